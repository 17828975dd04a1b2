//! External disturbances of section IV, read as in E5.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// The disturbance acting on every airframe.
///
/// The paper writes `d_V` with `Δm = 0.3 m` as if it were an acceleration; as an acceleration it would
/// reach 225 m/s² (23 g). It is read as a **force** (N) and divided by the true mass (E5); `d_Ω` is
/// read the same way as a **torque** (N·m, with `ΔJ = 0.3 J` per axis) divided by the true inertia.
/// Even then the full disturbance cannot be rejected inside the ±25° attitude limit, so it carries a
/// `scale` factor and results are reported over a range of scales.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Disturbance {
    /// No disturbance.
    #[default]
    None,
    /// Section IV's constant-plus-sinusoidal wind and moment disturbance, times `scale`.
    Paper { scale: f64 },
}

impl Disturbance {
    /// The paper's disturbance at a scale (`scale = 0` is still `Paper`, with zero effect).
    pub fn paper(scale: f64) -> Self {
        Self::Paper { scale }
    }

    /// The scale factor (0 for `None`).
    pub fn scale(&self) -> f64 {
        match self {
            Self::None => 0.0,
            Self::Paper { scale } => *scale,
        }
    }

    /// `d_V` as a force (N) at time `t_s`, with `Δm = 0.3 m_nominal`.
    pub fn force_n(&self, t_s: f64, m_nominal_kg: f64) -> Vector3<f64> {
        let s = self.scale();
        if s == 0.0 {
            return Vector3::zeros();
        }
        let t = t_s;
        let dm = 0.3 * m_nominal_kg;
        Vector3::new(
            20.0 * (1.0 + t.sin() + t.cos()),
            15.0 * (1.5 + (2.0 * t).sin() + (1.5 * t).cos()),
            18.0 * (1.0 + 1.5 * t.sin() + 2.0 * t.cos()),
        ) * (dm * s)
    }

    /// `d_Ω` as a body torque (N·m) at time `t_s`, with `ΔJ = 0.3 J_nominal` per axis.
    pub fn torque_n_m(&self, t_s: f64, j_nominal_kg_m2: &[f64; 3]) -> Vector3<f64> {
        let s = self.scale();
        if s == 0.0 {
            return Vector3::zeros();
        }
        let t = t_s;
        Vector3::new(
            0.1 * (1.0 + t.sin() + t.cos()) * 0.3 * j_nominal_kg_m2[0],
            0.07 * (1.0 + (3.0 * t).sin() + (2.0 * t).cos()) * 0.3 * j_nominal_kg_m2[1],
            0.09 * (1.0 + 0.8 * t.sin() + 0.7 * t.cos()) * 0.3 * j_nominal_kg_m2[2],
        ) * s
    }

    /// Checks the scale; the error names the field.
    pub fn validate(&self) -> Result<(), (String, f64, &'static str)> {
        let s = self.scale();
        if !(s.is_finite() && s >= 0.0) {
            return Err(("scale".into(), s, "must be finite and >= 0"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The full-scale wind force peaks near 21 m/s² on the biased airframe (E5).
    #[test]
    fn full_scale_peak_matches_errata() {
        let d = Disturbance::paper(1.0);
        let m_true = 8.2 * 1.3;
        let peak = (0..20000)
            .map(|k| d.force_n(k as f64 * 1e-3, 8.2).norm() / m_true)
            .fold(0.0, f64::max);
        assert!(peak > 19.0 && peak < 23.0, "peak {peak}");
        assert_eq!(Disturbance::None.force_n(3.0, 8.2), Vector3::zeros());
        assert_eq!(Disturbance::paper(0.5).force_n(1.0, 8.2), d.force_n(1.0, 8.2) * 0.5);
    }
}
