//! Autopilot configuration: control law, gains (Table 2 and tuned presets), loop rates, filters,
//! observer, potential and actuator limits; loadable from TOML.

use crate::filter::StageParams;
use crate::observer::ObserverGains;
use crate::potential::PotentialParams;
use plant::ActuatorLimits;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Which control law the autopilot flies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Law {
    /// The paper's law (eq. 19-30) with E6-E12 applied.
    Paper,
    /// The paper's law plus a disturbance observer on the velocity dynamics, the reference
    /// acceleration fed forward outside the eq. 25 filter, the attitude resolved at the inner
    /// rate and fed forward with its exact derivatives (see [`crate::observer`],
    /// [`crate::outer::OuterLoop::refresh`] and [`crate::flatness`]). Default.
    #[default]
    Extended,
    /// Eq. 23, 24 and 26 exactly as printed (E6), to show that they fail. Eq. 24's `sqrt(UᵀU/Z_col)`
    /// is imaginary since `Z_col < 0`; `|Z_col|` is used so the law can run at all.
    Printed,
}

impl std::str::FromStr for Law {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "paper" => Ok(Self::Paper),
            "extended" => Ok(Self::Extended),
            "printed" => Ok(Self::Printed),
            _ => Err(format!("unknown law `{s}` (expected paper, extended or printed)")),
        }
    }
}

/// Outer-loop gains (eq. 22-23).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OuterGains {
    pub k1v: f64,
    pub k2v: f64,
    pub k3v: f64,
    pub k4v: f64,
}

/// Inner-loop gains (eq. 28-30).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InnerGains {
    pub beta2: f64,
    pub k1: f64,
    pub k2: f64,
    pub k3: f64,
    pub k4: f64,
}

/// Controller gains.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gains {
    pub outer: OuterGains,
    pub inner: InnerGains,
}

impl Gains {
    /// Table 2 of the paper. With these the loop limit-cycles at about 5 Hz (E13).
    pub fn paper() -> Self {
        Self {
            outer: OuterGains {
                k1v: 1.0,
                k2v: 0.001,
                k3v: 1.0,
                k4v: 1.0,
            },
            inner: InnerGains {
                beta2: 1.0,
                k1: 0.001,
                k2: 18.0,
                k3: 0.001,
                k4: 18.0,
            },
        }
    }

    /// Tuned outer gains with Table 2's attitude gains: E13's k1V = k3V = 0.3, k4V = 0.01, but
    /// k2V = 0 instead of E13's 0.001. The eq. 25 filter turns the derivative of `k2V sign(e_P)`, an
    /// impulse at every zero crossing, into a 0.2 m/s² spike; with 0.001 case A reaches 1.6e-2 m,
    /// with 0 it reaches 8e-5 m. `Ṗ_d` is fed forward, so the term is unnecessary (E13).
    pub fn tuned() -> Self {
        Self {
            outer: OuterGains {
                k1v: 0.3,
                k2v: 0.0,
                k3v: 0.3,
                k4v: 0.01,
            },
            ..Self::paper()
        }
    }

    /// The extended law's gains: the tuned set with k1V = 1. The regularised `sig½` (ε = 1 cm,
    /// small-signal gain `k1V/√ε = 10 /s`) lets the position loop be stronger for large errors
    /// without the limit cycle the exact `sig½` has (the paper's law, unregularised, keeps the tuned
    /// set). k3V stays 0.3: larger values push the cyclic demand past its limit in the initial
    /// transient. Figures: docs/tracking.md, "Why the defaults".
    pub fn extended() -> Self {
        let mut g = Self::tuned();
        g.outer.k1v = 1.0;
        g
    }

    /// A preset by name (`paper`, `tuned` or `extended`).
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "paper" => Some(Self::paper()),
            "tuned" => Some(Self::tuned()),
            "extended" => Some(Self::extended()),
            _ => None,
        }
    }

    fn validate(&self) -> Result<(), (String, f64, &'static str)> {
        let o = &self.outer;
        let i = &self.inner;
        let all = [
            ("gains.outer.k1v", o.k1v),
            ("gains.outer.k2v", o.k2v),
            ("gains.outer.k3v", o.k3v),
            ("gains.outer.k4v", o.k4v),
            ("gains.inner.beta2", i.beta2),
            ("gains.inner.k1", i.k1),
            ("gains.inner.k2", i.k2),
            ("gains.inner.k3", i.k3),
            ("gains.inner.k4", i.k4),
        ];
        for (f, v) in all {
            if !(v.is_finite() && v >= 0.0) {
                return Err((f.into(), v, "must be finite and >= 0"));
            }
        }
        Ok(())
    }
}

/// Loop rates (E14): inner (attitude) and outer (position), an integer ratio apart.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rates {
    pub inner_hz: u32,
    pub outer_hz: u32,
}

impl Default for Rates {
    fn default() -> Self {
        Self {
            inner_hz: 1000,
            outer_hz: 250,
        }
    }
}

impl Rates {
    /// Inner steps per outer step.
    pub fn ratio(&self) -> u32 {
        self.inner_hz / self.outer_hz
    }

    /// Inner period (s).
    pub fn inner_dt_s(&self) -> f64 {
        1.0 / self.inner_hz as f64
    }

    /// Outer period (s).
    pub fn outer_dt_s(&self) -> f64 {
        1.0 / self.outer_hz as f64
    }

    fn validate(&self) -> Result<(), (String, f64, &'static str)> {
        if self.inner_hz == 0 || self.inner_hz > 100_000 {
            return Err(("rates.inner_hz".into(), self.inner_hz as f64, "must be in 1..=100000"));
        }
        if self.outer_hz == 0 || self.outer_hz > self.inner_hz || !self.inner_hz.is_multiple_of(self.outer_hz) {
            return Err((
                "rates.outer_hz".into(),
                self.outer_hz as f64,
                "must divide inner_hz (integer ratio, zero-order hold between)",
            ));
        }
        Ok(())
    }
}

/// Finite-time filter constants, with τ in loop periods so they follow the rates (E9).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Filters {
    /// τ of the velocity filter (eq. 25) in outer periods.
    pub outer_tau_periods: f64,
    /// τ of the attitude filter (eq. 27) in inner periods.
    pub inner_tau_periods: f64,
    /// `l` of every stage.
    pub l: f64,
    /// `m` of every stage.
    pub m: f64,
}

impl Default for Filters {
    /// E9's rule: τ = 2.5 outer periods, 5 inner periods, l = 1, m = 0.1.
    fn default() -> Self {
        Self {
            outer_tau_periods: 2.5,
            inner_tau_periods: 5.0,
            l: 1.0,
            m: 0.1,
        }
    }
}

impl Filters {
    /// The extended law's attitude filter: τ = 10 inner periods. Measured on case A: with E9's 5
    /// periods the attitude filter differentiates the outer loop's 250 Hz steps into a cyclic ripple
    /// (peak demand 0.19 rad, > 1 mrad reversals 400/s); with 10 periods the peak is 0.05 rad and
    /// the reversals 40/s, for 3e-5 m instead of 8e-6 m of error. (The paper's law, whose position
    /// loop limit-cycles, needs E9's faster filter to stay inside 2e-4 m.)
    pub fn extended() -> Self {
        Self {
            inner_tau_periods: 10.0,
            ..Self::default()
        }
    }
}

impl Filters {
    /// Stage constants of the velocity filter at `rates`.
    pub fn outer(&self, rates: &Rates) -> StageParams {
        StageParams {
            tau_s: self.outer_tau_periods * rates.outer_dt_s(),
            l: self.l,
            m: self.m,
        }
    }

    /// Stage constants of the attitude filter at `rates`.
    pub fn inner(&self, rates: &Rates) -> StageParams {
        StageParams {
            tau_s: self.inner_tau_periods * rates.inner_dt_s(),
            l: self.l,
            m: self.m,
        }
    }
}

/// Everything an [`crate::Autopilot`] needs besides the nominal model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AutopilotConfig {
    pub law: Law,
    pub gains: Gains,
    pub rates: Rates,
    pub filters: Filters,
    /// Observer on the velocity dynamics (extended law).
    pub observer_v: ObserverGains,
    pub potential: PotentialParams,
    /// The autopilot clips its own commands to these, so it knows what the plant applies.
    pub limits: ActuatorLimits,
    /// ε of the regularised `sig½` in the attitude surface (E11).
    pub sig_eps: f64,
    /// Extended law: ε of the regularised `sig½` (E11's form `e/sqrt(|e| + ε)`) and `sign`
    /// (`e/(|e| + ε)`) on `[e_P (m), e_V (m/s)]` in eq. 22-23. A `k4V sign(e_V)` jumps at every zero
    /// crossing of `e_V`, which a servo flies as command reversals; the exact `sig½` has infinite
    /// gain at zero, which no loop with the filters' and the sampling's delays can close (the
    /// paper's law limit-cycles). With the defaults (ε = 1 cm on e_P with k1V = 1, 1 mm/s on e_V with
    /// k3V = 0.3) the small-signal gains are 10 /s and 9.5 /s; convergence stays finite-time down to
    /// the ε-layer and exponential inside it. Figures: docs/tracking.md, "Why the defaults".
    pub outer_sig_eps: [f64; 2],
    /// Extended law: bound on the norm of the reference acceleration fed forward (m/s²). The
    /// default, 12 m/s², is above what a plan inside its bounds asks for at its nodes (with
    /// 25° of tilt and thrust up to 2 g, `|g e3 + R e3 T|` ≤ 11.5 m/s²; paper10's flight plan
    /// climbs away at 8.2 m/s²) and below the abrupt stops a minimum-time plan hides between its
    /// last node and `t_f` (19-25 m/s² on paper10's). The former 6 m/s² cut paper10's flight
    /// plan's take-off and made airframes 1, 2 and 8 lag by 0.31-0.43 m (docs/tracking.md).
    pub max_ref_accel_m_s2: f64,
    /// Extended law: feed the attitude that the reference's acceleration asks for forward with its
    /// exact rate and acceleration (differential flatness, from the reference's jerk and snap,
    /// [`crate::flatness`]), so that the attitude filter of eq. 27 acts on the feedback part only.
    pub flat_feed_forward: bool,
    /// Natural frequency (rad/s) of the critically damped reference model through which the inner
    /// loop follows the feed-forward attitude (`InnerLoop::follow`).
    pub ff_model_rad_s: f64,
    /// Largest commanded tilt of the thrust axis from vertical (rad); a safety limit, not a tuning
    /// knob. The resolved laws limit the tilt of the specific force and keep its vertical part.
    pub max_tilt_cmd_rad: f64,
    /// Bound on each component of the inner loop's integral term (rad/s², anti-windup).
    pub integral_limit: f64,
}

impl Default for AutopilotConfig {
    /// The extended law with its defaults ([`AutopilotConfig::for_law`]).
    fn default() -> Self {
        Self::for_law(Law::Extended)
    }
}

impl AutopilotConfig {
    /// Defaults for `law`: 1000/250 Hz, and the gains, filters and regularisation each law was
    /// measured to need (extended: [`Gains::extended`], [`Filters::extended`], `outer_sig_eps` =
    /// 1 cm and 1 mm/s; paper and printed: [`Gains::tuned`], E9's filters, exact `sig½`).
    pub fn for_law(law: Law) -> Self {
        let extended = law == Law::Extended;
        Self {
            law,
            gains: if extended { Gains::extended() } else { Gains::tuned() },
            rates: Rates::default(),
            filters: if extended {
                Filters::extended()
            } else {
                Filters::default()
            },
            observer_v: ObserverGains::default(),
            potential: if extended {
                PotentialParams::default()
            } else {
                PotentialParams::table2()
            },
            limits: ActuatorLimits::default(),
            sig_eps: 1e-3,
            outer_sig_eps: if extended { [1e-2, 1e-3] } else { [0.0, 0.0] },
            max_ref_accel_m_s2: 12.0,
            flat_feed_forward: extended,
            ff_model_rad_s: 50.0,
            max_tilt_cmd_rad: 45f64.to_radians(),
            integral_limit: 200.0,
        }
    }
}

/// Why an autopilot configuration could not be loaded.
#[derive(Debug)]
pub enum ConfigError {
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    Parse {
        path: PathBuf,
        message: String,
    },
    Invalid {
        path: PathBuf,
        field: String,
        value: f64,
        reason: &'static str,
    },
}

impl std::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Parse { path, message } => write!(f, "{}: {message}", path.display()),
            Self::Invalid {
                path,
                field,
                value,
                reason,
            } => {
                write!(f, "{}: field `{field}` = {value}: {reason}", path.display())
            }
        }
    }
}

impl std::error::Error for ConfigError {}

impl AutopilotConfig {
    /// Parses and validates TOML text (`path` names it in errors). Missing tables take the defaults.
    /// Fields the file leaves out take the defaults of the file's `law` ([`AutopilotConfig::for_law`]).
    pub fn from_toml(text: &str, path: &Path) -> Result<Self, ConfigError> {
        let parse = |message: String| ConfigError::Parse {
            path: path.to_path_buf(),
            message,
        };
        let file: toml::Table = toml::from_str(text).map_err(|e| parse(e.to_string()))?;
        let law = match file.get("law") {
            Some(v) => Law::deserialize(v.clone()).map_err(|e| parse(format!("field `law`: {e}")))?,
            None => Law::Extended,
        };
        let mut merged = toml::Table::try_from(Self::for_law(law)).expect("a configuration always serialises");
        merge(&mut merged, file);
        let cfg = Self::deserialize(merged).map_err(|e| parse(e.to_string()))?;
        cfg.validate().map_err(|(field, value, reason)| ConfigError::Invalid {
            path: path.to_path_buf(),
            field,
            value,
            reason,
        })?;
        Ok(cfg)
    }

    /// Reads and validates a TOML file (see [`AutopilotConfig::from_toml`]).
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml(&text, path)
    }

    /// Checks every field; the error gives field, value and reason.
    pub fn validate(&self) -> Result<(), (String, f64, &'static str)> {
        self.gains.validate()?;
        self.rates.validate()?;
        let f = &self.filters;
        for (n, v) in [
            ("filters.outer_tau_periods", f.outer_tau_periods),
            ("filters.inner_tau_periods", f.inner_tau_periods),
            ("filters.m", f.m),
        ] {
            // τ below one period makes the explicit-Euler filter unstable.
            if !(v.is_finite() && v > 0.0) || (n.contains("tau") && v < 1.0) {
                return Err((n.into(), v, "must be finite and > 0 (τ at least one period)"));
            }
        }
        if !(f.l.is_finite() && f.l >= 0.0) {
            return Err(("filters.l".into(), f.l, "must be finite and >= 0"));
        }
        for (name, o) in [("observer_v", &self.observer_v)] {
            for (k, v) in [("l1", o.l1), ("l2", o.l2), ("l3", o.l3), ("l4", o.l4), ("l5", o.l5)] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err((format!("{name}.{k}"), v, "must be finite and >= 0"));
                }
            }
        }
        self.potential
            .validate()
            .map_err(|(f, v, r)| (format!("potential.{f}"), v, r))?;
        let l = &self.limits;
        for (n, v) in [
            ("limits.col_rad", l.col_rad),
            ("limits.lon_rad", l.lon_rad),
            ("limits.lat_rad", l.lat_rad),
            ("limits.ped_rad", l.ped_rad),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err((n.into(), v, "must be finite and > 0"));
            }
        }
        for (i, v) in self.outer_sig_eps.iter().enumerate() {
            if !(v.is_finite() && *v >= 0.0) {
                return Err((format!("outer_sig_eps[{i}]"), *v, "must be finite and >= 0"));
            }
        }
        if !(self.sig_eps.is_finite() && self.sig_eps > 0.0) {
            return Err(("sig_eps".into(), self.sig_eps, "must be finite and > 0"));
        }
        if !(self.max_tilt_cmd_rad > 0.0 && self.max_tilt_cmd_rad < 1.5) {
            return Err(("max_tilt_cmd_rad".into(), self.max_tilt_cmd_rad, "must be in (0, 1.5)"));
        }
        if !(self.max_ref_accel_m_s2.is_finite() && self.max_ref_accel_m_s2 > 0.0) {
            return Err((
                "max_ref_accel_m_s2".into(),
                self.max_ref_accel_m_s2,
                "must be finite and > 0",
            ));
        }
        if !(self.ff_model_rad_s.is_finite()
            && self.ff_model_rad_s > 0.0
            && self.ff_model_rad_s * self.rates.inner_dt_s() <= 0.5)
        {
            return Err((
                "ff_model_rad_s".into(),
                self.ff_model_rad_s,
                "must be > 0 and at most half the inner rate (rad/s per Hz)",
            ));
        }
        if !(self.integral_limit.is_finite() && self.integral_limit > 0.0) {
            return Err(("integral_limit".into(), self.integral_limit, "must be finite and > 0"));
        }
        Ok(())
    }
}

/// Overlays `over` on `base`, table by table, so a file need only name what it changes.
fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}
