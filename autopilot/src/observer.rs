//! Finite-time disturbance observer: the extension that makes the paper's law flyable under model
//! bias and wind (E13).

use crate::sig::{sig_half, sign};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Gains of the observer; the error dynamics have the structure of Lemma 1 (eq. 18).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObserverGains {
    /// `λ1`: the `sig½` injection.
    pub l1: f64,
    /// `λ2`: the linear injection (1/s).
    pub l2: f64,
    /// `λ3`: the discontinuous integral gain; must exceed the Lipschitz bound of the disturbance.
    pub l3: f64,
    /// `λ4`: the linear integral gain (1/s²).
    pub l4: f64,
}

/// Estimates a lumped matched disturbance `Δ` in `ẋ = a(t) + Δ(t)`, where `x` is measured and `a` is
/// the acceleration the nominal model predicts for the applied command.
///
/// With `z` the estimate of `x`, `e = x - z` and `Δ̂` the estimate of `Δ`:
///
/// ```text
///   ż  = a + Δ̂ + λ1 sig½(e) + λ2 e
///   Δ̂̇  =      λ3 sign(e) + λ4 e
/// ```
///
/// **Why it converges.** With `ε = Δ - Δ̂` the error obeys `ė = -λ1 sig½(e) - λ2 e + ε`,
/// `ε̇ = -λ3 sign(e) - λ4 e + Δ̇`: componentwise the generalised super-twisting system of Lemma 1
/// (eq. 18; Moreno & Osorio, "Strict Lyapunov functions for the super-twisting algorithm", IEEE TAC
/// 2012). If `|Δ̇| ≤ L` and the gains satisfy that paper's gain conditions (`λ3 > L` among them,
/// with `λ1` large enough relative to `λ3` and `L`; the linear terms add robustness), a strict
/// Lyapunov function quadratic in `[sig½(e), e, ε]` gives `V̇ ≤ -γ V^½`, so `e` and `ε` reach zero
/// in finite time and stay there. The defaults (`λ3 = 5 m/s³`, `λ1 = 1.5√λ3` by
/// Levant's tuning rule) were sized for the section IV wind up to scale ≈ 0.15, whose derivative
/// is ≈ 30 s m/s³ at scale s; past that the estimate lags and the envelope table shows the error grow.
///
/// From then on `Δ̂ = Δ`, and the outer law that subtracts `Δ̂` sees the nominal velocity dynamics:
/// the argument of Theorem 1 holds with `d_V = 0` (so `k4V > ‖d_V‖` is met by any `k4V > 0`, a
/// condition E13 shows Table 2 cannot meet), up to the cascade terms the paper also neglects (the
/// attitude not yet at `Θ_d`, the `ξ2` filter error). The attitude loop keeps the paper's integral
/// sliding mode (Theorem 2), whose integral state already compensates a Lipschitz matched
/// disturbance; a second observer there was measured to add nothing. Because the extended law also
/// regularises `sig½` (E11 and `AutopilotConfig::outer_sig_eps`), its loops are finite-time down to
/// the ε-layer and exponential inside it ("practical" finite time). Before convergence the errors
/// stay bounded: the observer error is bounded for bounded `Δ̇`, and the tracking loops are
/// input-to-state stable in it, so no finite escape occurs.
///
/// **Caveat.** Under the model bias of E4, `Δ` contains `-b/(1+b) Z_col δcol`, so it depends on the
/// command itself: the algebraic loop through `Δ̂` is a contraction for `|b/(1+b)| < 1`, but a
/// discontinuous command term (`k4V sign(e_V)`) makes `Δ` jump, which no Lipschitz bound covers;
/// with the tuned `k4V = 0.01` the jumps are 0.005 m/s² and the estimate recovers within a step.
#[derive(Debug, Clone, Copy)]
pub struct DisturbanceObserver {
    gains: ObserverGains,
    z: Vector3<f64>,
    delta_hat: Vector3<f64>,
    started: bool,
}

impl DisturbanceObserver {
    pub fn new(gains: ObserverGains) -> Self {
        Self {
            gains,
            z: Vector3::zeros(),
            delta_hat: Vector3::zeros(),
            started: false,
        }
    }

    /// One step of length `dt`: `x` is the measurement now, `a_prev` the nominal acceleration over
    /// the interval that just ended (from the command applied during it). Predict-correct: `z` is
    /// first propagated over that interval, then the innovation against the current measurement
    /// corrects it, so measurement and estimate refer to the same instant.
    pub fn update(&mut self, x: &Vector3<f64>, a_prev: &Vector3<f64>, dt: f64) {
        if !self.started {
            self.z = *x;
            self.started = true;
            return;
        }
        let g = &self.gains;
        let z_pred = self.z + (a_prev + self.delta_hat) * dt;
        let e = x - z_pred;
        self.z = z_pred + (sig_half(&e) * g.l1 + e * g.l2) * dt;
        self.delta_hat += (sign(&e) * g.l3 + e * g.l4) * dt;
    }

    /// Current estimate `Δ̂`.
    pub fn estimate(&self) -> Vector3<f64> {
        self.delta_hat
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A double integrator `ẋ = Δ(t)` with a sinusoidal `Δ`: the estimate converges to it.
    #[test]
    fn converges_to_a_lipschitz_disturbance() {
        let g = ObserverGains {
            l1: 3.4,
            l2: 40.0,
            l3: 5.0,
            l4: 400.0,
        };
        let mut o = DisturbanceObserver::new(g);
        let dt = 1e-3;
        let delta = |t: f64| Vector3::new(1.0 + (2.0 * t).sin(), -2.26, 0.5 * t.cos());
        let mut x = Vector3::zeros();
        let mut worst_late = 0.0_f64;
        for k in 0..5000 {
            let t = k as f64 * dt;
            o.update(&x, &Vector3::zeros(), dt);
            // exact integration of ẋ = Δ over the step by the midpoint rule
            x += delta(t + 0.5 * dt) * dt;
            if t > 2.0 {
                worst_late = worst_late.max((o.estimate() - delta(t)).norm());
            }
        }
        assert!(worst_late < 0.05, "estimate error {worst_late}");
    }
}
