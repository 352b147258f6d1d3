//! A test rig: a small simulated device that behaves like the HIS prototype as
//! far as the supervisor can tell (follows setpoints when enabled, latches its own
//! faults and e-stop, sends status and pressures every 20 ms), with fault
//! injection, driven cycle by cycle through the supervisor the way the real loop
//! does it.

#![allow(dead_code)]

use hisrig_safety::*;

/// The cycle period of the tests (s).
pub const DT: f64 = 1e-3;

/// Cycles between two statuses (and pressures), as the device sends them.
pub const STATUS_EVERY: u64 = 20;

/// Fault bit for a device-internal fault (any bit of the default mask).
pub const INTERNAL_FAULT: u16 = 1 << 8;
/// The HYDRAULIC_LIMIT bit: reported, not a fault under the default mask.
pub const HYDRAULIC_LIMIT: u16 = 1 << 7;

/// What goes wrong during one cycle (several at once are allowed).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Injection {
    /// No feedback from the left / right actuator this cycle.
    pub silent_feedback: [bool; 2],
    /// No status and pressures this cycle (the periodic ones are skipped).
    pub silent_status: bool,
    /// CRC errors counted by the controller's receiver this cycle.
    pub crc_errors: u64,
    /// Alive-counter errors counted this cycle.
    pub sequence_errors: u64,
    /// The device trips a fault with these bits (latched in the device).
    pub fault_bits: u16,
    /// The device's own e-stop button is pressed (cause present while true).
    pub estop_button: bool,
    /// Added to both measured forces (N).
    pub force_offset_n: f64,
    /// Added to the left measured position (m).
    pub position_offset_m: f64,
    /// The pressures read this value (Pa) instead of the nominal ones.
    pub pressure_pa: Option<f64>,
    /// A measurement marked invalid (left position).
    pub invalid_position: bool,
    /// The device ignores Enable.
    pub refuse_enable: bool,
    /// The HYDRAULIC_LIMIT bit is reported (not latched).
    pub hydraulic_limit: bool,
}

/// The simulated device.
#[derive(Debug, Clone)]
pub struct FakeDevice {
    pub state: DeviceState,
    pub latched_bits: u16,
    /// Actuator positions (m).
    pub position_m: [f64; 2],
    /// The setpoint the actuator follows (applied one cycle late).
    target_m: [f64; 2],
    pub obs: Observation,
    pub cycle: u64,
    /// True while ramping to zero (after Disable, or in Fault).
    ramping: bool,
    crc_total: u64,
    seq_total: u64,
    estop_button: bool,
    /// Cycles since the last status slot, modulo STATUS_EVERY.
    slow_phase: u64,
}

/// Ramp speed of the device's own moves to zero (m/s), as the simulated device.
pub const RAMP_M_S: f64 = 0.01;

impl Default for FakeDevice {
    fn default() -> Self {
        FakeDevice {
            state: DeviceState::Disabled,
            latched_bits: 0,
            position_m: [0.0; 2],
            target_m: [0.0; 2],
            obs: Observation::default(),
            cycle: 0,
            ramping: false,
            crc_total: 0,
            seq_total: 0,
            estop_button: false,
            slow_phase: 0,
        }
    }
}

impl FakeDevice {
    /// The time of the present cycle (s).
    pub fn now_s(&self) -> f64 {
        self.cycle as f64 * DT
    }

    /// Advances one cycle with `inj` and returns the observation the loop sees.
    pub fn advance(&mut self, inj: &Injection) -> Observation {
        self.cycle += 1;
        let t = self.now_s();
        // Faults the device notices itself.
        if inj.fault_bits != 0 && self.state != DeviceState::EStop {
            self.latched_bits |= inj.fault_bits;
            self.state = DeviceState::Fault;
            self.ramping = true;
        }
        self.estop_button = inj.estop_button;
        if inj.estop_button {
            self.state = DeviceState::EStop;
            self.ramping = false;
        }
        // Motion.
        for i in 0..2 {
            match self.state {
                DeviceState::Enabled if !self.ramping => self.position_m[i] = self.target_m[i],
                DeviceState::EStop => {}
                _ if self.ramping => {
                    let z = self.position_m[i];
                    let step = RAMP_M_S * DT;
                    self.position_m[i] = if z.abs() <= step {
                        0.0
                    } else {
                        z - step * z.signum()
                    };
                }
                _ => {}
            }
        }
        if self.ramping && self.state == DeviceState::Enabled && self.position_m == [0.0; 2] {
            // A Disable completes at zero.
            self.ramping = false;
            self.state = DeviceState::Disabled;
        }
        // What is sent.
        for i in 0..2 {
            if !inj.silent_feedback[i] {
                let mut z = self.position_m[i];
                if i == 0 {
                    z += inj.position_offset_m;
                }
                let a = &mut self.obs.actuators[i];
                a.position_m = if i == 0 && inj.invalid_position {
                    None
                } else {
                    Some(z)
                };
                a.force_n = Some(40.0 + inj.force_offset_n);
                a.received_s = Some(t);
            }
        }
        self.crc_total += inj.crc_errors;
        self.seq_total += inj.sequence_errors;
        self.obs.link = LinkCounters {
            crc_errors: self.crc_total,
            sequence_errors: self.seq_total,
            ..LinkCounters::default()
        };
        self.slow_phase = (self.slow_phase + 1) % STATUS_EVERY;
        if self.slow_phase == 0 && !inj.silent_status {
            let hydraulic = if inj.hydraulic_limit {
                HYDRAULIC_LIMIT
            } else {
                0
            };
            self.obs.device = Some(DeviceStatus {
                state: self.state,
                fault_bits: self.latched_bits | hydraulic,
                crc_errors: 0,
                sequence_errors: 0,
                received_s: t,
            });
            self.obs.pressures_pa = [inj.pressure_pa.unwrap_or(6.5e6); PRESSURE_CHANNELS];
            self.obs.pressures_received_s = Some(t);
        }
        // A pressure excursion shows at once in the test (not only every 20 ms).
        if let Some(p) = inj.pressure_pa {
            self.obs.pressures_pa = [p; PRESSURE_CHANNELS];
        }
        self.obs
    }

    /// Takes in the supervisor's decision (it acts on it next cycle).
    pub fn receive(&mut self, d: &Decision, inj: &Injection) {
        if let Some(c) = d.device_command {
            match c {
                DeviceCommand::Enable => {
                    if self.state == DeviceState::Disabled && !inj.refuse_enable {
                        self.state = DeviceState::Enabled;
                        self.ramping = false;
                        self.target_m = self.position_m;
                    }
                }
                DeviceCommand::Disable => {
                    if self.state == DeviceState::Enabled {
                        self.ramping = true;
                    }
                }
                DeviceCommand::EStop => {
                    self.state = DeviceState::EStop;
                    self.latched_bits |= 1 << 3;
                    self.ramping = false;
                }
                DeviceCommand::ClearFault => {
                    let cause_gone = !self.estop_button && inj.fault_bits == 0;
                    if matches!(self.state, DeviceState::Fault | DeviceState::EStop) && cause_gone {
                        self.state = DeviceState::Disabled;
                        self.latched_bits = 0;
                        self.ramping = false;
                    }
                }
            }
        }
        if d.send && self.state == DeviceState::Enabled && !self.ramping {
            self.target_m = [d.setpoints[0].position_m, d.setpoints[1].position_m];
        }
    }
}

/// The supervisor and the device, run together.
pub struct Rig {
    pub sup: Supervisor,
    pub dev: FakeDevice,
    pub last: Option<Decision>,
}

impl Default for Rig {
    fn default() -> Self {
        Rig::with_limits(Limits::default())
    }
}

impl Rig {
    pub fn new() -> Rig {
        Rig::default()
    }

    pub fn with_limits(limits: Limits) -> Rig {
        Rig {
            sup: Supervisor::new(limits, DT).unwrap(),
            dev: FakeDevice::default(),
            last: None,
        }
    }

    /// One cycle: device -> observe -> (request) -> filter -> device. Returns the
    /// decision and the request's outcome.
    pub fn cycle_with(
        &mut self,
        inj: &Injection,
        request: Option<Request>,
        program_m: [f64; 2],
    ) -> (Decision, Option<Result<(), Refusal>>) {
        let obs = self.dev.advance(inj);
        self.sup.observe(self.dev.now_s(), &obs);
        let outcome = request.map(|r| self.sup.request(r));
        let d = self.sup.filter(program_m);
        self.dev.receive(&d, inj);
        self.last = Some(d);
        (d, outcome)
    }

    /// One healthy cycle with `program_m`.
    pub fn cycle(&mut self, program_m: [f64; 2]) -> Decision {
        self.cycle_with(&Injection::default(), None, program_m).0
    }

    /// `n` healthy cycles holding zero.
    pub fn idle(&mut self, n: usize) {
        for _ in 0..n {
            self.cycle([0.0; 2]);
        }
    }

    /// A healthy request at the next cycle.
    pub fn request(&mut self, r: Request) -> Result<(), Refusal> {
        self.cycle_with(&Injection::default(), Some(r), [0.0; 2])
            .1
            .unwrap()
    }

    /// From start-up to Running: settle, arm, wait for the enable, start.
    pub fn arm_and_start(&mut self) {
        self.idle(250);
        self.request(Request::Arm).unwrap();
        self.idle(2 * STATUS_EVERY as usize);
        self.request(Request::Start).unwrap();
        assert_eq!(self.sup.state(), RunState::Running);
    }
}
