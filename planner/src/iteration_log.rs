//! The iteration log both methods write (`planner solve --verbose`).

/// One line of the iteration log (IPOPT-like).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IterationRecord {
    /// Iteration number.
    pub iter: usize,
    /// Objective at the start of the iteration.
    pub objective: f64,
    /// Constraint violation (∞-norm) at the start of the iteration.
    pub inf_pr: f64,
    /// Scaled ∞-norm of the QP step.
    pub step: f64,
    /// Accepted step length.
    pub alpha: f64,
    /// Line-search trials.
    pub ls: usize,
    /// Interior-point iterations of the QP.
    pub qp_iterations: u32,
    /// Inequalities in the working set.
    pub working: usize,
    /// Whether the QP was solved in elastic mode.
    pub elastic: bool,
    /// Penalty parameter ν of the merit function.
    pub penalty: f64,
    /// Proximal strength δ of the Hessian this iteration.
    pub delta: f64,
    /// Seconds since the SQP started.
    pub elapsed_s: f64,
    /// Written by the convex method ([`crate::convex`]), whose columns mean other things: see
    /// [`IterationRecord::HEADER_CONVEX`].
    pub convex: bool,
}

impl IterationRecord {
    /// Header of the log.
    pub const HEADER: &'static str =
        "iter    objective    inf_pr     ||d||      alpha   ls  qp_it  work   penalty     delta   elapsed";

    /// Header of the convex method's log: σ = (t_f/2)² of the step, largest separation slack (m),
    /// largest position change (m), 1 if the step was accepted (0: re-solved with `added` outside
    /// pairs), interior-point iterations, separation rows, slack penalty, proximal strength.
    pub const HEADER_CONVEX: &'static str =
        "iter         sigma   slack_m    dpos_m    accept add qp_it  seprw   penalty      prox   elapsed";

    /// The header that fits this record.
    pub fn header(&self) -> &'static str {
        if self.convex {
            Self::HEADER_CONVEX
        } else {
            Self::HEADER
        }
    }

    /// One log line.
    pub fn line(&self) -> String {
        format!(
            "{:4}{} {:12.6e} {:9.2e} {:9.2e} {:9.2e} {:3} {:5} {:6} {:9.2e} {:9.2e} {:8.3}s",
            self.iter,
            if self.elastic { "e" } else { " " },
            self.objective,
            self.inf_pr,
            self.step,
            self.alpha,
            self.ls,
            self.qp_iterations,
            self.working,
            self.penalty,
            self.delta,
            self.elapsed_s
        )
    }
}
