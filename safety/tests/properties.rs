//! Property tests over random sessions: random programs (wild values, NaN,
//! infinities), random trouble (stale feedback, error bursts, fault bits, device
//! e-stop, out-of-range readings), random operator requests, random limits. Every
//! decision of every session is checked against:
//!
//! 1. the envelope: setpoints finite, |z| <= stroke, |v| <= velocity, and between
//!    consecutive sent setpoints |dv| <= acceleration * dt and dz = v dt;
//! 2. the safe stop: from the decision that first reports a fault, a decision
//!    with Disable and zero setpoints comes within
//!    `Supervisor::safe_stop_bound_cycles()` decisions (ceil(T / dt) + 4 + 1 with
//!    T = V/A + Z/V + V/A, or V/A + 2 sqrt(Z/A) when Z < V^2/A; 69 for the default
//!    limits at 1 kHz), unless an e-stop takes over first, and nothing is sent
//!    after it until the fault is reset; a requested stop likewise reaches Idle;
//! 3. e-stop wins: an e-stop request, or a device status saying e-stop, gives
//!    EStop in that same decision, and then only EStop (commanding EStop every
//!    cycle) until a reset is accepted.
//!
//! Sessions are short (a few thousand cycles) and the case counts modest, so the
//! whole file runs in seconds at the test profile's opt-level.

mod common;

use common::*;
use hisrig_safety::*;
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{Config, TestCaseError, TestRunner};

/// What the program asks for during a segment.
#[derive(Debug, Clone)]
enum Program {
    Zero,
    Sine {
        amp_m: f64,
        freq_hz: f64,
        offset_m: f64,
    },
    Step(f64),
    Square {
        amp_m: f64,
        half_period: u16,
    },
    /// Values cycled through, any f64 (NaN, infinities, huge, tiny).
    Values(Vec<f64>),
}

impl Program {
    fn at(&self, k: u32) -> [f64; 2] {
        let t = k as f64 * DT;
        let r = match self {
            Program::Zero => 0.0,
            Program::Sine {
                amp_m,
                freq_hz,
                offset_m,
            } => offset_m + amp_m * (2.0 * std::f64::consts::PI * freq_hz * t).sin(),
            Program::Step(z) => *z,
            Program::Square { amp_m, half_period } => {
                if (k / u32::from(*half_period)).is_multiple_of(2) {
                    *amp_m
                } else {
                    -amp_m
                }
            }
            Program::Values(v) => v[k as usize % v.len()],
        };
        let other = match self {
            Program::Values(v) => v[(k as usize + 1) % v.len()],
            _ => -0.5 * r,
        };
        [r, other]
    }
}

/// What goes wrong during (the start of) a segment.
#[derive(Debug, Clone, Copy)]
enum Trouble {
    None,
    SilentFeedback([bool; 2]),
    SilentStatus,
    Crc(u64),
    Sequence(u64),
    DeviceFault,
    EStopButton,
    Force(f64),
    Pressure(f64),
    Position(f64),
    InvalidPosition,
    RefuseEnable,
    Hydraulic,
}

impl Trouble {
    fn injection(self) -> Injection {
        let mut i = Injection::default();
        match self {
            Trouble::None => {}
            Trouble::SilentFeedback(s) => i.silent_feedback = s,
            Trouble::SilentStatus => i.silent_status = true,
            Trouble::Crc(n) => i.crc_errors = n,
            Trouble::Sequence(n) => i.sequence_errors = n,
            Trouble::DeviceFault => i.fault_bits = INTERNAL_FAULT,
            Trouble::EStopButton => i.estop_button = true,
            Trouble::Force(f) => i.force_offset_n = f,
            Trouble::Pressure(p) => i.pressure_pa = Some(p),
            Trouble::Position(z) => i.position_offset_m = z,
            Trouble::InvalidPosition => i.invalid_position = true,
            Trouble::RefuseEnable => i.refuse_enable = true,
            Trouble::Hydraulic => i.hydraulic_limit = true,
        }
        i
    }
}

#[derive(Debug, Clone)]
struct Segment {
    cycles: u16,
    program: Program,
    trouble: Trouble,
    trouble_cycles: u16,
    /// Requests at the first cycle and in the middle of the segment.
    requests: [Option<Request>; 2],
}

#[derive(Debug, Clone)]
struct Scenario {
    limits: Limits,
    segments: Vec<Segment>,
}

fn any_value() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -0.05..0.05f64,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(1e300),
        1 => Just(-f64::MAX),
        1 => Just(f64::MIN_POSITIVE),
        1 => any::<f64>(),
    ]
}

fn finite_wild() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -0.05..0.05f64,
        1 => Just(1e300),
        1 => Just(-1e300),
        1 => Just(f64::MAX),
        1 => -1e6..1e6f64,
    ]
}

fn program(non_finite: bool) -> impl Strategy<Value = Program> {
    let values = if non_finite {
        prop::collection::vec(any_value(), 1..12).boxed()
    } else {
        prop::collection::vec(finite_wild(), 1..12).boxed()
    };
    prop_oneof![
        1 => Just(Program::Zero),
        3 => (-0.03..0.03f64, 0.1..40.0f64, -0.01..0.01f64).prop_map(|(amp_m, freq_hz, offset_m)| {
            Program::Sine { amp_m, freq_hz, offset_m }
        }),
        2 => (-0.03..0.03f64).prop_map(Program::Step),
        2 => (-0.03..0.03f64, 1..200u16)
            .prop_map(|(amp_m, half_period)| Program::Square { amp_m, half_period }),
        2 => values.prop_map(Program::Values),
    ]
}

fn trouble(weight_none: u32) -> impl Strategy<Value = Trouble> {
    prop_oneof![
        weight_none => Just(Trouble::None),
        1 => any::<[bool; 2]>().prop_map(Trouble::SilentFeedback),
        1 => Just(Trouble::SilentStatus),
        1 => (0..30u64).prop_map(Trouble::Crc),
        1 => (0..30u64).prop_map(Trouble::Sequence),
        1 => Just(Trouble::DeviceFault),
        1 => Just(Trouble::EStopButton),
        1 => (-60_000.0..60_000.0f64).prop_map(Trouble::Force),
        1 => (0.0..30e6f64).prop_map(Trouble::Pressure),
        1 => (-0.01..0.01f64).prop_map(Trouble::Position),
        1 => Just(Trouble::InvalidPosition),
        1 => Just(Trouble::RefuseEnable),
        1 => Just(Trouble::Hydraulic),
    ]
}

fn request(weight_estop: u32) -> impl Strategy<Value = Option<Request>> {
    prop_oneof![
        4 => Just(None),
        3 => Just(Some(Request::Arm)),
        3 => Just(Some(Request::Start)),
        2 => Just(Some(Request::Reset)),
        1 => Just(Some(Request::Stop)),
        weight_estop => Just(Some(Request::EStop)),
    ]
}

/// Random but valid limits (actuators may differ), with a short rest time so
/// sessions arm often.
fn limits() -> impl Strategy<Value = Limits> {
    let actuator =
        (0.002..0.06f64, 0.02..2.0f64, 1.0..500.0f64).prop_map(|(z, v, a)| ActuatorLimits {
            stroke_m: z,
            velocity_m_s: v,
            acceleration_m_s2: a,
            ..ActuatorLimits::default()
        });
    prop_oneof![
        2 => Just(Limits::default()),
        3 => (actuator.clone(), actuator, 0.01..0.1f64).prop_map(|(left, right, rest_time_s)| Limits {
            left,
            right,
            rest_time_s,
            ..Limits::default()
        }),
    ]
}

#[derive(Clone, Copy)]
struct Weights {
    non_finite: bool,
    trouble_none: u32,
    estop: u32,
}

fn scenario(w: Weights) -> impl Strategy<Value = Scenario> {
    let segment = (
        1..400u16,
        program(w.non_finite),
        trouble(w.trouble_none),
        1..300u16,
        prop_oneof![
            // An operator who means it: arm, and start halfway through.
            1 => Just([Some(Request::Arm), Some(Request::Start)]),
            2 => [request(w.estop), request(w.estop)],
        ],
    )
        .prop_map(
            |(cycles, program, trouble, trouble_cycles, requests)| Segment {
                cycles,
                program,
                trouble,
                trouble_cycles,
                requests,
            },
        );
    (limits(), prop::collection::vec(segment, 4..24))
        .prop_map(|(limits, segments)| Scenario { limits, segments })
}

/// What a session exercised, to check the generators reach the interesting parts.
#[derive(Debug, Default, Clone, Copy)]
struct Coverage {
    running_cycles: u64,
    limited_events: u64,
    faults: u64,
    faults_in_motion: u64,
    estops: u64,
    resets: u64,
}

/// The three properties, checked decision by decision.
struct Checker {
    axes: [AxisEnvelope; 2],
    bound: u32,
    prev: Option<Decision>,
    /// Decisions since the fault was first reported, until it disabled.
    fault_age: Option<u32>,
    fault_disabled: bool,
    stop_age: Option<u32>,
    /// In EStop since then, and whether a reset has been accepted since.
    estop_latched: bool,
    reset_accepted: bool,
    cov: Coverage,
}

macro_rules! check {
    ($cond:expr, $($fmt:tt)*) => {
        prop_assert!($cond, $($fmt)*)
    };
}

impl Checker {
    fn new(sup: &Supervisor) -> Checker {
        Checker {
            axes: *sup.envelope().axes(),
            bound: sup.safe_stop_bound_cycles(),
            prev: None,
            fault_age: None,
            fault_disabled: false,
            stop_age: None,
            estop_latched: false,
            reset_accepted: false,
            cov: Coverage::default(),
        }
    }

    fn check(
        &mut self,
        d: &Decision,
        obs: &Observation,
        request: Option<Request>,
        outcome: Option<Result<(), Refusal>>,
    ) -> Result<(), TestCaseError> {
        // 1. The envelope.
        for (i, axis) in self.axes.iter().enumerate() {
            let sp = d.setpoints[i];
            check!(
                sp.position_m.is_finite() && sp.velocity_m_s.is_finite(),
                "non-finite setpoint {sp:?}"
            );
            check!(sp.position_m.abs() <= axis.stroke_m(), "stroke: {sp:?}");
            check!(
                sp.velocity_m_s.abs() <= axis.velocity_m_s() * (1.0 + 1e-12),
                "velocity: {sp:?}"
            );
            if let Some(p) = self.prev.filter(|p| p.send && d.send) {
                let last = p.setpoints[i];
                let dv = (sp.velocity_m_s - last.velocity_m_s).abs();
                check!(
                    dv <= axis.max_velocity_step_m_s() * (1.0 + 1e-9) + 1e-15,
                    "acceleration: {last:?} -> {sp:?}"
                );
                let dz = (sp.position_m - last.position_m) / axis.dt_s();
                check!(
                    (dz - sp.velocity_m_s).abs() <= 1e-9 * (1.0 + axis.velocity_m_s()),
                    "position and velocity disagree: {last:?} -> {sp:?}"
                );
            }
        }
        let prev_state = self.prev.map(|p| p.state);

        // 3. E-stop wins.
        if request == Some(Request::EStop) {
            check!(outcome == Some(Ok(())), "e-stop refused: {outcome:?}");
            check!(
                d.state == RunState::EStop,
                "e-stop request gave {:?}",
                d.state
            );
        }
        if obs.device.is_some_and(|s| s.state == DeviceState::EStop) {
            check!(
                d.state == RunState::EStop,
                "device e-stop gave {:?}",
                d.state
            );
        }
        if d.state == RunState::EStop && !self.estop_latched {
            self.estop_latched = true;
            self.reset_accepted = false;
            self.cov.estops += 1;
        }
        if self.estop_latched {
            if request == Some(Request::EStop)
                || d.events.iter().any(|e| e == Event::ResetAbandoned)
            {
                self.reset_accepted = false;
            }
            // Within a cycle the request comes after the observation: a reset can
            // be accepted in the very cycle the e-stop latched.
            if request == Some(Request::Reset) && outcome == Some(Ok(())) {
                self.reset_accepted = true;
            }
            if self.reset_accepted {
                // The device's confirmation (observe: EStop -> Idle) and an Arm
                // request (Idle -> Armed) can fall in the same cycle.
                let armed_through_idle = d.state == RunState::Armed
                    && request == Some(Request::Arm)
                    && outcome == Some(Ok(()));
                check!(
                    matches!(d.state, RunState::EStop | RunState::Idle) || armed_through_idle,
                    "after an accepted reset, e-stop went to {:?}",
                    d.state
                );
            } else {
                check!(
                    d.state == RunState::EStop,
                    "left e-stop without a reset: {:?}",
                    d.state
                );
                check!(
                    d.device_command == Some(DeviceCommand::EStop),
                    "e-stop not commanded: {:?}",
                    d.device_command
                );
            }
            if d.state == RunState::EStop {
                check!(!d.send, "setpoints sent in e-stop");
            } else {
                self.estop_latched = false;
                self.reset_accepted = false;
            }
        }

        // 2. Every fault reaches a completed safe stop within the bound.
        if d.state == RunState::Fault {
            if prev_state != Some(RunState::Fault) {
                self.fault_age = Some(0);
                self.fault_disabled = false;
                self.cov.faults += 1;
                if self
                    .prev
                    .is_some_and(|p| p.setpoints.iter().any(|s| s.velocity_m_s != 0.0))
                {
                    self.cov.faults_in_motion += 1;
                }
            }
            let age = self.fault_age.unwrap_or(0) + 1;
            self.fault_age = Some(age);
            if self.fault_disabled {
                check!(!d.send, "sent after the disable");
                check!(
                    d.setpoints == [Setpoint::ZERO; 2],
                    "moved after the disable"
                );
            } else if d.device_command == Some(DeviceCommand::Disable) {
                check!(
                    d.setpoints == [Setpoint::ZERO; 2] && !d.send,
                    "disabled away from zero: {:?}",
                    d.setpoints
                );
                self.fault_disabled = true;
            } else {
                check!(
                    age < self.bound,
                    "fault not stopped and disabled within {} cycles",
                    self.bound
                );
            }
        }
        if d.state == RunState::Stopping {
            let age = self.stop_age.map_or(1, |a| a + 1);
            self.stop_age = Some(age);
            check!(age < self.bound, "stop not complete within {}", self.bound);
        } else if prev_state == Some(RunState::Stopping) {
            if d.state == RunState::Idle {
                check!(
                    d.device_command == Some(DeviceCommand::Disable)
                        && d.setpoints == [Setpoint::ZERO; 2],
                    "a stop ended without a disable at zero"
                );
            }
            self.stop_age = None;
        }

        if request == Some(Request::Reset) && outcome == Some(Ok(())) {
            self.cov.resets += 1;
        }
        if d.state == RunState::Running {
            self.cov.running_cycles += 1;
        }
        self.cov.limited_events += d
            .events
            .iter()
            .filter(|e| matches!(e, Event::Limited { .. }))
            .count() as u64;
        self.prev = Some(*d);
        Ok(())
    }
}

/// Runs a scenario, checking every decision.
fn run(sc: &Scenario) -> Result<Coverage, TestCaseError> {
    let mut rig = Rig::with_limits(sc.limits);
    let mut checker = Checker::new(&rig.sup);
    let mut k: u32 = 0;
    for seg in &sc.segments {
        for c in 0..seg.cycles {
            let inj = if c < seg.trouble_cycles {
                seg.trouble.injection()
            } else {
                Injection::default()
            };
            let req = if c == 0 {
                seg.requests[0]
            } else if c == seg.cycles / 2 {
                seg.requests[1]
            } else {
                None
            };
            k += 1;
            let (d, outcome) = rig.cycle_with(&inj, req, seg.program.at(k));
            checker.check(&d, &rig.dev.obs, req, outcome)?;
        }
    }
    Ok(checker.cov)
}

const ENVELOPE: Weights = Weights {
    non_finite: false,
    trouble_none: 40,
    estop: 0,
};
const FAULTS: Weights = Weights {
    non_finite: true,
    trouble_none: 6,
    estop: 0,
};
const ESTOPS: Weights = Weights {
    non_finite: true,
    trouble_none: 10,
    estop: 1,
};

proptest! {
    #![proptest_config(Config { cases: 256, ..Config::default() })]

    /// (1) Mostly healthy sessions with wild programs: the envelope always holds.
    #[test]
    fn no_setpoint_ever_leaves_the_envelope(sc in scenario(ENVELOPE)) {
        run(&sc)?;
    }

    /// (2) Sessions full of trouble and non-finite requests: every fault stops.
    #[test]
    fn every_fault_reaches_a_safe_stop_within_the_bound(sc in scenario(FAULTS)) {
        run(&sc)?;
    }

    /// (3) Sessions with e-stop requests and device e-stops on top.
    #[test]
    fn estop_wins_over_everything(sc in scenario(ESTOPS)) {
        run(&sc)?;
    }
}

/// The generators reach what the properties are about: running, limiting,
/// faults in motion, e-stops, accepted resets. Without this a generator that never
/// gets past Idle would pass every property vacuously.
#[test]
fn the_sessions_exercise_every_path() {
    for (name, w) in [
        ("envelope", ENVELOPE),
        ("faults", FAULTS),
        ("estops", ESTOPS),
    ] {
        let mut runner = TestRunner::new_with_rng(
            Config {
                cases: 32,
                ..Config::default()
            },
            proptest::test_runner::TestRng::deterministic_rng(
                proptest::test_runner::RngAlgorithm::ChaCha,
            ),
        );
        let mut total = Coverage::default();
        let mut sessions_running = 0;
        let strategy = scenario(w);
        for _ in 0..32 {
            let sc = strategy.new_tree(&mut runner).unwrap().current();
            let c = run(&sc).unwrap();
            sessions_running += u32::from(c.running_cycles > 0);
            total.running_cycles += c.running_cycles;
            total.limited_events += c.limited_events;
            total.faults += c.faults;
            total.faults_in_motion += c.faults_in_motion;
            total.estops += c.estops;
            total.resets += c.resets;
        }
        eprintln!("{name}: {sessions_running}/32 sessions ran, {total:?}");
        assert!(
            sessions_running >= 8,
            "{name}: {sessions_running} sessions ran"
        );
        assert!(total.limited_events > 100, "{name}: {total:?}");
        assert!(total.faults_in_motion >= 5, "{name}: {total:?}");
        assert!(total.resets >= 5, "{name}: {total:?}");
        if w.estop > 0 {
            assert!(total.estops >= 10, "{name}: {total:?}");
        }
    }
}

/// The envelope limiter alone, with random limits, periods, feasible starting
/// states and any request at all (including moving ones at any velocity).
#[test]
fn the_limiter_never_leaves_the_envelope() {
    let strategy = (
        0.001..0.065f64,
        0.01..2.0f64,
        0.5..500.0f64,
        prop_oneof![Just(1e-3), Just(5e-3), 1e-4..5e-3f64],
        0.0..1.0f64,
        -1.0..1.0f64,
        prop::collection::vec((any_value(), any_value()), 1..400),
    );
    let mut runner = TestRunner::new(Config {
        cases: 1024,
        ..Config::default()
    });
    runner
        .run(&strategy, |(z, v, a, dt, zf, vf, reqs)| {
            let axis = AxisEnvelope::new(
                &ActuatorLimits {
                    stroke_m: z,
                    velocity_m_s: v,
                    acceleration_m_s2: a,
                    ..ActuatorLimits::default()
                },
                dt,
            );
            // A feasible start: at rest anywhere, or moving with room to brake.
            let vel = vf * v;
            let room = z - vel * vel / (2.0 * a);
            let start = if room > 0.0 {
                Setpoint {
                    position_m: (2.0 * zf - 1.0) * room * vel.signum(),
                    velocity_m_s: vel,
                }
            } else {
                Setpoint::at_rest((2.0 * zf - 1.0) * z)
            };
            prop_assert!(axis.is_feasible(start), "{start:?}");
            let mut sp = start;
            for (r, vr) in reqs {
                let l = axis.step(sp, r, vr);
                let n = l.setpoint;
                prop_assert!(n.position_m.is_finite() && n.velocity_m_s.is_finite());
                prop_assert!(n.position_m.abs() <= z, "{sp:?} -> {n:?}");
                prop_assert!(n.velocity_m_s.abs() <= v * (1.0 + 1e-12));
                let dv = (n.velocity_m_s - sp.velocity_m_s).abs();
                prop_assert!(dv <= a * dt * (1.0 + 1e-9) + 1e-15, "{sp:?} -> {n:?}");
                prop_assert!(axis.is_feasible(n), "{sp:?} -> {n:?}");
                if l.flags.is_empty() {
                    prop_assert!(
                        (n.position_m - r).abs() <= 1e-12,
                        "unflagged miss: {r} {n:?}"
                    );
                }
                if !r.is_finite() {
                    prop_assert!(l.flags.contains(LimitFlags::NON_FINITE));
                }
                sp = n;
            }
            Ok(())
        })
        .unwrap();
}

/// The safe stop alone: from states the limiter reaches by random driving, with
/// random limits, it is done within `SafeStop::max_cycles`.
#[test]
fn the_safe_stop_meets_its_bound_from_anywhere() {
    let strategy = (
        0.001..0.065f64,
        0.01..2.0f64,
        0.5..500.0f64,
        prop_oneof![Just(1e-3), Just(5e-3), 1e-4..5e-3f64],
        prop::collection::vec(-0.1..0.1f64, 1..300),
    );
    let mut runner = TestRunner::new(Config {
        cases: 1024,
        ..Config::default()
    });
    runner
        .run(&strategy, |(z, v, a, dt, drive)| {
            let l = ActuatorLimits {
                stroke_m: z,
                velocity_m_s: v,
                acceleration_m_s2: a,
                ..ActuatorLimits::default()
            };
            let limits = Limits {
                left: l,
                right: l,
                ..Limits::default()
            };
            let env = Envelope::new(&limits, dt);
            let axis = env.axis(Side::Left);
            let mut sp = Setpoint::ZERO;
            for r in drive {
                sp = axis.step(sp, r, 0.0).setpoint;
            }
            let mut stop = SafeStop::new(&env);
            stop.start([sp, Setpoint::ZERO]);
            let bound = SafeStop::max_cycles(&env);
            let mut n = 0;
            while !stop.is_done() {
                stop.step();
                n += 1;
                prop_assert!(n <= bound, "from {sp:?}: not done in {bound}");
            }
            Ok(())
        })
        .unwrap();
}
