//! An independent check of a plan's controls (eq. 4-5, E16-E17, E20, E23), from the plan's data
//! alone: Lagrange interpolation by the product formula (not the barycentric one the planner and
//! `ipc_types` use) and the attitude by ERRATA E6's formula, not the planner's inversion.

use ipc_types::Plan;

const G: f64 = 9.81;

/// The Lagrange basis of `nodes` at `t` by the product formula.
pub fn lagrange(nodes: &[f64], t: f64) -> Vec<f64> {
    (0..nodes.len())
        .map(|k| {
            (0..nodes.len())
                .filter(|&j| j != k)
                .map(|j| (t - nodes[j]) / (nodes[k] - nodes[j]))
                .product()
        })
        .collect()
}

/// `[φ, θ, T]` of the specific thrust `f` at yaw `psi` (ERRATA E6); level below 1e-4 m/s².
fn attitude(f: [f64; 3], psi: f64) -> [f64; 3] {
    let n = (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt();
    if n < 1e-4 {
        return [0.0, 0.0, -n];
    }
    let (s, c) = psi.sin_cos();
    let phi = ((s * f[0] - c * f[1]) / -n).clamp(-1.0, 1.0).asin();
    let theta = (-(c * f[0] + s * f[1])).atan2(-f[2]);
    [phi, theta, -n]
}

/// What the check finds: the largest excess over the bounds of the node controls as stored, and
/// of the controls recovered from the interpolated acceleration and yaw between the first and the
/// last LG point (rad or m/s²); the largest `|ψ|` at the nodes; the extrapolated yaw and horizontal
/// acceleration at t0 (E17).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlCheck {
    pub node_excess: f64,
    pub dense_excess: f64,
    pub max_node_yaw: f64,
    pub yaw_t0: f64,
    pub a_h_t0: f64,
}

/// Checks every trajectory of `plan` against `|φ|, |θ| ≤ tilt`, `|ψ| ≤ yaw`, `T_min ≤ T ≤ 0` on
/// `n` samples between its first and last control time.
pub fn check_controls(plan: &Plan, tilt: f64, yaw: f64, t_min: f64, n: usize) -> ControlCheck {
    let excess = |u: [f64; 4]| {
        (u[0].abs() - tilt)
            .max(u[1].abs() - tilt)
            .max(u[2].abs() - yaw)
            .max(t_min - u[3])
            .max(u[3])
    };
    let mut out = ControlCheck {
        node_excess: f64::NEG_INFINITY,
        dense_excess: f64::NEG_INFINITY,
        max_node_yaw: 0.0,
        yaw_t0: 0.0,
        a_h_t0: 0.0,
    };
    for tr in &plan.trajectories {
        let d = tr.data();
        let ct = &d.control_t_s;
        for u in &d.controls {
            out.node_excess = out.node_excess.max(excess(*u));
            out.max_node_yaw = out.max_node_yaw.max(u[2].abs());
        }
        let interp = |t: f64| {
            let b = lagrange(ct, t);
            let mut a = [0.0; 3];
            let mut psi = 0.0;
            for (k, w) in b.iter().enumerate() {
                for c in 0..3 {
                    a[c] += w * d.a_ned_m_s2[k][c];
                }
                psi += w * d.controls[k][2];
            }
            (a, psi)
        };
        let (a0, y0) = interp(d.t0_s);
        out.yaw_t0 = out.yaw_t0.max(y0.abs());
        out.a_h_t0 = out.a_h_t0.max(a0[0].hypot(a0[1]));
        let (first, last) = (ct[0], ct[ct.len() - 1]);
        for s in 0..=n {
            let t = first + (last - first) * s as f64 / n as f64;
            let (a, psi) = interp(t);
            let [phi, theta, thrust] = attitude([a[0], a[1], a[2] - G], psi);
            out.dense_excess = out.dense_excess.max(excess([phi, theta, psi, thrust]));
        }
    }
    out
}
