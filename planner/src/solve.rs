//! The top-level solve: scenario → initial guess (RRT or straight) → GPM NLP → SQP → dense-grid
//! check and refinement (E20) → [`ipc_types::Plan`] plus a [`Summary`].

use crate::attitude::{thrust_vector, AttitudeSet};
use crate::convex::{self, ConvexSettings};
use crate::guess;
use crate::iteration_log::IterationRecord;
use crate::lg::{LegendreGauss, LgError};
use crate::model::{acceleration, G};
use crate::nlp::{self, Nlp, NlpSettings};
use crate::refine::{dense_check, DenseReport, BOUND_TOL};
use crate::rrt;
use crate::scenario::{FlightMargin, Guess, Method, Scenario, ScenarioError};
use crate::status::Status;
use crate::transcription::{Limits, PointConstraint, Start, Transcription};
use crate::yaw::{self, YawError};
use ipc_types::{Plan, Trajectory, TrajectoryData, TrajectoryError};
use std::path::Path;
use std::time::Instant;

/// Numerical margin (m) added to the separation the constraints enforce, so that the delivered
/// plan meets the scenario's separation after the SQP's feasibility tolerance.
pub const SEPARATION_MARGIN_M: f64 = 1e-3;

/// Rounds of a flight plan (the round on the nodes, then the first refinement rounds) that may end
/// at their first feasible step, like every round of the paper's problem; later ones run to
/// convergence. With provisional rounds throughout, the rate term keeps positions sliding from
/// step to step, each provisional iterate shows the dense check a new near-miss, and the rounds
/// need not settle; strict late rounds settle them (docs/planner.md, "Rounds that end at their
/// first feasible step").
pub const PROVISIONAL_FLIGHT_ROUNDS: usize = 5;

/// How the convex method solves the airframes of a round.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Rounds {
    /// Apart where no separation row couples them, each with a time scale of its own (exact by
    /// the stretching argument of the rounds' holds), merged at the largest; a part of up to three
    /// airframes, of more with few rows between them, or of four or more (a
    /// block-arrow Newton system), by [`crate::ipm`] and the others by clarabel
    /// ([`crate::convex::ConvexSettings::separable`]). The default: on paper10 about six times
    /// faster than coupled rounds (docs/planner.md), and the 120-case sweep converges safe with
    /// either.
    #[default]
    Separable,
    /// Every airframe of a round in one subproblem, one time scale, by clarabel.
    Coupled,
}

impl Rounds {
    /// `"separable"` or `"coupled"` (as `planner solve --rounds` takes it).
    pub fn name(self) -> &'static str {
        match self {
            Self::Separable => "separable",
            Self::Coupled => "coupled",
        }
    }
}

/// Overrides of the scenario's settings for one solve.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Initial guess; default: the scenario's `solver.guess`.
    pub guess: Option<Guess>,
    /// Number of LG points K; default: the scenario's `k`.
    pub k: Option<usize>,
    /// Flight margin; default: the scenario's `flight_margin` (none for the paper's problem).
    pub flight_margin: Option<FlightMargin>,
    /// RRT seed; default: the scenario's `rrt.seed`.
    pub seed: Option<u64>,
    /// Method; default: the scenario's `solver.method`.
    pub method: Option<Method>,
    /// Called after every SQP iteration (the `--verbose` log).
    pub on_iteration: Option<fn(&IterationRecord)>,
    /// End every round of the convex method at convergence. By default every round of the paper's
    /// problem, and the first [`PROVISIONAL_FLIGHT_ROUNDS`] of a flight plan, end at their first
    /// feasible step ([`crate::convex::ConvexSettings::provisional`]), so the first round's `t_f` is that
    /// step's, an upper bound of the nodes-only optimum; strict rounds give the optimum itself,
    /// comparable with another GPM solver.
    pub strict_rounds: bool,
    /// Re-solve the whole subproblem after every step that brings outside pairs below the
    /// separation: no repairs by partial rounds ([`crate::convex::ConvexSettings::repair_max_fraction`]).
    pub no_repair: bool,
    /// How the convex method solves the airframes of a round.
    pub rounds: Rounds,
    /// Threads for the parts of a separable round, the dense check and the plan's controls (0 or
    /// 1: one); the plan is the same on any number.
    pub threads: usize,
    /// How the trajectory starts (E17, E22); [`Start::Paper`] needs [`Method::Nlp`].
    pub start: Start,
}

/// The summary `planner solve` prints.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// Outcome.
    pub status: Status,
    /// Common final time `t_f` (s) of the last iterate.
    pub tf_s: f64,
    /// `t_f` (s) of the first SQP round, before any dense-grid refinement: the plain GPM
    /// transcription with constraints at the nodes only. Comparable with another GPM solver when
    /// the round converged (`nodes_provisional` false; [`Options::strict_rounds`]).
    pub tf_nodes_s: f64,
    /// The first round ended at its first feasible step, not at convergence.
    pub nodes_provisional: bool,
    /// SQP iterations over all refinement rounds.
    pub iterations: usize,
    /// Seconds building the initial guess (RRT or straight line).
    pub rrt_s: f64,
    /// Seconds in the NLP (SQP plus dense check and refinement).
    pub nlp_s: f64,
    /// Seconds of the first SQP round alone (constraints at the nodes only, as the paper's Table 4).
    pub nodes_s: f64,
    /// Seconds in total.
    pub total_s: f64,
    /// Largest violation of the node constraints (collocation, quadrature end point, attitude,
    /// separation against the scenario's value, bounds).
    pub max_node_violation: f64,
    /// Smallest separation on the dense grid (m).
    pub dense_min_separation_m: f64,
    /// Largest state-bound excess (position, altitude, speed) on the dense grid.
    pub dense_max_bound_violation: f64,
    /// Largest excess of the controls recovered from the control interpolant over the attitude
    /// and thrust bounds between the first and the last LG point (rad or m/s²; [`crate::refine`]).
    pub dense_max_control_excess: f64,
    /// The same for the controls extrapolated before the first and after the last LG point
    /// (reported, not constrained).
    pub dense_max_control_excess_ends: f64,
    /// Number of LG points.
    pub k: usize,
    /// Initial guess used.
    pub guess: Guess,
    /// Method used.
    pub method: Method,
    /// How the trajectory starts (E17, E22).
    pub start: Start,
    /// How the convex method solved its rounds (`None` for the NLP).
    pub rounds: Option<Rounds>,
    /// Refinement rounds done.
    pub refinements: usize,
    /// Refinement constraints added.
    pub refinement_points: usize,
    /// Refinement rounds that solved only the airframes they concern ([`crate::convex::rounds`]).
    pub partial_rounds: usize,
    /// Steps whose few outside-pair violations a partial round repaired instead of a re-solve
    /// ([`crate::convex::ConvexSettings::repair_max_fraction`]).
    pub repairs: usize,
    /// Seconds inside clarabel.
    pub qp_s: f64,
    /// Seconds in NLP function/derivative evaluations.
    pub eval_s: f64,
    /// Seconds in the dense check.
    pub dense_s: f64,
    /// For a failed solve: what conflicts, where known.
    pub conflicts: Vec<String>,
    /// Notes (e.g. where the worst dense-grid bound excess is).
    pub notes: Vec<String>,
}

impl Summary {
    /// The summary as the JSON object of issue 3 (`status`, `tf_s`, `iterations`, `rrt_s`, `nlp_s`,
    /// `total_s`, `max_node_violation`, `dense_min_separation_m`, `dense_max_bound_violation`).
    pub fn to_json(&self) -> serde_json::Value {
        let num = |v: f64| {
            if v.is_finite() {
                serde_json::json!(v)
            } else {
                serde_json::Value::Null
            }
        };
        serde_json::json!({
            "status": self.status.name(),
            "method": self.method.name(),
            "start": self.start.name(),
            "rounds": self.rounds.map(Rounds::name),
            "tf_s": num(self.tf_s),
            "iterations": self.iterations,
            "rrt_s": num(self.rrt_s),
            "nlp_s": num(self.nlp_s),
            "total_s": num(self.total_s),
            "max_node_violation": num(self.max_node_violation),
            "dense_min_separation_m": num(self.dense_min_separation_m),
            "dense_max_bound_violation": num(self.dense_max_bound_violation),
            "dense_max_control_excess": num(self.dense_max_control_excess),
        })
    }

    /// Human-readable summary.
    pub fn text(&self) -> String {
        let mut s = format!(
            "status                     {}\n\
             t_f                        {:.4} s (nodes-only first round {:.4} s{} in {:.4} s)\n\
             K / guess / method / start {} / {} / {} / {}\n\
             SQP iterations             {}{}\n\
             refinements                {} rounds ({} on part of the airframes), {} point constraints\n\
             RRT (guess) time           {:.4} s\n\
             NLP time                   {:.4} s (QP {:.4} s, evaluations {:.4} s, dense check {:.4} s)\n\
             total time                 {:.4} s\n\
             max node violation         {:.3e}\n\
             dense min separation       {:.4} m\n\
             dense max bound violation  {:.3e} (states)\n\
             dense max control excess   {:.3e} (phi, theta, psi, T between the LG points; {:.3e} extrapolated at the ends)\n",
            self.status,
            self.tf_s,
            self.tf_nodes_s,
            if self.nodes_provisional {
                " at its first feasible step (--strict-rounds: its optimum)"
            } else {
                ""
            },
            self.nodes_s,
            self.k,
            self.guess.name(),
            match self.rounds {
                Some(r) => format!("{} ({} rounds)", self.method.name(), r.name()),
                None => self.method.name().to_string(),
            },
            self.start.name(),
            self.iterations,
            match self.repairs {
                0 => String::new(),
                1 => " (1 step repaired over the airframes it concerns)".to_string(),
                r => format!(" ({r} steps repaired over the airframes they concern)"),
            },
            self.refinements,
            self.partial_rounds,
            self.refinement_points,
            self.rrt_s,
            self.nlp_s,
            self.qp_s,
            self.eval_s,
            self.dense_s,
            self.total_s,
            self.max_node_violation,
            self.dense_min_separation_m,
            self.dense_max_bound_violation,
            self.dense_max_control_excess,
            self.dense_max_control_excess_ends
        );
        for c in &self.conflicts {
            s += &format!("conflict: {c}\n");
        }
        for n in &self.notes {
            s += &format!("note: {n}\n");
        }
        s
    }
}

/// The result of a solve that ran.
#[derive(Debug, Clone)]
pub struct Solution {
    /// The plan, only when `summary.status` is [`Status::Converged`].
    pub plan: Option<Plan>,
    /// The summary.
    pub summary: Summary,
}

/// Why a solve could not run.
#[derive(Debug)]
pub enum SolveError {
    /// The scenario (or an option overriding it) is invalid.
    Scenario(ScenarioError),
    /// The LG data could not be built.
    Lg(LgError),
    /// A trajectory of the solution is not valid (non-finite values).
    Trajectory { airframe: usize, source: TrajectoryError },
    /// [`Start::Paper`] asked of the convex method, whose controls are the thrust vector.
    PaperStartNeedsNlp,
}

impl std::fmt::Display for SolveError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Scenario(e) => write!(f, "{e}"),
            Self::Lg(e) => write!(f, "{e}"),
            Self::Trajectory { airframe, source } => write!(f, "trajectory of airframe {airframe}: {source}"),
            Self::PaperStartNeedsNlp => write!(
                f,
                "start `paper` (E17 on the Euler-angle interpolant) needs method `nlp`: the convex method's controls are the thrust vector"
            ),
        }
    }
}

impl std::error::Error for SolveError {}

impl ipc_types::process::Classified for SolveError {
    /// Bad input (the scenario with its overrides, K, the start for the method) or a failure at
    /// run time (a trajectory that is not finite).
    fn exit(&self) -> ipc_types::process::Exit {
        use ipc_types::process::Exit;
        match self {
            Self::Scenario(_) | Self::Lg(_) | Self::PaperStartNeedsNlp => Exit::BadInput,
            Self::Trajectory { .. } => Exit::Failure,
        }
    }
}

/// The limits the transcription enforces for `scn` with an optional flight margin.
pub fn limits(scn: &Scenario, margin: Option<&FlightMargin>) -> Limits {
    let b = &scn.bounds;
    let ang = b.angle_deg.to_radians();
    let (tilt, yaw, speed) = match margin {
        Some(m) => (
            m.tilt_deg.to_radians().min(ang),
            m.yaw_deg.to_radians().min(ang),
            m.speed_m_s.min(b.speed_m_s),
        ),
        None => (ang, ang, b.speed_m_s),
    };
    Limits {
        xy: b.xy_m,
        alt_max: b.alt_max_m,
        speed,
        tilt,
        yaw,
        thrust_min: b.thrust_min_m_s2,
        thrust_max: b.thrust_max_m_s2,
        tf_min: 1e-2,
        tf_max: scn.solver.tf_max_s,
    }
}

/// A lower bound on `t_f` from rest-to-rest motion of each airframe along each axis under the speed
/// box and an upper bound on the per-axis acceleration, with the airframe and axis that attain it.
pub fn tf_lower_bound(scn: &Scenario, lim: &Limits) -> (f64, usize, usize) {
    let tmax = lim.thrust_min.abs().max(lim.thrust_max.abs());
    // |(R e3)_x|, |(R e3)_y| ≤ sin(tilt) + sin(tilt) sin(yaw); vertical |g + T r3| ≤ max(|g + T_min|, g).
    let a_h = tmax * (lim.tilt.sin() + lim.tilt.sin() * lim.yaw.sin());
    let a_v = (G + lim.thrust_min).abs().max(G + lim.thrust_max.max(0.0)).max(G);
    let mut best = (0.0, 0, 0);
    for (i, a) in scn.airframes.iter().enumerate() {
        for c in 0..3 {
            let d = (a.goal[c] - a.start[c]).abs();
            let am = if c < 2 { a_h } else { a_v };
            let v = lim.speed;
            let t = if d >= v * v / am {
                d / v + v / am
            } else {
                2.0 * (d / am).sqrt()
            };
            if t > best.0 {
                best = (t, i, c);
            }
        }
    }
    best
}

/// The plan's node controls `[φ, θ, ψ, T]` of every airframe. The Euler-angle NLP's are its
/// variables; the convex method plans the thrust vector, whose yaws are chosen afterwards
/// ([`crate::yaw`]: within each node's attitude set, vanishing at t0 by E17), `φ, θ` following
/// from eq. 4 at those yaws; an airframe keeps its yaws in `previous` where they still realise
/// its thrust ([`yaw::realises`]). The airframes on up to `threads` threads
/// ([`crate::par::map`]), the result the same on any number.
pub fn plan_controls(
    tr: &Transcription,
    x: &[f64],
    method: Method,
    samples: usize,
    previous: Option<&[Vec<[f64; 4]>]>,
    threads: usize,
) -> Result<Vec<Vec<[f64; 4]>>, (usize, YawError)> {
    let k = tr.lg.k;
    let set = AttitudeSet::new(tr.limits.tilt, tr.limits.yaw);
    // The control basis at the dense grid's samples between the first and the last LG point.
    let between: Vec<Vec<f64>> = if method == Method::Convex {
        crate::refine::grid(tr, samples)
            .into_iter()
            .filter(|&t| t >= tr.lg.tau[0] && t <= tr.lg.tau[k - 1])
            .map(|t| tr.lg.control_basis(t))
            .collect()
    } else {
        Vec::new()
    };
    crate::par::map(threads, tr.airframes(), |i| {
        let nodes: Vec<[f64; 4]> = (0..k).map(|kk| tr.node_values(x, i, kk).u).collect();
        if method == Method::Nlp {
            return Ok(nodes);
        }
        let forces: Vec<[f64; 3]> = nodes.iter().map(|&u| thrust_vector(u)).collect();
        // The dense grid's samples, and the attitude points the dense check has added.
        let points = tr.extra.iter().filter_map(|pc| match pc {
            PointConstraint::Attitude { i: a, basis, .. } if *a == i => Some(basis),
            _ => None,
        });
        let samples: Vec<yaw::Sample> = between
            .iter()
            .chain(points)
            .map(|b| yaw::Sample {
                basis: b,
                force: [0, 1, 2].map(|c| b.iter().zip(&forces).map(|(w, f)| w * f[c]).sum()),
            })
            .collect();
        // The previous round's yaws where they still serve (an airframe a partial round held
        // and stretched, or one whose thrust moved little), new ones otherwise: a yaw QP for
        // yaws that still serve costs time and changes nothing the dense check sees.
        let previous_yaws: Option<Vec<f64>> = previous.map(|p| p[i].iter().map(|u| u[2]).collect());
        let psi = match previous_yaws {
            Some(psi) if yaw::realises(&set, &forces, tr.theta0_basis(), &samples, &psi) => psi,
            // New yaws nearest the previous round's: the attitude points the dense check adds
            // ask for the thrust at the yaw the interpolant has there, and yaws that moved
            // from round to round made each round's points ask at another yaw, shrinking the
            // set round after round (docs/planner.md, stop 25).
            Some(anchor) => {
                yaw::assign_near(&set, &forces, tr.theta0_basis(), &samples, &anchor).map_err(|e| (i, e))?
            }
            None => yaw::assign(&set, &forces, tr.theta0_basis(), &samples).map_err(|e| (i, e))?,
        };
        Ok(forces
            .iter()
            .zip(psi)
            .map(|(&f, p)| AttitudeSet::controls(f, p))
            .collect())
    })
    .into_iter()
    .collect()
}

/// How far in τ (of [−1, 1]) from a thrust or attitude point the dense check found the
/// midpoint points of [`midpoint_controls`] reach: a tenth of the horizon on either side, the
/// stretch along which a bang-bang interpolant's overshoot slides from point to point while it
/// rides its bound (docs/planner.md, issue 18 stop 29).
pub const MIDPOINT_REACH_TAU: f64 = 0.2;

/// Thrust and attitude points (E20) at the midpoints between consecutive LG points that `tr`
/// does not have yet: for each airframe with thrust or attitude points in `found` (the dense
/// check's), in the intervals whose midpoint lies within [`MIDPOINT_REACH_TAU`] of one of them;
/// in airframe order, then τ.
pub fn midpoint_controls(tr: &Transcription, found: &[PointConstraint]) -> Vec<PointConstraint> {
    let mut pts = Vec::new();
    for i in 0..tr.airframes() {
        let near: Vec<f64> = found
            .iter()
            .filter_map(|p| match p {
                PointConstraint::Control { i: a, tau, .. } | PointConstraint::Attitude { i: a, tau, .. } if *a == i => {
                    Some(*tau)
                }
                _ => None,
            })
            .collect();
        for w in tr.lg.tau.windows(2) {
            let tau = 0.5 * (w[0] + w[1]);
            if !near.iter().any(|t| (t - tau).abs() <= MIDPOINT_REACH_TAU) {
                continue;
            }
            let basis = tr.lg.control_basis(tau);
            let thrust = PointConstraint::Control {
                i,
                comp: 3,
                tau,
                basis: basis.clone(),
                upper: false,
                limit: tr.limits.thrust_min,
            };
            let attitude = PointConstraint::Attitude {
                i,
                tau,
                basis,
                yaw: None,
                margin: 0.0,
            };
            pts.extend([thrust, attitude].into_iter().filter(|p| !tr.extra.contains(p)));
        }
    }
    pts
}

/// Builds the plan's trajectories from the NLP variables `x` and the node controls `controls`
/// ([`plan_controls`]).
pub fn trajectories(tr: &Transcription, x: &[f64], controls: &[Vec<[f64; 4]>]) -> Result<Vec<Trajectory>, SolveError> {
    let tf = tr.tf(x);
    let k = tr.lg.k;
    let times: Vec<f64> = tr.lg.support.iter().map(|&t| LegendreGauss::time(t, 0.0, tf)).collect();
    let mut out = Vec::with_capacity(tr.airframes());
    for i in 0..tr.airframes() {
        let mut p = vec![tr.starts[i]];
        let mut v = vec![[0.0; 3]];
        let mut u = Vec::with_capacity(k);
        let mut a = Vec::with_capacity(k);
        for kk in 0..k {
            let nv = tr.node_values(x, i, kk);
            p.push(nv.p);
            v.push(nv.v);
            let uk = controls[i][kk];
            u.push(uk);
            a.push(acceleration([uk[0], uk[1], uk[2]], uk[3]));
        }
        let data = TrajectoryData {
            airframe: i as u32,
            t0_s: 0.0,
            tf_s: tf,
            state_t_s: times.clone(),
            p_ned_m: p,
            v_ned_m_s: v,
            control_t_s: times[1..].to_vec(),
            controls: u,
            a_ned_m_s2: a,
        };
        out.push(Trajectory::new(data).map_err(|source| SolveError::Trajectory { airframe: i, source })?);
    }
    Ok(out)
}

/// Solves the formation problem of `scn`.
pub fn solve(scn: &Scenario, opts: &Options) -> Result<Solution, SolveError> {
    let t_start = Instant::now();
    let mut scn = scn.clone();
    if let Some(k) = opts.k {
        scn.k = k;
    }
    if let Some(seed) = opts.seed {
        scn.rrt.seed = seed;
    }
    if opts.flight_margin.is_some() {
        scn.flight_margin = opts.flight_margin;
    }
    scn.validate(Path::new("<scenario>")).map_err(SolveError::Scenario)?;
    let guess_kind = opts.guess.unwrap_or(scn.solver.guess);
    let method = opts.method.unwrap_or(scn.solver.method);
    if opts.start == Start::Paper && method == Method::Convex {
        return Err(SolveError::PaperStartNeedsNlp);
    }
    let lg = LegendreGauss::new(scn.k).map_err(SolveError::Lg)?;
    let lim = limits(&scn, scn.flight_margin.as_ref());
    let mut summary = Summary {
        status: Status::Infeasible,
        tf_s: f64::NAN,
        tf_nodes_s: f64::NAN,
        nodes_provisional: false,
        iterations: 0,
        rrt_s: 0.0,
        nlp_s: 0.0,
        nodes_s: 0.0,
        total_s: 0.0,
        max_node_violation: f64::NAN,
        dense_min_separation_m: f64::NAN,
        dense_max_bound_violation: f64::NAN,
        dense_max_control_excess: f64::NAN,
        dense_max_control_excess_ends: f64::NAN,
        k: scn.k,
        guess: guess_kind,
        method,
        start: opts.start,
        rounds: (method == Method::Convex).then_some(opts.rounds),
        refinements: 0,
        refinement_points: 0,
        partial_rounds: 0,
        repairs: 0,
        qp_s: 0.0,
        eval_s: 0.0,
        dense_s: 0.0,
        conflicts: Vec::new(),
        notes: Vec::new(),
    };
    // Presolve: a proven lower bound on t_f above tf_max means no plan exists.
    let (tlb, ilb, clb) = tf_lower_bound(&scn, &lim);
    if tlb > lim.tf_max {
        let a = &scn.airframes[ilb];
        summary.conflicts.push(format!(
            "airframe {ilb} needs t_f ≥ {tlb:.3} s to cover {:.3} m along {} at ≤ {} m/s, but solver.tf_max_s = {}",
            (a.goal[clb] - a.start[clb]).abs(),
            ["x", "y", "z"][clb],
            lim.speed,
            lim.tf_max
        ));
        summary.total_s = t_start.elapsed().as_secs_f64();
        return Ok(Solution { plan: None, summary });
    }
    let rate = scn.flight_margin.map(|m| m.control_rate_weight).unwrap_or(0.0);
    // A flight plan keeps the extra separation of its margin on the dense grid too.
    let sep_plan = scn.separation_m + scn.flight_margin.map(|m| m.separation_extra_m).unwrap_or(0.0);
    let mut tr = Transcription::new(
        lg,
        scn.airframes.iter().map(|a| a.start).collect(),
        scn.airframes.iter().map(|a| a.goal).collect(),
        lim,
        sep_plan + SEPARATION_MARGIN_M,
        rate,
    );
    tr.level_at_end = scn.flight_margin.is_some() && method == Method::Convex;
    tr.start = opts.start;
    let t_guess = Instant::now();
    let mut x = match guess_kind {
        Guess::Straight => guess::straight(&tr, lim.speed, tlb),
        Guess::Rrt => match rrt::plan(&scn) {
            Ok(p) => guess::rrt(
                &tr,
                &p.paths,
                scn.rrt.step_m,
                scn.rrt.speed_m_s.min(lim.speed * 3f64.sqrt()),
                tlb,
            ),
            Err(e) => {
                summary.notes.push(format!("{e}; using the straight-line guess"));
                guess::straight(&tr, lim.speed, tlb)
            }
        },
    };
    summary.rrt_s = t_guess.elapsed().as_secs_f64();
    // The first round is the nodes-only problem (comparable with the NLP's on the same start);
    // the controls between the nodes (E20) are refined from the second (below).
    let t_nlp = Instant::now();
    let settings = NlpSettings {
        max_iterations: scn.solver.max_iterations,
        tol_feas: scn.solver.tol_feas,
        tol_step: scn.solver.tol_step,
        ..NlpSettings::default()
    };
    let mut cb = opts.on_iteration.map(|f| move |r: &IterationRecord| f(r));
    let mut refinements = 0;
    // Airframes the newest refinement points are on (None: the first round, over all of them).
    let mut round: Option<Vec<usize>> = None;
    let mut report: Option<DenseReport>;
    let mut trajs;
    // How many rounds may end at their first feasible step (ConvexSettings::provisional): every round of
    // the paper's problem, a flight plan's first PROVISIONAL_FLIGHT_ROUNDS, none with --strict-rounds.
    // One that the dense check finds clean is confirmed by a strict round before the plan leaves.
    let provisional_rounds = match (opts.strict_rounds, rate == 0.0) {
        (true, _) => 0,
        (false, true) => usize::MAX,
        (false, false) => PROVISIONAL_FLIGHT_ROUNDS,
    };
    let mut confirm = false;
    let mut provisional;
    let mut last_controls: Option<Vec<Vec<[f64; 4]>>> = None;
    loop {
        let remaining = NlpSettings {
            // At least one: a round starts only with iterations left (below).
            max_iterations: settings.max_iterations.saturating_sub(summary.iterations),
            ..settings
        };
        let log: Option<&mut dyn FnMut(&IterationRecord)> = cb.as_mut().map(|c| c as &mut dyn FnMut(&IterationRecord));
        // Both methods report the same outcome; the bookkeeping is shared.
        let (x_new, status, conflicts, iterations, qp_s, eval_s) = match method {
            Method::Nlp => {
                provisional = false;
                let r = nlp::solve(&mut tr, &x, &remaining, log);
                (r.x, r.status, r.conflicts, r.iterations, r.qp_s, r.eval_s)
            }
            Method::Convex => {
                let st = ConvexSettings {
                    max_iterations: remaining.max_iterations,
                    tol_feas: scn.solver.tol_feas.min(1e-4),
                    provisional: !confirm && refinements < provisional_rounds,
                    repair_max_fraction: if opts.no_repair {
                        0.0
                    } else {
                        ConvexSettings::default().repair_max_fraction
                    },
                    separable: opts.rounds == Rounds::Separable,
                    part_threads: opts.threads.max(1),
                    ..ConvexSettings::default()
                };
                let r = match &round {
                    Some(touched) => convex::solve_round(&tr, &x, touched, &st, log),
                    None => convex::solve(&tr, &x, &st, log),
                };
                if r.airframes_solved < tr.airframes() {
                    summary.partial_rounds += 1;
                }
                provisional = r.provisional;
                summary.repairs += r.repairs;
                (r.x, r.status, r.conflicts, r.iterations, r.qp_s, r.eval_s)
            }
        };
        x = x_new;
        summary.iterations += iterations;
        summary.qp_s += qp_s;
        summary.eval_s += eval_s;
        summary.tf_s = tr.tf(&x);
        if refinements == 0 {
            summary.tf_nodes_s = summary.tf_s;
            summary.nodes_provisional = provisional;
            summary.nodes_s = t_nlp.elapsed().as_secs_f64();
        }
        summary.status = status;
        summary.conflicts = conflicts;
        let t_dense = Instant::now();
        let controls = match plan_controls(
            &tr,
            &x,
            method,
            scn.solver.dense_samples,
            last_controls.as_deref(),
            opts.threads.max(1),
        ) {
            Ok(c) => c,
            Err((i, e)) => {
                summary.status = Status::Infeasible;
                summary.conflicts = vec![format!("airframe {i}: {e}")];
                trajs = Vec::new();
                report = None;
                break;
            }
        };
        trajs = trajectories(&tr, &x, &controls)?;
        let rep = dense_check(
            &tr,
            &trajs,
            &controls,
            &lim,
            sep_plan,
            scn.solver.dense_samples,
            method == Method::Convex,
            opts.threads.max(1),
        );
        last_controls = Some(controls);
        summary.dense_s += t_dense.elapsed().as_secs_f64();
        summary.dense_min_separation_m = rep.min_separation_m;
        summary.dense_max_bound_violation = rep.max_bound_violation;
        summary.dense_max_control_excess = rep.max_control_excess;
        let clean = rep.points.is_empty()
            && rep.max_bound_violation <= BOUND_TOL
            && rep.min_separation_m >= sep_plan
            && rep.max_control_excess <= BOUND_TOL;
        report = Some(rep);
        confirm = summary.status == Status::Converged && clean && provisional;
        // solver.max_iterations bounds the subproblems over all rounds: a round that would start
        // with none left ends the solve without a plan.
        let spent = summary.iterations >= settings.max_iterations;
        if confirm && !spent {
            continue;
        }
        if summary.status != Status::Converged || (clean && !confirm) {
            break;
        }
        if spent {
            summary.status = Status::IterationLimit;
            break;
        }
        if refinements >= scn.solver.max_refinements {
            summary.status = Status::UnsafeBetweenNodes;
            break;
        }
        let mut pts = report.as_ref().map(|r| r.points.clone()).unwrap_or_default();
        if method == Method::Convex {
            // Thrust and attitude at the midpoints of the intervals between LG points near where
            // this round left an airframe's controls out of bounds, where a bang-bang control's
            // interpolant overshoots most: without them the overshoot of a thrust that rides zero
            // slides from point to point (a vertical climb, `tests/convex.rs`). Every round adds
            // those it lacks: a later round's points can lie where the first round's did not.
            let mid = midpoint_controls(&tr, &pts);
            pts.extend(mid);
        }
        let mut touched: Vec<usize> = pts.iter().flat_map(convex::point_airframes).flatten().collect();
        touched.sort_unstable();
        touched.dedup();
        round = Some(touched);
        let added = tr.add_points(pts);
        if added == 0 {
            summary.status = Status::UnsafeBetweenNodes;
            break;
        }
        refinements += 1;
        summary.refinement_points += added;
    }
    summary.refinements = refinements;
    // Of the iterate the loop ended at (every exit leaves `tr` as that round solved it).
    summary.max_node_violation = match method {
        Method::Nlp => {
            tr.select_working_set(&x);
            tr.max_node_violation(&x, sep_plan)
        }
        Method::Convex => convex::max_node_violation(&tr, &x, sep_plan),
    };
    if let Some(rep) = &report {
        summary.dense_max_control_excess = rep.max_control_excess;
        summary.dense_max_control_excess_ends = rep.max_control_excess_ends;
        // What is left between the nodes, by how much: the conflicts of a plan that is not safe.
        let mut left = Vec::new();
        if rep.min_separation_m < sep_plan {
            left.push(format!(
                "dense-grid separation {:.4} m below {sep_plan} m",
                rep.min_separation_m
            ));
        }
        if rep.max_bound_violation > BOUND_TOL {
            left.push(format!(
                "dense-grid state bound exceeded by {:.3e}: {}",
                rep.max_bound_violation, rep.worst_bound
            ));
        }
        if rep.max_control_excess > BOUND_TOL {
            left.push(format!(
                "dense-grid control bound exceeded by {:.3e}{}: {}",
                rep.max_control_excess,
                if method == Method::Nlp {
                    " (the nlp method does not refine its controls; the convex method does)"
                } else {
                    ""
                },
                rep.worst_control
            ));
        }
        if summary.status == Status::UnsafeBetweenNodes {
            summary.conflicts.extend(left);
        } else {
            summary.notes.extend(left);
        }
        if rep.max_control_excess_ends > BOUND_TOL {
            summary.notes.push(format!(
                "controls extrapolated before the first or after the last LG point (not constrained): worst excess \
                 {:.3e}, {}",
                rep.max_control_excess_ends, rep.worst_control_ends
            ));
        }
    }
    summary.nlp_s = t_nlp.elapsed().as_secs_f64();
    summary.total_s = t_start.elapsed().as_secs_f64();
    let plan = if summary.status == Status::Converged {
        Some(Plan {
            tf_s: tr.tf(&x),
            trajectories: trajs,
        })
    } else {
        None
    };
    Ok(Solution { plan, summary })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_airframes() -> Transcription {
        Transcription::new(
            LegendreGauss::new(20).unwrap(),
            vec![[0.0, 0.0, 0.0], [0.0, 20.0, 0.0]],
            vec![[100.0, 0.0, -10.0], [100.0, 20.0, -10.0]],
            crate::convex::tests::limits(),
            5.0,
            0.0,
        )
    }

    fn attitude(i: usize, tau: f64, tr: &Transcription) -> PointConstraint {
        PointConstraint::Attitude {
            i,
            tau,
            basis: tr.lg.control_basis(tau),
            yaw: None,
            margin: 0.0,
        }
    }

    /// The midpoint points lie on the airframes with control points, at every interval midpoint
    /// within reach of one of that airframe's points and at no other, a thrust and an attitude
    /// point each; those the transcription already has are not asked for again.
    #[test]
    fn midpoints_cover_the_reach_of_the_control_points_once() {
        let mut tr = two_airframes();
        let state = PointConstraint::State {
            i: 0,
            comp: 3,
            tau: 0.9,
            basis: tr.lg.state_basis(0.9),
            upper: true,
            limit: 10.0,
        };
        let found = vec![attitude(1, -0.5, &tr), state.clone(), attitude(1, 0.3, &tr)];
        let mids: Vec<f64> = tr.lg.tau.windows(2).map(|w| 0.5 * (w[0] + w[1])).collect();
        let expected: Vec<f64> = mids
            .iter()
            .copied()
            .filter(|m| (m + 0.5).abs() <= MIDPOINT_REACH_TAU || (m - 0.3).abs() <= MIDPOINT_REACH_TAU)
            .collect();
        assert!(expected.len() >= 4 && expected.len() < mids.len());
        let pts = midpoint_controls(&tr, &found);
        assert_eq!(pts.len(), 2 * expected.len());
        for (pair, m) in pts.chunks(2).zip(&expected) {
            assert!(matches!(pair[0], PointConstraint::Control { i: 1, comp: 3, tau, .. } if tau == *m));
            assert!(matches!(pair[1], PointConstraint::Attitude { i: 1, tau, yaw: None, .. } if tau == *m));
        }
        // The next round: the same points are not added twice, a new one adds only its own reach.
        tr.add_points(pts);
        assert!(midpoint_controls(&tr, &found).is_empty());
        let later = midpoint_controls(&tr, &[attitude(1, 0.6, &tr)]);
        let far: Vec<f64> = mids
            .iter()
            .copied()
            .filter(|m| (m - 0.6).abs() <= MIDPOINT_REACH_TAU && !expected.contains(m))
            .collect();
        assert!(!far.is_empty());
        assert_eq!(later.len(), 2 * far.len());
        // A state point alone asks for no midpoints.
        assert!(midpoint_controls(&tr, &[state]).is_empty());
    }
}
