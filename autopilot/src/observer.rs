//! Disturbance observer on the velocity dynamics: the extension that makes the paper's law flyable
//! under model bias and wind (E13).

use crate::sig::{sig_half, sign};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Gains of the observer. With `λ1 = λ3 = 0` it is a linear extended-state observer; with them,
/// its first two states have the structure of Lemma 1 (eq. 18, generalised super-twisting).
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
    /// `λ5`: the gain (1/s³) of a third state that estimates `Δ̇`, so that a disturbance ramping
    /// at a constant rate leaves no steady estimation error (0: no third state).
    #[serde(default)]
    pub l5: f64,
}

impl Default for ObserverGains {
    /// The extended law's observer: linear, third order, its three error poles at −50 /s
    /// (`λ2 = 3ω`, `λ4 = 3ω²`, `λ5 = ω³`, ω = 50 /s), no discontinuous term: a discontinuous
    /// term makes `Δ̂` chatter every step, which the law flies as command reversals; the third state
    /// (`Δ̇`) leaves no steady error under a ramping disturbance. Figures: docs/tracking.md,
    /// "Commands a servo can follow".
    fn default() -> Self {
        let w = 50.0;
        Self {
            l1: 0.0,
            l2: 3.0 * w,
            l3: 0.0,
            l4: 3.0 * w * w,
            l5: w * w * w,
        }
    }
}

/// Estimates a lumped matched disturbance `Δ` in `ẋ = a(t) + Δ(t)`, where `x` is measured and `a` is
/// the acceleration the nominal model predicts for the applied command.
///
/// With `z` the estimate of `x`, `e = x - z`, `Δ̂` the estimate of `Δ` and `Δ̂'` that of `Δ̇`:
///
/// ```text
///   ż   = a + Δ̂ + λ1 sig½(e) + λ2 e
///   Δ̂̇   =      λ3 sign(e) + λ4 e + Δ̂'
///   Δ̂̇'  =      λ5 e
/// ```
///
/// **Why it converges (defaults, linear).** With `ε = Δ − Δ̂`, `ε' = Δ̇ − Δ̂'` the error obeys
/// `ė = −λ2 e + ε`, `ε̇ = −λ4 e + ε'`, `ε̇' = −λ5 e + Δ̈`: a linear system with characteristic
/// polynomial `s³ + λ2 s² + λ4 s + λ5 = (s + ω)³`, so the errors decay as `t² e^{−ωt}`; a
/// constant `Δ̈` leaves `ε = λ2 Δ̈ / λ5 = 3 Δ̈/ω²` (the section IV wind at scale 0.05 has
/// `|Δ̈|` below about 1 m/s⁴: about 1e-3 m/s²). The outer law that subtracts `Δ̂` then sees the nominal
/// velocity dynamics up to that error: the argument of Theorem 1 holds with `d_V` that small (so
/// `k4V > ‖d_V‖` is met by the tuned `k4V = 0.01`, a condition E13 shows Table 2 cannot meet), up
/// to the cascade terms the paper also neglects (the attitude not yet at `Θ_d`, the `ξ2` filter
/// error). The attitude loop keeps the paper's integral sliding mode (Theorem 2), whose integral
/// state already compensates a Lipschitz matched disturbance.
///
/// **With `λ1, λ3 > 0`** (and `λ5 = 0`), componentwise the generalised super-twisting system of
/// Lemma 1 (Moreno & Osorio, IEEE TAC 2012): if `|Δ̇| ≤ L` and the gains meet that paper's conditions
/// (`λ3 > L` among them), `e` and `ε` reach zero in finite time. Discretised at the inner rate,
/// `Δ̂` then chatters by `λ3 dt` from step to step (see [`ObserverGains::default`]).
///
/// **Caveat.** Under the model bias of E4, `Δ` contains `-b/(1+b) Z_col δcol`, so it depends on the
/// command itself: the algebraic loop through `Δ̂` is a contraction for `|b/(1+b)| < 1`.
#[derive(Debug, Clone, Copy)]
pub struct DisturbanceObserver {
    gains: ObserverGains,
    z: Vector3<f64>,
    delta_hat: Vector3<f64>,
    /// Estimate of `Δ̇` (λ5's state).
    delta_rate_hat: Vector3<f64>,
    started: bool,
}

impl DisturbanceObserver {
    pub fn new(gains: ObserverGains) -> Self {
        Self {
            gains,
            z: Vector3::zeros(),
            delta_hat: Vector3::zeros(),
            delta_rate_hat: Vector3::zeros(),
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
        self.delta_hat += (sign(&e) * g.l3 + e * g.l4 + self.delta_rate_hat) * dt;
        self.delta_rate_hat += e * (g.l5 * dt);
    }

    /// Current estimate `Δ̂`.
    pub fn estimate(&self) -> Vector3<f64> {
        self.delta_hat
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Worst estimate error after 1 s of `ẋ = Δ(t)` (the estimate compared with `Δ` half a step
    /// ahead: the rate state extrapolates over the step the estimate is used for).
    fn late_error(g: ObserverGains, delta: impl Fn(f64) -> Vector3<f64>) -> f64 {
        let dt = 1e-3;
        let mut o = DisturbanceObserver::new(g);
        let mut x = Vector3::zeros();
        let mut worst = 0.0_f64;
        for k in 0..5000 {
            let t = k as f64 * dt;
            o.update(&x, &Vector3::zeros(), dt);
            x += delta(t + 0.5 * dt) * dt;
            if t > 1.0 {
                worst = worst.max((o.estimate() - delta(t + 0.5 * dt)).norm());
            }
        }
        worst
    }

    /// The default (linear, third-order) observer follows a ramp with no steady error, which the
    /// same observer without its third state (λ5 = 0) cannot (`λ2/λ4` times the slope), and a
    /// sinusoidal wind within `3 |Δ̈|/ω²`.
    #[test]
    fn default_observer_tracks_ramps_and_sinusoids() {
        let ramp = |t: f64| Vector3::new(2.26, 0.5 * t, -0.3 * t);
        let e = late_error(ObserverGains::default(), ramp);
        assert!(e < 1e-6, "ramp: {e}");
        let no_rate = ObserverGains {
            l5: 0.0,
            ..ObserverGains::default()
        };
        let e0 = late_error(no_rate, ramp);
        assert!((e0 - 0.583 / 50.0).abs() < 1e-3, "ramp without λ5: {e0}");
        let wind = |t: f64| Vector3::new(1.0 + (2.0 * t).sin(), -2.26, 0.5 * t.cos());
        let e = late_error(ObserverGains::default(), wind);
        // |Δ̈| ≤ 4 m/s⁴ (the 2 rad/s component): 3 · 4 / 50² = 4.8e-3.
        assert!(e < 1.05 * 4.8e-3, "wind: {e}");
    }

    /// A double integrator `ẋ = Δ(t)` with a sinusoidal `Δ`: the super-twisting variant converges.
    #[test]
    fn converges_to_a_lipschitz_disturbance() {
        let g = ObserverGains {
            l1: 3.4,
            l2: 40.0,
            l3: 5.0,
            l4: 400.0,
            l5: 0.0,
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
