//! The SQP on problems with known answers: the rest-to-rest minimum-time double integrator
//! `ẍ = u, |u| ≤ a, |ẋ| ≤ v`, distance d, whose optimal time is `2√(d/a)` when the speed bound is
//! inactive and `d/v + v/a` otherwise, transcribed with the same Gauss pseudospectral scheme and the
//! same time scaling as the planner (W = sV, Û = σu, objective σ = (t_f/2)²).

use planner::lg::LegendreGauss;
use planner::nlp::{self, Nlp, NlpSettings, Triplets};
use planner::Status;

struct DoubleIntegrator {
    lg: LegendreGauss,
    d: f64,
    v: f64,
    a: f64,
    lb: Vec<f64>,
    ub: Vec<f64>,
    scale: Vec<f64>,
}

impl DoubleIntegrator {
    fn new(k: usize, d: f64, v: f64, a: f64) -> Self {
        let n = 3 * k + 1;
        let mut lb = vec![-1e4; n];
        let mut ub = vec![1e4; n];
        let mut scale = vec![1.0; n];
        for kk in 0..k {
            scale[3 * kk] = d;
            scale[3 * kk + 1] = d;
            scale[3 * kk + 2] = d;
        }
        lb[n - 1] = 1e-4;
        ub[n - 1] = 1e4;
        scale[n - 1] = 10.0;
        Self {
            lg: LegendreGauss::new(k).unwrap(),
            d,
            v,
            a,
            lb,
            ub,
            scale,
        }
    }
    fn k(&self) -> usize {
        self.lg.k
    }
    fn st(&self, x: &[f64], m: usize, c: usize) -> f64 {
        if m == 0 {
            0.0
        } else {
            x[3 * (m - 1) + c]
        }
    }
    fn kap(&self) -> f64 {
        1.0 / (2.0 * self.v * 10.0)
    }
}

impl Nlp for DoubleIntegrator {
    fn n(&self) -> usize {
        3 * self.k() + 1
    }
    fn lower(&self) -> &[f64] {
        &self.lb
    }
    fn upper(&self) -> &[f64] {
        &self.ub
    }
    fn scale(&self) -> &[f64] {
        &self.scale
    }
    fn m_eq(&self) -> usize {
        2 * self.k() + 2
    }
    fn m_in(&self) -> usize {
        3 * self.k()
    }
    fn select_working_set(&mut self, _x: &[f64]) {}
    fn outside_violation(&self, _x: &[f64]) -> f64 {
        0.0
    }
    fn objective(&self, x: &[f64]) -> f64 {
        x[self.n() - 1]
    }
    fn gradient(&self, _x: &[f64], g: &mut [f64]) {
        g.iter_mut().for_each(|v| *v = 0.0);
        g[self.n() - 1] = 1.0;
    }
    fn constraints(&self, x: &[f64], ce: &mut [f64], ci: &mut [f64]) {
        let k = self.k();
        let sig = x[self.n() - 1];
        let (mut ep, mut ew) = (0.0, 0.0);
        for kk in 0..k {
            let dp: f64 = (0..=k).map(|m| self.lg.d[kk][m] * self.st(x, m, 0)).sum();
            let dw: f64 = (0..=k).map(|m| self.lg.d[kk][m] * self.st(x, m, 1)).sum();
            ce[2 * kk] = dp - x[3 * kk + 1];
            ce[2 * kk + 1] = dw - x[3 * kk + 2];
            ep += self.lg.w[kk] * x[3 * kk + 1];
            ew += self.lg.w[kk] * x[3 * kk + 2];
            let w = x[3 * kk + 1];
            ci[3 * kk] = self.kap() * (self.v * self.v * sig - w * w);
            ci[3 * kk + 1] = self.a * sig - x[3 * kk + 2];
            ci[3 * kk + 2] = self.a * sig + x[3 * kk + 2];
        }
        ce[2 * k] = ep - self.d;
        ce[2 * k + 1] = ew;
    }
    fn jacobian(&self, x: &[f64], je: &mut Triplets, ji: &mut Triplets) {
        je.clear();
        ji.clear();
        let k = self.k();
        let is = self.n() - 1;
        for kk in 0..k {
            for m in 1..=k {
                je.push(2 * kk, 3 * (m - 1), self.lg.d[kk][m]);
                je.push(2 * kk + 1, 3 * (m - 1) + 1, self.lg.d[kk][m]);
            }
            je.push(2 * kk, 3 * kk + 1, -1.0);
            je.push(2 * kk + 1, 3 * kk + 2, -1.0);
            je.push(2 * k, 3 * kk + 1, self.lg.w[kk]);
            je.push(2 * k + 1, 3 * kk + 2, self.lg.w[kk]);
            ji.push(3 * kk, is, self.kap() * self.v * self.v);
            ji.push(3 * kk, 3 * kk + 1, -2.0 * self.kap() * x[3 * kk + 1]);
            ji.push(3 * kk + 1, is, self.a);
            ji.push(3 * kk + 1, 3 * kk + 2, -1.0);
            ji.push(3 * kk + 2, is, self.a);
            ji.push(3 * kk + 2, 3 * kk + 2, 1.0);
        }
    }
    fn hessian(&self, _x: &[f64], _le: &[f64], li: &[f64], delta: f64, h: &mut Triplets) {
        h.clear();
        for j in 0..self.n() {
            let mut v = delta / (self.scale[j] * self.scale[j]);
            if j % 3 == 1 && j < self.n() - 1 {
                v += 2.0 * self.kap() * li.get(3 * (j / 3)).copied().unwrap_or(0.0).max(0.0);
            }
            h.push(j, j, v);
        }
    }
    fn describe_eq(&self, r: usize) -> String {
        format!("eq {r}")
    }
    fn describe_in(&self, r: usize) -> String {
        format!("ineq {r}")
    }
}

fn solve(k: usize, d: f64, v: f64, a: f64) -> (Status, f64) {
    let mut p = DoubleIntegrator::new(k, d, v, a);
    // Guess: rest everywhere at half the distance, t_f = 10 s.
    let mut x0 = vec![0.0; p.n()];
    for kk in 0..k {
        x0[3 * kk] = 0.5 * d * (1.0 + p.lg.tau[kk]);
    }
    x0[3 * k] = 25.0;
    let r = nlp::solve(
        &mut p,
        &x0,
        &NlpSettings {
            max_iterations: 200,
            ..NlpSettings::default()
        },
        None,
    );
    (r.status, 2.0 * r.x[3 * k].sqrt())
}

#[test]
fn double_integrator_acceleration_limited() {
    // d = 1, a = 1, speed bound inactive: t_f = 2.
    let (st, tf) = solve(30, 1.0, 10.0, 1.0);
    assert_eq!(st, Status::Converged);
    assert!((tf - 2.0).abs() < 0.01 * 2.0, "t_f = {tf}");
}

#[test]
fn double_integrator_speed_limited() {
    // d = 10, v = 2, a = 1: t_f = d/v + v/a = 7.
    let (st, tf) = solve(30, 10.0, 2.0, 1.0);
    assert_eq!(st, Status::Converged);
    assert!((tf - 7.0).abs() < 0.01 * 7.0, "t_f = {tf}");
}

#[test]
fn unreachable_time_bound_is_infeasible() {
    // With t_f ≤ 1.5 s (σ ≤ 0.5625) the distance 1 cannot be covered at |u| ≤ 1 (needs 2 s).
    let mut p = DoubleIntegrator::new(12, 1.0, 10.0, 1.0);
    let n = p.n();
    p.ub[n - 1] = 0.5625;
    let x0 = vec![0.0; n];
    let r = nlp::solve(&mut p, &x0, &NlpSettings::default(), None);
    assert_eq!(r.status, Status::Infeasible, "conflicts {:?}", r.conflicts);
    assert!(!r.conflicts.is_empty());
}
