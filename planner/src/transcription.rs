//! The Gauss pseudospectral transcription (eq. 11-17) of the minimum-time formation problem
//! (eq. 4-10 with ERRATA E15-E19) as an NLP for the SQP, with analytic sparse Jacobians and a
//! convexified Hessian of the Lagrangian.
//!
//! # Time-scaled variables
//! With `s = (t_f − t0)/2` (eq. 11, t0 = 0) the collocation of eq. 17 reads `Σ_m D_km X_m = s f(X_k, U_k)`.
//! Its bilinear `s · f` coupling makes the QP model poor (the Lagrangian Hessian's `t_f`–control
//! cross terms are indefinite). The transcription therefore uses the exact change of variables
//! `W = s V` (m), `σ = s²` (s²), `T̂ = σ T` (m), under which eq. 4 becomes
//!
//! * `Σ_m D_km P_m − W_k = 0` (linear),
//! * `Σ_m D_km W_m − (σ g e3 + R(Θ_k) e3 T̂_k) = 0` (nonlinear only in Θ × T̂),
//! * end point by Gauss quadrature (eq. 15-16): `P_0 + Σ_k w_k W_k = P_goal`,
//!   `Σ_k w_k (σ g e3 + R e3 T̂_k) = 0` (rest at the goal, eq. 7),
//! * objective `σ = (t_f/2)²`, which has the same minimiser as `t_f` (eq. 10);
//! * speed bound `v_max² σ − W_c² ≥ 0` (eq. 5; a convex set, with PSD Lagrangian curvature) and
//!   thrust bound `T_min σ ≤ T̂_k ≤ T_max σ` (E16), linear.
//!
//! Collocation rows are in metres. The NLP is equivalent to the plain GPM transcription (same polynomials,
//! same collocation and quadrature), so `t_f` compares with an independent GPM solver at equal K.
//!
//! Other constraints: the start of eq. 8 ([`Start`]); position and attitude bounds as variable
//! bounds at the nodes (eq. 5, E15);
//! separation `‖P_ik − P_jk‖ − s_min ≥ 0` for i < j at the nodes (eq. 9, E18) in a working set of
//! the pairs closer than `s_min + band`; refinement points (E20) on the interpolants of eq. 13-14.
//!
//! Variables: per airframe i and LG point k the node `[P (3), W (3), Θ (3), T̂]`, then `σ`.

use crate::lg::LegendreGauss;
use crate::model::{ThrustAxis, G};
use crate::nlp::{Nlp, Triplets};

/// Variables per node: P (3), W (3), Θ (3), T̂ (1).
pub const NV: usize = 10;

/// How the trajectory starts (eq. 8 with E17, and E22): three equality rows per airframe for the
/// initial attitude, and for [`Start::Flown`] three more for the start of the position polynomial.
///
/// With E22 the acceleration the autopilot is fed, `P̈ = V̇`, is the degree-(K−1) interpolant of
/// the nodes' `σ g e3 + R(Θ_k) e3 T̂_k` (the control interpolant of the thrust vector), so a level
/// start of what is flown means that interpolant's horizontal components vanish at `τ = −1`.
/// The Euler-angle interpolant of the paper's reading is level there while the thrust-vector
/// interpolant, which is what the reference demands, need not be (docs/planner.md: up to 18° and
/// 1.3 g at t0 on paper10).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Start {
    /// The reference flown starts at rest and level: `Σ_k L_k(−1) W_k = W_0 = 0` (E22: eq. 17's
    /// row at τ_0 given the LG rows, so the position polynomial is the velocity polynomial's
    /// integral), `Σ_k L_k(−1) [R(Θ_k) e3 T̂_k]_{x,y} = 0` and `Σ_k L_k(−1) ψ_k = 0` (E17 on the
    /// thrust vector, as the convex method reads it). The default; what the plans are flown with.
    #[default]
    Flown,
    /// The paper's transcription: `Σ_k L_k(−1) Θ_k = 0` (E17 on the Euler-angle interpolant) and
    /// the position polynomial's start velocity free, comparable with another GPM solver (IPOPT's
    /// 26.057 s on paper10 at K = 20).
    Paper,
}

impl Start {
    /// `"flown"` or `"paper"` (as `planner solve --start` takes it).
    pub fn name(self) -> &'static str {
        match self {
            Self::Flown => "flown",
            Self::Paper => "paper",
        }
    }
}

/// The limits the transcription enforces (the hard bounds of eq. 5, or tighter with a flight margin).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// `|x|, |y| ≤ xy`.
    pub xy: f64,
    /// `0 ≤ −z ≤ alt_max` (E15).
    pub alt_max: f64,
    /// `|u|, |v|, |w| ≤ speed`.
    pub speed: f64,
    /// `|φ|, |θ| ≤ tilt` (rad).
    pub tilt: f64,
    /// `|ψ| ≤ yaw` (rad).
    pub yaw: f64,
    /// `thrust_min ≤ T ≤ thrust_max` (E16).
    pub thrust_min: f64,
    /// Upper thrust bound.
    pub thrust_max: f64,
    /// Lower bound on `t_f` (s).
    pub tf_min: f64,
    /// Upper bound on `t_f` (s).
    pub tf_max: f64,
}

impl Limits {
    /// Lower and upper bound of physical state component `c` (0..6: x, y, z, u, v, w).
    pub fn state(&self, c: usize) -> (f64, f64) {
        match c {
            0 | 1 => (-self.xy, self.xy),
            2 => (-self.alt_max, 0.0),
            _ => (-self.speed, self.speed),
        }
    }

    /// Lower and upper bound of physical control component `c` (0..4: φ, θ, ψ, T).
    pub fn control(&self, c: usize) -> (f64, f64) {
        match c {
            0 | 1 => (-self.tilt, self.tilt),
            2 => (-self.yaw, self.yaw),
            _ => (self.thrust_min, self.thrust_max),
        }
    }
}

/// A constraint at an extra time τ* on the interpolants (E20 refinement). `basis` holds the Lagrange
/// basis values at τ*: over the K+1 state support points for states (eq. 13), over the K LG points
/// for controls (eq. 14). Components and limits are physical (`comp` 0..6 for x..w, 0..4 for φ..T).
#[derive(Debug, Clone, PartialEq)]
pub enum PointConstraint {
    /// `‖P_i(τ*) − P_j(τ*)‖ − s_min ≥ 0`.
    Separation {
        i: usize,
        j: usize,
        tau: f64,
        basis: Vec<f64>,
    },
    /// State component `comp` of airframe `i` at τ* within `limit` (upper: `X ≤ limit`, else `X ≥ limit`).
    State {
        i: usize,
        comp: usize,
        tau: f64,
        basis: Vec<f64>,
        upper: bool,
        limit: f64,
    },
    /// Control component `comp` of airframe `i` at τ* within `limit`. For the convex method only
    /// the thrust (`comp` 3) is such a point: `‖F̂(τ*)‖ ≤ |T_min| σ` on its thrust-vector
    /// interpolant.
    Control {
        i: usize,
        comp: usize,
        tau: f64,
        basis: Vec<f64>,
        upper: bool,
        limit: f64,
    },
    /// The convex method's thrust-vector interpolant of airframe `i` at τ* within the attitude set
    /// (E23): in the piece its current value selects, or, with `yaw`, in the attitudes of
    /// `|φ|, |θ| ≤ tilt` at that yaw (the square `|p|∞ ≤ tan tilt` turned by it; for a plan whose
    /// interpolated yaw there does not realise the thrust direction); the set shrunk by `margin`
    /// in gnomonic coordinates (`tan` of the tilt). The Euler-angle NLP has no such points (its
    /// controls are its variables, `Control`).
    Attitude {
        i: usize,
        tau: f64,
        basis: Vec<f64>,
        yaw: Option<f64>,
        margin: f64,
    },
}

impl PointConstraint {
    /// The point with its airframe indices mapped by `map`, or `None` if one is not mapped.
    pub fn remapped(&self, map: &[Option<usize>]) -> Option<PointConstraint> {
        let mut out = self.clone();
        match &mut out {
            PointConstraint::Separation { i, j, .. } => {
                *i = map[*i]?;
                *j = map[*j]?;
            }
            PointConstraint::State { i, .. }
            | PointConstraint::Control { i, .. }
            | PointConstraint::Attitude { i, .. } => *i = map[*i]?,
        }
        Some(out)
    }
}

/// Why the NLP never evaluates an attitude point: [`Nlp::select_working_set`] leaves them out.
const NOT_IN_WORKING_SET: &str = "attitude points are the convex method's; the NLP's working set leaves them out";

/// One inequality row.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Ineq {
    /// `v_max² σ − W_c² ≥ 0`.
    Speed {
        i: usize,
        k: usize,
        c: usize,
    },
    /// `T̂ − T_min σ ≥ 0` (lower) or `T_max σ − T̂ ≥ 0` (upper).
    Thrust {
        i: usize,
        k: usize,
        upper: bool,
    },
    NodeSep {
        i: usize,
        j: usize,
        k: usize,
    },
    Point(usize),
}

/// The physical values of one node: position, velocity, controls `[φ, θ, ψ, T]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeValues {
    /// Position (m, NED).
    pub p: [f64; 3],
    /// Velocity (m/s, NED).
    pub v: [f64; 3],
    /// Controls `[φ, θ, ψ] (rad), T (m/s²)`.
    pub u: [f64; 4],
}

/// The GPM NLP of the formation problem.
#[derive(Debug, Clone)]
pub struct Transcription {
    /// LG data.
    pub lg: LegendreGauss,
    /// Start positions (m, NED).
    pub starts: Vec<[f64; 3]>,
    /// Goal positions (m, NED).
    pub goals: Vec<[f64; 3]>,
    /// Limits.
    pub limits: Limits,
    /// Separation the constraints enforce (m): the scenario's separation plus a small numerical margin.
    pub sep: f64,
    /// Working-set band (m): node pairs closer than `sep + band` enter the QP.
    pub band: f64,
    /// Control-rate weight ρ (flight margin), 0 for the paper's problem.
    pub rate_weight: f64,
    /// Arrive level: the control interpolant extrapolated to `τ = 1` is hover thrust, so the
    /// reference acceleration comes to zero at t_f with the velocity (flight plans; method `convex`).
    pub level_at_end: bool,
    /// How the trajectory starts (E17, E22).
    pub start: Start,
    /// Refinement constraints (E20).
    pub extra: Vec<PointConstraint>,
    working: Vec<Ineq>,
    /// `in_working[pair * K + k]`: node separation of pair (i < j, row-major) at node k is in the QP.
    in_working: Vec<bool>,
    lb: Vec<f64>,
    ub: Vec<f64>,
    scale: Vec<f64>,
    theta0: Vec<f64>,
}

/// Scale of the physical controls in the control-rate term (rad, rad, rad, m/s²).
pub const RATE_SCALE: [f64; 4] = [0.1, 0.1, 0.1, G];

impl Transcription {
    /// The NLP for `starts`/`goals` with K LG points.
    pub fn new(
        lg: LegendreGauss,
        starts: Vec<[f64; 3]>,
        goals: Vec<[f64; 3]>,
        limits: Limits,
        sep: f64,
        rate_weight: f64,
    ) -> Self {
        let k = lg.k;
        let na = starts.len();
        let n = na * NV * k + 1;
        let mut lb = vec![0.0; n];
        let mut ub = vec![0.0; n];
        let mut scale = vec![1.0; n];
        let smax = 0.5 * limits.tf_max;
        let s_typ = 15.0;
        let sc = [
            100.0,
            100.0,
            100.0,
            10.0 * s_typ,
            10.0 * s_typ,
            10.0 * s_typ,
            0.4,
            0.4,
            0.4,
            10.0 * s_typ * s_typ,
        ];
        for i in 0..na {
            for kk in 0..k {
                for c in 0..NV {
                    let j = i * NV * k + kk * NV + c;
                    let (l, u) = match c {
                        0..=2 => limits.state(c),
                        3..=5 => (-limits.speed * smax, limits.speed * smax),
                        6..=8 => limits.control(c - 6),
                        _ => (
                            limits.thrust_min.min(0.0) * smax * smax,
                            limits.thrust_max.max(0.0) * smax * smax,
                        ),
                    };
                    lb[j] = l;
                    ub[j] = u;
                    scale[j] = sc[c];
                }
            }
        }
        lb[n - 1] = (0.5 * limits.tf_min).powi(2);
        ub[n - 1] = smax * smax;
        scale[n - 1] = s_typ * s_typ;
        let theta0 = lg.control_basis(-1.0);
        let npairs = na * na.saturating_sub(1) / 2;
        Self {
            lg,
            starts,
            goals,
            limits,
            sep,
            band: 15.0,
            rate_weight,
            level_at_end: false,
            start: Start::default(),
            extra: Vec::new(),
            working: Vec::new(),
            in_working: vec![false; npairs * k],
            lb,
            ub,
            scale,
            theta0,
        }
    }

    /// The control basis at `τ = −1` (the extrapolation of eq. 14 that E17's initial attitude uses).
    pub fn theta0_basis(&self) -> &[f64] {
        &self.theta0
    }

    /// The quantity whose control interpolant [`Start`] levels at t0, at LG point `k`: component
    /// `a` of `R(Θ_k) e3 T̂_k` (a = x, y) for [`Start::Flown`], of `Θ_k` otherwise (and ψ always).
    fn start_attitude(&self, x: &[f64], i: usize, k: usize, a: usize) -> f64 {
        let b = self.ix(i, k, 0);
        match (self.start, a) {
            (Start::Flown, 0 | 1) => ThrustAxis::new([x[b + 6], x[b + 7], x[b + 8]]).r[a] * x[b + 9],
            _ => x[b + 6 + a],
        }
    }

    /// Equality rows per airframe, in this order: collocation (6 per LG point, eq. 17), end point
    /// (6, eq. 15-16), initial attitude (3, E17), and for [`Start::Flown`] the start velocity of
    /// the position polynomial (3, E22).
    pub fn eq_rows_per_airframe(&self) -> usize {
        6 * self.lg.k
            + 9
            + match self.start {
                Start::Flown => 3,
                Start::Paper => 0,
            }
    }

    /// Number of airframes.
    pub fn airframes(&self) -> usize {
        self.starts.len()
    }

    /// Index of component `c` (0..10) of airframe `i` at LG point `k` (0-based).
    #[inline]
    pub fn ix(&self, i: usize, k: usize, c: usize) -> usize {
        i * NV * self.lg.k + k * NV + c
    }

    /// Index of `σ = (t_f/2)²`.
    #[inline]
    pub fn isig(&self) -> usize {
        self.airframes() * NV * self.lg.k
    }

    /// `t_f` of the variables `x`.
    pub fn tf(&self, x: &[f64]) -> f64 {
        2.0 * x[self.isig()].max(0.0).sqrt()
    }

    /// The variable vector for `t_f` and physical node values `nodes[i][k]`.
    pub fn pack(&self, tf: f64, nodes: &[Vec<NodeValues>]) -> Vec<f64> {
        let s = 0.5 * tf;
        let sig = s * s;
        let mut x = vec![0.0; self.n()];
        for (i, af) in nodes.iter().enumerate() {
            for (kk, nv) in af.iter().enumerate() {
                for c in 0..3 {
                    x[self.ix(i, kk, c)] = nv.p[c];
                    x[self.ix(i, kk, 3 + c)] = s * nv.v[c];
                    x[self.ix(i, kk, 6 + c)] = nv.u[c];
                }
                x[self.ix(i, kk, 9)] = sig * nv.u[3];
            }
        }
        x[self.isig()] = sig;
        x
    }

    /// The airframes `ids` alone, in that order, under `limits` and the same settings, with the
    /// refinement points on them (those between one of them and another airframe left out), and
    /// the variables `x` of this transcription in its layout.
    pub fn subset(&self, ids: &[usize], limits: Limits, x: &[f64]) -> (Transcription, Vec<f64>) {
        let map = self.subset_map(ids);
        let mut sub = Transcription::new(
            self.lg.clone(),
            ids.iter().map(|&i| self.starts[i]).collect(),
            ids.iter().map(|&i| self.goals[i]).collect(),
            limits,
            self.sep,
            self.rate_weight,
        );
        sub.level_at_end = self.level_at_end;
        sub.band = self.band;
        sub.start = self.start;
        sub.extra = self.extra.iter().filter_map(|pc| pc.remapped(&map)).collect();
        let mut y = vec![0.0; sub.isig() + 1];
        for (a, &i) in ids.iter().enumerate() {
            self.copy_airframe_to(x, i, &sub, &mut y, a);
        }
        y[sub.isig()] = x[self.isig()];
        (sub, y)
    }

    /// Where each airframe of this transcription is in [`Transcription::subset`]`(ids, ..)`:
    /// `map[ids[a]] = Some(a)`, `None` for the airframes not in `ids`.
    pub fn subset_map(&self, ids: &[usize]) -> Vec<Option<usize>> {
        let mut map = vec![None; self.airframes()];
        for (a, &i) in ids.iter().enumerate() {
            map[i] = Some(a);
        }
        map
    }

    /// Copies airframe `i`'s node variables of `x` (this layout) to airframe `a` of `y` (the
    /// layout of `to`).
    pub fn copy_airframe_to(&self, x: &[f64], i: usize, to: &Transcription, y: &mut [f64], a: usize) {
        for k in 0..self.lg.k {
            for c in 0..NV {
                y[to.ix(a, k, c)] = x[self.ix(i, k, c)];
            }
        }
    }

    /// Position of airframe `i` at LG point `k` (m).
    pub fn node_pos(&self, x: &[f64], i: usize, k: usize) -> [f64; 3] {
        let b = self.ix(i, k, 0);
        [x[b], x[b + 1], x[b + 2]]
    }

    /// Physical values of airframe `i` at LG point `k`.
    pub fn node_values(&self, x: &[f64], i: usize, k: usize) -> NodeValues {
        let b = self.ix(i, k, 0);
        let sig = x[self.isig()];
        let s = sig.sqrt();
        NodeValues {
            p: self.node_pos(x, i, k),
            v: [x[b + 3] / s, x[b + 4] / s, x[b + 5] / s],
            u: [x[b + 6], x[b + 7], x[b + 8], x[b + 9] / sig],
        }
    }

    /// Scaled state component `c` (0..6: P, W) of airframe `i` at support point `m` (0 = start at rest).
    #[inline]
    fn xs(&self, x: &[f64], i: usize, m: usize, c: usize) -> f64 {
        if m == 0 {
            if c < 3 {
                self.starts[i][c]
            } else {
                0.0
            }
        } else {
            x[self.ix(i, m - 1, c)]
        }
    }

    /// Position of airframe `i` at a point with state basis `basis` over the K+1 support points
    /// (eq. 13).
    pub fn pos_at(&self, x: &[f64], i: usize, basis: &[f64]) -> [f64; 3] {
        let mut p = [0.0; 3];
        for (m, &l) in basis.iter().enumerate() {
            for (c, pc) in p.iter_mut().enumerate() {
                *pc += l * self.xs(x, i, m, c);
            }
        }
        p
    }

    fn node_distance(&self, x: &[f64], i: usize, j: usize, k: usize) -> (f64, [f64; 3]) {
        let (a, b) = (self.ix(i, k, 0), self.ix(j, k, 0));
        let dlt = [x[a] - x[b], x[a + 1] - x[b + 1], x[a + 2] - x[b + 2]];
        (norm(dlt), dlt)
    }

    fn ineq_value(&self, x: &[f64], q: Ineq) -> f64 {
        let sig = x[self.isig()];
        match q {
            Ineq::Speed { i, k, c } => {
                let w = x[self.ix(i, k, 3 + c)];
                self.speed_kappa(self.limits.speed) * (self.limits.speed * self.limits.speed * sig - w * w)
            }
            Ineq::Thrust { i, k, upper } => {
                let t = x[self.ix(i, k, 9)];
                if upper {
                    self.limits.thrust_max * sig - t
                } else {
                    t - self.limits.thrust_min * sig
                }
            }
            Ineq::NodeSep { i, j, k } => self.node_distance(x, i, j, k).0 - self.sep,
            Ineq::Point(e) => self.point_value(x, &self.extra[e]),
        }
    }

    fn point_value(&self, x: &[f64], pc: &PointConstraint) -> f64 {
        let sig = x[self.isig()];
        match pc {
            PointConstraint::Separation { i, j, basis, .. } => {
                let (a, b) = (self.pos_at(x, *i, basis), self.pos_at(x, *j, basis));
                norm([a[0] - b[0], a[1] - b[1], a[2] - b[2]]) - self.sep
            }
            PointConstraint::State {
                i,
                comp,
                basis,
                upper,
                limit,
                ..
            } => {
                let v: f64 = basis
                    .iter()
                    .enumerate()
                    .map(|(m, l)| l * self.xs(x, *i, m, *comp))
                    .sum();
                if *comp >= 3 {
                    // Speed at τ*: limit² σ − W(τ*)² ≥ 0 (symmetric bound).
                    return self.speed_kappa(limit.abs()) * (limit * limit * sig - v * v);
                }
                let lim = *limit;
                if *upper {
                    lim - v
                } else {
                    v - lim
                }
            }
            PointConstraint::Control {
                i,
                comp,
                basis,
                upper,
                limit,
                ..
            } => {
                let v: f64 = basis
                    .iter()
                    .enumerate()
                    .map(|(k, l)| l * x[self.ix(*i, k, 6 + comp)])
                    .sum();
                let lim = if *comp == 3 { limit * sig } else { *limit };
                if *upper {
                    lim - v
                } else {
                    v - lim
                }
            }
            PointConstraint::Attitude { .. } => unreachable!("{NOT_IN_WORKING_SET}"),
        }
    }

    /// Largest separation shortfall over all node pairs (m), with the pair and node.
    pub fn worst_node_separation(&self, x: &[f64]) -> (f64, usize, usize, usize) {
        let mut worst = (f64::NEG_INFINITY, 0, 0, 0);
        for k in 0..self.lg.k {
            for i in 0..self.airframes() {
                for j in i + 1..self.airframes() {
                    let v = self.sep - self.node_distance(x, i, j, k).0;
                    if v > worst.0 {
                        worst = (v, i, j, k);
                    }
                }
            }
        }
        worst
    }

    /// Largest violation of any node constraint (equalities, speed and thrust bounds, node
    /// separations against the scenario separation `sep_hard`, variable bounds, refinement points).
    /// Call after [`Nlp::select_working_set`] at `x`.
    pub fn max_node_violation(&self, x: &[f64], sep_hard: f64) -> f64 {
        let mut ceq = vec![0.0; self.m_eq()];
        let mut cin = vec![0.0; self.m_in()];
        self.constraints(x, &mut ceq, &mut cin);
        let mut v = ceq.iter().fold(0.0_f64, |a, c| a.max(c.abs()));
        let sig = x[self.isig()];
        for (q, c) in self.working.iter().zip(&cin) {
            match q {
                Ineq::NodeSep { .. } => {}
                // Report speed (|V| − v_max ≈ −c / (2 v_max σ)) and thrust in physical units.
                Ineq::Speed { .. } => v = v.max(-c * self.scale[self.isig()] / sig),
                Ineq::Thrust { .. } => v = v.max(-c / sig),
                Ineq::Point(_) => v = v.max(-c),
            }
        }
        let (w, ..) = self.worst_node_separation(x);
        v = v.max(w - (self.sep - sep_hard));
        for j in 0..x.len() {
            v = v.max(self.lb[j] - x[j]).max(x[j] - self.ub[j]);
        }
        v.max(0.0)
    }

    /// Appends refinement constraints, skipping duplicates; returns how many were new.
    pub fn add_points(&mut self, pts: Vec<PointConstraint>) -> usize {
        let mut added = 0;
        for p in pts {
            if !self.extra.contains(&p) {
                self.extra.push(p);
                added += 1;
            }
        }
        added
    }
}

/// Euclidean norm of a 3-vector.
pub(crate) fn norm(v: [f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// Unit direction of `d`, or a fixed direction when the points coincide (the constraint is then
/// non-differentiable; any unit vector is a valid subgradient direction).
fn unit(d: [f64; 3], n: f64) -> [f64; 3] {
    if n > 1e-9 {
        [d[0] / n, d[1] / n, d[2] / n]
    } else {
        [1.0, 0.0, 0.0]
    }
}

impl Nlp for Transcription {
    fn n(&self) -> usize {
        self.isig() + 1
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
        self.airframes() * self.eq_rows_per_airframe()
    }

    fn m_in(&self) -> usize {
        self.working.len()
    }

    fn select_working_set(&mut self, x: &[f64]) {
        self.working.clear();
        let k = self.lg.k;
        for i in 0..self.airframes() {
            for kk in 0..k {
                for c in 0..3 {
                    self.working.push(Ineq::Speed { i, k: kk, c });
                }
                self.working.push(Ineq::Thrust { i, k: kk, upper: true });
                self.working.push(Ineq::Thrust { i, k: kk, upper: false });
            }
        }
        let lim = self.sep + self.band;
        let mut p = 0;
        for i in 0..self.airframes() {
            for j in i + 1..self.airframes() {
                for kk in 0..k {
                    let inside = self.node_distance(x, i, j, kk).0 < lim;
                    self.in_working[p * k + kk] = inside;
                    if inside {
                        self.working.push(Ineq::NodeSep { i, j, k: kk });
                    }
                }
                p += 1;
            }
        }
        for (e, pc) in self.extra.iter().enumerate() {
            // The convex method's attitude points constrain its thrust-vector interpolant, which
            // this NLP does not have.
            if !matches!(pc, PointConstraint::Attitude { .. }) {
                self.working.push(Ineq::Point(e));
            }
        }
    }

    fn outside_violation(&self, x: &[f64]) -> f64 {
        let k = self.lg.k;
        let mut v = 0.0;
        let mut p = 0;
        for i in 0..self.airframes() {
            for j in i + 1..self.airframes() {
                for kk in 0..k {
                    if !self.in_working[p * k + kk] {
                        let d = self.node_distance(x, i, j, kk).0;
                        if d < self.sep {
                            v += self.sep - d;
                        }
                    }
                }
                p += 1;
            }
        }
        v
    }

    fn objective(&self, x: &[f64]) -> f64 {
        let mut f = x[self.isig()];
        if self.rate_weight > 0.0 {
            for i in 0..self.airframes() {
                for k in 0..self.lg.k - 1 {
                    // The thrust rate acts on T̂ / σ_typ (a fixed scale keeps the term convex).
                    for c in 0..4 {
                        let d = (x[self.ix(i, k + 1, 6 + c)] - x[self.ix(i, k, 6 + c)]) / self.rate_scale(c);
                        f += self.rate_weight * d * d;
                    }
                }
            }
        }
        f
    }

    fn gradient(&self, x: &[f64], g: &mut [f64]) {
        g.iter_mut().for_each(|v| *v = 0.0);
        g[self.isig()] = 1.0;
        if self.rate_weight > 0.0 {
            for i in 0..self.airframes() {
                for k in 0..self.lg.k - 1 {
                    for c in 0..4 {
                        let (a, b) = (self.ix(i, k, 6 + c), self.ix(i, k + 1, 6 + c));
                        let sc = self.rate_scale(c);
                        let d = 2.0 * self.rate_weight * (x[b] - x[a]) / (sc * sc);
                        g[b] += d;
                        g[a] -= d;
                    }
                }
            }
        }
    }

    fn constraints(&self, x: &[f64], c_eq: &mut [f64], c_in: &mut [f64]) {
        let k = self.lg.k;
        let sig = x[self.isig()];
        let mut r = 0;
        for i in 0..self.airframes() {
            let mut quad = [0.0; 6];
            for kk in 0..k {
                let b = self.ix(i, kk, 0);
                let th = [x[b + 6], x[b + 7], x[b + 8]];
                let t = x[b + 9];
                let rr = ThrustAxis::new(th).r;
                let f = [x[b + 3], x[b + 4], x[b + 5], rr[0] * t, rr[1] * t, sig * G + rr[2] * t];
                let drow = &self.lg.d[kk];
                for c in 0..6 {
                    let mut s = 0.0;
                    for (m, &dm) in drow.iter().enumerate() {
                        s += dm * self.xs(x, i, m, c);
                    }
                    c_eq[r] = s - f[c];
                    r += 1;
                    quad[c] += self.lg.w[kk] * f[c];
                }
            }
            for c in 0..6 {
                let goal = if c < 3 { self.goals[i][c] } else { 0.0 };
                c_eq[r] = self.xs(x, i, 0, c) + quad[c] - goal;
                r += 1;
            }
            for a in 0..3 {
                c_eq[r] = (0..k)
                    .map(|kk| self.theta0[kk] * self.start_attitude(x, i, kk, a))
                    .sum();
                r += 1;
            }
            if self.start == Start::Flown {
                for c in 0..3 {
                    c_eq[r] = (0..k).map(|kk| self.theta0[kk] * x[self.ix(i, kk, 3 + c)]).sum();
                    r += 1;
                }
            }
        }
        for (q, out) in self.working.iter().zip(c_in.iter_mut()) {
            *out = self.ineq_value(x, *q);
        }
    }

    fn jacobian(&self, x: &[f64], jeq: &mut Triplets, jin: &mut Triplets) {
        jeq.clear();
        jin.clear();
        let k = self.lg.k;
        let isig = self.isig();
        let mut r = 0;
        for i in 0..self.airframes() {
            let end_row = r + 6 * k;
            for kk in 0..k {
                let b = self.ix(i, kk, 0);
                let th = [x[b + 6], x[b + 7], x[b + 8]];
                let t = x[b + 9];
                let ax = ThrustAxis::new(th);
                let w = self.lg.w[kk];
                for c in 0..6 {
                    for m in 1..=k {
                        jeq.push(r, self.ix(i, m - 1, c), self.lg.d[kk][m]);
                    }
                    if c < 3 {
                        jeq.push(r, b + 3 + c, -1.0);
                        jeq.push(end_row + c, b + 3 + c, w);
                    } else {
                        let cc = c - 3;
                        for a in 0..3 {
                            let d = t * ax.dr[cc][a];
                            jeq.push(r, b + 6 + a, -d);
                            jeq.push(end_row + c, b + 6 + a, w * d);
                        }
                        jeq.push(r, b + 9, -ax.r[cc]);
                        jeq.push(end_row + c, b + 9, w * ax.r[cc]);
                        if cc == 2 {
                            jeq.push(r, isig, -G);
                            jeq.push(end_row + c, isig, w * G);
                        }
                    }
                    r += 1;
                }
            }
            r += 6;
            for a in 0..3 {
                for kk in 0..k {
                    let l = self.theta0[kk];
                    if self.start == Start::Paper || a == 2 {
                        jeq.push(r, self.ix(i, kk, 6 + a), l);
                    } else {
                        // `r_a(Θ) T̂`, as in the collocation rows.
                        let b = self.ix(i, kk, 0);
                        let ax = ThrustAxis::new([x[b + 6], x[b + 7], x[b + 8]]);
                        for p in 0..3 {
                            jeq.push(r, b + 6 + p, l * x[b + 9] * ax.dr[a][p]);
                        }
                        jeq.push(r, b + 9, l * ax.r[a]);
                    }
                }
                r += 1;
            }
            if self.start == Start::Flown {
                for c in 0..3 {
                    for kk in 0..k {
                        jeq.push(r, self.ix(i, kk, 3 + c), self.theta0[kk]);
                    }
                    r += 1;
                }
            }
        }
        let _ = r;
        for (row, q) in self.working.iter().enumerate() {
            match *q {
                Ineq::Speed { i, k: kk, c } => {
                    let j = self.ix(i, kk, 3 + c);
                    let kap = self.speed_kappa(self.limits.speed);
                    jin.push(row, isig, kap * self.limits.speed * self.limits.speed);
                    jin.push(row, j, -2.0 * kap * x[j]);
                }
                Ineq::Thrust { i, k: kk, upper } => {
                    if upper {
                        jin.push(row, isig, self.limits.thrust_max);
                        jin.push(row, self.ix(i, kk, 9), -1.0);
                    } else {
                        jin.push(row, isig, -self.limits.thrust_min);
                        jin.push(row, self.ix(i, kk, 9), 1.0);
                    }
                }
                Ineq::NodeSep { i, j, k: kk } => {
                    let (d, dlt) = self.node_distance(x, i, j, kk);
                    let u = unit(dlt, d);
                    for c in 0..3 {
                        jin.push(row, self.ix(i, kk, c), u[c]);
                        jin.push(row, self.ix(j, kk, c), -u[c]);
                    }
                }
                Ineq::Point(e) => match &self.extra[e] {
                    PointConstraint::Separation { i, j, basis, .. } => {
                        let (a, b) = (self.pos_at(x, *i, basis), self.pos_at(x, *j, basis));
                        let dlt = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
                        let u = unit(dlt, norm(dlt));
                        for (m, &l) in basis.iter().enumerate().skip(1) {
                            for c in 0..3 {
                                jin.push(row, self.ix(*i, m - 1, c), l * u[c]);
                                jin.push(row, self.ix(*j, m - 1, c), -l * u[c]);
                            }
                        }
                    }
                    PointConstraint::State {
                        i,
                        comp,
                        basis,
                        upper,
                        limit,
                        ..
                    } => {
                        if *comp >= 3 {
                            let w: f64 = basis
                                .iter()
                                .enumerate()
                                .map(|(m, l)| l * self.xs(x, *i, m, *comp))
                                .sum();
                            let kap = self.speed_kappa(limit.abs());
                            jin.push(row, isig, kap * limit * limit);
                            for (m, &l) in basis.iter().enumerate().skip(1) {
                                jin.push(row, self.ix(*i, m - 1, *comp), -2.0 * kap * w * l);
                            }
                        } else {
                            let sgn = if *upper { -1.0 } else { 1.0 };
                            for (m, &l) in basis.iter().enumerate().skip(1) {
                                jin.push(row, self.ix(*i, m - 1, *comp), sgn * l);
                            }
                        }
                    }
                    PointConstraint::Control {
                        i,
                        comp,
                        basis,
                        upper,
                        limit,
                        ..
                    } => {
                        let sgn = if *upper { -1.0 } else { 1.0 };
                        for (kk, &l) in basis.iter().enumerate() {
                            jin.push(row, self.ix(*i, kk, 6 + comp), sgn * l);
                        }
                        if *comp == 3 {
                            jin.push(row, isig, -sgn * limit);
                        }
                    }
                    PointConstraint::Attitude { .. } => unreachable!("{NOT_IN_WORKING_SET}"),
                },
            }
        }
    }

    /// Per node, the exact (Θ, T̂) block of `−Σ λ ∇²c` from the collocation and quadrature rows,
    /// projected to positive definite (eigenvalues clipped at `delta` in scaled variables); the
    /// exact `s` curvature of `σ − s² = 0` when it is convex; the (concave) separation curvature
    /// dropped; a proximal `delta / scale²` on every variable; the exact control-rate term.
    fn hessian(&self, x: &[f64], lam_eq: &[f64], lam_in: &[f64], delta: f64, h: &mut Triplets) {
        h.clear();
        let k = self.lg.k;
        let m_af = self.eq_rows_per_airframe();
        for i in 0..self.airframes() {
            let base = i * m_af;
            for kk in 0..k {
                let b = self.ix(i, kk, 0);
                let th = [x[b + 6], x[b + 7], x[b + 8]];
                let t = x[b + 9];
                let ax = ThrustAxis::new(th);
                let w = self.lg.w[kk];
                let mut a = nalgebra::Matrix4::<f64>::zeros();
                for cc in 0..3 {
                    let ld = lam_eq[base + 6 * kk + 3 + cc];
                    let le = lam_eq[base + 6 * k + 3 + cc];
                    // −λ_d ∇²(−r T̂) − λ_e w ∇²(r T̂) = (λ_d − w λ_e) ∇²(r_c T̂), and for a level
                    // start of the flown thrust vector − λ_0 L_k(−1) ∇²(r_c T̂) (c = x, y).
                    let l0 = match (self.start, cc) {
                        (Start::Flown, 0 | 1) => self.theta0[kk] * lam_eq[base + 6 * k + 6 + cc],
                        _ => 0.0,
                    };
                    let sg = ld - w * le - l0;
                    if sg == 0.0 {
                        continue;
                    }
                    for p in 0..3 {
                        for q in 0..3 {
                            a[(p, q)] += sg * t * ax.d2r[cc][p][q];
                        }
                        a[(p, 3)] += sg * ax.dr[cc][p];
                        a[(3, p)] += sg * ax.dr[cc][p];
                    }
                }
                let sc = [
                    self.scale[b + 6],
                    self.scale[b + 7],
                    self.scale[b + 8],
                    self.scale[b + 9],
                ];
                for p in 0..4 {
                    for q in 0..4 {
                        a[(p, q)] *= sc[p] * sc[q];
                    }
                }
                let eig = nalgebra::SymmetricEigen::new(a);
                let mut lam = eig.eigenvalues;
                for l in lam.iter_mut() {
                    *l = l.max(delta);
                }
                let ac = eig.eigenvectors * nalgebra::Matrix4::from_diagonal(&lam) * eig.eigenvectors.transpose();
                for p in 0..4 {
                    for q in p..4 {
                        h.push(b + 6 + p, b + 6 + q, ac[(p, q)] / (sc[p] * sc[q]));
                    }
                }
                for c in 0..6 {
                    h.push(b + c, b + c, delta / (self.scale[b + c] * self.scale[b + c]));
                }
                // Speed rows v²σ − W_c² ≥ 0 come first in the working set (5 static rows per
                // node: 3 speed, 2 thrust): −λ ∇²c = 2λ on W_c, PSD for λ ≥ 0.
                let row0 = (i * k + kk) * 5;
                for c in 0..3 {
                    if let Some(&l) = lam_in.get(row0 + c) {
                        if l > 0.0 {
                            h.push(b + 3 + c, b + 3 + c, 2.0 * l * self.speed_kappa(self.limits.speed));
                        }
                    }
                }
            }
            if self.rate_weight > 0.0 {
                for kk in 0..k - 1 {
                    for c in 0..4 {
                        let (a, b) = (self.ix(i, kk, 6 + c), self.ix(i, kk + 1, 6 + c));
                        let sc = self.rate_scale(c);
                        let v = 2.0 * self.rate_weight / (sc * sc);
                        h.push(a, a, v);
                        h.push(b, b, v);
                        h.push(a, b, -v);
                    }
                }
            }
        }
        let isig = self.isig();
        h.push(isig, isig, delta / (self.scale[isig] * self.scale[isig]));
    }

    fn describe_eq(&self, r: usize) -> String {
        let k = self.lg.k;
        let m_af = self.eq_rows_per_airframe();
        let (i, q) = (r / m_af, r % m_af);
        let names = ["x", "y", "z", "u", "v", "w"];
        if q < 6 * k {
            format!("airframe {i}: dynamics of {} at LG node {}", names[q % 6], q / 6 + 1)
        } else if q < 6 * k + 6 {
            let c = q - 6 * k;
            if c < 3 {
                format!(
                    "airframe {i}: goal position {} = {} m (eq. 6, 15-16)",
                    names[c], self.goals[i][c]
                )
            } else {
                format!("airframe {i}: final velocity {} = 0 (eq. 7, 15-16)", names[c])
            }
        } else if q < 6 * k + 9 {
            let a = q - 6 * k - 6;
            match (self.start, a) {
                (Start::Flown, 0 | 1) => format!(
                    "airframe {i}: initial horizontal thrust {} = 0 (eq. 8, E17 on the thrust vector)",
                    names[a]
                ),
                _ => format!(
                    "airframe {i}: initial attitude {} = 0 (eq. 8, E17)",
                    ["phi", "theta", "psi"][a]
                ),
            }
        } else {
            format!(
                "airframe {i}: start velocity {} of the position polynomial = 0 (eq. 17 at τ_0, E22)",
                names[3 + q - 6 * k - 9]
            )
        }
    }

    fn describe_in(&self, r: usize) -> String {
        let names = ["x", "y", "z", "u", "v", "w"];
        match self.working.get(r) {
            Some(Ineq::Speed { i, k, c }) => {
                format!("airframe {i}: speed |{}| <= v_max at LG node {}", names[3 + c], k + 1)
            }
            Some(Ineq::Thrust { i, k, upper }) => {
                format!(
                    "airframe {i}: thrust {} at LG node {}",
                    if *upper { "<= T_max" } else { ">= T_min" },
                    k + 1
                )
            }
            Some(Ineq::NodeSep { i, j, k }) => format!("separation of airframes {i} and {j} at LG node {}", k + 1),
            Some(Ineq::Point(e)) => match &self.extra[*e] {
                PointConstraint::Separation { i, j, tau, .. } => {
                    format!("separation of airframes {i} and {j} at tau = {tau:.4}")
                }
                PointConstraint::State { i, comp, tau, .. } => {
                    format!("airframe {i}: bound on {} at tau = {tau:.4}", names[*comp])
                }
                PointConstraint::Control { i, comp, tau, .. } => {
                    format!(
                        "airframe {i}: bound on {} at tau = {tau:.4}",
                        ["phi", "theta", "psi", "T"][*comp]
                    )
                }
                PointConstraint::Attitude { .. } => unreachable!("{NOT_IN_WORKING_SET}"),
            },
            None => format!("inequality {r}"),
        }
    }
}

impl Transcription {
    /// Row scale `1 / (2 v σ_typ)` of the speed rows, so that their values are close to the speed
    /// margin in m/s (the rows are `κ (v² σ − W²)`).
    fn speed_kappa(&self, v: f64) -> f64 {
        1.0 / (2.0 * v * self.scale[self.isig()])
    }

    fn rate_scale(&self, c: usize) -> f64 {
        if c < 3 {
            RATE_SCALE[c]
        } else {
            RATE_SCALE[3] * self.scale[self.isig()]
        }
    }
}
