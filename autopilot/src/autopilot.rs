//! The loop pair: outer and inner controllers at an integer rate ratio, with zero-order hold between,
//! and (extended law) the velocity disturbance observer.

use crate::config::{AutopilotConfig, Law};
use crate::inner::{InnerLoop, InnerOutput};
use crate::observer::DisturbanceObserver;
use crate::outer::{OuterLoop, OuterOutput};
use ipc_types::RefPoint;
use nalgebra::Vector3;
use plant::dynamics::thrust_m_s2;
use plant::kinematics::{e3, thrust_axis};
use plant::{ActuatorLimits, Command, HeliParams, State};

/// One airframe's autopilot. Real-time safe after construction: [`Autopilot::step`] allocates nothing,
/// takes no lock, reads no clock and does no I/O (checked by a test with a counting allocator).
///
/// Call [`Autopilot::step`] once per inner period; it runs the outer step on the first call and every
/// `inner_hz / outer_hz`-th call after, holding its output in between. A runtime that times the loops
/// separately calls [`Autopilot::outer_due`], [`Autopilot::step_outer`] and [`Autopilot::step_inner`].
#[derive(Debug, Clone)]
pub struct Autopilot {
    law: Law,
    ratio: u32,
    dt_s: f64,
    limits: ActuatorLimits,
    model: HeliParams,
    outer: OuterLoop,
    inner: InnerLoop,
    obs_v: DisturbanceObserver,
    /// Nominal acceleration predicted for the command applied since the last step.
    a_prev_v: Vector3<f64>,
    tick: u64,
    observed: bool,
    last_inner: InnerOutput,
    last_cmd: Command,
}

impl Autopilot {
    /// An autopilot flying `cfg` on the nominal model `model` (Table 1 for the paper's airframe).
    pub fn new(cfg: &AutopilotConfig, model: HeliParams) -> Self {
        Self {
            law: cfg.law,
            ratio: cfg.rates.ratio(),
            dt_s: cfg.rates.inner_dt_s(),
            limits: cfg.limits,
            model,
            outer: OuterLoop::new(cfg, model),
            inner: InnerLoop::new(cfg, model),
            obs_v: DisturbanceObserver::new(cfg.observer_v),
            a_prev_v: Vector3::zeros(),
            tick: 0,
            observed: false,
            last_inner: InnerOutput::default(),
            last_cmd: Command::default(),
        }
    }

    /// One inner period: observers, the outer step if due, the inner step. Returns the saturated command.
    pub fn step(&mut self, x: &State, r: &RefPoint, neighbors_p_ned: &[Vector3<f64>]) -> Command {
        if self.outer_due() {
            self.step_outer(x, r, neighbors_p_ned);
        }
        self.step_inner(x, r)
    }

    /// True if the next [`Autopilot::step_inner`] is the first of an outer period.
    pub fn outer_due(&self) -> bool {
        self.tick % self.ratio as u64 == 0
    }

    /// The outer step alone (call before [`Autopilot::step_inner`] when [`Autopilot::outer_due`]).
    pub fn step_outer(&mut self, x: &State, r: &RefPoint, neighbors_p_ned: &[Vector3<f64>]) -> OuterOutput {
        self.observe(x);
        self.outer.step(x, r, neighbors_p_ned)
    }

    /// The inner step alone, with the outer output held (the extended law refreshes its feed-forward
    /// terms from `r` at this rate). Returns the saturated command.
    pub fn step_inner(&mut self, x: &State, r: &RefPoint) -> Command {
        self.observe(x);
        let d_hat_v = self.d_hat_v();
        let o = self.outer.refresh(x, r, &d_hat_v);
        self.inner_with(x, &o)
    }

    fn inner_with(&mut self, x: &State, o: &OuterOutput) -> Command {
        let i = self.inner.step(x, &o.theta_d_rad, o.col_rad);
        let cmd = Command {
            col_rad: o.col_rad,
            lon_rad: i.u2_rad[0],
            lat_rad: i.u2_rad[1],
            ped_rad: i.u2_rad[2],
        }
        .saturated(&self.limits);
        self.predict(x, &cmd);
        self.last_inner = i;
        self.last_cmd = cmd;
        self.tick += 1;
        self.observed = false;
        cmd
    }

    /// Safe state for stale input: level attitude at the current heading, vertical speed damped.
    /// Counts as one inner period.
    pub fn hold_level(&mut self, x: &State) -> Command {
        self.observe(x);
        let d_hat = self.d_hat_v();
        let o = self.outer.level_hold(x, &d_hat);
        self.inner_with(x, &o)
    }

    /// The outer loop's last output (desired attitude, collective, errors).
    pub fn outer_output(&self) -> &OuterOutput {
        self.outer.output()
    }

    /// The inner loop's last output.
    pub fn inner_output(&self) -> &InnerOutput {
        &self.last_inner
    }

    /// The last command (saturated).
    pub fn last_command(&self) -> Command {
        self.last_cmd
    }

    /// The observer's estimate of the lumped velocity disturbance `Δ̂_V` (m/s²); zero unless the
    /// extended law runs.
    pub fn disturbance_estimate(&self) -> Vector3<f64> {
        self.d_hat_v()
    }

    /// Inner period (s).
    pub fn inner_period_s(&self) -> f64 {
        self.dt_s
    }

    /// Inner steps taken.
    pub fn ticks(&self) -> u64 {
        self.tick
    }

    fn d_hat_v(&self) -> Vector3<f64> {
        if self.law == Law::Extended {
            self.obs_v.estimate()
        } else {
            Vector3::zeros()
        }
    }

    /// Feeds the new measurement to the observer, once per inner period.
    fn observe(&mut self, x: &State) {
        if self.observed {
            return;
        }
        if self.law == Law::Extended {
            self.obs_v.update(&x.v_ned, &self.a_prev_v, self.dt_s);
        }
        self.observed = true;
    }

    /// Nominal acceleration over the coming period for the command just decided.
    fn predict(&mut self, x: &State, cmd: &Command) {
        if self.law != Law::Extended {
            return;
        }
        let m = &self.model;
        self.a_prev_v = e3() * m.g_m_s2 + thrust_axis(&x.theta_rad) * thrust_m_s2(m, x.v_ned[2], cmd.col_rad);
    }
}
