//! Properties of the convex method as a whole: exact at the nodes, monotone, provisional ends.

use super::*;
use crate::iteration_log::IterationRecord;
use crate::lg::LegendreGauss;
use crate::model::G;
use crate::nlp::Nlp;
use crate::status::Status;
use crate::transcription::Limits;
use crate::transcription::{PointConstraint, Transcription};

/// The limits of the unit tests' small problems: the paper's, in a 300 m box.
pub(crate) fn limits() -> Limits {
    Limits {
        xy: 300.0,
        alt_max: 300.0,
        speed: 10.0,
        tilt: 25f64.to_radians(),
        yaw: 25f64.to_radians(),
        thrust_min: -2.0 * G,
        thrust_max: 0.0,
        tf_min: 1e-2,
        tf_max: 1000.0,
    }
}

/// Refinement points of every kind on airframe `i` of `tr`: a speed and an altitude bound, a
/// thrust bound, an attitude point without and one with its yaw.
pub(crate) fn points_of_every_kind(tr: &Transcription, i: usize) -> Vec<PointConstraint> {
    let tau = 0.5 * (tr.lg.tau[3] + tr.lg.tau[4]);
    vec![
        PointConstraint::State {
            i,
            comp: 3,
            tau,
            basis: tr.lg.state_basis(tau),
            upper: true,
            limit: 8.0,
        },
        PointConstraint::State {
            i,
            comp: 2,
            tau,
            basis: tr.lg.state_basis(tau),
            upper: true,
            limit: -1.0,
        },
        PointConstraint::Control {
            i,
            comp: 3,
            tau,
            basis: tr.lg.control_basis(tau),
            upper: false,
            limit: -15.0,
        },
        PointConstraint::Attitude {
            i,
            tau,
            basis: tr.lg.control_basis(tau),
            yaw: None,
            margin: 0.01,
        },
        PointConstraint::Attitude {
            i,
            tau: 0.0,
            basis: tr.lg.control_basis(0.0),
            yaw: Some(0.2),
            margin: 0.0,
        },
    ]
}

/// Three airframes crossing at one point at equal altitude.
pub(crate) fn crossing() -> Transcription {
    let lim = limits();
    Transcription::new(
        // Odd K: a node at τ = 0, where the straight-line guesses of all three meet.
        LegendreGauss::new(11).unwrap(),
        vec![[-40.0, 0.0, -10.0], [40.0, 0.0, -10.0], [0.0, -40.0, -10.0]],
        vec![[40.0, 0.0, -10.0], [-40.0, 0.0, -10.0], [0.0, 40.0, -10.0]],
        lim,
        5.0,
        0.0,
    )
}

/// The cone program's solution, mapped back to `(Θ, T̂)`, satisfies the Euler-angle NLP's own
/// collocation, end-point and start equations (eq. 15-17, E17 and E22 of [`crate::transcription::Start::Flown`]),
/// evaluated by the independent code of [`Transcription`]: the reformulation is exact at the nodes.
#[test]
fn solution_satisfies_the_euler_angle_collocation() {
    let mut tr = crossing();
    let x0 = crate::guess::straight(&tr, 10.0, 8.0);
    let res = solve(&tr, &x0, &ConvexSettings::default(), None);
    assert_eq!(res.status, Status::Converged);
    tr.select_working_set(&res.x);
    let mut ceq = vec![0.0; tr.m_eq()];
    let mut cin = vec![0.0; tr.m_in()];
    tr.constraints(&res.x, &mut ceq, &mut cin);
    // Every row, the flown start's E17 on the thrust vector and E22 included, but the yaw's
    // (the plan's yaws are chosen after the solve, `crate::yaw`, and checked there).
    let (per, psi_row) = (tr.eq_rows_per_airframe(), 6 * tr.lg.k + 8);
    for (r, c) in ceq.iter().enumerate() {
        if r % per != psi_row {
            assert!(c.abs() < 1e-6, "row {r}: {}", tr.describe_eq(r));
        }
    }
    // Node separation and the bounds hold too.
    let (worst, ..) = tr.worst_node_separation(&res.x);
    assert!(worst <= 1e-6, "separation short by {worst}");
    assert!(max_node_violation(&tr, &res.x, 5.0) < 1e-6);
}

/// Every accepted iterate is feasible, so t_f never increases (the convex-concave argument of
/// the module doc), logged iteration by iteration; without repairs, the one exception.
#[test]
fn t_f_never_rises_once_the_iterates_are_feasible() {
    let tr = crossing();
    let x0 = crate::guess::straight(&tr, 10.0, 8.0);
    let mut sig = Vec::new();
    let mut log = |r: &IterationRecord| {
        if r.ls == 0 && r.inf_pr <= 1e-6 {
            sig.push(r.objective)
        }
    };
    let st = ConvexSettings {
        repair_max_fraction: 0.0,
        ..ConvexSettings::default()
    };
    let res = solve(&tr, &x0, &st, Some(&mut log));
    assert_eq!(res.status, Status::Converged);
    assert!(sig.len() >= 2, "{} feasible iterates", sig.len());
    for w in sig.windows(2) {
        assert!(w[1] <= w[0] * (1.0 + 1e-7), "σ rose from {} to {}", w[0], w[1]);
    }
}

/// A provisional end stops at the first feasible step, before the step that would confirm σ:
/// fewer subproblems, a feasible iterate, and a strict run from it ends where the strict run
/// from the guess ends (t_f within 1e-6 relative).
#[test]
fn a_provisional_end_stops_at_the_first_feasible_step() {
    let tr = crossing();
    let x0 = crate::guess::straight(&tr, 10.0, 8.0);
    let strict = solve(&tr, &x0, &ConvexSettings::default(), None);
    assert_eq!(strict.status, Status::Converged);
    assert!(
        !strict.provisional && strict.iterations >= 2,
        "{} subproblems",
        strict.iterations
    );
    let quick = ConvexSettings {
        provisional: true,
        ..ConvexSettings::default()
    };
    let prov = solve(&tr, &x0, &quick, None);
    assert_eq!(prov.status, Status::Converged);
    assert!(prov.provisional);
    assert!(
        prov.iterations < strict.iterations,
        "{} against {}",
        prov.iterations,
        strict.iterations
    );
    let v = max_node_violation(&tr, &prov.x, tr.sep);
    assert!(v < 1e-6, "provisional iterate: node violation {v}");
    let confirmed = solve(&tr, &prov.x, &ConvexSettings::default(), None);
    assert_eq!(confirmed.status, Status::Converged);
    assert!(!confirmed.provisional);
    let (tc, ts) = (tr.tf(&confirmed.x), tr.tf(&strict.x));
    assert!((tc - ts).abs() < 1e-6 * ts, "confirmed t_f {tc} against {ts}");
}

/// Three airframes on parallel paths 60 m apart, of different lengths: no separation row couples
/// them, so the separable rounds ([`ConvexSettings::separable`]) solve them apart, each with a
/// time scale of its own, and merge at the largest. That is exact here: t_f of the coupled
/// iteration to 1e-6 relative, whether the one-airframe subproblems go to [`crate::ipm`] or
/// to clarabel (within 1e-6 of each other too), and the merged plan meets every node constraint.
/// The parts solved on two threads give the same iterate, to the bit.
#[test]
fn separable_rounds_match_the_coupled_iteration_where_nothing_couples() {
    let tr = Transcription::new(
        LegendreGauss::new(12).unwrap(),
        vec![[0.0, 0.0, -10.0], [0.0, 60.0, -10.0], [0.0, 120.0, -10.0]],
        vec![[120.0, 20.0, -10.0], [60.0, 60.0, -20.0], [90.0, 150.0, -5.0]],
        limits(),
        5.0,
        0.0,
    );
    let x0 = crate::guess::straight(&tr, 10.0, 8.0);
    let coupled = solve(&tr, &x0, &ConvexSettings::default(), None);
    assert_eq!(coupled.status, Status::Converged);
    let tf = tr.tf(&coupled.x);
    let mut first: Option<Vec<f64>> = None;
    for (ipm_max_airframes, part_threads) in [(1, 1), (1, 2), (0, 1)] {
        let case = format!("ipm_max_airframes {ipm_max_airframes}, part_threads {part_threads}");
        let st = ConvexSettings {
            separable: true,
            ipm_max_airframes,
            ipm_max_schur: 0,
            ipm_arrow: ipm_max_airframes > 0,
            part_threads,
            ..ConvexSettings::default()
        };
        let apart = solve(&tr, &x0, &st, None);
        assert_eq!(apart.status, Status::Converged, "{case}");
        assert_eq!(apart.iterations, 3, "{case}: one subproblem per airframe");
        let ta = tr.tf(&apart.x);
        assert!((ta - tf).abs() < 1e-6 * tf, "{case}: t_f {ta} against the coupled {tf}");
        let v = max_node_violation(&tr, &apart.x, tr.sep);
        assert!(v < 1e-6, "{case}: node violation {v}");
        match (&first, part_threads) {
            (None, _) => first = Some(apart.x.clone()),
            (Some(x), 2) => assert!(x == &apart.x, "{case}: not the one-thread iterate"),
            _ => {}
        }
    }
}
