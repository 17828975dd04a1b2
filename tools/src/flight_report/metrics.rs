//! The accuracy table's figures of one airframe: position error over the whole flight and after the
//! transient, attitude error per axis, settling time, command peaks and saturation. The definitions
//! are `sim`'s (`tools::lockstep`): errors after the transient are for t ≥ `transient_s`, the
//! settling time is the last time ‖ē_P‖∞ exceeded the threshold.

use super::flight::Flight;
use serde::{Deserialize, Serialize};

/// When the position error settled.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Settling {
    /// ‖ē_P‖∞ never exceeded the threshold.
    Always,
    /// Last time it did (s).
    At(f64),
    /// It still did at the last sample.
    Never,
}

/// Max and RMS of a series.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MaxRms {
    pub max: f64,
    pub rms: f64,
    pub n: usize,
}

impl MaxRms {
    /// Over the finite values of `v` (NaN with no finite value).
    pub fn of(v: impl Iterator<Item = f64>) -> MaxRms {
        let (mut max, mut s2, mut n) = (f64::NAN, 0.0, 0usize);
        for x in v.filter(|x| x.is_finite()) {
            max = if max.is_nan() { x.abs() } else { max.max(x.abs()) };
            s2 += x * x;
            n += 1;
        }
        MaxRms {
            max,
            rms: if n > 0 { (s2 / n as f64).sqrt() } else { f64::NAN },
            n,
        }
    }
}

/// The figures of one airframe.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Accuracy {
    pub airframe: usize,
    /// ‖ē_P‖ (m), whole flight and t ≥ transient.
    pub pos_all: MaxRms,
    pub pos_after: MaxRms,
    /// Per axis x, y, z: max |ē_P| (m) after the transient.
    pub pos_axis_after_m: [f64; 3],
    /// Per axis φ, θ, ψ: max |Θ_d − Θ| (rad), whole flight and after the transient.
    pub att_all_rad: [f64; 3],
    pub att_after_rad: [f64; 3],
    pub settling: Settling,
    /// Nearest other airframe over the flight (m); `None` alone.
    pub min_separation_m: Option<f64>,
    /// Per channel: largest |demand| (rad) and the fraction of inner steps demanding beyond the limit.
    pub peak_demand_rad: [f64; 4],
    pub saturated_fraction: [f64; 4],
}

/// Figures of `f`; `min_separation_m` comes from [`super::separation`].
pub fn accuracy(f: &Flight, transient_s: f64, settle_m: f64, min_separation_m: Option<f64>) -> Accuracy {
    let after = |t: &f64| *t >= transient_s;
    let pos_all = MaxRms::of(f.e_p_norm_m.iter().copied());
    let pos_after = MaxRms::of(
        f.t_outer_s
            .iter()
            .zip(&f.e_p_norm_m)
            .filter(|(t, _)| after(t))
            .map(|(_, e)| *e),
    );
    let pos_axis_after_m = std::array::from_fn(|k| {
        MaxRms::of(
            f.t_outer_s
                .iter()
                .zip(&f.e_p_m)
                .filter(|(t, _)| after(t))
                .map(|(_, e)| e[k]),
        )
        .max
    });
    let att_all_rad = std::array::from_fn(|k| MaxRms::of(f.att_err_rad.iter().map(|e| e[k])).max);
    let att_after_rad = std::array::from_fn(|k| {
        MaxRms::of(
            f.t_inner_s
                .iter()
                .zip(&f.att_err_rad)
                .filter(|(t, _)| after(t))
                .map(|(_, e)| e[k]),
        )
        .max
    });
    let over = |e: &[f64; 3]| e.iter().any(|x| !(x.abs() <= settle_m));
    let settling = match f.e_p_m.iter().rposition(over) {
        None => Settling::Always,
        Some(k) if k + 1 == f.e_p_m.len() => Settling::Never,
        Some(k) => Settling::At(f.t_outer_s[k]),
    };
    let peak_demand_rad = std::array::from_fn(|c| MaxRms::of(f.demand_rad.iter().map(|u| u[c])).max);
    let saturated_fraction = std::array::from_fn(|c| {
        let n = f.demand_rad.iter().filter(|u| u[c].abs() > f.limits_rad[c]).count();
        n as f64 / f.demand_rad.len().max(1) as f64
    });
    Accuracy {
        airframe: f.airframe,
        pos_all,
        pos_after,
        pos_axis_after_m,
        att_all_rad,
        att_after_rad,
        settling,
        min_separation_m,
        peak_demand_rad,
        saturated_fraction,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::ulog::LogEnd;

    fn flight() -> Flight {
        // e = (0.1, 0, 0) until t = 2, then (0, 0.003, -0.004): settles (1 cm) at t = 1.5.
        let t: Vec<f64> = (0..8).map(|k| k as f64 * 0.5).collect();
        let e: Vec<[f64; 3]> = t
            .iter()
            .map(|&t| if t < 2.0 { [0.1, 0.0, 0.0] } else { [0.0, 0.003, -0.004] })
            .collect();
        Flight {
            airframe: 1,
            path: "ap1.ulg".into(),
            scenario: String::new(),
            ver_sw: String::new(),
            gains_preset: String::new(),
            e_p_norm_m: e
                .iter()
                .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
                .collect(),
            p_ned_m: vec![[0.0; 3]; 8],
            ref_ned_m: vec![[0.0; 3]; 8],
            e_p_m: e,
            t_outer_s: t.clone(),
            t_inner_s: t,
            att_err_rad: (0..8).map(|k| [0.01 * k as f64, -0.02, 0.0]).collect(),
            demand_rad: (0..8).map(|k| [0.2 * (k % 2) as f64, 0.0, -0.1, 0.0]).collect(),
            command_rad: vec![[0.0; 4]; 8],
            limits_rad: [0.15, 0.15, 0.15, 0.3],
            dropouts: 0,
            dropout_ms: 0,
            end: LogEnd::Closed,
            bytes: 0,
        }
    }

    #[test]
    fn figures_of_a_known_flight() {
        let a = accuracy(&flight(), 2.0, 0.01, Some(7.0));
        assert_eq!(a.pos_all.max, 0.1);
        assert_eq!(a.pos_all.n, 8);
        // 4 samples of 0.1 and 4 of 0.005: RMS sqrt((4 * 0.01 + 4 * 2.5e-5) / 8).
        assert!((a.pos_all.rms - ((0.04 + 1e-4) / 8.0f64).sqrt()).abs() < 1e-15);
        assert_eq!((a.pos_after.n, a.pos_after.max), (4, 0.005));
        assert!((a.pos_after.rms - 0.005).abs() < 1e-15);
        assert_eq!(a.pos_axis_after_m, [0.0, 0.003, 0.004]);
        assert_eq!(a.settling, Settling::At(1.5));
        assert!((a.att_all_rad[0] - 0.07).abs() < 1e-15);
        assert_eq!(a.att_after_rad[1], 0.02);
        assert_eq!(a.peak_demand_rad[0], 0.2);
        assert_eq!(a.saturated_fraction, [0.5, 0.0, 0.0, 0.0]);
        assert_eq!(a.min_separation_m, Some(7.0));
        assert_eq!(accuracy(&flight(), 2.0, 0.001, None).settling, Settling::Never);
        assert_eq!(accuracy(&flight(), 2.0, 0.2, None).settling, Settling::Always);
    }
}
