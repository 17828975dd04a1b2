//! The scenario file: airframes with start and goal positions, bounds (eq. 5, E15, E16), separation
//! (eq. 9, E18), number of LG points K and solver settings; its validation and the generator behind
//! `planner gen`.
//!
//! Positions are NED metres `[x, y, z]` with z down, so altitude is `-z` (E2, E15).

use crate::prng::SplitMix64;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Which initial guess the SQP starts from (section III.A.2, E21).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Guess {
    /// The RRT paths of section III.A.2-3, time-scaled on a common clock.
    Rrt,
    /// Straight lines from start to goal on a common smooth time scaling.
    Straight,
}

impl Guess {
    /// `"rrt"` or `"straight"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Rrt => "rrt",
            Self::Straight => "straight",
        }
    }

    /// Parses `"rrt"` or `"straight"`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "rrt" => Some(Self::Rrt),
            "straight" => Some(Self::Straight),
            _ => None,
        }
    }
}

/// Which NLP and iteration solve the transcription.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Method {
    /// The SQP on the convex reformulation with thrust-vector controls ([`crate::convex`]): convex cone
    /// subproblems, separation linearised. The default.
    Convex,
    /// The SQP on the Euler-angle NLP of [`crate::transcription`] ([`crate::nlp`]): the paper's
    /// controls as they are, QP subproblems with a convexified Hessian and a line search.
    Nlp,
}

impl Method {
    /// `"convex"` or `"nlp"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Convex => "convex",
            Self::Nlp => "nlp",
        }
    }

    /// Parses `"convex"` or `"nlp"`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "convex" => Some(Self::Convex),
            "nlp" => Some(Self::Nlp),
            _ => None,
        }
    }
}

/// One airframe's boundary positions (eq. 6); velocities are zero at both ends (eq. 7).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Airframe {
    /// Start position (m, NED).
    pub start: [f64; 3],
    /// Goal position (m, NED).
    pub goal: [f64; 3],
}

/// The hard bounds of eq. 5 with E15 (altitude) and E16 (thrust).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// `|x|, |y| ≤ xy_m`.
    pub xy_m: f64,
    /// `0 ≤ -z ≤ alt_max_m`.
    pub alt_max_m: f64,
    /// `|u|, |v|, |w| ≤ speed_m_s`.
    pub speed_m_s: f64,
    /// `|φ|, |θ|, |ψ| ≤ angle_deg`.
    pub angle_deg: f64,
    /// Lower thrust bound (m/s², `-2g` in E16).
    pub thrust_min_m_s2: f64,
    /// Upper thrust bound (m/s², `0` in E16).
    pub thrust_max_m_s2: f64,
}

impl Default for Bounds {
    /// The paper's values.
    fn default() -> Self {
        Self {
            xy_m: 300.0,
            alt_max_m: 300.0,
            speed_m_s: 10.0,
            angle_deg: 25.0,
            thrust_min_m_s2: -2.0 * crate::model::G,
            thrust_max_m_s2: 0.0,
        }
    }
}

/// SQP and refinement settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverSettings {
    /// Largest number of SQP iterations over all refinement rounds.
    pub max_iterations: usize,
    /// Feasibility tolerance on the node constraints (m, m/s).
    pub tol_feas: f64,
    /// Step tolerance (scaled variables, ∞-norm).
    pub tol_step: f64,
    /// Upper bound on `t_f` (s); an unreachable value makes the problem infeasible.
    pub tf_max_s: f64,
    /// Dense-grid refinement rounds (E20). A round ends the loop as soon as the dense check is
    /// clean, so the cap only decides when a plan that keeps needing points is given up. Default 30:
    /// the flight plans (`--flight`) of the generated 40-airframe scenarios need 9, 14 and 15
    /// rounds (seeds 1-3), and at 10 two of the three ended `unsafe_between_nodes` a few mm short.
    pub max_refinements: usize,
    /// Samples per node interval of the dense check (E20: at least 20).
    pub dense_samples: usize,
    /// Initial guess.
    pub guess: Guess,
    /// Method.
    pub method: Method,
}

impl Default for SolverSettings {
    fn default() -> Self {
        Self {
            max_iterations: 500,
            tol_feas: 1e-5,
            tol_step: 1e-6,
            tf_max_s: 1000.0,
            max_refinements: 30,
            dense_samples: 20,
            guess: Guess::Rrt,
            method: Method::Convex,
        }
    }
}

/// RRT settings (section III.A.2-3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RrtSettings {
    /// Step length δ of Step 3 (m), the same for all airframes.
    pub step_m: f64,
    /// Goal bias `p_g` of Step 1.
    pub goal_bias: f64,
    /// Largest number of random samples per airframe.
    pub max_samples: usize,
    /// Seed of the random point selection.
    pub seed: u64,
    /// Horizontal margin (m) of the sampling box around all starts and goals.
    pub margin_m: f64,
    /// Altitude margin (m) above the highest start or goal of the sampling box.
    pub alt_margin_m: f64,
    /// Shorten the raw tree path by collision-checked shortcuts (same step, same clock).
    pub smooth: bool,
    /// Cruise speed of the time scaling of the RRT guess (m/s).
    pub speed_m_s: f64,
}

impl Default for RrtSettings {
    fn default() -> Self {
        Self {
            step_m: 5.0,
            goal_bias: 0.3,
            max_samples: 20_000,
            seed: 1,
            margin_m: 20.0,
            alt_margin_m: 20.0,
            smooth: true,
            speed_m_s: 10.0,
        }
    }
}

/// Planning inside tighter limits than the hard ones, so the autopilot has room to correct errors,
/// and a small weight on control rates against bang-bang switching. With the `convex` method a
/// flight plan also arrives level (hover thrust at t_f), so the reference acceleration does not
/// jump to zero at the goal. The comparison figures use the paper's problem as is (no margin).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightMargin {
    /// Tilt limit `|φ|, |θ|` (deg), below the hard `angle_deg`.
    pub tilt_deg: f64,
    /// Yaw limit `|ψ|` (deg), at most the hard `angle_deg`. 0 by default: a flight plan holds the
    /// heading, since the helicopter's yaw authority is low (pedal, E12) and a plan that swings
    /// the yaw through its bound leaves the attitude loop less room; the paper's problem uses the
    /// whole yaw range (E23).
    pub yaw_deg: f64,
    /// Speed limit per axis (m/s), below the hard `speed_m_s`.
    pub speed_m_s: f64,
    /// Weight `ρ` of the control-rate term added to the objective. Method `convex`:
    /// `ρ Σ_k ‖(F̂_{k+1} − F̂_k) / (σ̄ g)‖²` over consecutive LG nodes (the thrust vector in units of
    /// g). Method `nlp`: `ρ Σ_k ‖(U_{k+1} − U_k) / s_U‖²` (`s_U` = 0.1 rad for angles, g for thrust).
    pub control_rate_weight: f64,
    /// Separation (m) planned on top of `separation_m`, on the nodes and on the dense grid, for
    /// the tracking error in flight.
    pub separation_extra_m: f64,
}

impl Default for FlightMargin {
    /// Documented defaults for flight: 20° tilt (5° under the hard limit), 8 m/s per axis (2 m/s
    /// under), 1 m of extra separation (more than the lock-step flights' tracking error) and a
    /// control-rate weight of 1e-2, which costs about 1 % of t_f on paper10 and keeps its
    /// dense-grid refinement settling (the measurements are in docs/planner.md, "Flight margin").
    fn default() -> Self {
        Self {
            tilt_deg: 20.0,
            yaw_deg: 0.0,
            speed_m_s: 8.0,
            control_rate_weight: 1e-2,
            separation_extra_m: 1.0,
        }
    }
}

/// A validated scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Name, for logs.
    pub name: String,
    /// The airframes, in formation order.
    pub airframes: Vec<Airframe>,
    /// Minimum Euclidean separation `‖P_i − P_j‖` (m, eq. 9 with E18).
    pub separation_m: f64,
    /// Number of LG points K.
    pub k: usize,
    /// Hard bounds (eq. 5).
    pub bounds: Bounds,
    /// SQP settings.
    pub solver: SolverSettings,
    /// RRT settings.
    pub rrt: RrtSettings,
    /// Optional flight margin (off for the paper's problem).
    pub flight_margin: Option<FlightMargin>,
}

/// Why a scenario was rejected. Every message names the file, the field and the value.
#[derive(Debug)]
pub enum ScenarioError {
    /// The file could not be read.
    Io { path: PathBuf, source: std::io::Error },
    /// The file is not valid TOML for a scenario (the parser's message names the field).
    Parse { path: PathBuf, message: String },
    /// A required field is missing.
    Missing { path: PathBuf, field: String },
    /// A field has a value outside its domain.
    Invalid {
        path: PathBuf,
        field: String,
        value: String,
        reason: String,
    },
    /// Two starts or two goals are closer than the separation.
    TooClose {
        path: PathBuf,
        field_a: String,
        field_b: String,
        distance_m: f64,
        separation_m: f64,
    },
}

impl std::fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Io { path, source } => write!(f, "{}: {source}", path.display()),
            Self::Parse { path, message } => write!(f, "{}: not a valid scenario: {message}", path.display()),
            Self::Missing { path, field } => write!(f, "{}: missing field `{field}`", path.display()),
            Self::Invalid { path, field, value, reason } => {
                write!(f, "{}: field `{field}` = {value}: {reason}", path.display())
            }
            Self::TooClose { path, field_a, field_b, distance_m, separation_m } => write!(
                f,
                "{}: `{field_a}` and `{field_b}` are {distance_m:.3} m apart, closer than separation_m = {separation_m}",
                path.display()
            ),
        }
    }
}

impl std::error::Error for ScenarioError {}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAirframe {
    start: Option<Vec<f64>>,
    goal: Option<Vec<f64>>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawBounds {
    xy_m: Option<f64>,
    alt_max_m: Option<f64>,
    speed_m_s: Option<f64>,
    angle_deg: Option<f64>,
    thrust_min_m_s2: Option<f64>,
    thrust_max_m_s2: Option<f64>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawSolver {
    max_iterations: Option<i64>,
    tol_feas: Option<f64>,
    tol_step: Option<f64>,
    tf_max_s: Option<f64>,
    max_refinements: Option<i64>,
    dense_samples: Option<i64>,
    guess: Option<String>,
    method: Option<String>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawRrt {
    step_m: Option<f64>,
    goal_bias: Option<f64>,
    max_samples: Option<i64>,
    seed: Option<i64>,
    margin_m: Option<f64>,
    alt_margin_m: Option<f64>,
    smooth: Option<bool>,
    speed_m_s: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFlight {
    tilt_deg: Option<f64>,
    yaw_deg: Option<f64>,
    speed_m_s: Option<f64>,
    control_rate_weight: Option<f64>,
    separation_extra_m: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: Option<String>,
    separation_m: Option<f64>,
    k: Option<i64>,
    bounds: Option<RawBounds>,
    solver: Option<RawSolver>,
    rrt: Option<RawRrt>,
    flight_margin: Option<RawFlight>,
    airframes: Option<Vec<RawAirframe>>,
}

/// Largest formation a scenario may hold.
pub const MAX_AIRFRAMES: usize = 200;

struct Checker<'a> {
    path: &'a Path,
}

impl Checker<'_> {
    fn missing(&self, field: &str) -> ScenarioError {
        ScenarioError::Missing {
            path: self.path.to_path_buf(),
            field: field.to_string(),
        }
    }
    fn invalid(&self, field: &str, value: impl std::fmt::Display, reason: &str) -> ScenarioError {
        ScenarioError::Invalid {
            path: self.path.to_path_buf(),
            field: field.to_string(),
            value: value.to_string(),
            reason: reason.to_string(),
        }
    }
    fn req<T>(&self, v: Option<T>, field: &str) -> Result<T, ScenarioError> {
        v.ok_or_else(|| self.missing(field))
    }
    fn finite(&self, v: f64, field: &str) -> Result<f64, ScenarioError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.invalid(field, v, "must be a finite number"))
        }
    }
    fn positive(&self, v: f64, field: &str) -> Result<f64, ScenarioError> {
        let v = self.finite(v, field)?;
        if v > 0.0 {
            Ok(v)
        } else {
            Err(self.invalid(field, v, "must be positive"))
        }
    }
    fn int_in(&self, v: i64, lo: i64, hi: i64, field: &str) -> Result<usize, ScenarioError> {
        if (lo..=hi).contains(&v) {
            Ok(v as usize)
        } else {
            Err(self.invalid(field, v, &format!("must be an integer in {lo}..={hi}")))
        }
    }
    fn point(&self, v: Option<Vec<f64>>, field: &str, b: &Bounds) -> Result<[f64; 3], ScenarioError> {
        let v = self.req(v, field)?;
        if v.len() != 3 {
            return Err(self.invalid(field, format!("{v:?}"), "must be [x, y, z] (m, NED)"));
        }
        for (c, &x) in v.iter().enumerate() {
            self.finite(x, &format!("{field}[{c}]"))?;
        }
        for c in 0..2 {
            if v[c].abs() > b.xy_m {
                return Err(self.invalid(
                    &format!("{field}[{c}]"),
                    v[c],
                    &format!("outside the bound |{}| ≤ bounds.xy_m = {}", ["x", "y"][c], b.xy_m),
                ));
            }
        }
        if !(v[2] <= 0.0 && -v[2] <= b.alt_max_m) {
            return Err(self.invalid(
                &format!("{field}[2]"),
                v[2],
                &format!(
                    "z is down (NED): altitude -z must be in [0, bounds.alt_max_m = {}]",
                    b.alt_max_m
                ),
            ));
        }
        Ok([v[0], v[1], v[2]])
    }
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses and validates scenario text; `path` is only used in messages.
    pub fn parse(text: &str, path: &Path) -> Result<Self, ScenarioError> {
        let raw: RawScenario = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let ck = Checker { path };
        let rb = ck.req(raw.bounds, "bounds")?;
        let bounds = Bounds {
            xy_m: ck.positive(ck.req(rb.xy_m, "bounds.xy_m")?, "bounds.xy_m")?,
            alt_max_m: ck.positive(ck.req(rb.alt_max_m, "bounds.alt_max_m")?, "bounds.alt_max_m")?,
            speed_m_s: ck.positive(ck.req(rb.speed_m_s, "bounds.speed_m_s")?, "bounds.speed_m_s")?,
            angle_deg: ck.positive(ck.req(rb.angle_deg, "bounds.angle_deg")?, "bounds.angle_deg")?,
            thrust_min_m_s2: ck.finite(
                ck.req(rb.thrust_min_m_s2, "bounds.thrust_min_m_s2")?,
                "bounds.thrust_min_m_s2",
            )?,
            thrust_max_m_s2: ck.finite(
                ck.req(rb.thrust_max_m_s2, "bounds.thrust_max_m_s2")?,
                "bounds.thrust_max_m_s2",
            )?,
        };
        if bounds.angle_deg >= 90.0 {
            return Err(ck.invalid("bounds.angle_deg", bounds.angle_deg, "must be below 90"));
        }
        if !(bounds.thrust_min_m_s2 < bounds.thrust_max_m_s2) {
            return Err(ck.invalid(
                "bounds.thrust_min_m_s2",
                bounds.thrust_min_m_s2,
                &format!("must be below bounds.thrust_max_m_s2 = {}", bounds.thrust_max_m_s2),
            ));
        }
        let g = crate::model::G;
        if !(bounds.thrust_min_m_s2 <= -g && -g <= bounds.thrust_max_m_s2) {
            return Err(ck.invalid(
                "bounds.thrust_min_m_s2",
                bounds.thrust_min_m_s2,
                &format!("the thrust range must contain hover, T = -g = {}", -g),
            ));
        }
        let separation_m = ck.positive(ck.req(raw.separation_m, "separation_m")?, "separation_m")?;
        let k = ck.int_in(ck.req(raw.k, "k")?, 2, crate::lg::LegendreGauss::MAX_K as i64, "k")?;

        let d = SolverSettings::default();
        let rs = raw.solver.unwrap_or_default();
        let guess = match rs.guess {
            None => d.guess,
            Some(s) => Guess::parse(&s)
                .ok_or_else(|| ck.invalid("solver.guess", format!("{s:?}"), "must be \"rrt\" or \"straight\""))?,
        };
        let method = match rs.method {
            None => d.method,
            Some(s) => Method::parse(&s)
                .ok_or_else(|| ck.invalid("solver.method", format!("{s:?}"), "must be \"convex\" or \"nlp\""))?,
        };
        let solver = SolverSettings {
            max_iterations: ck.int_in(
                rs.max_iterations.unwrap_or(d.max_iterations as i64),
                1,
                100_000,
                "solver.max_iterations",
            )?,
            tol_feas: ck.positive(rs.tol_feas.unwrap_or(d.tol_feas), "solver.tol_feas")?,
            tol_step: ck.positive(rs.tol_step.unwrap_or(d.tol_step), "solver.tol_step")?,
            tf_max_s: ck.positive(rs.tf_max_s.unwrap_or(d.tf_max_s), "solver.tf_max_s")?,
            max_refinements: ck.int_in(
                rs.max_refinements.unwrap_or(d.max_refinements as i64),
                0,
                1000,
                "solver.max_refinements",
            )?,
            dense_samples: ck.int_in(
                rs.dense_samples.unwrap_or(d.dense_samples as i64),
                20,
                10_000,
                "solver.dense_samples",
            )?,
            guess,
            method,
        };
        let d = RrtSettings::default();
        let rr = raw.rrt.unwrap_or_default();
        let goal_bias = ck.finite(rr.goal_bias.unwrap_or(d.goal_bias), "rrt.goal_bias")?;
        if !(0.0..1.0).contains(&goal_bias) {
            return Err(ck.invalid("rrt.goal_bias", goal_bias, "must be in [0, 1)"));
        }
        let seed = rr.seed.unwrap_or(d.seed as i64);
        if seed < 0 {
            return Err(ck.invalid("rrt.seed", seed, "must be non-negative"));
        }
        let rrt = RrtSettings {
            step_m: ck.positive(rr.step_m.unwrap_or(d.step_m), "rrt.step_m")?,
            goal_bias,
            max_samples: ck.int_in(
                rr.max_samples.unwrap_or(d.max_samples as i64),
                1,
                10_000_000,
                "rrt.max_samples",
            )?,
            seed: seed as u64,
            margin_m: ck.positive(rr.margin_m.unwrap_or(d.margin_m), "rrt.margin_m")?,
            alt_margin_m: ck.positive(rr.alt_margin_m.unwrap_or(d.alt_margin_m), "rrt.alt_margin_m")?,
            smooth: rr.smooth.unwrap_or(d.smooth),
            speed_m_s: ck.positive(rr.speed_m_s.unwrap_or(d.speed_m_s), "rrt.speed_m_s")?,
        };
        let flight_margin = match raw.flight_margin {
            None => None,
            Some(f) => {
                let d = FlightMargin::default();
                let fm = FlightMargin {
                    tilt_deg: ck.positive(f.tilt_deg.unwrap_or(d.tilt_deg), "flight_margin.tilt_deg")?,
                    yaw_deg: ck.finite(f.yaw_deg.unwrap_or(d.yaw_deg), "flight_margin.yaw_deg")?,
                    speed_m_s: ck.positive(f.speed_m_s.unwrap_or(d.speed_m_s), "flight_margin.speed_m_s")?,
                    control_rate_weight: ck.finite(
                        f.control_rate_weight.unwrap_or(d.control_rate_weight),
                        "flight_margin.control_rate_weight",
                    )?,
                    separation_extra_m: ck.finite(
                        f.separation_extra_m.unwrap_or(d.separation_extra_m),
                        "flight_margin.separation_extra_m",
                    )?,
                };
                Some(fm)
            }
        };
        let raw_af = ck.req(raw.airframes, "airframes")?;
        let mut airframes = Vec::with_capacity(raw_af.len());
        for (i, a) in raw_af.into_iter().enumerate() {
            let start = ck.point(a.start, &format!("airframes[{i}].start"), &bounds)?;
            let goal = ck.point(a.goal, &format!("airframes[{i}].goal"), &bounds)?;
            airframes.push(Airframe { start, goal });
        }
        let s = Scenario {
            name: raw.name.unwrap_or_else(|| {
                path.file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default()
            }),
            airframes,
            separation_m,
            k,
            bounds,
            solver,
            rrt,
            flight_margin,
        };
        s.validate(path)?;
        Ok(s)
    }

    /// Checks the invariants a scenario built in code must also meet: at least one airframe, finite
    /// positions inside the bounds, starts and goals at least the separation apart, a valid flight
    /// margin. `path` is only used in messages.
    pub fn validate(&self, path: &Path) -> Result<(), ScenarioError> {
        let ck = Checker { path };
        if self.airframes.is_empty() || self.airframes.len() > MAX_AIRFRAMES {
            return Err(ck.invalid(
                "airframes",
                format!("{} entries", self.airframes.len()),
                &format!("must hold 1..={MAX_AIRFRAMES} airframes"),
            ));
        }
        ck.positive(self.separation_m, "separation_m")?;
        if !(2..=crate::lg::LegendreGauss::MAX_K).contains(&self.k) {
            return Err(ck.invalid(
                "k",
                self.k,
                &format!("must be in 2..={}", crate::lg::LegendreGauss::MAX_K),
            ));
        }
        for (i, a) in self.airframes.iter().enumerate() {
            for (name, p) in [("start", a.start), ("goal", a.goal)] {
                ck.point(Some(p.to_vec()), &format!("airframes[{i}].{name}"), &self.bounds)?;
            }
        }
        if let Some((name, i, j, d)) = self.first_pair_closer_than(self.separation_m) {
            return Err(ScenarioError::TooClose {
                path: path.to_path_buf(),
                field_a: format!("airframes[{i}].{name}"),
                field_b: format!("airframes[{j}].{name}"),
                distance_m: d,
                separation_m: self.separation_m,
            });
        }
        if let Some(f) = &self.flight_margin {
            if !(f.tilt_deg > 0.0 && f.tilt_deg <= self.bounds.angle_deg) {
                return Err(ck.invalid(
                    "flight_margin.tilt_deg",
                    f.tilt_deg,
                    &format!("must be in (0, bounds.angle_deg = {}]", self.bounds.angle_deg),
                ));
            }
            if !(f.yaw_deg >= 0.0 && f.yaw_deg <= self.bounds.angle_deg) {
                return Err(ck.invalid(
                    "flight_margin.yaw_deg",
                    f.yaw_deg,
                    &format!("must be in [0, bounds.angle_deg = {}]", self.bounds.angle_deg),
                ));
            }
            if !(f.speed_m_s > 0.0 && f.speed_m_s <= self.bounds.speed_m_s) {
                return Err(ck.invalid(
                    "flight_margin.speed_m_s",
                    f.speed_m_s,
                    &format!("must be in (0, bounds.speed_m_s = {}]", self.bounds.speed_m_s),
                ));
            }
            if !(f.control_rate_weight >= 0.0 && f.control_rate_weight.is_finite()) {
                return Err(ck.invalid(
                    "flight_margin.control_rate_weight",
                    f.control_rate_weight,
                    "must be finite and ≥ 0",
                ));
            }
            if !(f.separation_extra_m >= 0.0 && f.separation_extra_m.is_finite()) {
                return Err(ck.invalid(
                    "flight_margin.separation_extra_m",
                    f.separation_extra_m,
                    "must be finite and ≥ 0",
                ));
            }
            // The extra separation must fit between the starts and between the goals.
            let need = self.separation_m + f.separation_extra_m;
            if let Some((name, i, j, d)) = self.first_pair_closer_than(need) {
                return Err(ck.invalid(
                    "flight_margin.separation_extra_m",
                    f.separation_extra_m,
                    &format!(
                        "airframes[{i}].{name} and airframes[{j}].{name} are {d:.3} m apart, less than \
                         separation_m + separation_extra_m = {need}"
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The first pair of starts, then of goals, closer than `limit_m`: (`"start"` or `"goal"`, i, j,
    /// distance).
    fn first_pair_closer_than(&self, limit_m: f64) -> Option<(&'static str, usize, usize, f64)> {
        let n = self.airframes.len();
        type End = (&'static str, fn(&Airframe) -> [f64; 3]);
        let ends: [End; 2] = [("start", |a| a.start), ("goal", |a| a.goal)];
        ends.into_iter().find_map(|(name, at)| {
            (0..n)
                .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
                .map(|(i, j)| (name, i, j, dist(at(&self.airframes[i]), at(&self.airframes[j]))))
                .find(|&(.., d)| d < limit_m)
        })
    }

    /// A generated scenario of `n` airframes whose straight-line paths cross: starts on a 10 m grid in
    /// the (-x, -y) corner on the ground, goals a 10 m-spaced formation at 20 m altitude across the
    /// field, assigned in a random order (deterministic for `seed`).
    pub fn generated(n: usize, seed: u64, k: usize) -> Self {
        let n = n.clamp(1, MAX_AIRFRAMES);
        let cols = (n as f64).sqrt().ceil() as usize;
        let spacing = 10.0;
        let starts: Vec<[f64; 3]> = (0..n)
            .map(|i| {
                [
                    -250.0 + spacing * (i % cols) as f64,
                    -250.0 + spacing * (i / cols) as f64,
                    0.0,
                ]
            })
            .collect();
        let mut goals: Vec<[f64; 3]> = (0..n)
            .map(|i| {
                [
                    100.0 + spacing * (i / cols) as f64,
                    100.0 + spacing * (i % cols) as f64,
                    -20.0,
                ]
            })
            .collect();
        let mut rng = SplitMix64::new(seed);
        for i in (1..n).rev() {
            let j = rng.below(i + 1);
            goals.swap(i, j);
        }
        Scenario {
            name: format!("generated-n{n}-seed{seed}"),
            airframes: starts
                .into_iter()
                .zip(goals)
                .map(|(start, goal)| Airframe { start, goal })
                .collect(),
            separation_m: 5.0,
            k,
            bounds: Bounds::default(),
            solver: SolverSettings::default(),
            rrt: RrtSettings {
                seed,
                ..RrtSettings::default()
            },
            flight_margin: None,
        }
    }

    /// The scenario as TOML text that [`Scenario::parse`] reads back.
    pub fn to_toml(&self) -> String {
        let b = &self.bounds;
        let s = &self.solver;
        let r = &self.rrt;
        let mut t = format!(
            "# Formation-generation scenario (paper section II, ERRATA E15-E18). Positions NED (m), z down.\n\
             name = {:?}\nseparation_m = {:?}\nk = {}\n\n[bounds]\nxy_m = {:?}\nalt_max_m = {:?}\nspeed_m_s = {:?}\n\
             angle_deg = {:?}\nthrust_min_m_s2 = {:?}\nthrust_max_m_s2 = {:?}\n\n[solver]\nmax_iterations = {}\n\
             tol_feas = {:e}\ntol_step = {:e}\ntf_max_s = {:?}\nmax_refinements = {}\ndense_samples = {}\nguess = {:?}\nmethod = {:?}\n\n\
             [rrt]\nstep_m = {:?}\ngoal_bias = {:?}\nmax_samples = {}\nseed = {}\nmargin_m = {:?}\nalt_margin_m = {:?}\n\
             smooth = {}\nspeed_m_s = {:?}\n",
            self.name, self.separation_m, self.k, b.xy_m, b.alt_max_m, b.speed_m_s, b.angle_deg, b.thrust_min_m_s2,
            b.thrust_max_m_s2, s.max_iterations, s.tol_feas, s.tol_step, s.tf_max_s, s.max_refinements, s.dense_samples,
            s.guess.name(), s.method.name(), r.step_m, r.goal_bias, r.max_samples, r.seed, r.margin_m, r.alt_margin_m, r.smooth, r.speed_m_s
        );
        if let Some(f) = &self.flight_margin {
            t += &format!(
                "\n[flight_margin]\ntilt_deg = {:?}\nyaw_deg = {:?}\nspeed_m_s = {:?}\ncontrol_rate_weight = {:e}\nseparation_extra_m = {:?}\n",
                f.tilt_deg, f.yaw_deg, f.speed_m_s, f.control_rate_weight, f.separation_extra_m
            );
        }
        for a in &self.airframes {
            t += &format!(
                "\n[[airframes]]\nstart = [{:?}, {:?}, {:?}]\ngoal = [{:?}, {:?}, {:?}]\n",
                a.start[0], a.start[1], a.start[2], a.goal[0], a.goal[1], a.goal[2]
            );
        }
        t
    }
}

/// Euclidean distance.
pub fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}
