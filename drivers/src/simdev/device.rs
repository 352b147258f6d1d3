//! The simulated HIS device itself: state machine, supervision, fault injection
//! and the hisrig CAN frames it sends, over a `Plant` (the physics), driven by the
//! caller's clock.

use hisrig_model::his::{HisOutput, HisParams};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

use super::config::{ConfigError, SimDeviceConfig};
use super::injection::{Injection, MAX_ADDED_LATENCY_S};
use super::plant::{Motion, Plant};
use super::tx_queue::TxQueue;
use crate::protocol::catalog::{
    Node, FEEDBACK_FORCE, FEEDBACK_POSITION, PRESSURES_A_SIGNALS, SIM_FAULT,
};
use crate::protocol::e2e::CounterSender;
use crate::protocol::{
    Actuator, CommandCode, DeviceFaults, DeviceState, Frame, Message, Receiver, RxStats,
    SimFaultKind, Status,
};

/// Period of STATUS and PRESSURES_A/B (s), as the catalog specifies.
const SLOW_PERIOD_S: f64 = 0.020;

/// Independent random streams, so that switching one injection on does not change
/// the numbers another one draws (e.g. the load-cell noise, drawn by the plant
/// from a stream of its own, with and without drops).
const STREAM_DROP: u64 = 0x6472_6F70_0000_0002;
const STREAM_CORRUPT: u64 = 0x6372_6300_0000_0003;

/// Fault bits latched into the Fault state. HYDRAULIC_LIMIT is not among them: it
/// belongs to the specimen, not to the rig.
const LATCHING: u16 = !DeviceFaults::HYDRAULIC_LIMIT;

/// A transport-agnostic simulated HIS device: two servo-hydraulic actuators
/// driving the nonlinear HIS model, with load cells, the CAN message set of
/// `protocol`, and fault injection. No I/O, no threads, no sleeping: the caller
/// feeds received frames with `receive` and moves the device's monotonic clock
/// with `advance`, which returns the frames to send. The physics (actuators,
/// HIS model, load cells, the sensor freeze and force bias) is a [`Plant`],
/// which this type drives as the protocol and behaviour front end.
///
/// # Contract
///
/// **Time.** Physics runs in fixed internal steps of `1 / internal_rate_hz`
/// (>= 2 kHz). `advance(now_s)` runs every step that ends by `now_s` and pushes
/// every frame due by `now_s`. A frame passed to `receive` takes effect from the
/// next internal step: to be exact, call `advance(now)` before `receive(now, ..)`.
/// Non-finite times are ignored (`advance`) or replaced by the device's own time
/// (`receive`). No allocation happens in `receive` or `advance` after
/// construction (only the caller's `out` may grow), and no input panics: every
/// received frame goes through `Receiver::accept` (CRC, length, range, alive
/// counter); anything refused is counted and never used.
///
/// **Actuators.** Each actuator follows a position reference through a pure delay
/// (`delay_s`, ring buffer) and a second-order servo (`natural_freq_hz`,
/// `damping_ratio`), integrated exactly at the internal rate. While Enabled the
/// reference is the last valid setpoint position received since the Enable,
/// held between setpoints (zero-order hold; the velocity feed-forward is accepted
/// but not used). A setpoint beyond `travel_limit_m` is clamped to it and trips a
/// TRAVEL_LIMIT_LEFT/RIGHT fault (only setpoints are checked: the servo's own
/// overshoot is not). The actuator positions and velocities are the HIS strokes
/// (positive up) at every internal step.
///
/// **Sensors.** Measured force = HIS rod force (`F = A (p_lower - p_upper)`, the
/// FEEDBACK convention) through a first-order low-pass at
/// `load_cell_bandwidth_hz`, plus Gaussian noise of `load_cell_noise_n` RMS
/// (seeded, reproducible), plus the ForceBias injection, saturated at
/// `load_cell_range_n`, minus the zero offset, delayed by `force_delay_s`. A raw
/// reading beyond the range trips FORCE_OVERLOAD_LEFT/RIGHT. Measured position =
/// actuator position delayed by `position_delay_s`. A
/// frozen sensor (FreezeSensor) keeps reporting, as valid, its last position and
/// force. ZeroLoadCells (accepted only when Disabled and not ramping) takes the
/// present filtered reading, bias included, as the offset.
///
/// **States.** Disabled: the reference holds where it is. Enable (from Disabled
/// only) -> Enabled: the reference starts where it is and follows the setpoints
/// received from then on. Disable (from Enabled) ramps the reference to zero at
/// `ramp_velocity_m_s`; the state stays Enabled during that ramp (setpoints and
/// supervision ignored) and becomes Disabled once both are at zero, so a
/// Disabled STATUS means "at rest at zero" after a Disable. EStop, from any
/// state: the actuators lock at once where they are (position held, velocity
/// zero, delay flushed), state EStop, ESTOP bit, latched. Any fault (watchdog,
/// heartbeat, travel, overload) -> Fault, latched: the reference ramps to zero at
/// `ramp_velocity_m_s`, then holds (in EStop a new fault adds its bit and the
/// actuators stay locked). ClearFault from Fault or EStop -> Disabled, holding
/// where the actuators are, only when the cause of every latched bit is gone:
/// WATCHDOG needs a valid setpoint younger than `watchdog_s` for both actuators,
/// HEARTBEAT_LOST a heartbeat younger than `heartbeat_timeout_s`, a travel bit the
/// last setpoint and the actuator within travel, an overload bit the raw reading
/// within range; ESTOP clears on the ClearFault itself. Otherwise nothing changes.
/// Refused commands are counted (`refused_commands`): Enable in Fault, EStop or
/// during the disable ramp; ClearFault whose causes remain; ZeroLoadCells when
/// not Disabled at rest.
///
/// **Supervision** (only while Enabled and following): if either actuator has had
/// no valid setpoint for `watchdog_s` (counted from the later of its last valid
/// setpoint and the Enable), the device trips WATCHDOG: state Fault at once, the
/// reference holds for `watchdog_hold_s`, then ramps to zero. A controller
/// heartbeat absent for `heartbeat_timeout_s` (counted likewise) trips
/// HEARTBEAT_LOST the same way. The heartbeat's controller state is not
/// interpreted.
///
/// **HYDRAULIC_LIMIT** is set in the reported faults while the HIS model reports
/// a physical limit (`LimitFlags` non-empty), held until the next STATUS so a
/// short excursion is still seen. It is not latched and never causes the Fault
/// state: it is the specimen under test reaching its limit, not a rig failure.
///
/// **Frames sent.** FEEDBACK_L and FEEDBACK_R every `1 / feedback_rate_hz`
/// (first at one period after start), with the sensor readings and both valid
/// flags set (values clamped to the signal ranges; a value that is not a number
/// is sent as invalid). STATUS every 20 ms: state, faults (latched bits plus
/// HYDRAULIC_LIMIT), `rx_crc_errors` = Receiver bad-CRC count mod 256,
/// `rx_sequence_errors` = (repeated frames + frames received after a gap) mod 256,
/// `setpoint_age_ms` = age of the older of the two actuators' last valid
/// setpoints, saturating at 255 (255 before any). PRESSURES_A/B every 20 ms from
/// the HIS output, clamped to 0..32.767 MPa. Each message has its own alive
/// counter, which advances for every frame produced, sent or not (so a receiver
/// sees injected drops and silence as gaps). Periodic frames are sampled at the
/// first internal step at or after their due time, so a feedback rate that does
/// not divide the internal rate jitters by less than one internal step.
///
/// **Fault injection** (start-up keys in `[simdev]`, SIM_FAULT frames or
/// `set_fault`, identical effect): DropFrames (ppm) drops received frames before
/// the Receiver sees them (SIM_FAULT frames exempt) and sent frames; AddLatency
/// (us, at most 100 ms) delays every sent frame, order kept; FreezeSensor (mask: 1
/// left, 2 right); ForceBias (N, both load cells); Silence sends nothing (frames
/// due while silent are discarded, reception goes on); CorruptCrc (ppm) flips one
/// bit of byte 0 (the CRC) of a sent frame. `active = false` switches the kind
/// off whatever the value.
#[derive(Debug, Clone)]
pub struct SimDevice {
    cfg: SimDeviceConfig,
    plant: Plant,
    next_feedback: u64,
    next_slow: u64,
    state: DeviceState,
    /// Enabled but ramping to zero after a Disable command.
    disabling: bool,
    latched: u16,
    hydraulic_seen: bool,
    enabled_at_s: f64,
    last_heartbeat_s: Option<f64>,
    /// Last valid setpoint position per actuator (m), as received (not clamped).
    last_setpoint_m: [Option<f64>; 2],
    /// When it was received (s, device clock).
    last_setpoint_s: [Option<f64>; 2],
    rx: Receiver,
    rx_after_gap: u64,
    refused_commands: u64,
    injection: Injection,
    rng_drop: Xoshiro256PlusPlus,
    rng_corrupt: Xoshiro256PlusPlus,
    tx_counters: [CounterSender; 5],
    tx: TxQueue,
}

/// Index of each sent message's alive counter.
const TX_FEEDBACK_L: usize = 0;
const TX_FEEDBACK_R: usize = 1;
const TX_STATUS: usize = 2;
const TX_PRESSURES_A: usize = 3;
const TX_PRESSURES_B: usize = 4;

fn travel_bit(i: usize) -> u16 {
    if i == 0 {
        DeviceFaults::TRAVEL_LIMIT_LEFT
    } else {
        DeviceFaults::TRAVEL_LIMIT_RIGHT
    }
}

fn overload_bit(i: usize) -> u16 {
    if i == 0 {
        DeviceFaults::FORCE_OVERLOAD_LEFT
    } else {
        DeviceFaults::FORCE_OVERLOAD_RIGHT
    }
}

/// `v` clamped to `[lo, hi]`, or `None` when it is not a number.
fn clamp_finite(v: f64, lo: f64, hi: f64) -> Option<f64> {
    if v.is_nan() {
        None
    } else {
        Some(v.clamp(lo, hi))
    }
}

impl SimDevice {
    /// A device at rest: Disabled, actuators centred, the HIS at equilibrium, the
    /// start-up fault injections of `cfg` active. Both configurations are validated.
    pub fn new(cfg: SimDeviceConfig, his: HisParams) -> Result<SimDevice, ConfigError> {
        let plant = Plant::new(&cfg, his)?;
        // Every frame the device can produce within the longest latency, plus one
        // step's worth: the queue never has to grow.
        let frames_per_s = 2.0 * cfg.feedback_rate_hz + 3.0 / SLOW_PERIOD_S;
        let capacity = (MAX_ADDED_LATENCY_S * frames_per_s).ceil() as usize + 16;
        let seed = cfg.seed;
        Ok(SimDevice {
            plant,
            next_feedback: 1,
            next_slow: 1,
            state: DeviceState::Disabled,
            disabling: false,
            latched: 0,
            hydraulic_seen: false,
            enabled_at_s: 0.0,
            last_heartbeat_s: None,
            last_setpoint_m: [None; 2],
            last_setpoint_s: [None; 2],
            rx: Receiver::new(Node::Device),
            rx_after_gap: 0,
            refused_commands: 0,
            injection: Injection::from_config(&cfg),
            rng_drop: Xoshiro256PlusPlus::seed_from_u64(seed ^ STREAM_DROP),
            rng_corrupt: Xoshiro256PlusPlus::seed_from_u64(seed ^ STREAM_CORRUPT),
            tx_counters: [CounterSender::default(); 5],
            tx: TxQueue::with_capacity(capacity),
            cfg,
        })
    }

    /// The configuration the device runs with.
    pub fn config(&self) -> &SimDeviceConfig {
        &self.cfg
    }

    /// The physics the device drives (read only: the device owns its motion).
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The device's physics time (s): the end of the last internal step.
    pub fn time_s(&self) -> f64 {
        self.plant.time_s()
    }

    /// The device state.
    pub fn state(&self) -> DeviceState {
        self.state
    }

    /// The fault bits STATUS reports now: the latched ones plus HYDRAULIC_LIMIT.
    pub fn faults(&self) -> DeviceFaults {
        let hyd = if self.hydraulic_seen {
            DeviceFaults::HYDRAULIC_LIMIT
        } else {
            0
        };
        DeviceFaults(self.latched | hyd)
    }

    /// What the device's receiver has seen (dropped frames by injection excluded:
    /// they never reached it).
    pub fn rx_stats(&self) -> RxStats {
        self.rx.stats()
    }

    /// Commands refused so far (see the contract on `SimDevice`).
    pub fn refused_commands(&self) -> u64 {
        self.refused_commands
    }

    /// The true actuator positions (m), left then right (not the sensors').
    pub fn actuator_positions_m(&self) -> [f64; 2] {
        self.plant.positions_m()
    }

    /// The true actuator velocities (m/s), left then right.
    pub fn actuator_velocities_m_s(&self) -> [f64; 2] {
        self.plant.velocities_m_s()
    }

    /// The forces the load cells report (N), left then right: filtered, noisy,
    /// biased, zeroed, possibly frozen, as FEEDBACK carries them.
    pub fn measured_forces_n(&self) -> [f64; 2] {
        self.plant.measured_forces_n()
    }

    /// The HIS model's output at the last internal step.
    pub fn his_output(&self) -> &HisOutput {
        self.plant.his_output()
    }

    /// The device's own e-stop button (the hardware input of a real rig's e-stop
    /// chain, not a command): EStop at once, as the EStop command does.
    pub fn press_estop(&mut self) {
        self.state = DeviceState::EStop;
        self.latched |= DeviceFaults::ESTOP;
        self.disabling = false;
        self.set_motion(Motion::Locked);
    }

    /// Switches a fault injection on or off; the same effect as a SIM_FAULT frame.
    pub fn set_fault(&mut self, kind: SimFaultKind, active: bool, value: i32) {
        self.injection.apply(kind, active, value);
        // The physical injections act in the plant.
        for (i, a) in Actuator::BOTH.into_iter().enumerate() {
            self.plant.set_sensor_frozen(a, self.injection.frozen[i]);
            self.plant.set_force_bias_n(a, self.injection.force_bias_n);
        }
    }

    /// A frame received from the bus at `now_s` (seconds on the device's
    /// monotonic clock). Untrusted: anything the receiver refuses is counted and
    /// ignored.
    pub fn receive(&mut self, now_s: f64, frame: &Frame) {
        let now_s = if now_s.is_finite() {
            now_s
        } else {
            self.time_s()
        };
        // SIM_FAULT is exempt from the drop fault, so a test tool can always
        // switch the drop off again.
        if frame.id() != SIM_FAULT.id && self.chance_drop() {
            return;
        }
        let (msg, lost) = match self.rx.accept(frame) {
            Ok(ok) => ok,
            Err(_) => return,
        };
        if lost > 0 {
            self.rx_after_gap += 1;
        }
        match msg {
            Message::Setpoint {
                actuator,
                position_m,
                ..
            } => self.on_setpoint(now_s, actuator, position_m),
            Message::Command(code) => self.on_command(now_s, code),
            Message::Heartbeat(_) => self.last_heartbeat_s = Some(now_s),
            Message::SimFault {
                kind,
                active,
                value,
            } => self.set_fault(kind, active, value),
            // The device's own messages are refused by the receiver already.
            Message::Feedback { .. }
            | Message::Status(_)
            | Message::PressuresA(_)
            | Message::PressuresB(_) => {}
        }
    }

    /// Advances the physics to `now_s` in fixed internal steps and pushes every
    /// frame due by `now_s` into `out` (which the caller clears). A `now_s` at or
    /// before the device's time only releases frames whose latency has expired.
    pub fn advance(&mut self, now_s: f64, out: &mut Vec<Frame>) {
        if !now_s.is_finite() {
            return;
        }
        let dt_s = self.plant.step_s();
        // Tolerance for a caller's clock computed as n * period in floating point.
        let tol = 1e-6 * dt_s;
        while (self.plant.steps() + 1) as f64 * dt_s <= now_s + tol {
            self.step();
            self.emit_due();
            self.release(now_s, out);
        }
        self.release(now_s, out);
    }

    /// Both actuators' motion is `m`.
    fn motion_is(&self, m: Motion) -> bool {
        Actuator::BOTH
            .into_iter()
            .all(|a| self.plant.motion(a) == m)
    }

    /// Sets both actuators' motion (the device moves them together).
    fn set_motion(&mut self, m: Motion) {
        for a in Actuator::BOTH {
            self.plant.set_motion(a, m);
        }
    }

    fn on_setpoint(&mut self, now_s: f64, actuator: Actuator, position_m: f64) {
        let i = actuator.index();
        self.last_setpoint_m[i] = Some(position_m);
        self.last_setpoint_s[i] = Some(now_s);
        if self.state != DeviceState::Enabled || !self.motion_is(Motion::Follow) {
            return;
        }
        let limit = self.cfg.travel_limit_m;
        let target_m = position_m.clamp(-limit, limit);
        self.plant.set_target_m(actuator, target_m);
        if position_m.abs() > limit {
            // The clamped value is the reference the fault ramp starts from.
            self.plant.set_reference_m(actuator, target_m);
            self.trip(travel_bit(i), Motion::Ramp);
        }
    }

    fn on_command(&mut self, now_s: f64, code: CommandCode) {
        match code {
            CommandCode::Enable => match self.state {
                DeviceState::Disabled => {
                    self.state = DeviceState::Enabled;
                    // Follow starts from where the references are.
                    self.set_motion(Motion::Follow);
                    self.enabled_at_s = now_s;
                }
                DeviceState::Enabled if !self.disabling => {}
                _ => self.refused_commands += 1,
            },
            CommandCode::Disable => {
                if self.state == DeviceState::Enabled {
                    self.disabling = true;
                    self.set_motion(Motion::Ramp);
                }
            }
            CommandCode::EStop => self.press_estop(),
            CommandCode::ClearFault => match self.state {
                DeviceState::Fault | DeviceState::EStop => {
                    if self.remaining_causes(now_s) == 0 {
                        self.latched = 0;
                        self.state = DeviceState::Disabled;
                        // Hold where the actuators are, not where the ramp had got
                        // to: no motion starts on a state change.
                        for a in Actuator::BOTH {
                            self.plant.hold_at_position(a);
                        }
                    } else {
                        self.refused_commands += 1;
                    }
                }
                DeviceState::Disabled | DeviceState::Enabled => {}
            },
            CommandCode::ZeroLoadCells => {
                if self.state == DeviceState::Disabled && self.motion_is(Motion::Hold) {
                    self.plant.zero_load_cells();
                } else {
                    self.refused_commands += 1;
                }
            }
        }
    }

    /// Latched bits whose cause is still present at `now_s`.
    fn remaining_causes(&self, now_s: f64) -> u16 {
        let mut remaining = 0;
        // Times are finite (receive replaces a non-finite one), so ages are never NaN.
        let age = |t: Option<f64>| t.map_or(f64::INFINITY, |t| now_s - t);
        let limit = self.cfg.travel_limit_m;
        let positions_m = self.plant.positions_m();
        let over_range = self.plant.force_over_range();
        for i in 0..2 {
            if self.latched & DeviceFaults::WATCHDOG != 0
                && age(self.last_setpoint_s[i]) > self.cfg.watchdog_s
            {
                remaining |= DeviceFaults::WATCHDOG;
            }
            let sp_ok = self.last_setpoint_m[i].is_none_or(|p| p.abs() <= limit);
            if self.latched & travel_bit(i) != 0 && !(sp_ok && positions_m[i].abs() <= limit) {
                remaining |= travel_bit(i);
            }
            if self.latched & overload_bit(i) != 0 && over_range[i] {
                remaining |= overload_bit(i);
            }
        }
        if self.latched & DeviceFaults::HEARTBEAT_LOST != 0
            && age(self.last_heartbeat_s) > self.cfg.heartbeat_timeout_s
        {
            remaining |= DeviceFaults::HEARTBEAT_LOST;
        }
        remaining
    }

    /// Latches `bit`; enters Fault with `motion` unless already stopping there.
    fn trip(&mut self, bit: u16, motion: Motion) {
        self.latched |= bit & LATCHING;
        match self.state {
            DeviceState::EStop => {}
            DeviceState::Fault => {}
            DeviceState::Disabled | DeviceState::Enabled => {
                self.state = DeviceState::Fault;
                self.disabling = false;
                self.set_motion(motion);
            }
        }
    }

    /// One internal step: supervision, then the plant (references, actuators,
    /// HIS, sensors), then what the step's outcome means for the state.
    fn step(&mut self) {
        self.supervise(self.plant.time_s());
        self.plant.step();
        // A Disable completes once the ramp has brought both references to zero
        // (before any fault of this step, which then wins).
        if self.disabling && self.motion_is(Motion::Hold) {
            self.disabling = false;
            self.state = DeviceState::Disabled;
        }
        if !self.plant.his_output().limits.is_empty() {
            self.hydraulic_seen = true;
        }
        let mut overloads = 0;
        for (i, over) in self.plant.force_over_range().into_iter().enumerate() {
            if over {
                overloads |= overload_bit(i);
            }
        }
        if overloads != 0 {
            self.trip(overloads, Motion::Ramp);
        }
    }

    /// Watchdog and heartbeat, at the start of a step at `t_s`.
    fn supervise(&mut self, t_s: f64) {
        if self.state != DeviceState::Enabled || !self.motion_is(Motion::Follow) {
            return;
        }
        let since = |t: Option<f64>, start: f64| t_s - t.map_or(start, |t| t.max(start));
        let start = self.enabled_at_s;
        let starved = self
            .last_setpoint_s
            .iter()
            .any(|&t| since(t, start) > self.cfg.watchdog_s);
        let hold_until = Motion::HoldUntil(t_s + self.cfg.watchdog_hold_s);
        if starved {
            self.trip(DeviceFaults::WATCHDOG, hold_until);
        }
        if since(self.last_heartbeat_s, start) > self.cfg.heartbeat_timeout_s {
            self.trip(DeviceFaults::HEARTBEAT_LOST, hold_until);
        }
    }

    /// Produces the periodic frames due at the end of the step just made.
    fn emit_due(&mut self) {
        let t_s = self.time_s();
        let tol = 1e-6 * self.plant.step_s();
        if self.next_feedback as f64 / self.cfg.feedback_rate_hz <= t_s + tol {
            self.next_feedback += 1;
            let positions_m = self.plant.sensed_positions_m();
            let forces_n = self.plant.measured_forces_n();
            for (i, actuator) in Actuator::BOTH.into_iter().enumerate() {
                let msg = Message::Feedback {
                    actuator,
                    position_m: clamp_finite(
                        positions_m[i],
                        FEEDBACK_POSITION.min,
                        FEEDBACK_POSITION.max,
                    ),
                    force_n: clamp_finite(forces_n[i], FEEDBACK_FORCE.min, FEEDBACK_FORCE.max),
                };
                self.send(t_s, [TX_FEEDBACK_L, TX_FEEDBACK_R][i], msg);
            }
        }
        if self.next_slow as f64 * SLOW_PERIOD_S <= t_s + tol {
            self.next_slow += 1;
            let status = Message::Status(self.status(t_s));
            self.send(t_s, TX_STATUS, status);
            let his_out = self.plant.his_output();
            // Reported once: from here on the bit shows only limits reached after.
            self.hydraulic_seen = !his_out.limits.is_empty();
            let p = his_out.pressures;
            let (lo, hi) = (PRESSURES_A_SIGNALS[2].min, PRESSURES_A_SIGNALS[2].max);
            let c = |v: f64| clamp_finite(v, lo, hi).unwrap_or(0.0);
            let a = Message::PressuresA([c(p.ul_pa), c(p.ll_pa), c(p.ur_pa)]);
            let b = Message::PressuresB([c(p.lr_pa), c(p.g1_pa), c(p.g2_pa)]);
            self.send(t_s, TX_PRESSURES_A, a);
            self.send(t_s, TX_PRESSURES_B, b);
        }
    }

    fn status(&self, t_s: f64) -> Status {
        let stats = self.rx.stats();
        let age_s = self
            .last_setpoint_s
            .iter()
            .map(|t| t.map_or(f64::INFINITY, |t| t_s - t))
            .fold(0.0, f64::max);
        Status {
            state: self.state,
            faults: self.faults(),
            rx_crc_errors: (stats.bad_crc % 256) as u8,
            rx_sequence_errors: ((stats.repeated + self.rx_after_gap) % 256) as u8,
            // Saturating float-to-int cast: infinity (no setpoint yet) gives 255.
            setpoint_age_ms: (age_s * 1e3).floor().clamp(0.0, 255.0) as u8,
        }
    }

    /// Encodes `msg` with its counter and queues it, applying the injections.
    fn send(&mut self, t_s: f64, counter: usize, msg: Message) {
        let c = self.tx_counters[counter].advance();
        let Ok(mut frame) = msg.encode(c) else {
            // Every value is clamped to its signal's range first, so this is a
            // device bug; report it rather than send nothing unnoticed.
            self.trip(DeviceFaults::INTERNAL, Motion::Ramp);
            return;
        };
        if self.injection.silence || self.chance_drop() {
            return;
        }
        let p = self.injection.corrupt_crc_probability;
        if p > 0.0 && self.rng_corrupt.random::<f64>() < p {
            let bit = self.rng_corrupt.random_range(0..8u32);
            if let Some(b) = frame.data_mut().first_mut() {
                *b ^= 1 << bit;
            }
        }
        if !self.tx.push(t_s + self.injection.added_latency_s, frame) {
            // Sized at construction for the longest latency: a device bug.
            self.trip(DeviceFaults::INTERNAL, Motion::Ramp);
        }
    }

    fn release(&mut self, now_s: f64, out: &mut Vec<Frame>) {
        // The same tolerance as for steps: a frame released at t + latency comes
        // out at a caller's tick computed as n * period, not one tick later.
        let tol = 1e-6 * self.plant.step_s();
        while let Some(frame) = self.tx.pop_due(now_s + tol) {
            if !self.injection.silence {
                out.push(frame);
            }
        }
    }

    fn chance_drop(&mut self) -> bool {
        let p = self.injection.drop_probability;
        p > 0.0 && self.rng_drop.random::<f64>() < p
    }
}
