//! Helpers of the recorder tests: synthetic samples and events, 1 kHz real-time pacing,
//! the Python `mcap` reader (`tests/read_mcap.py`) and the Rust `mcap` linear reader.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::f64::consts::TAU;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use hisrig_drivers::device::{BusState, LinkDiagnostics};
use hisrig_drivers::protocol::DeviceFaults;
use hisrig_runtime::record::topics::{
    HisPressures, LoopTiming, Measured, ProgramPosition, RigState, Setpoint,
};
use hisrig_runtime::record::{Event, EventKind, Sample};
use serde_json::Value;

/// Loop period, seconds.
pub const PERIOD_S: f64 = 1e-3;

/// The values of one synthetic cycle, flat, as the tests compare them with what
/// is read back (independently of the recorder's own types).
#[derive(Clone, Copy, Debug)]
pub struct Synth {
    pub cycle: u64,
    pub t_s: f64,
    pub requested_m: [f64; 2],
    pub setpoint_m: [f64; 2],
    pub setpoint_velocity_m_s: [f64; 2],
    pub measured_position_m: [f64; 2],
    pub measured_force_n: [f64; 2],
    pub feedback_age_s: [f64; 2],
    pub pressures_pa: [f64; 6],
    pub run_state: u8,
    pub device_state: u8,
    pub device_faults: u16,
    pub motion: u8,
    pub segment: u32,
    pub freq_hz: f64,
    pub segment_t_s: f64,
    pub wake_latency_s: f64,
    pub compute_s: f64,
    pub overruns: u64,
    pub rx_accepted: u64,
    pub rx_refused: u64,
    pub rx_lost: u64,
    pub tx_queue_full: u64,
    pub tx_errors: u64,
    pub rx_errors: u64,
    pub error_frames: u64,
    pub foreign_frames: u64,
    pub bus_state: u8,
    pub queue_full_drops: u64,
}

impl Synth {
    /// The recorder's sample of these values.
    pub fn sample(&self) -> Sample {
        let (c, t) = (self.cycle, self.t_s);
        Sample {
            setpoint: Setpoint::new(
                c,
                t,
                self.requested_m,
                self.setpoint_m,
                self.setpoint_velocity_m_s,
            ),
            measured: Measured::new(
                c,
                t,
                self.measured_position_m,
                self.measured_force_n,
                self.feedback_age_s,
                self.setpoint_m,
            ),
            pressures: HisPressures::new(c, t, self.pressures_pa),
            state: RigState::new(
                c,
                t,
                self.run_state,
                self.device_state,
                self.device_faults,
                ProgramPosition {
                    motion: self.motion,
                    segment: self.segment,
                    freq_hz: self.freq_hz,
                    segment_t_s: self.segment_t_s,
                },
            ),
            timing: LoopTiming::new(
                c,
                t,
                self.wake_latency_s,
                self.compute_s,
                self.overruns,
                &LinkDiagnostics {
                    rx_accepted: self.rx_accepted,
                    rx_refused: self.rx_refused,
                    rx_lost: self.rx_lost,
                    tx_queue_full: self.tx_queue_full,
                    tx_errors: self.tx_errors,
                    rx_errors: self.rx_errors,
                    error_frames: self.error_frames,
                    foreign_frames: self.foreign_frames,
                    bus: BusState::ALL[usize::from(self.bus_state)],
                    ..LinkDiagnostics::default()
                },
                self.queue_full_drops,
            ),
            hpu: None,
            program: (),
        }
    }
}

/// A deterministic synthetic cycle: a 1.5 Hz roll clipped at 10 mm, no feedback
/// (NaN) for the first three cycles, a watchdog fault now and then.
pub fn synth(cycle: u64) -> Synth {
    let t = cycle as f64 * PERIOD_S;
    let w = TAU * 1.5;
    let req = 0.012 * (w * t).sin();
    let sp = req.clamp(-0.010, 0.010);
    let v = if req.abs() < 0.010 {
        0.012 * w * (w * t).cos()
    } else {
        0.0
    };
    let no_feedback = cycle < 3;
    let nan2 = [f64::NAN; 2];
    Synth {
        cycle,
        t_s: t,
        requested_m: [req, -req],
        setpoint_m: [sp, -sp],
        setpoint_velocity_m_s: [v, -v],
        measured_position_m: if no_feedback {
            nan2
        } else {
            [sp - 1e-4, -sp + 1e-4]
        },
        measured_force_n: if no_feedback {
            nan2
        } else {
            [1500.0 * (w * t).sin(), -1500.0 * (w * t).sin()]
        },
        feedback_age_s: if no_feedback { nan2 } else { [0.0012, 0.0013] },
        pressures_pa: [
            2.0e5 + 1.0e4 * (w * t).sin(),
            2.0e5 - 1.0e4 * (w * t).sin(),
            2.0e5 - 1.0e4 * (w * t).sin(),
            2.0e5 + 1.0e4 * (w * t).sin(),
            1.9e5,
            if cycle.is_multiple_of(2) {
                1.8e5
            } else {
                f64::NAN
            },
        ],
        run_state: if cycle < 100 { 1 } else { 2 },
        device_state: 1,
        device_faults: if cycle % 5000 >= 4990 {
            DeviceFaults::WATCHDOG
        } else {
            0
        },
        motion: 1,
        segment: (cycle / 2000) as u32,
        freq_hz: 1.5,
        segment_t_s: (cycle % 2000) as f64 * 1e-3,
        wake_latency_s: 1e-5 * (cycle % 7) as f64,
        compute_s: 2e-5 + 1e-7 * (cycle % 13) as f64,
        overruns: cycle / 10_000,
        rx_accepted: cycle * 2,
        rx_refused: cycle / 1000,
        rx_lost: cycle / 3000,
        tx_queue_full: 0,
        tx_errors: 0,
        rx_errors: 0,
        error_frames: cycle / 4000,
        foreign_frames: 0,
        bus_state: 0,
        queue_full_drops: 0,
    }
}

/// The synthetic event of `cycle`, if it has one: a state change at 100, an info every
/// 1000 cycles.
pub fn synth_event(cycle: u64) -> Option<Event> {
    let t = cycle as f64 * PERIOD_S;
    if cycle == 100 {
        Some(Event::new(
            t,
            cycle,
            EventKind::StateChange,
            "armed -> running",
        ))
    } else if cycle.is_multiple_of(1000) {
        let mut e = Event::new(t, cycle, EventKind::Info, "");
        use std::fmt::Write as _;
        write!(e.text, "segment {} at {:.3} s", cycle / 2000, t).unwrap();
        Some(e)
    } else {
        None
    }
}

/// Sleeps until `start + cycle` periods (absolute deadlines, no drift).
pub fn wait_for_cycle(start: Instant, cycle: u64) {
    let deadline = start + Duration::from_secs_f64(cycle as f64 * PERIOD_S);
    let now = Instant::now();
    if deadline > now {
        std::thread::sleep(deadline - now);
    }
}

/// Reads `path` with `tests/read_mcap.py` (the Python `mcap` package) and returns its JSON
/// summary. Fails (never skips) when python3 or the package is missing.
pub fn read_with_python(path: &Path) -> Value {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/read_mcap.py");
    let out = Command::new("python3")
        .arg(script)
        .arg(path)
        .output()
        .unwrap_or_else(|e| panic!("cannot run python3 ({e}): the recorder tests need Python 3"));
    let stderr = String::from_utf8_lossy(&out.stderr);
    match out.status.code() {
        Some(0) => {}
        Some(3) => panic!(
            "the Python `mcap` package is missing: install it with \
             `python3 -m pip install mcap` (./run-tests does)\n{stderr}"
        ),
        _ => panic!(
            "read_mcap.py failed on {}: {}\n{stderr}",
            path.display(),
            out.status
        ),
    }
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("read_mcap.py printed no JSON ({e}):\n{stderr}"))
}

/// What the Rust `mcap` crate's linear reader finds.
#[derive(Debug, Default)]
pub struct Linear {
    /// Messages per topic.
    pub counts: BTreeMap<String, u64>,
    /// Highest sequence (cycle) per topic.
    pub last_sequence: BTreeMap<String, u32>,
    /// Sequence gaps per topic.
    pub gaps: BTreeMap<String, u64>,
    /// The error that stopped the read (a truncated file), if any.
    pub error: Option<String>,
}

/// Reads every message of `path` with `mcap::MessageStream`, stopping at the first error.
pub fn read_linear(path: &Path) -> Linear {
    let bytes = std::fs::read(path).unwrap();
    let mut out = Linear::default();
    let stream = match mcap::MessageStream::new(&bytes) {
        Ok(s) => s,
        Err(e) => {
            out.error = Some(e.to_string());
            return out;
        }
    };
    for m in stream {
        match m {
            Ok(m) => {
                let topic = m.channel.topic.clone();
                if let Some(&last) = out.last_sequence.get(&topic) {
                    if m.sequence != last.wrapping_add(1) {
                        *out.gaps.entry(topic.clone()).or_default() += 1;
                    }
                }
                out.last_sequence.insert(topic.clone(), m.sequence);
                *out.counts.entry(topic).or_default() += 1;
            }
            Err(e) => {
                out.error = Some(e.to_string());
                break;
            }
        }
    }
    out
}

/// Asserts that a decoded message of `topic` holds the values of `s` (a few fields per
/// topic, compared exactly: JSON round-trips f64; NaN fields must be absent).
pub fn assert_message_matches(topic: &str, msg: &Value, s: &Synth) {
    let num = |key: &str| -> Option<f64> {
        let v = msg.get(key)?;
        assert!(v.is_number(), "{topic}.{key} = {v}");
        v.as_f64()
    };
    let same = |key: &str, want: f64| {
        let got = num(key);
        if want.is_nan() {
            assert_eq!(
                got, None,
                "{topic}.{key}: an unknown value must be left out"
            );
        } else {
            assert_eq!(got, Some(want), "{topic}.{key} at cycle {}", s.cycle);
        }
    };
    assert_eq!(msg["cycle"].as_u64(), Some(s.cycle), "{topic}.cycle");
    same("t_s", s.t_s);
    match topic {
        "/rig/setpoint" => {
            same("requested_left_m", s.requested_m[0]);
            same("requested_right_m", s.requested_m[1]);
            same("setpoint_left_m", s.setpoint_m[0]);
            same("setpoint_right_m", s.setpoint_m[1]);
            same("setpoint_velocity_left_m_s", s.setpoint_velocity_m_s[0]);
        }
        "/rig/measured" => {
            same("position_left_m", s.measured_position_m[0]);
            same("force_right_n", s.measured_force_n[1]);
            same("feedback_age_left_s", s.feedback_age_s[0]);
        }
        "/his/pressures" => {
            same("p_ul_pa", s.pressures_pa[0]);
            same("p_lr_pa", s.pressures_pa[3]);
            same("p_g2_pa", s.pressures_pa[5]);
        }
        "/rig/state" => {
            assert_eq!(msg["run_state"].as_u64(), Some(s.run_state as u64));
            let run = match s.run_state {
                1 => "armed",
                2 => "running",
                _ => "?",
            };
            assert_eq!(msg["run_state_name"], run);
            assert_eq!(msg["device_state_name"], "enabled");
            assert_eq!(msg["device_faults"].as_u64(), Some(s.device_faults as u64));
            let names: Vec<&str> = if s.device_faults & DeviceFaults::WATCHDOG != 0 {
                vec!["setpoint watchdog"]
            } else {
                vec![]
            };
            assert_eq!(msg["device_fault_names"], serde_json::json!(names));
            assert_eq!(msg["motion_name"], "roll");
            assert_eq!(msg["segment"].as_u64(), Some(s.segment as u64));
            same("freq_hz", s.freq_hz);
            same("segment_t_s", s.segment_t_s);
        }
        "/loop/timing" => {
            same("wake_latency_s", s.wake_latency_s);
            same("compute_s", s.compute_s);
            assert_eq!(msg["overruns"].as_u64(), Some(s.overruns));
            assert_eq!(msg["rx_accepted"].as_u64(), Some(s.rx_accepted));
            assert_eq!(msg["rx_lost"].as_u64(), Some(s.rx_lost));
            assert_eq!(msg["error_frames"].as_u64(), Some(s.error_frames));
            assert_eq!(msg["bus_state_name"], "active");
        }
        other => panic!("unexpected topic {other}"),
    }
}

/// The five per-sample topics and their schema names.
pub const SAMPLE_TOPICS: [(&str, &str); 5] = [
    ("/rig/setpoint", "hisrig.Setpoint"),
    ("/rig/measured", "hisrig.Measured"),
    ("/his/pressures", "hisrig.HisPressures"),
    ("/rig/state", "hisrig.RigState"),
    ("/loop/timing", "hisrig.LoopTiming"),
];
