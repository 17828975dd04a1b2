//! The formation-generation planner of section III.A of the paper (issue 3): minimum common flight
//! time (eq. 10) for N helicopters on the particle model (eq. 4) under the bounds, boundary values
//! and separation of eq. 5-9, resolved as in ERRATA E15-E21.
//!
//! Pipeline ([`solve()`]): an RRT initial guess ([`rrt`], [`guess`]) or a straight-line one; the Gauss
//! pseudospectral transcription ([`lg`], [`transcription`]); one of two SQP methods on clarabel
//! ([`Method`]): `convex` ([`convex`], the default), whose subproblems keep eq. 4's dynamics and
//! bounds exact as cones in thrust-vector controls and linearise only the separation, or `nlp`
//! ([`nlp`]), the paper's Euler-angle controls with QP subproblems and a line search; the
//! dense-grid check and refinement between the nodes ([`refine`]; the convex method re-solves only
//! the airframes a round concerns, [`convex::rounds`]); the result as an [`ipc_types::Plan`] with
//! a [`Summary`] and an explicit [`Status`].
//!
//! The convex method describes the paper's attitude set (ψ free, E23) by convex pieces
//! ([`attitude`]), reads E17 on its thrust vector, and bounds the controls between the nodes too
//! (E20); it converges where the NLP stalls (generated scenarios of 20 and 40 airframes).
//!
//! ```no_run
//! let scn = planner::Scenario::load(std::path::Path::new("planner/scenarios/paper10.toml")).unwrap();
//! let sol = planner::solve(&scn, &planner::Options::default()).unwrap();
//! println!("{}", sol.summary.text());
//! if let Some(plan) = sol.plan { plan.write(std::path::Path::new("plan.json")).unwrap(); }
//! ```

pub mod attitude;
pub mod bench;
pub mod command;
pub mod convex;
pub mod csc;
pub mod guess;
pub mod ipm;
pub mod iteration_log;
pub mod lg;
pub mod model;
pub mod nlp;
pub mod par;
pub mod prng;
pub mod refine;
pub mod rrt;
pub mod scenario;
pub mod solve;
pub mod status;
pub mod sweep;
pub mod transcription;
pub mod yaw;

pub use scenario::{FlightMargin, Guess, Method, Scenario, ScenarioError};
pub use solve::{solve, Options, Rounds, Solution, SolveError, Summary};
pub use status::Status;
pub use transcription::Start;
