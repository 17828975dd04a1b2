//! The `convex` method (the default): an SQP on the convex reformulation of eq. 4, every subproblem
//! a convex quadratic cone program solved by clarabel.
//!
//! # Why a reformulation
//! In the time-scaled variables of [`crate::transcription`] (`W = sV`, `σ = s²`) write the control as
//! the specific thrust vector `F̂ = σ R(Θ) e3 T` instead of `(Θ, T̂)`. Then eq. 4 collocates linearly,
//!
//! * `Σ_m D_km P_m − W_k = 0`, `Σ_m D_km W_m − σ g e3 − F̂_k = 0` (eq. 17),
//! * end point by quadrature (eq. 15-16): `Σ_k w_k W_k = P_goal − P_0`, `Σ_k w_k (σ g e3 + F̂_k) = 0`,
//! * the position collocated at the start too (E22): `Σ_k L_k(−1) W_k = W_0` (eq. 17's row at τ_0
//!   given the LG rows, `W_0 = 0` at rest), so `Ṗ = V` holds between the nodes too and the flown
//!   reference `P(t0) + ∫V` is the position polynomial the node and dense checks measure,
//!
//! and every bound of eq. 5 and E16 becomes a convex cone:
//!
//! * speed `|V_c| ≤ v_max` ⇔ `W_c² ≤ v_max² σ` (a rotated second-order cone),
//! * thrust `|T| ≤ 2g` ⇔ `‖F̂‖ ≤ |T_min| σ` (a second-order cone); `T ≤ 0` follows from the
//!   attitude rows,
//! * attitude `|φ|, |θ|, |ψ| ≤ α` (eq. 5, E23): the set of thrust directions it reaches is not
//!   convex (a notch on each axis), so each node's `F̂` is held in one of its convex pieces, chosen
//!   from the iterate ([`crate::attitude`]: linear rows and one second-order cone per node); the
//!   yaw is free, and the plan's yaws are chosen after the solve ([`crate::yaw`]),
//! * the initial attitude of eq. 8 / E17: `F̂_x, F̂_y` of the control interpolant vanish at
//!   `τ = −1` (the attitude of the interpolated thrust is level at t0, and its yaw interpolant is
//!   zero there).
//!
//! Between the nodes (E20) the dense check adds the same cones on the interpolants of eq. 13-14
//! (speed, thrust and attitude at a refinement point) where it finds them out of bounds; the
//! first round is the nodes-only problem. A flight plan
//! (`Transcription::level_at_end`) also ends at hover thrust, `F̂(τ = 1) = −σ g e3`, and holds the
//! yaw at 0 (its [`crate::FlightMargin::yaw_deg`]), which leaves one piece, the ψ = 0 square.
//!
//! This is [`crate::transcription::Start::Flown`]: with E22 the control interpolant of `F̂` is the
//! acceleration the autopilot is fed, so levelling it levels what is flown. The Euler-angle NLP
//! solves the same start (`planner solve --method nlp`: the same nodes-only t_f on paper10, to
//! 1e-4) and the paper's too (`--start paper`, E17 on its attitude interpolant and no E22: the
//! reference's 26.057 s, whose flown reference starts tilted; docs/planner.md).

//! # The iteration
//! Only the separation of eq. 9 / E18 stays nonconvex. Its Lagrangian curvature is negative
//! semidefinite (`‖·‖` is convex and the constraint is `‖·‖ ≥ s_min`), so the convexified Hessian
//! the SQP uses ([`crate::nlp`] clips it) is exactly the objective's own; the subproblem keeps the
//! convex constraints exact and linearises the separation at the current iterate,
//! `n̂ᵀ(P_i − P_j) ≥ s_min` with `n̂` the unit direction between the airframes. That half-space lies
//! inside the true feasible set, so from a feasible iterate every subproblem is feasible, every
//! step is feasible and `t_f` decreases monotonically (the convex-concave procedure): no merit
//! function or line search is needed. (A flight plan's control-rate weight trades σ against the
//! rate term, and σ then moves by up to about 1e-5 relative either way between late steps, as on
//! the generated 40-airframe flight plans.) From an infeasible guess the separation rows carry ℓ1
//! slacks with a growing penalty until they vanish.
//!
//! Separation rows enter for the node pairs closer than `s_min + band`; a step that brings an outside
//! pair below `s_min` is re-solved with that pair added, or, where those pairs concern few
//! airframes, repaired by a partial round over them with the others held at the step
//! ([`ConvexSettings::repair_max_fraction`]; σ may then end above the previous iterate's, the one
//! exception to its monotone decrease). Refinement points (E20) enter as the
//! same rows on the interpolants of eq. 13-14. The iteration ends when a feasible step no longer
//! lowers σ (relative change below `tol_obj`), or at once when no separation row binds at the step:
//! then the step solves the true problem locally, since `‖Δ‖ ≥ n̂ᵀΔ > s_min` there. With
//! [`ConvexSettings::provisional`] it ends at the first feasible step instead, and the caller goes on
//! from there.

//!
//! # Modules, by role
//! [`layout`] (the variables and their map to the transcription's), [`separation`] (the linearised
//! rows), [`assembly`] (one subproblem), [`condensed`] (the subproblem of one airframe or of a few
//! coupled ones in fewer variables, for [`crate::ipm`]), [`scaling`], [`subproblem`] (clarabel),
//! [`feasibility`]
//! (node-constraint check, infeasibility report), [`iteration`] (the sequence of subproblems) and
//! [`rounds`] (partial rounds and repairs, and the driver of the iteration).

pub mod assembly;
pub mod condensed;
pub mod feasibility;
pub mod iteration;
pub mod layout;
pub mod rounds;
pub mod scaling;
pub mod separation;
pub mod subproblem;
#[cfg(test)]
pub(crate) mod tests;

pub use feasibility::max_node_violation;
pub use iteration::{ConvexResult, ConvexSettings};
pub use rounds::{point_airframes, solve, solve_round, solve_with};
pub use separation::Keepout;
