//! Behaviour tests of the simulated device, driven by an in-test controller that
//! encodes frames with `Message::encode` on a virtual clock (no sleeping).

use std::f64::consts::PI;

use hisrig_model::his::{HisModel, HisParams};
use hisrig_model::Strokes;

use super::{SimDevice, SimDeviceConfig};
use crate::protocol::catalog::{Node, FEEDBACK_L, SETPOINT_L};
use crate::protocol::codec::DecodeError;
use crate::protocol::e2e::{frame_crc, CounterSender};
use crate::protocol::{
    Actuator, CommandCode, ControllerState, DeviceFaults, DeviceState, Frame, Message, Receiver,
    SimFaultKind, Status,
};

/// A minimal controller: one alive counter per message it sends, a receiver for
/// what the device sends, a virtual clock and logs of everything received.
struct Ctl {
    dev: SimDevice,
    tick_s: f64,
    ticks: u64,
    heartbeat: bool,
    counters: [CounterSender; 5],
    rx: Receiver,
    out: Vec<Frame>,
    /// Every frame the device sent, with the virtual time it came out.
    frames: Vec<(f64, Frame)>,
    /// Decoded feedback per actuator.
    feedback: [Vec<FeedbackSample>; 2],
    statuses: Vec<(f64, Status)>,
}

/// One decoded FEEDBACK frame: (arrival time, position, force).
type FeedbackSample = (f64, Option<f64>, Option<f64>);

const CMD: usize = 0;
const SP_L: usize = 1;
const SP_R: usize = 2;
const HB: usize = 3;
const SIM: usize = 4;

impl Ctl {
    fn new(cfg: SimDeviceConfig) -> Ctl {
        Ctl::with(cfg, HisParams::default(), 1e-3)
    }

    fn with(cfg: SimDeviceConfig, his: HisParams, tick_s: f64) -> Ctl {
        Ctl {
            dev: SimDevice::new(cfg, his).unwrap(),
            tick_s,
            ticks: 0,
            heartbeat: true,
            counters: [CounterSender::default(); 5],
            rx: Receiver::new(Node::Controller),
            out: Vec::with_capacity(64),
            frames: Vec::new(),
            feedback: [Vec::new(), Vec::new()],
            statuses: Vec::new(),
        }
    }

    fn t(&self) -> f64 {
        self.ticks as f64 * self.tick_s
    }

    fn encode(&mut self, msg: Message) -> Frame {
        let slot = match msg {
            Message::Command(_) => CMD,
            Message::Setpoint {
                actuator: Actuator::Left,
                ..
            } => SP_L,
            Message::Setpoint { .. } => SP_R,
            Message::Heartbeat(_) => HB,
            _ => SIM,
        };
        msg.encode(self.counters[slot].advance()).unwrap()
    }

    fn send(&mut self, msg: Message) {
        let f = self.encode(msg);
        self.dev.receive(self.t(), &f);
    }

    fn command(&mut self, code: CommandCode) {
        self.send(Message::Command(code));
    }

    fn sim_fault(&mut self, kind: SimFaultKind, active: bool, value: i32) {
        self.send(Message::SimFault {
            kind,
            active,
            value,
        });
    }

    fn setpoint_msg(actuator: Actuator, position_m: f64) -> Message {
        Message::Setpoint {
            actuator,
            position_m,
            velocity_m_s: None,
        }
    }

    fn setpoints(&mut self, p: [f64; 2]) {
        self.send(Ctl::setpoint_msg(Actuator::Left, p[0]));
        self.send(Ctl::setpoint_msg(Actuator::Right, p[1]));
    }

    /// Moves the clock one tick, lets the device run to it, reads what it sent and
    /// sends the heartbeat when due (every 20 ms).
    fn tick(&mut self) {
        self.ticks += 1;
        let t = self.t();
        self.out.clear();
        self.dev.advance(t, &mut self.out);
        let sent: Vec<Frame> = self.out.drain(..).collect();
        for f in sent {
            self.frames.push((t, f));
            match self.rx.accept(&f) {
                Ok((
                    Message::Feedback {
                        actuator,
                        position_m,
                        force_n,
                    },
                    _,
                )) => self.feedback[actuator.index()].push((t, position_m, force_n)),
                Ok((Message::Status(s), _)) => self.statuses.push((t, s)),
                _ => {}
            }
        }
        let hb_ticks = (0.020 / self.tick_s).round() as u64;
        if self.heartbeat && self.ticks % hb_ticks == 1 % hb_ticks {
            self.send(Message::Heartbeat(ControllerState::Running));
        }
    }

    /// Runs `duration_s`, sending the setpoints `sp(t)` every tick when it gives some.
    fn run(&mut self, duration_s: f64, mut sp: impl FnMut(f64) -> Option<[f64; 2]>) {
        let n = (duration_s / self.tick_s).round() as u64;
        for _ in 0..n {
            self.tick();
            if let Some(p) = sp(self.t()) {
                self.setpoints(p);
            }
        }
    }

    fn last_status(&self) -> Status {
        self.statuses.last().expect("a STATUS was received").1
    }

    fn enable(&mut self) {
        self.tick();
        self.setpoints([0.0, 0.0]);
        self.command(CommandCode::Enable);
        assert_eq!(self.dev.state(), DeviceState::Enabled);
    }
}

fn quiet() -> SimDeviceConfig {
    SimDeviceConfig {
        load_cell_noise_n: 0.0,
        ..Default::default()
    }
}

/// First-harmonic amplitude and phase (rad) of samples `x(t)` at frequency `f`,
/// over a whole number of cycles.
fn harmonic(samples: &[(f64, f64)], f_hz: f64) -> (f64, f64) {
    let w = 2.0 * PI * f_hz;
    let (mut s, mut c) = (0.0, 0.0);
    for &(t, x) in samples {
        s += x * (w * t).sin();
        c += x * (w * t).cos();
    }
    let n = samples.len() as f64;
    let (a, b) = (2.0 * s / n, 2.0 * c / n);
    // x = a sin + b cos = amp sin(wt + phase)
    ((a * a + b * b).sqrt(), b.atan2(a))
}

#[test]
fn step_response_has_the_dead_time_then_a_second_order_response() {
    let cfg = SimDeviceConfig::default();
    let (tau, zeta, fnat) = (cfg.delay_s, cfg.damping_ratio, cfg.natural_freq_hz);
    // Tick at the internal rate so every step is observed.
    let mut c = Ctl::with(cfg, HisParams::default(), 0.5e-3);
    c.enable();
    c.run(0.05, |_| Some([0.0, 0.0]));
    let t0 = c.t();
    let step_m = 1e-3;
    let mut trace = Vec::new();
    for _ in 0..600 {
        c.setpoints([step_m, 0.0]);
        c.tick();
        trace.push((c.t() - t0, c.dev.actuator_positions_m()[0]));
    }
    // Nothing moves for tau.
    for &(t, x) in &trace {
        if t <= tau + 1e-9 {
            assert_eq!(x, 0.0, "moved at {t} s, before the delay");
        }
    }
    assert!(
        trace.iter().any(|&(t, x)| t <= tau + 0.6e-3 && x > 0.0),
        "moves right after tau"
    );
    // Then a second-order response: peak overshoot exp(-pi zeta / sqrt(1 - zeta^2))
    // (4.6 % at zeta 0.7) at the damped half period after the delay.
    let (t_peak, x_peak) =
        trace
            .iter()
            .copied()
            .fold((0.0, f64::MIN), |m, p| if p.1 > m.1 { p } else { m });
    let expected_os = (-PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
    let os = x_peak / step_m - 1.0;
    assert!((os - expected_os).abs() < 0.002, "overshoot {os}");
    assert!((0.044..0.048).contains(&os), "about 4.6 %: {os}");
    let wd = 2.0 * PI * fnat * (1.0 - zeta * zeta).sqrt();
    assert!(
        (t_peak - (tau + PI / wd)).abs() <= 0.6e-3,
        "peak at {t_peak} s"
    );
    // Settles: within 0.1 % after 0.2 s.
    for &(t, x) in &trace {
        if t > 0.2 {
            assert!((x / step_m - 1.0).abs() < 1e-3, "at {t} s: {x}");
        }
    }
    // The position sensor reports the same, to the signal's 1 um.
    let (_, p, f) = *c.feedback[0].last().unwrap();
    assert!((p.unwrap() - step_m).abs() <= 1e-6);
    assert!(f.is_some());
}

#[test]
fn a_10_hz_sine_lags_by_the_delay_plus_the_servo_phase() {
    let cfg = quiet();
    let (tau, zeta, fnat) = (cfg.delay_s, cfg.damping_ratio, cfg.natural_freq_hz);
    let mut c = Ctl::new(cfg);
    c.enable();
    let (f, a) = (10.0, 2e-3);
    let sine = move |t: f64| a * (2.0 * PI * f * t).sin();
    c.run(0.5, |t| Some([sine(t), 0.0]));
    let mut samples = Vec::new();
    for _ in 0..1000 {
        c.tick();
        samples.push((c.t(), c.dev.actuator_positions_m()[0]));
        c.setpoints([sine(c.t()), 0.0]);
    }
    let (amp, phase) = harmonic(&samples, f);
    let lag_deg = -phase.to_degrees();
    // The setpoint is the sine sampled every tick and held: half a tick of delay.
    let r = f / fnat;
    let servo_deg = (2.0 * zeta * r).atan2(1.0 - r * r).to_degrees();
    let expected = 360.0 * f * (tau + c.tick_s / 2.0) + servo_deg;
    assert!(
        (lag_deg - expected).abs() < 0.3,
        "lag {lag_deg} deg, expected {expected}"
    );
    // The reference: "5 ms plus 40 Hz is about 38 degrees of lag at 10 Hz".
    assert!((lag_deg - 38.0).abs() < 3.0, "{lag_deg}");
    let gain = 1.0 / ((1.0 - r * r).powi(2) + (2.0 * zeta * r).powi(2)).sqrt();
    assert!((amp / a - gain).abs() < 0.01, "gain {}", amp / a);
}

#[test]
fn measured_forces_agree_with_the_his_model_driven_by_the_actuators() {
    let cfg = SimDeviceConfig::default();
    let (sigma, fc) = (cfg.load_cell_noise_n, cfg.load_cell_bandwidth_hz);
    let dt = 1.0 / cfg.internal_rate_hz;
    let mut c = Ctl::with(cfg, HisParams::default(), dt);
    let mut direct = HisModel::new(&HisParams::default()).unwrap();
    c.enable();
    let (f, a) = (1.0, 3e-3);
    let mut max_force = 0.0f64;
    let mut errors = Vec::new();
    let mut work_j = 0.0;
    let n = (3.0 / dt) as usize;
    for k in 0..n {
        let t = c.t();
        // Slow roll, faded in over the first second: z_R = -z_L.
        let env = (t.min(1.0) * PI / 2.0).sin().powi(2);
        let z = a * env * (2.0 * PI * f * t).sin();
        c.setpoints([z, -z]);
        let before = c.feedback[0].len();
        c.tick();
        let x = c.dev.actuator_positions_m();
        let v = c.dev.actuator_velocities_m_s();
        let out = direct.step(
            Strokes {
                z_l_m: x[0],
                z_r_m: x[1],
                v_l_m_s: v[0],
                v_r_m_s: v[1],
            },
            dt,
        );
        let direct_forces = [out.f_l_n, out.f_r_n];
        assert_eq!(out.f_l_n, c.dev.his_output().f_l_n);
        if c.feedback[0].len() > before && k as f64 * dt > 1.5 {
            for i in 0..2 {
                let (_, _, force) = *c.feedback[i].last().unwrap();
                errors.push(force.unwrap() - direct_forces[i]);
                max_force = max_force.max(direct_forces[i].abs());
                work_j += force.unwrap() * x[i];
            }
        }
    }
    // A roll spring: restoring force of roughly 1.9 MN/m times the stroke.
    assert!(max_force > 0.5 * 1.9e6 * a, "roll force {max_force} N");
    // A first-order lag's error is at most about |F| w / w_c; noise adds 5 sigma,
    // the 1 N resolution half a newton.
    let lag_bound = max_force * f / fc;
    let bound = lag_bound + 5.0 * sigma + 0.5;
    let worst = errors.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    assert!(worst < bound, "worst {worst} N, bound {bound} N");
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    assert!(mean.abs() < sigma, "mean error {mean}");
    // HIS convention: an upward stroke is resisted by a negative rod force.
    assert!(work_j < 0.0, "restoring");
}

#[test]
fn watchdog_holds_then_ramps_to_zero_in_fault_and_clear_fault_needs_setpoints() {
    let cfg = quiet();
    let (wd, hold, ramp_v, tau) = (
        cfg.watchdog_s,
        cfg.watchdog_hold_s,
        cfg.ramp_velocity_m_s,
        cfg.delay_s,
    );
    let mut c = Ctl::new(cfg);
    c.enable();
    let x0 = 2e-3;
    c.run(0.3, |_| Some([x0, -x0]));
    let t_last = c.t();
    // Setpoints stop; heartbeats go on.
    let mut trace = Vec::new();
    let mut t_trip = None;
    let ramp_time = x0 / ramp_v;
    let horizon = wd + hold + ramp_time + 0.15;
    for _ in 0..((horizon / c.tick_s) as usize) {
        c.tick();
        if t_trip.is_none() && c.dev.state() == DeviceState::Fault {
            t_trip = Some(c.t());
        }
        trace.push((c.t(), c.dev.actuator_positions_m()));
    }
    let t_trip = t_trip.expect("the watchdog trips");
    assert!(
        t_trip > t_last + wd && t_trip <= t_last + wd + 2e-3,
        "{t_trip}"
    );
    assert!(c.dev.faults().has(DeviceFaults::WATCHDOG));
    let s = c.last_status();
    assert_eq!(s.state, DeviceState::Fault);
    assert!(s.faults.has(DeviceFaults::WATCHDOG));
    assert_eq!(s.setpoint_age_ms, 255, "saturated");
    for &(t, x) in &trace {
        if t <= t_trip + hold + tau {
            assert!(
                (x[0] - x0).abs() < 1e-6 && (x[1] + x0).abs() < 1e-6,
                "held at {t}"
            );
        }
    }
    // Mid-ramp the speed is the ramp velocity, towards zero.
    let mid = t_trip + hold + tau + ramp_time / 2.0;
    let at = |t: f64| {
        trace
            .iter()
            .find(|p| p.0 >= t)
            .map(|p| p.1)
            .expect("in the trace")
    };
    let speed = (at(mid - 0.02)[0] - at(mid + 0.02)[0]) / 0.04;
    assert!((speed / ramp_v - 1.0).abs() < 0.05, "ramp speed {speed}");
    // At zero within wd + hold + ramp time (plus the servo's delay and settling).
    let end = trace.last().unwrap();
    assert!(end.0 <= t_last + horizon + 1e-9);
    assert!(
        end.1[0].abs() < 5e-6 && end.1[1].abs() < 5e-6,
        "{:?}",
        end.1
    );
    assert_eq!(c.dev.state(), DeviceState::Fault, "latched");

    // Clearing without a live setpoint stream is refused...
    c.command(CommandCode::ClearFault);
    assert_eq!(c.dev.state(), DeviceState::Fault);
    assert_eq!(c.dev.refused_commands(), 1);
    // ...and accepted once setpoints flow again.
    c.run(0.005, |_| Some([0.0, 0.0]));
    c.command(CommandCode::ClearFault);
    assert_eq!(c.dev.state(), DeviceState::Disabled);
    c.run(0.04, |_| Some([0.0, 0.0]));
    let s = c.last_status();
    assert_eq!(
        (s.state, s.faults),
        (DeviceState::Disabled, DeviceFaults(0))
    );
    assert!(s.setpoint_age_ms <= 1);
}

#[test]
fn lost_heartbeat_trips_while_enabled_only() {
    let cfg = quiet();
    let timeout = cfg.heartbeat_timeout_s;
    let mut c = Ctl::new(cfg);
    c.heartbeat = false;
    c.run(1.0, |_| Some([0.0, 0.0]));
    assert_eq!(
        c.dev.state(),
        DeviceState::Disabled,
        "not supervised when disabled"
    );
    c.command(CommandCode::Enable);
    let t_enable = c.t();
    c.run(timeout + 0.01, |_| Some([0.0, 0.0]));
    assert_eq!(c.dev.state(), DeviceState::Fault);
    assert!(c.dev.faults().has(DeviceFaults::HEARTBEAT_LOST));
    assert!(!c.dev.faults().has(DeviceFaults::WATCHDOG));
    assert!(c.t() > t_enable + timeout);
    c.heartbeat = true;
    c.run(0.03, |_| Some([0.0, 0.0]));
    c.command(CommandCode::ClearFault);
    assert_eq!(c.dev.state(), DeviceState::Disabled);
}

#[test]
fn e_stop_wins_immediately_enable_is_refused_and_clear_fault_disables() {
    let mut c = Ctl::new(quiet());
    c.enable();
    let sine = |t: f64| 3e-3 * (2.0 * PI * 5.0 * t).sin();
    c.run(0.3, |t| Some([sine(t), -sine(t)]));
    let v = c.dev.actuator_velocities_m_s();
    assert!(v[0].abs() > 0.01, "moving when the e-stop comes: {v:?}");
    c.command(CommandCode::EStop);
    assert_eq!(c.dev.state(), DeviceState::EStop);
    assert!(c.dev.faults().has(DeviceFaults::ESTOP));
    let held = c.dev.actuator_positions_m();
    c.run(0.1, |t| Some([sine(t), -sine(t)]));
    assert_eq!(c.dev.actuator_positions_m(), held, "locked where it was");
    assert_eq!(c.last_status().state, DeviceState::EStop);
    c.command(CommandCode::Enable);
    assert_eq!(c.dev.state(), DeviceState::EStop);
    assert_eq!(c.dev.refused_commands(), 1);
    c.command(CommandCode::ClearFault);
    assert_eq!(c.dev.state(), DeviceState::Disabled);
    assert_eq!(c.dev.faults(), DeviceFaults(0));
    c.run(0.1, |_| Some([0.0, 0.0]));
    let x = c.dev.actuator_positions_m();
    assert!((x[0] - held[0]).abs() < 1e-9, "Disabled holds where it was");
    c.command(CommandCode::Enable);
    assert_eq!(c.dev.state(), DeviceState::Enabled);
}

#[test]
fn disable_ramps_to_zero_then_reports_disabled() {
    let cfg = quiet();
    let ramp_v = cfg.ramp_velocity_m_s;
    let mut c = Ctl::new(cfg);
    c.enable();
    c.run(0.2, |_| Some([3e-3, 1e-3]));
    c.command(CommandCode::Disable);
    let t_disable = c.t();
    let mut t_disabled = None;
    for _ in 0..600 {
        c.tick();
        if t_disabled.is_none() && c.dev.state() == DeviceState::Disabled {
            t_disabled = Some(c.t());
        }
    }
    let t_disabled = t_disabled.expect("disabled after the ramp");
    let ramp = 3e-3 / ramp_v;
    assert!((t_disabled - t_disable - ramp).abs() < 2e-3, "{t_disabled}");
    let x = c.dev.actuator_positions_m();
    assert!(x[0].abs() < 1e-6 && x[1].abs() < 1e-6, "{x:?}");
    assert_eq!(c.dev.faults(), DeviceFaults(0), "a disable is no fault");
}

#[test]
fn a_setpoint_beyond_travel_is_clamped_and_faults() {
    let cfg = SimDeviceConfig {
        travel_limit_m: 0.005,
        ..quiet()
    };
    let limit = cfg.travel_limit_m;
    let mut c = Ctl::new(cfg);
    c.enable();
    let mut peak = 0.0f64;
    for _ in 0..300 {
        c.tick();
        c.setpoints([limit + 1e-3, 0.0]);
        peak = peak.max(c.dev.actuator_positions_m()[0]);
    }
    assert_eq!(c.dev.state(), DeviceState::Fault);
    assert!(c.dev.faults().has(DeviceFaults::TRAVEL_LIMIT_LEFT));
    assert!(!c.dev.faults().has(DeviceFaults::TRAVEL_LIMIT_RIGHT));
    assert!(peak <= limit * 1.05, "never far beyond the limit: {peak}");
    c.command(CommandCode::ClearFault);
    assert_eq!(
        c.dev.state(),
        DeviceState::Fault,
        "the setpoint is still bad"
    );
    c.run(0.01, |_| Some([0.0, 0.0]));
    c.command(CommandCode::ClearFault);
    assert_eq!(c.dev.state(), DeviceState::Disabled);
}

#[test]
fn corrupted_setpoints_are_counted_and_never_used_repeats_likewise() {
    let mut c = Ctl::new(quiet());
    c.enable();
    c.run(0.05, |_| Some([0.0, 0.0]));
    let n_bad = 300; // more than 255: the STATUS count wraps
    for k in 0..n_bad {
        c.tick();
        // A 5 mm setpoint with one bit flipped, then the genuine 0 mm one with the
        // same alive counter: no gap, so only the CRC error is counted.
        let counter = c.counters[SP_L].advance();
        let mut bad = Ctl::setpoint_msg(Actuator::Left, 5e-3)
            .encode(counter)
            .unwrap();
        bad.data_mut()[2 + k % 4] ^= 1 << (k % 8);
        let good = Ctl::setpoint_msg(Actuator::Left, 0.0)
            .encode(counter)
            .unwrap();
        c.dev.receive(c.t(), &bad);
        c.dev.receive(c.t(), &good);
        c.send(Ctl::setpoint_msg(Actuator::Right, 0.0));
    }
    c.run(0.03, |_| Some([0.0, 0.0]));
    assert!(c.dev.actuator_positions_m()[0].abs() < 1e-12, "never used");
    assert_eq!(c.dev.rx_stats().bad_crc, n_bad as u64);
    let s = c.last_status();
    assert_eq!(s.rx_crc_errors, (n_bad % 256) as u8);
    assert_eq!(s.rx_sequence_errors, 0);
    assert_eq!(s.state, DeviceState::Enabled);

    // Repeats: the same counter again, even with a new value, is refused.
    let n_rep = 7;
    for _ in 0..n_rep {
        c.tick();
        let counter = c.counters[SP_L].advance();
        for p in [0.0, 5e-3] {
            let f = Ctl::setpoint_msg(Actuator::Left, p)
                .encode(counter)
                .unwrap();
            c.dev.receive(c.t(), &f);
        }
        c.send(Ctl::setpoint_msg(Actuator::Right, 0.0));
    }
    c.run(0.03, |_| Some([0.0, 0.0]));
    assert!(c.dev.actuator_positions_m()[0].abs() < 1e-12, "never used");
    let s = c.last_status();
    assert_eq!(s.rx_sequence_errors, n_rep);
    assert_eq!(s.rx_crc_errors, (n_bad % 256) as u8);
    // A gap counts as one sequence error too (the frame after it is used).
    c.tick();
    c.counters[SP_L].advance();
    c.setpoints([0.0, 0.0]);
    c.run(0.03, |_| Some([0.0, 0.0]));
    assert_eq!(c.last_status().rx_sequence_errors, n_rep + 1);
}

#[test]
fn dropped_frames_follow_the_probability_and_sim_fault_is_exempt() {
    let mut c = Ctl::new(quiet());
    let p = 0.2;
    c.sim_fault(SimFaultKind::DropFrames, true, (p * 1e6) as i32);
    let n_s = 5.0;
    c.run(n_s, |_| Some([0.0, 0.0]));
    let expected = 2.0 * n_s * 1000.0; // FEEDBACK_L + FEEDBACK_R at 1 kHz
    let got = c.feedback[0].len() + c.feedback[1].len();
    let sd = (expected * p * (1.0 - p)).sqrt();
    let kept = expected * (1.0 - p);
    assert!((got as f64 - kept).abs() < 4.0 * sd, "{got} of {expected}");
    // Received frames: setpoints and heartbeats.
    let sent = 2.0 * n_s * 1000.0 + n_s / 0.02;
    let accepted = c.dev.rx_stats().accepted as f64 - 1.0; // the SIM_FAULT
    let sd = (sent * p * (1.0 - p)).sqrt();
    assert!(
        (accepted - sent * (1.0 - p)).abs() < 4.0 * sd,
        "{accepted} of {sent}"
    );
    // Drop everything; the SIM_FAULT that ends it still gets through.
    c.sim_fault(SimFaultKind::DropFrames, true, 1_000_000);
    c.run(0.1, |_| Some([0.0, 0.0]));
    let n = c.frames.len();
    c.run(0.1, |_| Some([0.0, 0.0]));
    assert_eq!(c.frames.len(), n, "all dropped");
    c.sim_fault(SimFaultKind::DropFrames, false, 0);
    c.run(0.1, |_| Some([0.0, 0.0]));
    assert!(c.frames.len() >= n + 200);
}

#[test]
fn added_latency_shifts_every_frame_by_the_latency() {
    let tick = 0.5e-3;
    let run = |latency_us: i32| {
        let mut c = Ctl::with(SimDeviceConfig::default(), HisParams::default(), tick);
        c.dev
            .set_fault(SimFaultKind::AddLatency, latency_us > 0, latency_us);
        c.enable();
        c.run(0.3, |t| Some([1e-3 * (2.0 * PI * 3.0 * t).sin(), 0.0]));
        c.frames
    };
    let base = run(0);
    let late = run(2500);
    assert!(base.len() > 600);
    // The same frames, in the same order, each 2.5 ms later.
    for (a, b) in base.iter().zip(&late) {
        assert_eq!(a.1, b.1);
        assert!((b.0 - a.0 - 2.5e-3).abs() < 1e-9, "{} -> {}", a.0, b.0);
    }
    assert!(late.len() < base.len() && late.len() + 20 > base.len());
    // Feedback comes out every period, whatever the latency.
    let fb: Vec<f64> = late
        .iter()
        .filter(|f| f.1.id() == FEEDBACK_L.id)
        .map(|f| f.0)
        .collect();
    assert!(fb.windows(2).all(|w| (w[1] - w[0] - 1e-3).abs() < 1e-9));
    assert!((fb[0] - (1e-3 + 2.5e-3)).abs() < 1e-9);
}

#[test]
fn frozen_sensor_holds_its_values_while_the_actuator_moves() {
    let mut c = Ctl::new(SimDeviceConfig::default());
    c.enable();
    let sine = |t: f64| 2e-3 * (2.0 * PI * 2.0 * t).sin();
    c.run(0.3, |t| Some([sine(t), -sine(t)]));
    c.sim_fault(SimFaultKind::FreezeSensor, true, 1);
    c.run(0.002, |t| Some([sine(t), -sine(t)]));
    let from = c.feedback[0].len();
    let true_before = c.dev.actuator_positions_m()[0];
    c.run(0.3, |t| Some([sine(t), -sine(t)]));
    let frozen = c.feedback[0][from..].to_vec();
    assert!(frozen.len() >= 290);
    assert!(frozen
        .iter()
        .all(|f| f.1 == frozen[0].1 && f.2 == frozen[0].2));
    assert!(
        frozen[0].1.is_some() && frozen[0].2.is_some(),
        "still flagged valid"
    );
    assert!((c.dev.actuator_positions_m()[0] - true_before).abs() > 1e-4);
    let right = &c.feedback[1][from..];
    assert!(right.iter().any(|f| f.1 != right[0].1), "right not frozen");
    c.sim_fault(SimFaultKind::FreezeSensor, false, 0);
    let from = c.feedback[0].len();
    c.run(0.05, |t| Some([sine(t), -sine(t)]));
    let thawed = &c.feedback[0][from..];
    assert!(thawed.iter().any(|f| f.1 != frozen[0].1));
}

#[test]
fn force_bias_shifts_both_forces_and_zeroing_removes_it_when_disabled() {
    let make = || {
        let mut c = Ctl::new(SimDeviceConfig::default());
        c.enable();
        c
    };
    let (mut a, mut b) = (make(), make());
    b.sim_fault(SimFaultKind::ForceBias, true, 1500);
    a.sim_fault(SimFaultKind::ForceBias, false, 0);
    let sine = |t: f64| 2e-3 * (2.0 * PI * 2.0 * t).sin();
    a.run(0.3, |t| Some([sine(t), -sine(t)]));
    b.run(0.3, |t| Some([sine(t), -sine(t)]));
    for i in 0..2 {
        for (fa, fb) in a.feedback[i].iter().zip(&b.feedback[i]).skip(5) {
            let d = fb.2.unwrap() - fa.2.unwrap();
            assert!((d - 1500.0).abs() <= 1.0, "shift {d}");
        }
    }
    // Zeroing is refused while enabled, accepted when disabled at rest.
    b.command(CommandCode::ZeroLoadCells);
    assert_eq!(b.dev.refused_commands(), 1);
    b.command(CommandCode::Disable);
    b.run(0.5, |_| None);
    assert_eq!(b.dev.state(), DeviceState::Disabled);
    b.command(CommandCode::ZeroLoadCells);
    b.run(0.01, |_| None);
    let f = b.dev.measured_forces_n();
    assert!(f[0].abs() < 30.0 && f[1].abs() < 30.0, "{f:?}");
}

#[test]
fn a_force_beyond_the_load_cell_range_faults_even_when_disabled() {
    let mut c = Ctl::new(quiet());
    c.run(0.01, |_| None);
    c.sim_fault(SimFaultKind::ForceBias, true, 70_000);
    c.run(0.03, |_| None);
    assert_eq!(c.dev.state(), DeviceState::Fault);
    let f = c.dev.faults();
    assert!(f.has(DeviceFaults::FORCE_OVERLOAD_LEFT) && f.has(DeviceFaults::FORCE_OVERLOAD_RIGHT));
    // Saturated at the range, sent within the signal range.
    assert_eq!(c.feedback[0].last().unwrap().2, Some(60_000.0));
    c.command(CommandCode::ClearFault);
    assert_eq!(c.dev.state(), DeviceState::Fault);
    c.sim_fault(SimFaultKind::ForceBias, false, 0);
    c.run(0.01, |_| None);
    c.command(CommandCode::ClearFault);
    assert_eq!(c.dev.state(), DeviceState::Disabled);
}

#[test]
fn silence_sends_nothing_and_resumes_with_a_counter_gap() {
    let mut c = Ctl::new(SimDeviceConfig::default());
    c.run(0.1, |_| Some([0.0, 0.0]));
    c.sim_fault(SimFaultKind::Silence, true, 0);
    let n = c.frames.len();
    c.run(0.2, |_| Some([0.0, 0.0]));
    assert_eq!(c.frames.len(), n, "nothing at all");
    // Still listening while silent.
    c.command(CommandCode::Enable);
    assert_eq!(c.dev.state(), DeviceState::Enabled);
    c.sim_fault(SimFaultKind::Silence, false, 0);
    let lost_before = c.rx.stats().lost;
    c.run(0.05, |_| Some([0.0, 0.0]));
    assert!(c.frames.len() > n + 90);
    assert!(c.rx.stats().lost > lost_before, "the receiver sees a gap");
}

#[test]
fn corrupt_crc_makes_sent_frames_fail_to_decode() {
    let mut c = Ctl::new(SimDeviceConfig {
        corrupt_crc_probability: 1.0,
        ..Default::default()
    });
    c.run(0.1, |_| None);
    assert!(c.frames.len() > 200);
    for (_, f) in &c.frames {
        assert!(matches!(
            Message::decode(f),
            Err(DecodeError::BadCrc { .. })
        ));
    }
    c.sim_fault(SimFaultKind::CorruptCrc, true, 100_000);
    let n = c.frames.len();
    c.run(5.0, |_| None);
    let total = (c.frames.len() - n) as f64;
    let bad = c.frames[n..]
        .iter()
        .filter(|f| Message::decode(&f.1).is_err())
        .count() as f64;
    let sd = (total * 0.1 * 0.9).sqrt();
    assert!((bad - 0.1 * total).abs() < 4.0 * sd, "{bad} of {total}");
}

#[test]
fn hydraulic_limits_are_reported_but_never_latch_a_fault() {
    // A low mean pressure: the expanding-side accumulator empties within a few mm.
    let his = HisParams {
        mean_pressure_pa: 4.2e6,
        ..HisParams::default()
    };
    let mut c = Ctl::with(quiet(), his, 1e-3);
    c.enable();
    // Out to 12 mm of roll and back over one second.
    let env = |t: f64| (t.min(1.0) * PI).sin().powi(2);
    c.run(1.0, |t| Some([12e-3 * env(t), -12e-3 * env(t)]));
    assert!(
        c.statuses
            .iter()
            .any(|s| s.1.faults.has(DeviceFaults::HYDRAULIC_LIMIT)),
        "reported"
    );
    assert!(c.statuses.iter().all(|s| s.1.state == DeviceState::Enabled));
    c.run(0.5, |_| Some([0.0, 0.0]));
    assert!(!c.last_status().faults.has(DeviceFaults::HYDRAULIC_LIMIT));
    assert_eq!(c.dev.state(), DeviceState::Enabled);
}

#[test]
fn same_seed_same_frames_other_seed_other_noise() {
    let run = |seed: u64| {
        let mut c = Ctl::new(SimDeviceConfig {
            seed,
            drop_probability: 0.05,
            corrupt_crc_probability: 0.05,
            ..Default::default()
        });
        c.enable();
        c.run(0.5, |t| Some([2e-3 * (2.0 * PI * 4.0 * t).sin(), 0.0]));
        c.frames
    };
    let a = run(7);
    assert_eq!(a, run(7));
    assert_ne!(a, run(8));
}

#[test]
fn starting_up_with_faults_from_the_config() {
    let text = "[simdev]\nfrozen_sensor_right = true\nforce_bias_n = 250.0\n\
                load_cell_noise_n = 0.0\nadded_latency_s = 0.004\n";
    let (cfg, his) = SimDeviceConfig::from_toml_str(text).unwrap();
    let mut c = Ctl::with(cfg, his, 1e-3);
    c.enable();
    c.run(0.3, |t| Some([2e-3 * (2.0 * PI * 2.0 * t).sin(); 2]));
    assert!((c.feedback[0][0].0 - 5e-3).abs() < 1e-9, "4 ms late");
    let right = &c.feedback[1];
    assert!(right.iter().all(|f| f.1 == Some(0.0) && f.2 == Some(250.0)));
    assert!(c.feedback[0].iter().any(|f| f.1 != Some(0.0)));
}

#[test]
fn untrusted_input_never_panics() {
    let mut dev = SimDevice::new(SimDeviceConfig::default(), HisParams::default()).unwrap();
    let mut out = Vec::new();
    let mut seed = 0x1234_5678_9abc_def0u64;
    let mut next = || {
        // xorshift64: a fixed, dependency-free stream of junk.
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    };
    let ids = [
        0x010u16, 0x100, 0x101, 0x180, 0x300, 0x310, 0x7F0, 0x123, 0x7FF,
    ];
    for k in 0..20_000u64 {
        let r = next();
        let id = ids[(r % ids.len() as u64) as usize];
        let len = ((r >> 8) % 9) as usize;
        let bytes = next().to_le_bytes();
        let mut f = Frame::new(id, &bytes[..len]).unwrap();
        // Half of them with a correct CRC, so they reach the range checks.
        if r & (1 << 20) != 0 && len > 0 {
            let crc = frame_crc(id, f.data());
            f.data_mut()[0] = crc;
        }
        let t = match k % 1000 {
            0 => f64::NAN,
            1 => f64::INFINITY,
            2 => -1.0,
            _ => k as f64 * 1e-4,
        };
        dev.receive(t, &f);
        if k % 5 == 0 {
            out.clear();
            dev.advance(t, &mut out);
        }
    }
    for (kind, v) in [
        (SimFaultKind::AddLatency, i32::MIN),
        (SimFaultKind::AddLatency, i32::MAX),
        (SimFaultKind::ForceBias, i32::MIN),
        (SimFaultKind::DropFrames, -5),
        (SimFaultKind::FreezeSensor, -1),
    ] {
        dev.set_fault(kind, true, v);
        dev.advance(dev.time_s() + 0.05, &mut out);
    }
    assert!(!dev.faults().has(DeviceFaults::INTERNAL));
}

#[test]
fn setpoints_before_enable_do_not_move_the_actuators() {
    let mut c = Ctl::new(quiet());
    c.run(0.1, |_| Some([4e-3, 4e-3]));
    assert_eq!(c.dev.actuator_positions_m(), [0.0, 0.0]);
    c.command(CommandCode::Enable);
    c.run(0.02, |_| None);
    assert!(
        c.dev.actuator_positions_m()[0].abs() < 1e-12,
        "bumpless enable"
    );
    // A setpoint sent under the wrong identifier's CRC never counts either.
    let f = Ctl::setpoint_msg(Actuator::Left, 4e-3).encode(0).unwrap();
    let moved = Frame::new(SETPOINT_L.id + 1, f.data()).unwrap();
    c.dev.receive(c.t(), &moved);
    assert!(c.dev.rx_stats().bad_crc >= 1);
}

mod allocation {
    //! The counting global allocator (per thread), shared by the no-allocation tests.
    hisrig_alloc_count::install!();
    pub use hisrig_alloc_count::count;
}

#[test]
fn receive_and_advance_do_not_allocate() {
    let mut dev = SimDevice::new(
        SimDeviceConfig {
            drop_probability: 0.01,
            corrupt_crc_probability: 0.01,
            added_latency_s: 0.1,
            ..Default::default()
        },
        HisParams::default(),
    )
    .unwrap();
    let mut out = Vec::with_capacity(256);
    let mut counters = [CounterSender::default(); 5];
    let before = allocation::count();
    let mut send = |dev: &mut SimDevice, t: f64, slot: usize, msg: Message| {
        let f = msg.encode(counters[slot].advance()).unwrap();
        dev.receive(t, &f);
    };
    for k in 1..=3000u64 {
        let t = k as f64 * 1e-3;
        out.clear();
        dev.advance(t, &mut out);
        if k % 20 == 1 {
            send(
                &mut dev,
                t,
                HB,
                Message::Heartbeat(ControllerState::Running),
            );
        }
        let p = 2e-3 * (t * 20.0).sin();
        send(&mut dev, t, SP_L, Ctl::setpoint_msg(Actuator::Left, p));
        send(&mut dev, t, SP_R, Ctl::setpoint_msg(Actuator::Right, -p));
        let cmd = match k {
            10 => Some(CommandCode::Enable),
            1000 => Some(CommandCode::EStop),
            1100 => Some(CommandCode::ClearFault),
            1200 => Some(CommandCode::Enable),
            2000 => Some(CommandCode::Disable),
            _ => None,
        };
        if let Some(code) = cmd {
            send(&mut dev, t, CMD, Message::Command(code));
        }
        if k == 1500 {
            dev.set_fault(SimFaultKind::FreezeSensor, true, 3);
            dev.set_fault(SimFaultKind::ForceBias, true, 100);
        }
    }
    assert_eq!(allocation::count() - before, 0, "allocations in the loop");
}
