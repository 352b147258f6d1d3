//! The CiA 402 application of a simulated axis: the drive state machine over
//! one actuator of the plant, in cyclic synchronous position mode, with its
//! supervision (following error, software position limits, load cell
//! overload, RPDO watchdog, the master's heartbeat) and its process values.
//!
//! Hydraulic drives hold position when they stop: quick stop and every fault
//! lock the actuator where it is (`Motion::Locked`), and the disabled states
//! hold it where it actually is (`Motion::Hold`). Nothing ramps on its own.

use super::comm::{emcy_code, errors, Comm, TIME_TOL_S};
use super::INCREMENTS_PER_M;
use crate::canopen::cia402::{Command, DriveStateMachine, ExtraBits, QuickStopOptionCode, State};
use crate::canopen::emcy::error_register;
use crate::canopen::nmt::NmtState;
use crate::canopen::od::ObjectDictionary;
use crate::protocol::Actuator;
use crate::simdev::{Motion, Plant};

/// How long the following error may exceed its window (0x6065) before the
/// drive faults (s).
pub const FOLLOWING_ERROR_TIME_S: f64 = 0.010;

/// Latched fault causes, checked again at a fault reset.
mod cause {
    pub const FOLLOWING: u8 = 1 << 0;
    pub const TRAVEL: u8 = 1 << 1;
    pub const OVERLOAD: u8 = 1 << 2;
    pub const RPDO_TIMEOUT: u8 = 1 << 3;
    pub const HEARTBEAT: u8 = 1 << 4;
    pub const INJECTED: u8 = 1 << 5;
}

/// Metres to increments, saturating (NaN: 0).
pub(super) fn to_inc(m: f64) -> i32 {
    (m * INCREMENTS_PER_M).round() as i32
}

/// The drive side of one axis.
#[derive(Debug, Clone)]
pub(super) struct AxisApp {
    actuator: Actuator,
    sm: DriveStateMachine,
    /// Latched fault causes (`cause::*`).
    causes: u8,
    enabled_at_s: f64,
    following_since_s: Option<f64>,
    following_error: bool,
    internal_limit: bool,
    /// The frozen sensor's last position (increments) and force (N).
    frozen: Option<(i32, f64)>,
    bias_n: f64,
    watchdog_s: f64,
}

impl AxisApp {
    /// The axis driving `actuator` at power-on (not ready to switch on).
    pub fn new(actuator: Actuator, od: &ObjectDictionary, watchdog_s: f64) -> AxisApp {
        AxisApp {
            actuator,
            sm: DriveStateMachine::new(quick_stop(od)),
            causes: 0,
            enabled_at_s: 0.0,
            following_since_s: None,
            following_error: false,
            internal_limit: false,
            frozen: None,
            bias_n: 0.0,
            watchdog_s,
        }
    }

    /// The CiA 402 state.
    pub fn state(&self) -> State {
        self.sm.state()
    }

    /// Back to power-on (reset node); the actuator holds where it is.
    pub fn reset(&mut self, od: &ObjectDictionary, plant: &mut Plant) {
        *self = AxisApp::new(self.actuator, od, self.watchdog_s);
        self.bias_n = f64::from(od.i32(super::access::INJECTION, 4).unwrap_or(0));
        if plant.motion(self.actuator) != Motion::Hold {
            plant.hold_at_position(self.actuator);
        }
    }

    fn csp(od: &ObjectDictionary) -> bool {
        od.i8(0x6061, 0) == Ok(8)
    }

    fn position_inc(&self, plant: &Plant) -> i32 {
        match self.frozen {
            Some((p, _)) => p,
            None => to_inc(plant.sensed_positions_m()[self.actuator.index()]),
        }
    }

    fn force_n(&self, plant: &Plant) -> f64 {
        match self.frozen {
            Some((_, f)) => f,
            None => plant.measured_forces_n()[self.actuator.index()] + self.bias_n,
        }
    }

    /// 0x6041 as it stands.
    fn statusword(&self, od: &ObjectDictionary, node_errors: u8) -> u16 {
        self.sm.statusword(ExtraBits {
            warning: node_errors & errors::WARNINGS != 0,
            remote: true,
            target_reached: false,
            internal_limit: self.internal_limit,
            follows_target: Self::csp(od),
            following_error: self.following_error,
        })
    }

    /// Writes the process values: 0x6041, 0x6064, 0x606C, 0x6077, 0x60F4.
    pub fn sample(&mut self, od: &mut ObjectDictionary, plant: &Plant, node_errors: u8) {
        let i = self.actuator.index();
        let position = self.position_inc(plant);
        let velocity = if self.frozen.is_some() {
            0
        } else {
            to_inc(plant.velocities_m_s()[i])
        };
        let rated_mn = od.u32(0x6076, 0).unwrap_or(0);
        let per_mille = if rated_mn == 0 {
            0
        } else {
            (self.force_n(plant) * 1e6 / f64::from(rated_mn)).round() as i16
        };
        let demand = to_inc(plant.target_m(self.actuator));
        let sw = self.statusword(od, node_errors);
        let _ = od.set_value_unchecked(0x6041, 0, &sw.to_le_bytes());
        let _ = od.set_value_unchecked(0x6064, 0, &position.to_le_bytes());
        let _ = od.set_value_unchecked(0x606C, 0, &velocity.to_le_bytes());
        let _ = od.set_value_unchecked(0x6077, 0, &per_mille.to_le_bytes());
        let following = demand.saturating_sub(position);
        let _ = od.set_value_unchecked(0x60F4, 0, &following.to_le_bytes());
    }

    /// The freeze (0x2100 sub 3) and force bias (sub 4) as the dictionary has them.
    pub fn on_injection(&mut self, od: &ObjectDictionary, plant: &Plant) {
        let freeze = od.u8(super::access::INJECTION, 3).unwrap_or(0) != 0;
        match (freeze, self.frozen) {
            (true, None) => self.frozen = Some((self.position_inc(plant), self.force_n(plant))),
            (false, Some(_)) => self.frozen = None,
            _ => {}
        }
        self.bias_n = f64::from(od.i32(super::access::INJECTION, 4).unwrap_or(0));
    }

    /// Moves the actuator as the new state wants it.
    fn entered(&mut self, to: State, od: &ObjectDictionary, plant: &mut Plant, t_s: f64) {
        let a = self.actuator;
        match to {
            State::OperationEnabled => {
                self.enabled_at_s = t_s;
                self.following_since_s = None;
                self.internal_limit = false;
                // The target starts at the actual position.
                plant.hold_at_position(a);
                if Self::csp(od) {
                    plant.set_motion(a, Motion::Follow);
                }
            }
            State::QuickStopActive | State::FaultReactionActive | State::Fault => {
                if plant.motion(a) != Motion::Locked {
                    plant.set_motion(a, Motion::Locked);
                }
            }
            State::NotReadyToSwitchOn
            | State::SwitchOnDisabled
            | State::ReadyToSwitchOn
            | State::SwitchedOn => {
                if plant.motion(a) != Motion::Hold {
                    plant.hold_at_position(a);
                }
            }
        }
    }

    fn changed(
        &mut self,
        change: Option<(State, State)>,
        od: &ObjectDictionary,
        plant: &mut Plant,
        t_s: f64,
    ) {
        if let Some((_, to)) = change {
            self.entered(to, od, plant, t_s);
        }
    }

    /// Latches `c` and faults the drive (transition 13: fault reaction active,
    /// the actuator locked); `code`: the EMCY to send with it. A cause already
    /// latched does nothing (one EMCY per cause until the fault reset).
    fn trip(
        &mut self,
        od: &mut ObjectDictionary,
        comm: &mut Comm,
        plant: &mut Plant,
        t_s: f64,
        c: u8,
        code: Option<(u16, u8)>,
    ) {
        if self.causes & c != 0 {
            return;
        }
        self.causes |= c;
        comm.errors |= errors::FAULT;
        if let Some((code, class)) = code {
            comm.emcy(od, t_s, code, class);
        }
        let change = self.sm.fault();
        self.changed(change, od, plant, t_s);
    }

    /// An injected EMCY of a fault class (its EMCY already sent).
    pub fn trip_injected(
        &mut self,
        od: &mut ObjectDictionary,
        comm: &mut Comm,
        plant: &mut Plant,
        t_s: f64,
    ) {
        // Each injection is a new event, whatever was latched before.
        self.causes &= !cause::INJECTED;
        self.trip(od, comm, plant, t_s, cause::INJECTED, None);
    }

    /// The master's heartbeat is lost (EMCY 0x8130 already sent): fault.
    pub fn on_master_lost(
        &mut self,
        od: &mut ObjectDictionary,
        comm: &mut Comm,
        plant: &mut Plant,
        t_s: f64,
    ) {
        self.trip(od, comm, plant, t_s, cause::HEARTBEAT, None);
    }

    fn limits(od: &ObjectDictionary) -> Option<(i32, i32)> {
        let lo = od.i32(0x607D, 1).ok()?;
        let hi = od.i32(0x607D, 2).ok()?;
        (lo < hi).then_some((lo, hi))
    }

    /// Whether a latched cause is still there, as a fault reset sees it.
    fn cause_present(&self, od: &ObjectDictionary, comm: &Comm, plant: &Plant, t_s: f64) -> bool {
        let c = self.causes;
        let beyond = |v: i32| Self::limits(od).is_some_and(|(lo, hi)| !(lo..=hi).contains(&v));
        (c & cause::TRAVEL != 0
            && (beyond(od.i32(0x607A, 0).unwrap_or(0)) || beyond(self.position_inc(plant))))
            || (c & cause::OVERLOAD != 0 && plant.force_over_range()[self.actuator.index()])
            || (c & cause::RPDO_TIMEOUT != 0
                && comm.nmt == NmtState::Operational
                && comm
                    .last_rpdo_s
                    .is_none_or(|r| t_s - r > self.watchdog_s + TIME_TOL_S))
            || (c & cause::HEARTBEAT != 0 && comm.consumer.lost)
    }

    /// The controlword (0x6040) and target (0x607A) in the dictionary take effect:
    /// one state transition, then the target when operation is enabled in CSP.
    pub fn apply_outputs(
        &mut self,
        od: &mut ObjectDictionary,
        comm: &mut Comm,
        plant: &mut Plant,
        t_s: f64,
    ) {
        self.sm.set_quick_stop_option(quick_stop(od));
        let present = self.cause_present(od, comm, plant, t_s);
        self.sm.set_fault_cause_present(present);
        let cw = od.u16(0x6040, 0).unwrap_or(0);
        let reset_edge = self.sm.decode_controlword(cw) == Some(Command::FaultReset);
        let change = self.sm.on_controlword(cw);
        match change {
            Some((State::Fault, _)) => {
                // A fault reset that succeeded: every error is gone.
                self.causes = 0;
                self.following_error = false;
                self.internal_limit = false;
                comm.error_reset(od, t_s);
            }
            // Outside fault, the reset edge acknowledges the warnings.
            _ if reset_edge && !self.sm.state().is_fault() => {
                comm.clear_error(od, t_s, errors::WARNINGS);
            }
            _ => {}
        }
        self.changed(change, od, plant, t_s);
        if self.sm.is_operation_enabled() && Self::csp(od) {
            let a = self.actuator;
            let target = od.i32(0x607A, 0).unwrap_or(0);
            match Self::limits(od) {
                Some((lo, hi)) if !(lo..=hi).contains(&target) => {
                    self.internal_limit = true;
                    plant.set_target_m(a, f64::from(target.clamp(lo, hi)) / INCREMENTS_PER_M);
                    self.trip(
                        od,
                        comm,
                        plant,
                        t_s,
                        cause::TRAVEL,
                        Some((emcy_code::TRAVEL_LIMIT, error_register::MANUFACTURER)),
                    );
                }
                _ => plant.set_target_m(a, f64::from(target) / INCREMENTS_PER_M),
            }
        }
    }

    /// After each internal step: the automatic transitions (1, 12, 14), then
    /// overload, following error and RPDO watchdog.
    pub fn after_step(
        &mut self,
        od: &mut ObjectDictionary,
        comm: &mut Comm,
        plant: &mut Plant,
        t_s: f64,
    ) {
        let change = match self.sm.state() {
            State::NotReadyToSwitchOn => self.sm.power_on_done(),
            State::FaultReactionActive => self.sm.fault_reaction_done(),
            State::QuickStopActive => {
                self.sm.set_quick_stop_option(quick_stop(od));
                self.sm.quick_stop_done()
            }
            _ => None,
        };
        self.changed(change, od, plant, t_s);

        if plant.force_over_range()[self.actuator.index()] {
            let code = (emcy_code::FORCE_OVERLOAD, error_register::MANUFACTURER);
            self.trip(od, comm, plant, t_s, cause::OVERLOAD, Some(code));
        }
        if !self.sm.is_operation_enabled() {
            self.following_since_s = None;
            return;
        }
        if Self::csp(od) {
            let window = od.u32(0x6065, 0).unwrap_or(u32::MAX);
            let error = i64::from(to_inc(plant.target_m(self.actuator)))
                - i64::from(self.position_inc(plant));
            if window != u32::MAX && error.unsigned_abs() > u64::from(window) {
                let since = *self.following_since_s.get_or_insert(t_s);
                if t_s - since > FOLLOWING_ERROR_TIME_S + TIME_TOL_S {
                    self.following_error = true;
                    let code = (emcy_code::FOLLOWING_ERROR, error_register::DEVICE_PROFILE);
                    self.trip(od, comm, plant, t_s, cause::FOLLOWING, Some(code));
                }
            } else {
                self.following_since_s = None;
            }
        }
        if self.sm.is_operation_enabled() {
            let since = comm
                .last_rpdo_s
                .map_or(self.enabled_at_s, |r| r.max(self.enabled_at_s));
            if t_s - since > self.watchdog_s + TIME_TOL_S {
                let code = (emcy_code::RPDO_TIMEOUT, error_register::COMMUNICATION);
                self.trip(od, comm, plant, t_s, cause::RPDO_TIMEOUT, Some(code));
            }
        }
    }
}

fn quick_stop(od: &ObjectDictionary) -> QuickStopOptionCode {
    QuickStopOptionCode(od.i16(0x605A, 0).unwrap_or(QuickStopOptionCode::DEFAULT.0))
}
