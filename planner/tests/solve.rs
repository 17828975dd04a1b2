//! End-to-end solves: paper10 (E20 dense-grid safety, t_f against the independent GPM solver), a
//! small crossing scenario, infeasible scenarios (explicit status, nothing written) and the CLI.

mod common;

use ipc_types::{Plan, Reference};
use planner::{solve, Guess, Method, Options, Scenario, Start, Status};
use std::path::{Path, PathBuf};
use std::process::Command;

fn scenario(name: &str) -> Scenario {
    Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios").join(name)).unwrap()
}

fn scenario_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios").join(name)
}

/// The `planner` binary run with `args`, to its end.
fn planner(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_planner")).args(args).output().unwrap()
}

/// `planner solve --scenario SCENARIO --out PLAN --json` with the plan file in a fresh temporary
/// folder named after `tag`: the run's output and where its plan goes.
fn solve_json(scenario: &str, tag: &str) -> (std::process::Output, PathBuf) {
    let d = std::env::temp_dir().join(format!("planner-test-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let plan = d.join("plan.json");
    let out = planner(&[
        "solve",
        "--scenario",
        scenario_path(scenario).to_str().unwrap(),
        "--out",
        plan.to_str().unwrap(),
        "--json",
    ]);
    (out, plan)
}

/// The acceleration of the controls `[φ, θ, ψ, T]` by eq. 4, `V̇ = g e3 + T R(φ, θ, ψ) e3` (NED,
/// Z-Y-X Euler angles; `common`'s `attitude` is its inverse).
fn acceleration(u: [f64; 4]) -> [f64; 3] {
    let [phi, theta, psi, t] = u;
    let (sf, cf) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = psi.sin_cos();
    [
        t * (cp * st * cf + sp * sf),
        t * (sp * st * cf - cp * sf),
        9.81 + t * ct * cf,
    ]
}

/// What [`check_plan`] finds.
#[derive(Debug, Clone, Copy)]
struct PlanCheck {
    /// Smallest distance between two airframes on the grid (m).
    min_sep: f64,
    /// Largest excess over the state bounds on the grid (m or m/s).
    bound_excess: f64,
    /// Largest `|V̇ − a(u)|` at the control times (m/s²): the derivative of the plan's velocity
    /// interpolant against the acceleration its controls give by eq. 4.
    dynamics: f64,
    /// Largest distance of a trajectory's ends from its start and goal (m).
    ends: f64,
}

/// Independent check of a plan: separation and the state bounds on a dense grid by `sample`,
/// the ends against the scenario's start and goal, and the plan's motion against its controls
/// (eq. 4 at every control time, [`acceleration`], the velocity interpolant differentiated by the product formula
/// of `common::lagrange`, not the planner's barycentric one), so a plan whose controls do not fly
/// its path (a constant hover, say) fails. The bounds on the controls: `common::check_controls`.
fn check_plan(plan: &Plan, scn: &Scenario) -> PlanCheck {
    let tf = plan.tf_s;
    let n = 2000;
    let b = &scn.bounds;
    let (mut min_sep, mut worst) = (f64::INFINITY, 0.0_f64);
    for s in 0..=n {
        let t = tf * s as f64 / n as f64;
        let samples: Vec<_> = plan.trajectories.iter().map(|tr| tr.sample(t)).collect();
        for r in &samples {
            worst = worst.max(r.p_ned[0].abs() - b.xy_m).max(r.p_ned[1].abs() - b.xy_m);
            worst = worst.max(r.p_ned[2]).max(-r.p_ned[2] - b.alt_max_m);
            for c in 0..3 {
                worst = worst.max(r.v_ned[c].abs() - b.speed_m_s);
            }
        }
        for i in 0..samples.len() {
            for j in i + 1..samples.len() {
                let (a, c) = (samples[i].p_ned, samples[j].p_ned);
                let d = ((a[0] - c[0]).powi(2) + (a[1] - c[1]).powi(2) + (a[2] - c[2]).powi(2)).sqrt();
                min_sep = min_sep.min(d);
            }
        }
    }
    let (mut dynamics, mut ends) = (0.0_f64, 0.0_f64);
    for (tr, a) in plan.trajectories.iter().zip(&scn.airframes) {
        let d = tr.data();
        let v = |t: f64| {
            let w = common::lagrange(&d.state_t_s, t);
            [0, 1, 2].map(|c| w.iter().zip(&d.v_ned_m_s).map(|(w, v)| w * v[c]).sum::<f64>())
        };
        let h = 1e-4 * (d.tf_s - d.t0_s);
        for (t, u) in d.control_t_s.iter().zip(&d.controls) {
            let (vp, vm) = (v(t + h), v(t - h));
            let acc = acceleration(*u);
            for c in 0..3 {
                dynamics = dynamics.max(((vp[c] - vm[c]) / (2.0 * h) - acc[c]).abs());
            }
        }
        let (s, e) = (tr.sample(d.t0_s), tr.sample(plan.tf_s));
        for c in 0..3 {
            ends = ends
                .max((s.p_ned[c] - a.start[c]).abs())
                .max((e.p_ned[c] - a.goal[c]).abs());
        }
    }
    PlanCheck {
        min_sep,
        bound_excess: worst,
        dynamics,
        ends,
    }
}

/// The plan of `plan`'s paths with every control a level hover (`[0, 0, 0, −g]`), or, with
/// `still`, hovering at the starts throughout: what a solver that returned its guess's controls,
/// or nothing at all, would deliver.
fn hovering(plan: &Plan, still: bool) -> Plan {
    let trajectories = plan
        .trajectories
        .iter()
        .map(|tr| {
            let mut d = tr.data().clone();
            for u in &mut d.controls {
                *u = [0.0, 0.0, 0.0, -9.81];
            }
            d.a_ned_m_s2.iter_mut().for_each(|a| *a = [0.0; 3]);
            if still {
                let p0 = d.p_ned_m[0];
                d.p_ned_m.iter_mut().for_each(|p| *p = p0);
                d.v_ned_m_s.iter_mut().for_each(|v| *v = [0.0; 3]);
            }
            ipc_types::Trajectory::new(d).unwrap()
        })
        .collect();
    Plan {
        tf_s: plan.tf_s,
        trajectories,
    }
}

/// The Euler-angle NLP with the paper's start (`Start::Paper`) is the paper's problem as it is, the
/// one the independent IPOPT solver solved: at the nodes its t_f matches IPOPT's 26.06 s at K = 20 (ERRATA reference values), from
/// the straight-line guess (E21: at N = 10 the RRT guess did not help IPOPT either; the RRT guess
/// is measured by the benchmark). Its minimum-time controls are bang-bang, and between the nodes
/// their interpolant leaves the bounds (E20); the NLP does not refine its controls, so it delivers
/// no plan and names the bound, where and by how much.
#[test]
fn paper10_k20_nlp_matches_the_reference_at_the_nodes_and_names_its_control_excess() {
    let mut scn = scenario("paper10.toml");
    scn.solver.max_refinements = 5;
    let sol = solve(
        &scn,
        &Options {
            guess: Some(Guess::Straight),
            method: Some(Method::Nlp),
            start: Start::Paper,
            ..Options::default()
        },
    )
    .unwrap();
    let s = &sol.summary;
    assert!((s.tf_nodes_s - 26.06).abs() <= 0.005 * 26.06, "{}", s.text());
    assert!(s.max_node_violation <= 1e-5, "{}", s.text());
    assert_eq!(s.status, Status::UnsafeBetweenNodes, "{}", s.text());
    assert!(sol.plan.is_none());
    assert!(s.dense_max_control_excess > 1e-3, "{}", s.text());
    let c = s.conflicts.join("; ");
    assert!(
        c.contains("control bound exceeded by") && c.contains("does not refine") && c.contains("airframe"),
        "{c}"
    );
}

/// The two methods on the start that is flown (`Start::Flown`: E22, E17 on the thrust vector)
/// reach the same nodes-only optimum on paper10 at K = 20, by different means: the convex
/// method's strict first round (cones on the thrust vector, attitude pieces, clarabel) and the
/// Euler-angle NLP's first round (SQP with a line search on (Θ, T̂)). Both lie above the paper's
/// 26.06 s, the price of starting what is flown at rest and level.
#[test]
fn paper10_k20_methods_agree_at_the_nodes_on_the_flown_start() {
    let mut scn = scenario("paper10.toml");
    scn.solver.max_refinements = 1;
    let nodes = |method| {
        let o = Options {
            guess: Some(Guess::Straight),
            method: Some(method),
            strict_rounds: true,
            ..Options::default()
        };
        let s = solve(&scn, &o).unwrap().summary;
        assert!(s.max_node_violation <= 1e-5, "{method:?}: {}", s.text());
        s.tf_nodes_s
    };
    let (convex, nlp) = (nodes(Method::Convex), nodes(Method::Nlp));
    assert!((convex - nlp).abs() <= 2e-4 * nlp, "convex {convex} s, nlp {nlp} s");
    assert!(nlp > 26.06 * 1.003 && nlp < 26.06 * 1.01, "nlp {nlp} s");
}

#[test]
fn crossing_scenario_is_separated_between_the_nodes() {
    let scn = scenario("cross4.toml");
    let sol = solve(&scn, &Options::default()).unwrap();
    assert_eq!(sol.summary.status, Status::Converged, "{}", sol.summary.text());
    let plan = sol.plan.unwrap();
    let pc = check_plan(&plan, &scn);
    assert!(pc.min_sep >= 5.0 - 1e-6, "{pc:?}");
    assert!(pc.bound_excess <= 1e-3, "{pc:?}");
    assert!(pc.dynamics <= 1e-4 && pc.ends <= 0.05, "{pc:?}");
    // The check fails a plan whose controls do not fly its path, or that does not fly at all.
    let moving = check_plan(&hovering(&plan, false), &scn);
    assert!(moving.dynamics > 1.0, "hover controls on the plan's path: {moving:?}");
    let still = check_plan(&hovering(&plan, true), &scn);
    assert!(still.ends > 10.0, "hovering at the starts: {still:?}");
    // Controls between the nodes too (E20), and E17 at t0: level thrust, zero yaw.
    let a = scn.bounds.angle_deg.to_radians();
    let c = common::check_controls(&plan, a, a, scn.bounds.thrust_min_m_s2, 2000);
    assert!(c.node_excess <= 1e-9 && c.dense_excess <= 1e-3, "{c:?}");
    assert!(c.yaw_t0 <= 1e-6 && c.a_h_t0 <= 1e-6, "{c:?}");
    // Four airframes through one point cannot all fly straight: the lower bound is 8 + 10/a.
    assert!(sol.summary.tf_s > 8.0);
}

/// The position polynomial the planner checks is the integral of the velocity polynomial the
/// autopilots fly (E22): the position is collocated at the start too, so `Ṗ = V` holds between the
/// nodes, not only at the LG points. Without that row `V − Ṗ = −Ṗ(t0) (−1)^K P_K(τ)` and the two
/// positions part by centimetres mid-flight. Checked twice: by `ipc_types`' integrated reference,
/// and independently by central differences of the position polynomial against the velocity one.
#[test]
fn the_flown_position_is_the_checked_position_polynomial() {
    let scn = scenario("cross4.toml");
    for margin in [None, Some(planner::FlightMargin::default())] {
        let flight = margin.is_some();
        let opts = Options {
            flight_margin: margin,
            ..Options::default()
        };
        let sol = solve(&scn, &opts).unwrap();
        assert_eq!(sol.summary.status, Status::Converged, "{}", sol.summary.text());
        let plan = sol.plan.unwrap();
        for tr in &plan.trajectories {
            let offset = tr.max_reference_offset_m(2000);
            assert!(
                offset < 1e-6,
                "flight {flight}, airframe {}: offset {offset:e} m",
                tr.airframe()
            );
            let (t0, tf) = (tr.t0_s(), tr.tf_s());
            let h = 1e-4;
            let mut worst = 0.0_f64;
            for n in 0..=1000 {
                let t = t0 + h + (tf - t0 - 2.0 * h) * n as f64 / 1000.0;
                let (pa, _) = tr.position_velocity(t - h);
                let (pb, _) = tr.position_velocity(t + h);
                let (_, v) = tr.position_velocity(t);
                for c in 0..3 {
                    worst = worst.max(((pb[c] - pa[c]) / (2.0 * h) - v[c]).abs());
                }
            }
            assert!(
                worst < 1e-5,
                "flight {flight}, airframe {}: |dP/dt - V| {worst:e} m/s",
                tr.airframe()
            );
        }
    }
}

#[test]
fn presolve_infeasible_names_the_conflict_and_writes_nothing() {
    let scn = scenario("infeasible_tf20.toml");
    let sol = solve(&scn, &Options::default()).unwrap();
    assert_eq!(sol.summary.status, Status::Infeasible);
    assert!(sol.plan.is_none());
    let c = sol.summary.conflicts.join("; ");
    assert!(c.contains("airframe") && c.contains("tf_max_s = 20"), "{c}");

    let (out, plan) = solve_json("infeasible_tf20.toml", "infeasible");
    // Solved without a plan: exit 1 (2 is bad input or usage).
    assert_eq!(out.status.code(), Some(1));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["status"], "infeasible");
    assert!(!plan.exists());
    assert!(!plan.with_extension("json.tmp").exists());
}

#[test]
fn both_methods_detect_infeasibility_the_presolve_misses() {
    // Two airframes; t_f capped between the presolve bound and the true optimum.
    let text = "separation_m = 5.0\nk = 10\n[bounds]\nxy_m = 300.0\nalt_max_m = 300.0\nspeed_m_s = 10.0\nangle_deg = 25.0\n\
                thrust_min_m_s2 = -19.62\nthrust_max_m_s2 = 0.0\n[solver]\nguess = \"straight\"\ntf_max_s = 5.95\n\
                [[airframes]]\nstart = [0.0, 0.0, 0.0]\ngoal = [50.0, 0.0, 0.0]\n[[airframes]]\nstart = [0.0, 20.0, 0.0]\ngoal = [50.0, 20.0, 0.0]\n";
    let scn = Scenario::parse(text, Path::new("tight.toml")).unwrap();
    let lim = planner::solve::limits(&scn, None);
    let (lb, ..) = planner::solve::tf_lower_bound(&scn, &lim);
    assert!(lb < 5.95, "presolve bound {lb} must not catch this case");
    let free = Scenario {
        solver: planner::scenario::SolverSettings {
            tf_max_s: 1000.0,
            ..scn.solver
        },
        ..scn.clone()
    };
    for method in [Method::Convex, Method::Nlp] {
        let opts = Options {
            method: Some(method),
            ..Options::default()
        };
        let opt = solve(&free, &opts).unwrap().summary;
        // The NLP's bang-bang controls leave their bounds between the nodes (it does not refine
        // them), but its nodes-only optimum is what the cap must cut.
        let solved = match method {
            Method::Convex => opt.status == Status::Converged,
            Method::Nlp => matches!(opt.status, Status::Converged | Status::UnsafeBetweenNodes),
        };
        assert!(solved, "{method:?}: {}", opt.text());
        assert!(
            opt.tf_nodes_s > 6.0,
            "optimum {} must exceed the cap ({method:?})",
            opt.tf_nodes_s
        );
        let sol = solve(&scn, &opts).unwrap();
        assert_eq!(
            sol.summary.status,
            Status::Infeasible,
            "{method:?}: {}",
            sol.summary.text()
        );
        assert!(sol.plan.is_none());
        assert!(!sol.summary.conflicts.is_empty());
        if method == Method::Convex {
            // Both airframes need ~7.2 s alone: the report names them and the cap.
            let c = sol.summary.conflicts.join("; ");
            assert!(c.contains("airframe 0 alone") && c.contains("tf_max_s = 5.95"), "{c}");
        }
    }
}

#[test]
fn cli_solve_writes_plan_and_json_summary() {
    let (out, plan) = solve_json("cross4.toml", "cli");
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let keys: Vec<&str> = v.as_object().unwrap().keys().map(|k| k.as_str()).collect();
    for k in [
        "status",
        "tf_s",
        "iterations",
        "rrt_s",
        "nlp_s",
        "total_s",
        "max_node_violation",
        "dense_min_separation_m",
        "dense_max_bound_violation",
        "method",
        "start",
        "rounds",
    ] {
        assert!(keys.contains(&k), "missing {k} in {v}");
    }
    assert_eq!(v["status"], "converged");
    assert_eq!(v["start"], "flown");
    assert_eq!(v["rounds"], "separable");
    // The coupled rounds solve the same problem: converged and safe too, to the same t_f within
    // what the airframes that do not set it may move (the plans differ there), and what the
    // refinement rounds' different paths end at (9.3520 s separable against 9.2717 s coupled,
    // 0.9 %, since the yaws are chosen nearest the previous round's; 9.3425 / 9.3100 s before).
    let out = planner(&[
        "solve",
        "--scenario",
        scenario_path("cross4.toml").to_str().unwrap(),
        "--rounds",
        "coupled",
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let c: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(c["rounds"], "coupled");
    assert_eq!(c["status"], "converged");
    let (ts, tc) = (v["tf_s"].as_f64().unwrap(), c["tf_s"].as_f64().unwrap());
    assert!((ts - tc).abs() <= 1.5e-2 * tc, "separable {ts} s, coupled {tc} s");
    let p = Plan::read(&plan).unwrap();
    assert_eq!(p.trajectories.len(), 4);
    assert!((p.tf_s - v["tf_s"].as_f64().unwrap()).abs() < 1e-12);
    // gen writes a scenario that solve reads.
    let g = plan.with_file_name("gen.toml");
    let out = planner(&["gen", "--airframes", "3", "--seed", "5", "--out", g.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(0));
    assert_eq!(Scenario::load(&g).unwrap().airframes.len(), 3);
}

/// `planner sweep` runs the robustness sweep in Rust (no python): one line per case, both guesses,
/// the paper's problem and the flight plan, the totals, the ordered table in `--out`; exit 0 when
/// every case converged, 2 on a bad option.
#[test]
fn cli_sweep_runs_the_cases_and_reports_them() {
    let d = std::env::temp_dir().join(format!("planner-test-{}-sweep", std::process::id()));
    let out = planner(&[
        "sweep",
        "--airframes",
        "2",
        "--seeds",
        "1",
        "--jobs",
        "2",
        "--out",
        d.to_str().unwrap(),
    ]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{text}");
    let cases: Vec<&str> = text.lines().filter(|l| !l.starts_with('#')).collect();
    assert_eq!(cases.len(), 4, "{text}");
    for problem in ["nodes", "flight"] {
        for guess in ["rrt", "straight"] {
            assert!(
                cases
                    .iter()
                    .any(|l| l.starts_with(&format!("2 1 {guess} {problem} converged"))),
                "{text}"
            );
        }
    }
    assert!(text.contains("# 4 cases, 4 converged"), "{text}");
    let table = std::fs::read_to_string(d.join("sweep.txt")).unwrap();
    assert_eq!(table.lines().count(), 6, "{table}");
    let bad = planner(&["sweep", "--airframes", "0"]);
    assert_eq!(bad.status.code(), Some(2));
}
