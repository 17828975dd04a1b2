//! The explicit outcome of a solve.

/// How the SQP (and the dense-grid refinement after it) ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// KKT point found: node constraints within `tol_feas`, SQP step below `tol_step`, and the dense
    /// grid (E20) shows separation and bounds hold between the nodes. Only this status yields a plan.
    Converged,
    /// No feasible point: the presolve bound on `t_f` exceeds `tf_max_s`, or the SQP stalled in
    /// elastic mode at a positive constraint violation (a stationary point of the violation). The
    /// summary names the conflicting constraints.
    Infeasible,
    /// The SQP iteration limit was reached before convergence.
    IterationLimit,
    /// The QP solver failed, or the line search found no decrease even with a stronger proximal term.
    NumericalFailure,
    /// The SQP converged at the nodes, but the dense grid still showed violations between the nodes
    /// after `max_refinements` rounds of refinement.
    UnsafeBetweenNodes,
}

impl Status {
    /// The name used in summaries and JSON: `converged`, `infeasible`, `iteration_limit`,
    /// `numerical_failure`, `unsafe_between_nodes`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Converged => "converged",
            Self::Infeasible => "infeasible",
            Self::IterationLimit => "iteration_limit",
            Self::NumericalFailure => "numerical_failure",
            Self::UnsafeBetweenNodes => "unsafe_between_nodes",
        }
    }
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
