//! Finite-time integral filters (eq. 25 and eq. 27), discretised at the rate of the loop that runs them.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Constants of one filter stage `ẏ = -(y - u)/τ - l (y - u)/(‖y - u‖^½ + m)` (eq. 25, 27). The paper
/// gives none; E9's rule: τ ≈ 2.5 × outer period for the outer filter, τ ≈ 5 × inner period for the
/// attitude filter, l = 1, m = 0.1. Faster filters amplify the sampling staircase.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageParams {
    /// Time constant τ (s).
    pub tau_s: f64,
    /// Finite-time gain l (1/s·unit^½).
    pub l: f64,
    /// Regularisation m (unit^½).
    pub m: f64,
}

/// One stage: tracks its input `u` and returns its own derivative as the estimate of `u̇`.
#[derive(Debug, Clone, Copy)]
struct Stage {
    y: Vector3<f64>,
}

impl Stage {
    /// One explicit-Euler step of length `dt`; returns `ẏ` (used as the next stage's input).
    fn step(&mut self, p: &StageParams, u: &Vector3<f64>, dt: f64) -> Vector3<f64> {
        let e = self.y - u;
        let y_dot = -e / p.tau_s - e * (p.l / (e.norm().sqrt() + p.m));
        self.y += y_dot * dt;
        y_dot
    }
}

/// A chain of `N` stages: output 0 tracks the input, output k estimates its k-th derivative.
///
/// `N = 2` is eq. 25 (`ξ1 → V_d`, `ξ2 ≈ V̇_d`), `N = 3` is eq. 27 (`Θ1c → Θ_d`, `Θ2c ≈ Θ̇_d`,
/// `Θ3c ≈ Θ̈_d`), as read in E9.
#[derive(Debug, Clone, Copy)]
pub struct FiniteTimeFilter<const N: usize> {
    stages: [Stage; N],
    params: StageParams,
    started: bool,
}

impl<const N: usize> FiniteTimeFilter<N> {
    /// A filter whose every stage uses `params`.
    pub fn new(params: StageParams) -> Self {
        Self {
            stages: [Stage { y: Vector3::zeros() }; N],
            params,
            started: false,
        }
    }

    /// Feeds input `u` for one step of `dt` seconds. The first call starts the filter at `u` with zero
    /// derivatives, so it does not ring from an arbitrary initial state.
    pub fn step(&mut self, u: &Vector3<f64>, dt: f64) {
        if !self.started {
            self.stages[0].y = *u;
            for s in &mut self.stages[1..] {
                s.y = Vector3::zeros();
            }
            self.started = true;
        }
        let mut input = *u;
        for s in &mut self.stages {
            input = s.step(&self.params, &input, dt);
        }
    }

    /// Output of stage `k` (0: the filtered input; k: estimate of the k-th derivative).
    pub fn output(&self, k: usize) -> Vector3<f64> {
        self.stages[k].y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a smooth input the chain recovers the first and second derivatives.
    #[test]
    fn recovers_derivatives_of_a_smooth_signal() {
        let p = StageParams {
            tau_s: 5e-3,
            l: 1.0,
            m: 0.1,
        };
        let mut f = FiniteTimeFilter::<3>::new(p);
        let dt = 1e-3;
        let u = |t: f64| Vector3::new((t).sin(), 0.5 * t * t, 0.0);
        let mut t = 0.0;
        for _ in 0..3000 {
            f.step(&u(t), dt);
            t += dt;
        }
        let tl = t - dt;
        // Lags of a few τ are expected; compare with the lagged signal.
        let lag = 3.0 * p.tau_s * 0.5;
        assert!((f.output(0)[1] - 0.5 * tl * tl).abs() < 0.05, "{}", f.output(0)[1]);
        assert!((f.output(1)[1] - (tl - lag)).abs() < 0.05, "{}", f.output(1)[1]);
        assert!((f.output(2)[1] - 1.0).abs() < 0.05, "{}", f.output(2)[1]);
        assert!((f.output(1)[0] - (tl - lag).cos()).abs() < 0.05);
    }
}
