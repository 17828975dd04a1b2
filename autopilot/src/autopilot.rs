//! The loop pair: outer and inner controllers at an integer rate ratio (zero-order hold between for
//! the paper's law, a first-order hold for the extended law), and the extended law's velocity
//! disturbance observer.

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
    /// Inner periods the next measurement comes after the one before (1 but after a gap).
    gap_periods: u32,
    last_inner: InnerOutput,
    last_cmd: Command,
}

impl Autopilot {
    /// An autopilot flying `cfg` on the nominal model `model` (Table 1 for the paper's airframe).
    /// An autopilot flying a validated `cfg` (see [`Autopilot::try_new`]).
    ///
    /// # Panics
    /// If `cfg` or `model` is invalid (e.g. `outer_hz` not dividing `inner_hz`): configurations
    /// loaded with [`AutopilotConfig::load`] are validated already.
    pub fn new(cfg: &AutopilotConfig, model: HeliParams) -> Self {
        match Self::try_new(cfg, model) {
            Ok(a) => a,
            Err(e) => panic!("invalid autopilot configuration: {e}"),
        }
    }

    /// An autopilot, or the first invalid field of `cfg` or `model`.
    pub fn try_new(cfg: &AutopilotConfig, model: HeliParams) -> Result<Self, InvalidConfig> {
        cfg.validate()
            .map_err(|(field, value, reason)| InvalidConfig { field, value, reason })?;
        model.validate().map_err(|(field, value, reason)| InvalidConfig {
            field: format!("model.{field}"),
            value,
            reason,
        })?;
        Ok(Self::build(cfg, model))
    }

    fn build(cfg: &AutopilotConfig, model: HeliParams) -> Self {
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
            gap_periods: 1,
            last_inner: InnerOutput::default(),
            last_cmd: Command::default(),
        }
    }

    /// One inner period: observers, the outer step if due, the inner step. Returns the saturated command.
    ///
    /// A measurement with a non-finite component is not used: the step returns trim (all channels
    /// zero) and leaves every internal state untouched, so one bad sample cannot latch NaN into the
    /// filters, integrals or observer. The caller decides what a run of them means (stale input).
    pub fn step(&mut self, x: &State, r: &RefPoint, neighbors_p_ned: &[Vector3<f64>]) -> Command {
        if !x.is_finite() {
            return self.reject();
        }
        if self.outer_due() {
            self.step_outer(x, r, neighbors_p_ned);
        }
        self.step_inner(x, r)
    }

    /// Says that the next measurement comes `periods` inner periods after the previous one instead
    /// of one: a plant that integrated missed deadlines in one step, a simulator step that never
    /// arrived. The observer then predicts over the whole interval (the command held, as the plant
    /// held it), so the gap is not read as a disturbance (read as one period, each missed
    /// millisecond at 5 m/s² is a 5 mm/s innovation; figures in docs/tracking.md). The rest of the
    /// controller still counts one period per step. `0` counts as 1.
    pub fn measurement_after(&mut self, periods: u32) {
        self.gap_periods = periods.max(1);
    }

    /// True if the next [`Autopilot::step_inner`] is the first of an outer period.
    pub fn outer_due(&self) -> bool {
        self.tick.is_multiple_of(self.ratio as u64)
    }

    /// The outer step alone (call before [`Autopilot::step_inner`] when [`Autopilot::outer_due`]).
    /// A non-finite measurement is ignored (the output is held).
    pub fn step_outer(&mut self, x: &State, r: &RefPoint, neighbors_p_ned: &[Vector3<f64>]) -> OuterOutput {
        if !x.is_finite() {
            return *self.outer.output();
        }
        self.observe(x);
        self.outer.step(x, r, neighbors_p_ned)
    }

    /// The inner step alone, with the outer output held (the extended law refreshes its feed-forward
    /// terms from `r` at this rate). Returns the saturated command.
    /// A non-finite measurement gives trim, as in [`Autopilot::step`].
    pub fn step_inner(&mut self, x: &State, r: &RefPoint) -> Command {
        if !x.is_finite() {
            return self.reject();
        }
        self.observe(x);
        let d_hat_v = self.d_hat_v();
        let o = self.outer.refresh(x, r, &d_hat_v);
        self.inner_with(x, &o)
    }

    fn inner_with(&mut self, x: &State, o: &OuterOutput) -> Command {
        // The N_col feed-forward of eq. 30 uses the collective the plant will apply.
        let col = o.col_rad.clamp(-self.limits.col_rad, self.limits.col_rad);
        let i = self.inner.step(x, &o.theta_d_rad, o.attitude_ff.as_ref(), col);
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
        if !x.is_finite() {
            return self.reject();
        }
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

    /// Answer to a non-finite measurement: trim, nothing updated. Still one inner period.
    fn reject(&mut self) -> Command {
        self.tick += 1;
        self.observed = false;
        self.last_cmd = Command::default();
        self.last_cmd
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
            self.obs_v
                .update(&x.v_ned, &self.a_prev_v, self.dt_s * f64::from(self.gap_periods));
        }
        self.gap_periods = 1;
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

/// An invalid autopilot configuration: the field, its value and what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct InvalidConfig {
    pub field: String,
    pub value: f64,
    pub reason: &'static str,
}

impl std::fmt::Display for InvalidConfig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "`{}` = {}: {}", self.field, self.value, self.reason)
    }
}

impl std::error::Error for InvalidConfig {}
