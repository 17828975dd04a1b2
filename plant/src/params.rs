//! Model parameters (Table 1), the parameter bias of section IV (E4), actuator limits, and the TOML
//! configuration of a plant.

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Parameters of eq. 1 for one airframe, as the equations use them (accelerations, not forces).
///
/// [`HeliParams::table1`] gives the nominal values of Table 1, which the controller keeps.
/// [`HeliParams::biased`] gives the plant's "true" values under a mass/inertia bias (E4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeliParams {
    /// Mass `m` (kg).
    pub m_kg: f64,
    /// Gravity `g` (m/s²).
    pub g_m_s2: f64,
    /// Rotor thrust at zero collective deviation, as an acceleration (m/s²): the `-g` inside
    /// `T = -g + Z_w w + Z_col δcol` (E2). Equals `g` for the nominal airframe, `g/1.3` under a 30 %
    /// mass bias (E4).
    pub trim_thrust_m_s2: f64,
    /// Heave damping `Z_w` (1/s).
    pub z_w_per_s: f64,
    /// Collective effectiveness `Z_col` (m/(rad·s²)); negative: `δcol > 0` is more upward thrust.
    pub z_col: f64,
    /// Diagonal of the inertia matrix `J` (kg·m²).
    pub j_kg_m2: [f64; 3],
    /// Diagonal of the rate-damping matrix `A` (1/s).
    pub a_per_s: [f64; 3],
    /// Control matrix `B` (1/s²), rows `[ṗ, q̇, ṙ]`, columns `[δlon, δlat, δped]`.
    pub b_per_s2: [[f64; 3]; 3],
    /// Collective-to-yaw coupling `N_col` (1/s²).
    pub n_col_per_s2: f64,
}

impl HeliParams {
    /// Table 1 of the paper.
    pub fn table1() -> Self {
        Self {
            m_kg: 8.2,
            g_m_s2: 9.81,
            trim_thrust_m_s2: 9.81,
            z_w_per_s: -0.7615,
            z_col: -131.4125,
            j_kg_m2: [0.18, 0.34, 0.28],
            a_per_s: [-48.1757, -25.5048, -0.9808],
            b_per_s2: [[0.0, 1689.5, 135.8], [894.5, 0.0, 0.0], [0.0, 0.0, 135.8]],
            n_col_per_s2: -0.3705,
        }
    }

    /// The true parameters of an airframe whose mass and inertia are `(1 + bias)` times these (E4):
    /// force terms (trim thrust, `Z_w`, `Z_col`) scale by `1/(1 + mass_bias)`, moment terms
    /// (`A`, `B`, `N_col`) by `1/(1 + inertia_bias)`.
    pub fn biased(&self, u: &Uncertainty) -> Self {
        let km = 1.0 + u.mass_bias;
        let kj = 1.0 + u.inertia_bias;
        let mut p = *self;
        p.m_kg *= km;
        p.trim_thrust_m_s2 /= km;
        p.z_w_per_s /= km;
        p.z_col /= km;
        p.j_kg_m2 = self.j_kg_m2.map(|v| v * kj);
        p.a_per_s = self.a_per_s.map(|v| v / kj);
        p.b_per_s2 = self.b_per_s2.map(|r| r.map(|v| v / kj));
        p.n_col_per_s2 /= kj;
        p
    }

    /// `J` as a matrix.
    pub fn j(&self) -> Vector3<f64> {
        Vector3::from(self.j_kg_m2)
    }

    /// `A` diagonal.
    pub fn a(&self) -> Vector3<f64> {
        Vector3::from(self.a_per_s)
    }

    /// `B` as a matrix.
    pub fn b(&self) -> Matrix3<f64> {
        let b = &self.b_per_s2;
        Matrix3::new(
            b[0][0], b[0][1], b[0][2], b[1][0], b[1][1], b[1][2], b[2][0], b[2][1], b[2][2],
        )
    }

    /// Checks every value is finite and physically meaningful; the error names the field.
    pub fn validate(&self) -> Result<(), (String, f64, &'static str)> {
        let pos = [
            ("m_kg", self.m_kg),
            ("g_m_s2", self.g_m_s2),
            ("trim_thrust_m_s2", self.trim_thrust_m_s2),
        ];
        for (f, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return Err((f.into(), v, "must be finite and > 0"));
            }
        }
        for (i, v) in self.j_kg_m2.iter().enumerate() {
            if !(v.is_finite() && *v > 0.0) {
                return Err((format!("j_kg_m2[{i}]"), *v, "must be finite and > 0"));
            }
        }
        if !(self.z_col.is_finite() && self.z_col < 0.0) {
            return Err((
                "z_col".into(),
                self.z_col,
                "must be finite and < 0 (δcol > 0 is more thrust, E2)",
            ));
        }
        let rest = [self.z_w_per_s, self.n_col_per_s2].into_iter().chain(self.a_per_s);
        for v in rest.chain(self.b_per_s2.iter().flatten().copied()) {
            if !v.is_finite() {
                return Err(("z_w_per_s/n_col_per_s2/a_per_s/b_per_s2".into(), v, "must be finite"));
            }
        }
        if self.b().determinant().abs() < 1e-9 {
            return Err(("b_per_s2".into(), self.b().determinant(), "B must be invertible (E12)"));
        }
        Ok(())
    }
}

impl Default for HeliParams {
    fn default() -> Self {
        Self::table1()
    }
}

/// Model uncertainty of section IV (E4): relative bias of the plant's mass and inertia.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Uncertainty {
    /// Relative mass bias (0.3 = 30 % heavier than nominal).
    pub mass_bias: f64,
    /// Relative inertia bias.
    pub inertia_bias: f64,
}

impl Uncertainty {
    /// The same relative bias on mass and inertia.
    pub fn uniform(bias: f64) -> Self {
        Self {
            mass_bias: bias,
            inertia_bias: bias,
        }
    }
}

/// Actuator limits (rad), symmetric about trim. Commands beyond them are clipped by the plant.
///
/// Defaults: collective ±0.15 rad (±8.6°: rotor force from −1 g (downward) to +3 g with Table 1's
/// `Z_col`),
/// cyclic (lon, lat) ±0.15 rad, pedal ±0.30 rad (pedal authority is low, E12).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorLimits {
    pub col_rad: f64,
    pub lon_rad: f64,
    pub lat_rad: f64,
    pub ped_rad: f64,
}

impl Default for ActuatorLimits {
    fn default() -> Self {
        Self {
            col_rad: 0.15,
            lon_rad: 0.15,
            lat_rad: 0.15,
            ped_rad: 0.30,
        }
    }
}

impl ActuatorLimits {
    /// Limits as `[col, lon, lat, ped]`.
    pub fn as_array(&self) -> [f64; 4] {
        [self.col_rad, self.lon_rad, self.lat_rad, self.ped_rad]
    }
}

/// A plant's TOML configuration. Every table is optional and defaults as documented.
///
/// ```toml
/// substeps = 2                  # RK4 sub-steps per plant step
/// [params]                      # Table 1 (all fields required if the table is present)
/// m_kg = 8.2
/// # ...
/// [uncertainty]
/// mass_bias = 0.3
/// inertia_bias = 0.3
/// [limits]
/// col_rad = 0.15
/// lon_rad = 0.15
/// lat_rad = 0.15
/// ped_rad = 0.3
/// [disturbance]
/// kind = "paper"                # or "none"
/// scale = 0.05
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    pub params: HeliParams,
    pub uncertainty: Uncertainty,
    pub limits: ActuatorLimits,
    pub disturbance: crate::Disturbance,
    /// RK4 sub-steps per plant step.
    pub substeps: u32,
}

impl Default for PlantConfig {
    fn default() -> Self {
        Self {
            params: HeliParams::table1(),
            uncertainty: Uncertainty::default(),
            limits: ActuatorLimits::default(),
            disturbance: crate::Disturbance::None,
            substeps: 2,
        }
    }
}

/// Why a plant configuration could not be loaded.
#[derive(Debug)]
pub enum PlantConfigError {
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

impl std::fmt::Display for PlantConfigError {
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

impl std::error::Error for PlantConfigError {}

impl PlantConfig {
    /// Parses and validates TOML text; `path` is only used in error messages.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self, PlantConfigError> {
        let cfg: PlantConfig = toml::from_str(text).map_err(|e| PlantConfigError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        cfg.validate()
            .map_err(|(field, value, reason)| PlantConfigError::Invalid {
                path: path.to_path_buf(),
                field,
                value,
                reason,
            })?;
        Ok(cfg)
    }

    /// Reads and validates a TOML file.
    pub fn load(path: &Path) -> Result<Self, PlantConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| PlantConfigError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml(&text, path)
    }

    /// Checks every field; the error gives field, value and reason.
    pub fn validate(&self) -> Result<(), (String, f64, &'static str)> {
        self.params
            .validate()
            .map_err(|(f, v, r)| (format!("params.{f}"), v, r))?;
        let u = &self.uncertainty;
        for (f, v) in [
            ("uncertainty.mass_bias", u.mass_bias),
            ("uncertainty.inertia_bias", u.inertia_bias),
        ] {
            if !(v.is_finite() && v > -0.9) {
                return Err((f.into(), v, "must be finite and > -0.9"));
            }
        }
        let l = &self.limits;
        for (f, v) in [
            ("limits.col_rad", l.col_rad),
            ("limits.lon_rad", l.lon_rad),
            ("limits.lat_rad", l.lat_rad),
            ("limits.ped_rad", l.ped_rad),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err((f.into(), v, "must be finite and > 0"));
            }
        }
        self.disturbance
            .validate()
            .map_err(|(f, v, r)| (format!("disturbance.{f}"), v, r))?;
        if self.substeps == 0 || self.substeps > 1000 {
            return Err(("substeps".into(), self.substeps as f64, "must be in 1..=1000"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bias_scales_force_and_moment_terms() {
        let p = HeliParams::table1().biased(&Uncertainty::uniform(0.3));
        assert!((p.m_kg - 10.66).abs() < 1e-12);
        assert!((p.trim_thrust_m_s2 - 9.81 / 1.3).abs() < 1e-12);
        assert!((p.b_per_s2[0][1] - 1689.5 / 1.3).abs() < 1e-9);
        assert!((p.j_kg_m2[1] - 0.34 * 1.3).abs() < 1e-12);
    }

    /// B is invertible with det ≈ -2.05e8 (E12); its inverse is exact to rounding.
    #[test]
    fn b_inverse_is_exact() {
        let b = HeliParams::table1().b();
        assert!((b.determinant() + 2.0525e8).abs() < 1e5, "det B = {}", b.determinant());
        let bi = b.try_inverse().unwrap();
        assert!((b * bi - Matrix3::identity()).norm() < 1e-14);
        assert!((bi * b - Matrix3::identity()).norm() < 1e-14);
        // Pedal authority is low: a unit yaw acceleration needs 1/135.8 rad of pedal.
        assert!((bi[(2, 2)] - 1.0 / 135.8).abs() < 1e-15);
    }

    #[test]
    fn config_errors_name_the_field_and_value() {
        let path = Path::new("cfg.toml");
        let e = PlantConfig::from_toml(
            "[limits]\ncol_rad = -1.0\nlon_rad = 0.1\nlat_rad = 0.1\nped_rad = 0.1\n",
            path,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("cfg.toml") && e.contains("limits.col_rad") && e.contains("-1"),
            "{e}"
        );
        let e = PlantConfig::from_toml("substeps = 2\nbogus = 1\n", path)
            .unwrap_err()
            .to_string();
        assert!(e.contains("bogus"), "{e}");
        let e = PlantConfig::from_toml("[disturbance]\nkind = \"paper\"\nscale = nan\n", path)
            .unwrap_err()
            .to_string();
        assert!(e.contains("disturbance.scale"), "{e}");
        let ok = PlantConfig::from_toml("[uncertainty]\nmass_bias = 0.3\ninertia_bias = 0.3\n", path).unwrap();
        assert_eq!(ok.uncertainty, Uncertainty::uniform(0.3));
        assert_eq!(ok.params, HeliParams::table1());
    }
}
