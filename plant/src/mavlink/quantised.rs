//! [`Quantised`]: a state source seen through PX4's simulator messages without the sockets, the direct
//! path with the MAVLink path's quantisation injected (`plant --quantise`). Its states are what the
//! bridge decodes from what the emulator's MAVLink mode sends ([`super::quantise`]: HIL_STATE_QUATERNION
//! or ODOMETRY), and the commands it applies are what the emulator reads from HIL_ACTUATOR_CONTROLS
//! ([`super::actuators::through_the_wire`]: one `f32` rounding per channel). So a lock-step flight of the
//! plant with `--quantise M` predicts the flight through the bridge with message M: everything else on
//! the two paths (time `k · dt`, the hold policy, the barrier) is the same runtime.

use super::actuators::through_the_wire;
use super::geo::LocalProjection;
use super::quantise::{hil_state_quaternion, odometry};
use crate::dynamics::Command;
use crate::params::ActuatorLimits;
use crate::source::{Readiness, SourceState, StateSource};

/// Which state message the states go through.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "runtime", derive(clap::ValueEnum))]
pub enum StateMessage {
    /// HIL_STATE_QUATERNION: lat/lon 1e-7°, altitude mm, velocity cm/s, `f32` attitude and rates.
    HilStateQuaternion,
    /// ODOMETRY (`MAV_FRAME_LOCAL_NED`): every field `f32`.
    Odometry,
}

/// `inner` as the MAVLink path delivers it (see the module doc).
pub struct Quantised<S> {
    inner: S,
    message: StateMessage,
    proj: LocalProjection,
    limits: Vec<ActuatorLimits>,
    wire: Vec<Command>,
}

impl<S: StateSource> Quantised<S> {
    /// `inner`'s states through `message` (positions projected around `proj`'s home), its commands
    /// through HIL_ACTUATOR_CONTROLS normalised by `limits` (one per airframe, as the simulator's).
    ///
    /// # Panics
    /// If `limits` does not have one entry per airframe.
    pub fn new(inner: S, message: StateMessage, proj: LocalProjection, limits: Vec<ActuatorLimits>) -> Self {
        assert_eq!(limits.len(), inner.airframes(), "one set of limits per airframe");
        let wire = vec![Command::default(); limits.len()];
        Self {
            inner,
            message,
            proj,
            limits,
            wire,
        }
    }

    /// The source underneath (its true states).
    pub fn inner(&self) -> &S {
        &self.inner
    }
}

impl<S: StateSource> StateSource for Quantised<S> {
    fn airframes(&self) -> usize {
        self.inner.airframes()
    }

    fn dt_s(&self) -> f64 {
        self.inner.dt_s()
    }

    fn step_index(&self) -> u64 {
        self.inner.step_index()
    }

    fn state(&self, i: usize) -> SourceState {
        let mut s = self.inner.state(i);
        s.state = match self.message {
            StateMessage::HilStateQuaternion => hil_state_quaternion(&s.state, &self.proj),
            StateMessage::Odometry => odometry(&s.state),
        };
        s
    }

    fn advance(&mut self, commands: &[Command], periods: u32) {
        for ((w, u), l) in self.wire.iter_mut().zip(commands).zip(&self.limits) {
            *w = through_the_wire(u, l);
        }
        self.inner.advance(&self.wire, periods);
    }

    fn poll(&mut self, wait_ns: u64) -> Readiness {
        self.inner.poll(wait_ns)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mavlink::geo::Home;
    use crate::{Fleet, PlantConfig};
    use nalgebra::Vector3;

    #[test]
    fn states_are_the_messages_quantisation_and_commands_the_wires() {
        let cfg = PlantConfig::default();
        let starts = [Vector3::new(3.3333333, -4.4444444, -20.1234567)];
        let proj = LocalProjection::new(Home::default()).unwrap();
        let fleet = Fleet::new(&cfg, &starts, 1e-3);
        let mut q = Quantised::new(fleet.clone(), StateMessage::HilStateQuaternion, proj, vec![cfg.limits]);
        let truth = fleet.airframes[0].state;
        assert_eq!(q.state(0).state, hil_state_quaternion(&truth, &proj));
        assert_ne!(q.state(0).state.p_ned, truth.p_ned, "the quantisation shows");
        let u = [Command {
            col_rad: 0.0123456789,
            lon_rad: -0.2,
            lat_rad: 0.01,
            ped_rad: 0.1,
        }];
        q.advance(&u, 1);
        let mut direct = fleet.clone();
        direct.step(&[through_the_wire(&u[0], &cfg.limits)]);
        assert_eq!(q.inner().airframes[0].state, direct.airframes[0].state);
        assert_eq!(q.inner().airframes[0].applied, through_the_wire(&u[0], &cfg.limits));
        assert_eq!(q.state(0).t_s, direct.t_s);
        let o = Quantised::new(fleet, StateMessage::Odometry, proj, vec![cfg.limits]);
        assert_eq!(o.state(0).state, odometry(&truth));
    }
}
