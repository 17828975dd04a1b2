//! The RRT guess: deterministic for a seed, paths reach the goals, and the collision strategy
//! (other airframes' points at iterations k−1..k+1) holds on the common clock.

use planner::rrt;
use planner::scenario::dist;
use planner::Scenario;
use std::path::Path;

#[test]
fn paper10_paths_are_deterministic_safe_and_complete() {
    let scn = Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/paper10.toml")).unwrap();
    let a = rrt::plan(&scn).unwrap();
    let b = rrt::plan(&scn).unwrap();
    assert_eq!(a, b);
    for (p, af) in a.paths.iter().zip(&scn.airframes) {
        assert_eq!(p[0], af.start);
        assert_eq!(*p.last().unwrap(), af.goal);
        for w in p.windows(2) {
            assert!(dist(w[0], w[1]) <= scn.rrt.step_m + 1e-9);
        }
    }
    assert!(rrt::min_clock_separation(&a.paths) >= scn.separation_m);
    let mut other = scn.clone();
    other.rrt.seed = 99;
    assert_ne!(rrt::plan(&other).unwrap().paths, a.paths);
}

#[test]
fn crossing_generated_scenario_has_safe_paths() {
    let scn = Scenario::generated(20, 4, 10);
    let p = rrt::plan(&scn).unwrap();
    assert!(rrt::min_clock_separation(&p.paths) >= scn.separation_m);
}
