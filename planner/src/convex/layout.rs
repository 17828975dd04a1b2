//! The variables of the convex program and their map to the transcription's (eq. 4 inverted).

use crate::attitude::AttitudeSet;
use crate::model::{controls_for, ThrustAxis, G};
use crate::transcription::{norm, Transcription, NV};

/// Variables per node of the convex program: `P (3), W (3), F̂ (3)`.
pub const NZ: usize = 9;

/// The iterate of the convex program: `z` of length `N K NZ + 1` (σ last).
pub(super) struct Layout {
    /// Airframes.
    pub(super) na: usize,
    /// LG points.
    pub(super) k: usize,
}

impl Layout {
    /// Index of component `c` (0..NZ) of airframe `i` at LG point `k`.
    #[inline]
    pub(super) fn iz(&self, i: usize, k: usize, c: usize) -> usize {
        (i * self.k + k) * NZ + c
    }
    /// Index of `σ`.
    #[inline]
    pub(super) fn isig(&self) -> usize {
        self.na * self.k * NZ
    }
    /// Number of variables.
    pub(super) fn n(&self) -> usize {
        self.isig() + 1
    }
}

/// The control of the convex program at node `k` of airframe `i` of `x`: `F̂ = R(Θ) e3 T̂`.
pub(crate) fn f_hat(tr: &Transcription, x: &[f64], i: usize, k: usize) -> [f64; 3] {
    let th = [x[tr.ix(i, k, 6)], x[tr.ix(i, k, 7)], x[tr.ix(i, k, 8)]];
    let t_hat = x[tr.ix(i, k, 9)];
    ThrustAxis::new(th).r.map(|rc| rc * t_hat)
}

/// `z` from transcription variables: `F̂ = R(Θ) e3 T̂`.
pub(super) fn from_transcription(tr: &Transcription, x: &[f64], lay: &Layout) -> Vec<f64> {
    let mut z = vec![0.0; lay.n()];
    for i in 0..lay.na {
        for k in 0..lay.k {
            for c in 0..6 {
                z[lay.iz(i, k, c)] = x[tr.ix(i, k, c)];
            }
            let f = f_hat(tr, x, i, k);
            for c in 0..3 {
                z[lay.iz(i, k, 6 + c)] = f[c];
            }
        }
    }
    z[lay.isig()] = x[tr.isig()];
    z
}

/// Transcription variables from `z`: `T̂ = −‖F̂‖`, `R e3 = −F̂/‖F̂‖` (eq. 4 inverted) at the yaw of
/// smallest magnitude that realises it within the attitude set ([`AttitudeSet::yaw_for`]), or at
/// `ψ = 0` outside it (an iterate that is not yet feasible). Any such yaw gives back the same
/// `F̂`; the plan's yaws are chosen afterwards ([`crate::yaw`]).
pub(super) fn to_transcription(tr: &Transcription, z: &[f64], lay: &Layout) -> Vec<f64> {
    let mut x = vec![0.0; tr.isig() + 1];
    let att = AttitudeSet::new(tr.limits.tilt, tr.limits.yaw);
    for i in 0..lay.na {
        for k in 0..lay.k {
            for c in 0..6 {
                x[tr.ix(i, k, c)] = z[lay.iz(i, k, c)];
            }
            let f = [z[lay.iz(i, k, 6)], z[lay.iz(i, k, 7)], z[lay.iz(i, k, 8)]];
            // F̂ is σ times the specific thrust, and the inverse of eq. 4 is homogeneous in it:
            // `controls_for` of the "acceleration" F̂ + g e3 gives Θ at ψ = 0 and T̂ = −‖F̂‖.
            let u = match att.yaw_for(f) {
                Some(psi) if psi != 0.0 => AttitudeSet::controls(f, psi),
                _ => controls_for([f[0], f[1], f[2] + G]),
            };
            for (c, uc) in u.iter().enumerate() {
                x[tr.ix(i, k, 6 + c)] = *uc;
            }
        }
    }
    x[tr.isig()] = z[lay.isig()];
    debug_assert_eq!(NV, 10);
    x
}

/// `x` at `σ_new` with every airframe held: `P` and `W` at the nodes kept, `F̂ = D W − σ g e3`
/// shifted by `−(σ_new − σ) g e3` so eq. 17 and the end-point equations stay exact
/// (see [`super::rounds`] for why the convex constraints then still hold when `σ_new ≥ σ`).
pub(crate) fn hold_at_sigma(tr: &Transcription, x: &[f64], sigma_new: f64) -> Vec<f64> {
    let lay = Layout {
        na: tr.airframes(),
        k: tr.lg.k,
    };
    let mut z = from_transcription(tr, x, &lay);
    let dsig = sigma_new - z[lay.isig()];
    for i in 0..lay.na {
        for k in 0..lay.k {
            z[lay.iz(i, k, 8)] -= dsig * G;
        }
    }
    z[lay.isig()] = sigma_new;
    to_transcription(tr, &z, &lay)
}

/// Position of airframe `i` at `at` in `z`.
pub(super) fn pos(tr: &Transcription, z: &[f64], lay: &Layout, i: usize, at: &Where) -> [f64; 3] {
    match at {
        Where::Node(k) => [z[lay.iz(i, *k, 0)], z[lay.iz(i, *k, 1)], z[lay.iz(i, *k, 2)]],
        Where::Basis(b) => {
            let mut p = [0.0; 3];
            for c in 0..3 {
                p[c] = b[0] * tr.starts[i][c] + (1..b.len()).map(|m| b[m] * z[lay.iz(i, m - 1, c)]).sum::<f64>();
            }
            p
        }
    }
}

/// `P_i − P_j` at `at` in `z`, and its norm.
pub(super) fn distance(tr: &Transcription, z: &[f64], lay: &Layout, i: usize, j: usize, at: &Where) -> ([f64; 3], f64) {
    let (a, b) = (pos(tr, z, lay, i, at), pos(tr, z, lay, j, at));
    let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    (d, norm(d))
}

/// Typical magnitude of each variable of the subproblem at the reference `σ̄` (slacks: 1 m).
pub(super) fn column_scale(tr: &Transcription, lay: &Layout, sig_ref: f64, nt: usize) -> Vec<f64> {
    let s_ref = sig_ref.sqrt();
    let v = tr.limits.speed;
    let sc = [
        100.0,
        100.0,
        100.0,
        v * s_ref,
        v * s_ref,
        v * s_ref,
        G * sig_ref,
        G * sig_ref,
        G * sig_ref,
    ];
    let mut out = vec![1.0; nt];
    for (j, o) in out.iter_mut().enumerate().take(lay.isig()) {
        *o = sc[j % NZ];
    }
    out[lay.isig()] = sig_ref;
    out
}

/// A point of an airframe's trajectory: LG node `k`, or a refinement point given by its state
/// basis over the K+1 support points (index 0 is the start, eq. 13).
#[derive(Debug, Clone)]
pub(super) enum Where<'a> {
    Node(usize),
    Basis(&'a [f64]),
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::convex::tests::crossing;

    #[test]
    fn thrust_vector_round_trip() {
        let tr = crossing();
        let lay = Layout { na: 3, k: 11 };
        let mut x = crate::guess::straight(&tr, 10.0, 8.0);
        x[tr.ix(1, 3, 6)] = 0.2;
        x[tr.ix(1, 3, 7)] = -0.3;
        let z = from_transcription(&tr, &x, &lay);
        let back = to_transcription(&tr, &z, &lay);
        for j in 0..x.len() {
            assert!((x[j] - back[j]).abs() < 1e-12, "variable {j}: {} vs {}", x[j], back[j]);
        }
    }
}
