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
/// **Why it converges in finite time.** With `ε = Δ - Δ̂` the error obeys
/// `ė = -λ1 sig½(e) - λ2 e + ε`, `ε̇ = -λ3 sign(e) - λ4 e + Δ̇`, componentwise the generalised
/// super-twisting system of Lemma 1 (eq. 18; Moreno & Osorio 2012) with perturbation `Δ̇`. For
/// `|Δ̇| ≤ L` and `λ3 > L` (with `λ1` large enough, e.g. `λ1 ≥ 1.5 √λ3`), a strict Lyapunov function
/// quadratic in `[sig½(e), e, ε]` decreases like `-V^½`, so `e` and `ε` reach zero in finite time
/// and stay there. From then on `Δ̂ = Δ`, and the outer law that subtracts `Δ̂` sees the nominal,
/// disturbance-free velocity dynamics: Theorem 1 applies with `d_V = 0` (so `k4V > ‖d_V‖` is met by
/// any `k4V > 0`, which E13 shows Table 2 cannot meet). The attitude loop keeps the paper's integral
/// sliding mode (Theorem 2), whose integral state already compensates a Lipschitz matched
/// disturbance; a second observer there was measured to add nothing. The cascade of finite-time
/// stable subsystems keeps the paper's finite-time character. Before convergence the errors are
/// bounded (the observer error is bounded for bounded `Δ̇`, the tracking loops are ISS in that
/// input), so no finite escape occurs. Under the model bias of E4, `Δ` depends on the command itself (a reduced
/// control effectiveness `1/(1+b)`); for `b > -1/2` this algebraic loop is a contraction, and `Δ̇`
/// stays bounded as long as the command is.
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

    /// One explicit-Euler step of length `dt`: `x` is the measurement now, `a_prev` the nominal
    /// acceleration over the last interval (from the command applied during it).
    pub fn update(&mut self, x: &Vector3<f64>, a_prev: &Vector3<f64>, dt: f64) {
        if !self.started {
            self.z = *x;
            self.started = true;
            return;
        }
        let g = &self.gains;
        // Predict z over the last interval with the estimate held, then correct.
        let e_old = x - self.z;
        let z_dot = a_prev + self.delta_hat + sig_half(&e_old) * g.l1 + e_old * g.l2;
        let d_dot = sign(&e_old) * g.l3 + e_old * g.l4;
        self.z += z_dot * dt;
        self.delta_hat += d_dot * dt;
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
