//! The SQP on the convex reformulation (`planner::convex`, the default method): a known optimum,
//! paper10 against the independent GPM reference, the restriction it makes, and its errors.

mod common;

use ipc_types::Reference;
use planner::{solve, Guess, Method, Options, Scenario, Status};
use std::path::Path;

fn scenario(name: &str) -> Scenario {
    Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios").join(name)).unwrap()
}

fn convex() -> Options {
    Options {
        method: Some(Method::Convex),
        ..Options::default()
    }
}

/// A plan's end position within 5 cm of the goal on every axis.
fn assert_at_goal(p_ned: [f64; 3], goal: [f64; 3]) {
    for c in 0..3 {
        assert!((p_ned[c] - goal[c]).abs() < 0.05, "end {p_ned:?} vs {goal:?}");
    }
}

/// The convex method planning inside the flight margin `fm` (`planner solve --flight`).
fn flight(fm: planner::FlightMargin) -> Options {
    Options {
        flight_margin: Some(fm),
        ..convex()
    }
}

/// A vertical climb of h at speed limit v: thrust in [0, 2g] gives ±g, so rest to rest takes
/// h / v + v / g (tilt is of no use). The analytic optimum checks the whole chain: collocation,
/// quadrature end point, cones, the scaling of the subproblem and the recovery of t_f from σ.
#[test]
fn vertical_climb_reaches_the_analytic_minimum_time() {
    let (h, v) = (60.0, 5.0);
    let text = format!(
        "separation_m = 5.0\nk = 30\n[bounds]\nxy_m = 300.0\nalt_max_m = 300.0\nspeed_m_s = {v}\nangle_deg = 25.0\n\
         thrust_min_m_s2 = -19.62\nthrust_max_m_s2 = 0.0\n[solver]\nguess = \"straight\"\n\
         [[airframes]]\nstart = [0.0, 0.0, 0.0]\ngoal = [0.0, 0.0, {}]\n",
        -h
    );
    let scn = Scenario::parse(&text, Path::new("climb.toml")).unwrap();
    let sol = solve(&scn, &convex()).unwrap();
    let s = &sol.summary;
    assert_eq!(s.status, Status::Converged, "{}", s.text());
    let exact = h / v + v / 9.81;
    // Nodes only: the GPM optimum of a bang-bang problem is within a fraction of a percent.
    assert!(
        (s.tf_nodes_s - exact).abs() < 0.005 * exact,
        "t_f {} vs {exact}",
        s.tf_nodes_s
    );
    // Refinement between the nodes can only lengthen it.
    assert!(s.tf_s >= s.tf_nodes_s - 1e-9 && s.tf_s < 1.01 * exact, "{}", s.text());
    assert!(s.dense_max_bound_violation <= 1e-3, "{}", s.text());
}

/// paper10 at K = 20 with the paper's attitude set (E23: ψ free, the set described by convex
/// pieces per node, `planner::attitude`). At the nodes its t_f lies within 0.8 % above the
/// independent IPOPT value of the Euler-angle NLP (26.06 s), which reads E17 on the Euler angles
/// where the convex method reads it on the thrust vector, and has no position collocation at the
/// start (E22; 26.196 s at the nodes with both, as the NLP finds on the same start:
/// `tests/solve.rs`); the delivered plan meets the bounds on
/// its controls between the nodes too (E20), which costs more (within 1.5 %). Checked on the plan
/// alone by an independent interpolation and E6's attitude formula: node controls within eq. 5
/// and E16, with yaws used; the controls recovered from the interpolated acceleration and yaw
/// within them between the first and the last LG point; E17 at t0 (level thrust, zero yaw).
#[test]
fn paper10_k20_convex_is_safe_and_close_to_the_reference() {
    let scn = scenario("paper10.toml");
    let a = 25f64.to_radians();
    for guess in [Guess::Rrt, Guess::Straight] {
        let sol = solve(
            &scn,
            &Options {
                guess: Some(guess),
                ..convex()
            },
        )
        .unwrap();
        let s = &sol.summary;
        assert_eq!(s.status, Status::Converged, "{guess:?}: {}", s.text());
        assert!(
            s.tf_nodes_s >= 26.06 * (1.0 - 5e-4) && s.tf_nodes_s <= 26.06 * 1.008,
            "{guess:?}: {}",
            s.text()
        );
        assert!(
            s.tf_s >= s.tf_nodes_s && s.tf_s <= 26.06 * 1.015,
            "{guess:?}: {}",
            s.text()
        );
        assert!(s.dense_min_separation_m >= 5.0, "{}", s.text());
        assert!(s.dense_max_bound_violation <= 1e-3, "{}", s.text());
        assert!(s.dense_max_control_excess <= 1e-3, "{}", s.text());
        assert!(s.max_node_violation <= 1e-5, "{}", s.text());
        // The last refinement rounds concern few airframes and solve only those (convex::rounds), so
        // the checks here and below cover plans merged from partial rounds.
        assert!(s.partial_rounds >= 1, "{guess:?}: {}", s.text());
        let plan = sol.plan.unwrap();
        let c = common::check_controls(&plan, a, a, -19.62, 4000);
        assert!(c.node_excess <= 1e-9, "{guess:?}: {c:?}");
        assert!(c.dense_excess <= 1e-3, "{guess:?}: {c:?}");
        assert!(c.max_node_yaw > 0.1, "{guess:?}: the yaw is not used: {c:?}");
        assert!(c.yaw_t0 <= 1e-6 && c.a_h_t0 <= 1e-6, "{guess:?}: E17: {c:?}");
        for (tr, a) in plan.trajectories.iter().zip(&scn.airframes) {
            assert_at_goal(tr.sample(plan.tf_s).p_ned, a.goal);
        }
    }
}

/// Provisional rounds (`quick`) against strict ones on the same problem: fewer subproblems, `t_f`
/// within `rel` relative.
fn assert_quicker_and_close(quick: &planner::Summary, strict: &planner::Summary, rel: f64) {
    assert!(quick.nodes_provisional && !strict.nodes_provisional);
    assert!(
        quick.iterations < strict.iterations,
        "{} against {} subproblems",
        quick.iterations,
        strict.iterations
    );
    assert!(
        (quick.tf_s - strict.tf_s).abs() < rel * strict.tf_s,
        "t_f {} against {}",
        quick.tf_s,
        strict.tf_s
    );
}

/// Rounds of the paper's problem end at their first feasible step (`ConvexSettings::provisional`),
/// with a strict round where the dense check adds nothing: fewer subproblems than strict rounds, a
/// plan as safe and within 3e-4 relative in t_f (the refinement of the controls between the nodes
/// takes a path of its own either way), and a first-round t_f that bounds the strict nodes-only
/// optimum from above. Generated 6 airframes, seed 3.
#[test]
fn provisional_rounds_match_strict_rounds_in_fewer_subproblems() {
    let scn = Scenario::generated(6, 3, 20);
    let quick = solve(&scn, &convex()).unwrap().summary;
    let strict = solve(
        &scn,
        &Options {
            strict_rounds: true,
            ..convex()
        },
    )
    .unwrap()
    .summary;
    for s in [&quick, &strict] {
        assert_eq!(s.status, Status::Converged, "{}", s.text());
        assert!(s.dense_min_separation_m >= 5.0, "{}", s.text());
        assert!(s.dense_max_control_excess <= 1e-3, "{}", s.text());
    }
    // 2.1e-4 since the midpoint controls join at the first refinement, not the first round.
    assert_quicker_and_close(&quick, &strict, 3e-4);
    assert!(
        quick.tf_nodes_s >= strict.tf_nodes_s * (1.0 - 1e-9),
        "first round {} below the optimum {}",
        quick.tf_nodes_s,
        strict.tf_nodes_s
    );
}

/// A flight plan keeps the flight margin's separation on the dense grid and its bounds, and every
/// airframe arrives at its goal, level (zero reference acceleration at t_f).
fn assert_flight_plan_safe(scn: &Scenario, fm: planner::FlightMargin, sol: planner::Solution) {
    let s = &sol.summary;
    assert_eq!(s.status, Status::Converged, "{}", s.text());
    assert!(
        s.dense_min_separation_m >= scn.separation_m + fm.separation_extra_m,
        "{}",
        s.text()
    );
    assert!(s.dense_max_bound_violation <= 1e-3, "{}", s.text());
    assert!(s.max_node_violation <= 1e-5, "{}", s.text());
    let plan = sol.plan.unwrap();
    for (tr, a) in plan.trajectories.iter().zip(&scn.airframes) {
        let e = tr.sample(plan.tf_s);
        assert!(e.a_ned.iter().all(|v| v.abs() < 1e-6), "a(t_f) = {:?}", e.a_ned);
        assert_at_goal(e.p_ned, a.goal);
    }
}

/// The flight plan `tools/run.sh` flies (paper10, `--flight`).
#[test]
fn paper10_flight_plan_is_safe_and_arrives_level() {
    let scn = scenario("paper10.toml");
    let fm = scn.flight_margin.unwrap_or_default();
    let sol = solve(&scn, &flight(fm)).unwrap();
    assert_flight_plan_safe(&scn, fm, sol);
}

/// A flight plan's late refinement rounds are partial too (scp_round: the held airframes keep
/// their rate term, t_f does not fall), and the merged plan is as safe as a whole one. Generated
/// 3 airframes, seed 2: two of its six refinement rounds are partial.
#[test]
fn flight_plan_merges_partial_rounds_safely() {
    let scn = Scenario::generated(3, 2, 20);
    let fm = planner::FlightMargin::default();
    let sol = solve(&scn, &flight(fm)).unwrap();
    assert!(sol.summary.partial_rounds >= 1, "{}", sol.summary.text());
    assert_flight_plan_safe(&scn, fm, sol);
}

/// A flight plan's first rounds end at their first feasible step, later ones are strict
/// (`PROVISIONAL_FLIGHT_ROUNDS`). Generated 6 airframes, seed 3 is a case whose iterates slide
/// with provisional rounds throughout, so that every round shows the dense check a new excess: it
/// then ends `unsafe_between_nodes` after 30 refinement rounds (35 subproblems; an altitude excess
/// of 1.2 cm remains at the last). With the cap it must converge to a safe flight plan, and end in
/// fewer subproblems than strict rounds (46 against 73 when this was written). (The case was
/// generated 12 airframes seed 2 until steps that crowd few airframes were repaired over them,
/// after which that one settled either way.)
#[test]
fn provisional_flight_rounds_settle_a_sliding_contact() {
    let scn = Scenario::generated(6, 3, 20);
    let fm = planner::FlightMargin::default();
    let opts = Options {
        guess: Some(Guess::Rrt),
        ..flight(fm)
    };
    let quick = solve(&scn, &opts).unwrap();
    let strict = solve(
        &scn,
        &Options {
            strict_rounds: true,
            ..opts.clone()
        },
    )
    .unwrap()
    .summary;
    assert_quicker_and_close(&quick.summary, &strict, 1e-3);
    assert_flight_plan_safe(&scn, fm, quick);
}

/// A control-rate weight (the flight margin) smooths the thrust vector between nodes at a small
/// cost in t_f.
#[test]
fn control_rate_weight_smooths_the_plan() {
    let scn = scenario("cross4.toml");
    let roughness = |w: f64| {
        let mut fm = scn.flight_margin.unwrap_or_default();
        fm.control_rate_weight = w;
        let sol = solve(&scn, &flight(fm)).unwrap();
        assert_eq!(
            sol.summary.status,
            Status::Converged,
            "weight {w}: {}",
            sol.summary.text()
        );
        let plan = sol.plan.unwrap();
        let r: f64 = plan
            .trajectories
            .iter()
            .map(|t| {
                let a = &t.data().a_ned_m_s2;
                a.windows(2)
                    .map(|p| (0..3).map(|c| (p[1][c] - p[0][c]).powi(2)).sum::<f64>())
                    .sum::<f64>()
            })
            .sum();
        (r, sol.summary.tf_s)
    };
    let (r0, t0) = roughness(0.0);
    let (r1, t1) = roughness(1e-2);
    assert!(r1 < 0.5 * r0, "roughness {r1} with the weight vs {r0} without");
    assert!(t1 >= t0 - 1e-6 && t1 < 1.1 * t0, "t_f {t1} vs {t0}");
}

#[test]
fn unknown_method_names_the_field_and_value() {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/cross4.toml"))
        .unwrap()
        .replace("guess = \"straight\"", "guess = \"straight\"\nmethod = \"ipopt\"");
    let e = Scenario::parse(&text, Path::new("bad.toml")).unwrap_err().to_string();
    assert!(
        e.contains("solver.method") && e.contains("ipopt") && e.contains("bad.toml"),
        "{e}"
    );
}

/// A flight plan keeps separation_m + separation_extra_m on the dense grid and arrives level; the
/// extra separation must fit between the starts.
#[test]
fn flight_margin_keeps_the_extra_separation() {
    let scn = scenario("cross4.toml");
    let sol = solve(&scn, &flight(planner::FlightMargin::default())).unwrap();
    let s = &sol.summary;
    assert_eq!(s.status, Status::Converged, "{}", s.text());
    let extra = planner::FlightMargin::default().separation_extra_m;
    assert!(extra > 0.0);
    assert!(s.dense_min_separation_m >= scn.separation_m + extra, "{}", s.text());
    // A flight plan arrives level: the reference acceleration ends at zero with the velocity.
    let plan = sol.plan.unwrap();
    for tr in &plan.trajectories {
        let e = tr.sample(plan.tf_s);
        assert!(e.a_ned.iter().all(|a| a.abs() < 1e-6), "a(t_f) = {:?}", e.a_ned);
    }

    let text = "separation_m = 5.0\nk = 10\n[bounds]\nxy_m = 300.0\nalt_max_m = 300.0\nspeed_m_s = 10.0\nangle_deg = 25.0\n\
                thrust_min_m_s2 = -19.62\nthrust_max_m_s2 = 0.0\n[flight_margin]\nseparation_extra_m = 1.0\n\
                [[airframes]]\nstart = [0.0, 0.0, 0.0]\ngoal = [50.0, 0.0, 0.0]\n[[airframes]]\nstart = [0.0, 5.5, 0.0]\ngoal = [50.0, 20.0, 0.0]\n";
    let e = Scenario::parse(text, Path::new("close.toml")).unwrap_err().to_string();
    assert!(
        e.contains("close.toml") && e.contains("flight_margin.separation_extra_m") && e.contains("5.500 m apart"),
        "{e}"
    );
}

/// Two airframes that keep contact make the iteration converge only linearly (each step slides
/// the pair a little along its linearised row, σ falls by a few 1e-7). The generated 3-airframe
/// scenario of seed 1 is such a case: the default `tol_obj` ends each strict round once the steps
/// stop paying (33 subproblems; 72 with a tolerance of 1e-7), and the plan is still safe. The test
/// runs strict rounds: rounds that end at their first feasible step (the default) take 15
/// subproblems at either tolerance, so they would not show a crawl.
#[test]
fn a_sliding_contact_ends_without_crawling() {
    let scn = Scenario::generated(3, 1, 20);
    let sol = solve(
        &scn,
        &Options {
            strict_rounds: true,
            ..convex()
        },
    )
    .unwrap();
    let s = &sol.summary;
    assert_eq!(s.status, Status::Converged, "{}", s.text());
    assert!(s.iterations <= 50, "{} subproblems: {}", s.iterations, s.text());
    assert!(s.dense_min_separation_m >= scn.separation_m, "{}", s.text());
    assert!(s.dense_max_bound_violation <= 1e-3, "{}", s.text());
}

/// A step that brings node pairs from outside the working set below the separation, and concerns
/// few airframes, is repaired by a partial round over those airframes instead of a whole re-solve
/// (`ScpSettings::repair_max_fraction`): generated 20 airframes seed 3 repairs its first round's
/// step, and the plan is as safe, and as fast to 1e-5 relative in t_f, as with whole re-solves.
#[test]
fn a_step_that_crowds_few_airframes_is_repaired_over_them() {
    let scn = Scenario::generated(20, 3, 20);
    let repaired = solve(&scn, &convex()).unwrap();
    let whole = solve(
        &scn,
        &Options {
            no_repair: true,
            ..convex()
        },
    )
    .unwrap();
    assert!(repaired.summary.repairs >= 1, "{}", repaired.summary.text());
    assert_eq!(whole.summary.repairs, 0, "{}", whole.summary.text());
    for sol in [&repaired, &whole] {
        let s = &sol.summary;
        assert_eq!(s.status, Status::Converged, "{}", s.text());
        assert!(s.max_node_violation <= 1e-6, "{}", s.text());
        assert!(s.dense_min_separation_m >= scn.separation_m, "{}", s.text());
        assert!(s.dense_max_bound_violation <= 1e-3, "{}", s.text());
        let plan = sol.plan.as_ref().expect("a converged solve has a plan");
        for (t, a) in plan.trajectories.iter().zip(&scn.airframes) {
            assert_at_goal(t.sample(plan.tf_s).p_ned, a.goal);
        }
    }
    let (r, w) = (&repaired.summary, &whole.summary);
    assert!(
        (r.tf_s - w.tf_s).abs() < 1e-5 * w.tf_s,
        "t_f {} against {}",
        r.tf_s,
        w.tf_s
    );
}

/// `solver.max_iterations` bounds the subproblems over all rounds, repairs included: a repair
/// spends the iterations the step left, no more, a repair that runs out gives way to the whole
/// re-solve (not to a nested solve), and a round that would start with none left ends the solve.
/// Generated 20 airframes seed 3, with strict or provisional rounds: the unlimited solve takes `n`
/// subproblems over several rounds and repairs a step (checked, so that the budgets below run out
/// inside the first round's repair, in later rounds and in the last one); with a budget of 1, 2,
/// `n / 2` and `n − 1` it spends exactly the budget and ends `iteration_limit` with no plan. (Before
/// this was checked, a budget of 2 gave 3 subproblems with strict rounds, and 7 and a plan with
/// provisional ones: every round had at least one.)
#[test]
fn the_iteration_budget_holds_over_rounds_and_repairs() {
    for strict_rounds in [true, false] {
        let opts = Options {
            strict_rounds,
            ..convex()
        };
        let free = solve(&Scenario::generated(20, 3, 20), &opts).unwrap();
        let f = &free.summary;
        assert_eq!(f.status, Status::Converged, "{}", f.text());
        let n = f.iterations;
        assert!(
            n >= 5 && f.refinements >= 2 && f.repairs >= 1,
            "strict rounds {strict_rounds}: the unlimited solve must span rounds and a repair: {}",
            f.text()
        );
        for budget in [1, 2, n / 2, n - 1] {
            let mut scn = Scenario::generated(20, 3, 20);
            scn.solver.max_iterations = budget;
            let sol = solve(&scn, &opts).unwrap();
            let s = &sol.summary;
            let case = format!("budget {budget} of {n}, strict rounds {strict_rounds}");
            assert_eq!(s.iterations, budget, "{case}: {}", s.text());
            assert_eq!(s.status, Status::IterationLimit, "{case}: {}", s.text());
            assert!(sol.plan.is_none(), "{case}");
        }
    }
}

/// On two threads (`--threads 2`: the separable rounds' parts, the plan's controls and the dense
/// check by airframe and pair) the plan and every figure of the check are those of one thread:
/// the parts and checks are independent and gathered in airframe order. Generated 6 airframes,
/// seed 3 (coupled airframes, several refinement rounds), and its flight plan.
#[test]
fn two_threads_give_the_plan_of_one() {
    let scn = Scenario::generated(6, 3, 20);
    for flight in [false, true] {
        let opts = |threads: usize| Options {
            threads,
            flight_margin: flight.then(|| scn.flight_margin.unwrap_or_default()),
            ..convex()
        };
        let one = solve(&scn, &opts(1)).unwrap();
        let two = solve(&scn, &opts(2)).unwrap();
        let (a, b) = (&one.summary, &two.summary);
        assert_eq!(a.status, Status::Converged, "{}", a.text());
        assert_eq!(one.plan, two.plan, "flight {flight}");
        assert_eq!(
            (a.iterations, a.refinement_points, a.dense_min_separation_m),
            (b.iterations, b.refinement_points, b.dense_min_separation_m)
        );
        assert_eq!(
            (a.dense_max_bound_violation, a.dense_max_control_excess, &a.conflicts),
            (b.dense_max_bound_violation, b.dense_max_control_excess, &b.conflicts)
        );
    }
}
