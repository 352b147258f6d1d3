//! The real sweep program (`hisrig::programs::sweep::SweepProgram`) in the real
//! rig task against the simulated device, stepped deterministically on a
//! synthetic clock (`hisrig_runtime::lockstep`): no threads, no sleeping, no
//! wall-clock timing.

use hisrig::programs::sweep::{Program, SweepProgram};
use hisrig_model::signals::Phase;
use hisrig_runtime::config::RigConfig;
use hisrig_runtime::lockstep::Lockstep;
use hisrig_runtime::record::{EventKind, Sample};
use hisrig_runtime::task::Outcome;

const RATE_HZ: f64 = 1000.0;
const DT: f64 = 1.0 / RATE_HZ;
const RUNNING: u8 = 2;
const STOPPING: u8 = 3;

/// What these tests read of a recorded cycle, flattened from the recorder's
/// topics (`/rig/setpoint`, `/rig/measured`, `/rig/state`, `/loop/timing`):
/// the one place that follows the recorder's layout.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Rec {
    cycle: u64,
    t_s: f64,
    run_state: u8,
    requested_m: [f64; 2],
    setpoint_m: [f64; 2],
    setpoint_velocity_m_s: [f64; 2],
    measured_position_m: [f64; 2],
    measured_force_n: [f64; 2],
    segment: u32,
    segment_t_s: f64,
    wake_latency_s: f64,
    overruns: u64,
    motion: u8,
    freq_hz: f64,
}

fn rec(s: &Sample<()>) -> Rec {
    Rec {
        cycle: s.cycle(),
        t_s: s.t_s(),
        run_state: s.state.run_state,
        requested_m: s.setpoint.requested_m(),
        setpoint_m: s.setpoint.setpoint_m(),
        setpoint_velocity_m_s: s.setpoint.velocity_m_s(),
        measured_position_m: s.measured.position_m(),
        measured_force_n: s.measured.force_n(),
        segment: s.state.segment,
        segment_t_s: s.state.segment_t_s,
        wake_latency_s: s.timing.wake_latency_s,
        overruns: s.timing.overruns,
        motion: s.state.motion,
        freq_hz: s.state.freq_hz,
    }
}

/// Every cycle recorded so far.
fn recs(ls: &Lockstep<SweepProgram>) -> Vec<Rec> {
    ls.samples.iter().map(rec).collect()
}

/// A short roll sweep: 2 mm at 2 and 4 Hz, 2 full cycles each with 1-cycle fades
/// (4 s of program).
fn config() -> RigConfig {
    let mut cfg = RigConfig::default();
    cfg.rig.rate_hz = RATE_HZ;
    cfg.sweep.motion = "roll".into();
    cfg.sweep.amplitude_mm = 2.0;
    cfg.sweep.freqs_hz = vec![2.0, 4.0];
    cfg.sweep.cycles = 2;
    cfg.sweep.fade_cycles = 1.0;
    cfg
}

fn program(cfg: &RigConfig) -> Program {
    Program::from_section(&cfg.sweep).expect("the sweep section builds")
}

fn lockstep(cfg: &RigConfig) -> Lockstep<SweepProgram> {
    let p = SweepProgram::new(program(cfg), cfg.rig.rate_hz);
    Lockstep::new(cfg, p, false).expect("the lockstep of a valid config")
}

/// The Running samples in which the program was asked (the cycle that enters
/// Running holds the armed position and has no segment time yet).
fn program_samples(samples: &[Rec]) -> Vec<&Rec> {
    samples
        .iter()
        .filter(|s| s.run_state == RUNNING && s.segment_t_s.is_finite())
        .collect()
}

/// Steps until the program is `t_s` into its segment `segment`.
fn run_to(ls: &mut Lockstep<SweepProgram>, segment: u32, t_s: f64) {
    let got = ls.run_until(20_000, |l| {
        l.samples
            .last()
            .map(rec)
            .is_some_and(|s| s.run_state == RUNNING && s.segment == segment && s.segment_t_s >= t_s)
    });
    assert!(
        got,
        "never reached segment {segment} at {t_s} s: {:?}",
        ls.events
    );
}

/// Setpoints stay inside the envelope: stroke and velocity at every cycle, and
/// velocity and position steps within acceleration and velocity times the period
/// between consecutive sending cycles (1e-9: rounding only).
fn assert_in_envelope(cfg: &RigConfig, samples: &[Rec]) {
    let l = cfg.safety.left;
    for s in samples {
        for i in 0..2 {
            assert!(s.setpoint_m[i].abs() <= l.stroke_m, "cycle {}", s.cycle);
            assert!(
                s.setpoint_velocity_m_s[i].abs() <= l.velocity_m_s * (1.0 + 1e-9),
                "cycle {}",
                s.cycle
            );
        }
    }
    let sending = |s: &Rec| (1..=4).contains(&s.run_state);
    for w in samples.windows(2) {
        if !(sending(&w[0]) && sending(&w[1])) {
            continue;
        }
        for i in 0..2 {
            let a = (w[1].setpoint_velocity_m_s[i] - w[0].setpoint_velocity_m_s[i]).abs() / DT;
            let v = (w[1].setpoint_m[i] - w[0].setpoint_m[i]).abs() / DT;
            assert!(
                a <= l.acceleration_m_s2 * (1.0 + 1e-9) + 1e-9,
                "cycle {}: side {i} acceleration {a} m/s^2 (limit {})",
                w[1].cycle,
                l.acceleration_m_s2
            );
            assert!(
                v <= l.velocity_m_s * (1.0 + 1e-9) + 1e-9,
                "cycle {}: side {i} velocity {v} m/s (limit {})",
                w[1].cycle,
                l.velocity_m_s
            );
        }
    }
}

#[test]
fn the_sweep_completes_and_its_record_follows_the_program() {
    let cfg = config();
    let prog = program(&cfg);
    let duration_s = prog.duration_s();
    assert!(
        (duration_s - 3.0).abs() < 1e-9,
        "2 Hz: 4 cycles, 4 Hz: 4 cycles: {duration_s} s"
    );
    let mut ls = lockstep(&cfg);
    let outcome = ls.run(20_000);
    assert_eq!(outcome, Outcome::Completed, "events: {:?}", ls.events);
    assert!(ls.event_texts(EventKind::Fault).is_empty());
    assert!(
        ls.event_texts(EventKind::LimitApplied).is_empty(),
        "the sweep fits the envelope: {:?}",
        ls.event_texts(EventKind::LimitApplied)
    );

    // Tick k asks for the program at k / rate: every recorded field is the
    // program's own sample at that time, and the request goes through unshaped.
    let r = recs(&ls);
    let running = program_samples(&r);
    let ticks = (duration_s * RATE_HZ).floor() as usize + 1;
    assert_eq!(running.len(), ticks, "program ticks for {duration_s} s");
    let mut segments = Vec::new();
    for (k, s) in running.iter().enumerate() {
        let p = prog.sample(k as f64 / RATE_HZ).expect("inside the program");
        let st = p.signal.strokes;
        assert_eq!(s.motion, 1, "cycle {}: roll", s.cycle);
        assert_eq!(s.segment, p.signal.segment as u32, "cycle {}", s.cycle);
        assert_eq!(s.freq_hz, p.signal.freq_hz, "cycle {}", s.cycle);
        assert_eq!(s.segment_t_s, p.signal.segment_t_s, "cycle {}", s.cycle);
        assert_eq!(s.requested_m, [st.z_l_m, st.z_r_m], "cycle {}", s.cycle);
        assert_eq!(s.setpoint_m, s.requested_m, "cycle {}: shaped", s.cycle);
        assert_eq!(s.requested_m[0], -s.requested_m[1], "roll: mirrored");
        if segments.last() != Some(&(s.segment, s.freq_hz)) {
            segments.push((s.segment, s.freq_hz));
        }
    }
    assert_eq!(segments, [(0, 2.0), (1, 4.0)], "segments in order");
    // The segment changes 2 s in (4 cycles at 2 Hz): t = 2.000 s is the 4 Hz
    // segment's first instant.
    let change = running.iter().position(|s| s.segment == 1).unwrap();
    assert_eq!(change, 2000, "first tick of the 4 Hz segment");
    let peak = running
        .iter()
        .map(|s| s.requested_m[0].abs())
        .fold(0.0f64, f64::max);
    assert!((peak - 0.002).abs() < 1e-6, "amplitude {peak} m");

    // Then the safe stop from the program's end (at rest at zero) and Idle.
    let last = *recs(&ls).last().unwrap();
    assert_eq!(last.run_state, 0);
    assert_eq!(last.setpoint_m, [0.0; 2]);
    assert!(recs(&ls).iter().any(|s| s.run_state == STOPPING));
    assert_in_envelope(&cfg, &recs(&ls));
}

/// The simulated actuator: a pure 5 ms delay and a 40 Hz, zeta 0.7 second-order
/// servo. The setpoint of tick k reaches the device at its next internal step
/// (0.5 ms at 2 kHz), and the feedback tick k reads was sampled at the tick's own
/// instant (the 1 kHz feedback cadence falls on the loop's ticks), so the measured
/// position is the setpoint through `tau` = 5.5 ms of delay and the servo. For a
/// sine of amplitude A at f the error amplitude is then |1 - G(jw) e^(-jw tau)| A.
fn predicted_error_m(amp_m: f64, f_hz: f64) -> f64 {
    let w = 2.0 * std::f64::consts::PI * f_hz;
    let wn = 2.0 * std::f64::consts::PI * 40.0;
    let zeta = 0.7;
    let tau = 0.005 + 0.0005;
    // G = wn^2 / (wn^2 - w^2 + j 2 zeta wn w)
    let (re, im) = (wn * wn - w * w, 2.0 * zeta * wn * w);
    let den = re * re + im * im;
    let (g_re, g_im) = (wn * wn * re / den, -wn * wn * im / den);
    // G e^{-j w tau}
    let (c, s) = ((w * tau).cos(), -(w * tau).sin());
    let (h_re, h_im) = (g_re * c - g_im * s, g_re * s + g_im * c);
    amp_m * ((1.0 - h_re).powi(2) + h_im.powi(2)).sqrt()
}

#[test]
fn the_measured_positions_track_the_setpoints_within_the_servo_lag() {
    let cfg = config();
    let prog = program(&cfg);
    let mut ls = lockstep(&cfg);
    assert_eq!(ls.run(20_000), Outcome::Completed);
    let r = recs(&ls);
    let running = program_samples(&r);
    for (segment, f_hz) in [(0u32, 2.0), (1, 4.0)] {
        // The full-amplitude cycles of the segment, after the servo settled from
        // the fade-in (one cycle of the fade is plenty at 40 Hz).
        let steady: Vec<&&Rec> = running
            .iter()
            .enumerate()
            .filter(|(k, s)| {
                s.segment == segment
                    && prog.sample(*k as f64 / RATE_HZ).unwrap().signal.phase == Phase::Steady
            })
            .map(|(_, s)| s)
            .collect();
        assert!(steady.len() > 400, "{} steady cycles", steady.len());
        let err = steady
            .iter()
            .flat_map(|s| (0..2).map(move |i| (s.setpoint_m[i] - s.measured_position_m[i]).abs()))
            .fold(0.0f64, f64::max);
        // The error is the lag: shifted by the best whole number of cycles, the
        // measured position matches the setpoint much more closely.
        let (lag, residual) = (0..30usize)
            .map(|lag| {
                let r = steady
                    .iter()
                    .filter_map(|s| {
                        let k = s.cycle as usize;
                        let earlier = &r[k.checked_sub(lag)?];
                        Some((earlier.setpoint_m[0] - s.measured_position_m[0]).abs())
                    })
                    .fold(0.0f64, f64::max);
                (lag, r)
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        let predicted = predicted_error_m(0.002, f_hz);
        eprintln!(
            "{f_hz} Hz: max |setpoint - measured| {:.1} um (predicted {:.1} um); best lag {lag} cycles, residual {:.1} um",
            err * 1e6,
            predicted * 1e6,
            residual * 1e6
        );
        // Within 3 % of the linear prediction, plus 2 um for the 1 um resolution
        // of the setpoint and feedback signals: the sim is deterministic, the
        // margin covers the servo's discretisation and the sampling of the peak.
        assert!(
            (err - predicted).abs() <= 0.03 * predicted + 2e-6,
            "{f_hz} Hz: tracking error {err} m against the predicted {predicted} m"
        );
        // The lag is 5.5 ms of transport plus the servo's low-frequency group delay
        // 2 zeta / wn = 5.6 ms: 11.1 ms, 11 cycles.
        assert_eq!(lag, 11, "{f_hz} Hz: best lag");
        // What is left after the whole-cycle shift is the 0.1 ms left over times
        // the peak velocity (2 pi f A), the servo's phase not being a pure delay,
        // and the 1 um resolution: allow 0.15 ms of velocity plus 2 um.
        let v_peak = 2.0 * std::f64::consts::PI * f_hz * 0.002;
        assert!(
            residual <= 0.15e-3 * v_peak + 2e-6,
            "{f_hz} Hz: residual {residual} m after a {lag}-cycle shift (error {err} m)"
        );
    }
}

#[test]
fn an_interrupt_in_the_middle_of_a_segment_stops_smoothly() {
    let cfg = config();
    let mut ls = lockstep(&cfg);
    // Mid 4 Hz segment, full amplitude.
    run_to(&mut ls, 1, 0.55);
    let at = ls.samples.len();
    let before = *recs(&ls).last().unwrap();
    ls.interrupt();
    let outcome = ls.run(20_000);
    assert_eq!(outcome, Outcome::Interrupted, "events: {:?}", ls.events);
    assert!(
        ls.event_texts(EventKind::Fault).is_empty(),
        "{:?}",
        ls.events
    );
    let stop = &recs(&ls)[at..];
    assert_eq!(stop[0].run_state, STOPPING);
    let bound = ls.supervisor().safe_stop_bound_cycles() as usize;
    let zero = stop
        .iter()
        .position(|s| s.setpoint_m == [0.0; 2] && s.setpoint_velocity_m_s == [0.0; 2])
        .expect("the setpoints reach zero");
    assert!(zero < bound, "zero after {zero} cycles, bound {bound}");
    assert_in_envelope(&cfg, &recs(&ls));
    // The stop continues the motion: no velocity jump at the hand-over.
    let dv = (stop[0].setpoint_velocity_m_s[0] - before.setpoint_velocity_m_s[0]).abs() / DT;
    assert!(
        dv <= cfg.safety.left.acceleration_m_s2 * (1.0 + 1e-9),
        "{dv} m/s^2"
    );
    let fmax = recs(&ls)
        .iter()
        .flat_map(|s| s.measured_force_n)
        .filter(|f| f.is_finite())
        .fold(0.0f64, |m, f| m.max(f.abs()));
    assert!(fmax < cfg.safety.left.force_n, "peak force {fmax} N");
    eprintln!(
        "interrupt at {:?} m, {:?} m/s: setpoints at zero after {zero} cycles (bound {bound}); peak force {fmax:.0} N",
        before.setpoint_m, before.setpoint_velocity_m_s
    );
}

#[test]
fn a_stall_mid_segment_within_the_timeouts_resumes_at_the_next_tick() {
    // The supervisor's feedback timeout and the device's setpoint watchdog both at
    // 50 ms, so a 20 ms stall is within them (the device's default watchdog is
    // 20 ms: a 20 ms stall reaches it and faults the run).
    let mut cfg = config();
    cfg.safety.feedback_timeout_s = 0.05;
    cfg.simdev.watchdog_s = 0.05;
    let mut reference = lockstep(&cfg);
    assert_eq!(reference.run(20_000), Outcome::Completed);

    let mut ls = lockstep(&cfg);
    run_to(&mut ls, 1, 0.3);
    let at = ls.samples.len();
    ls.stall(0.02);
    let outcome = ls.run(20_000);
    assert_eq!(outcome, Outcome::Completed, "events: {:?}", ls.events);
    let (before, stalled) = (&recs(&ls)[at - 1], &recs(&ls)[at]);
    assert!((stalled.wake_latency_s - 0.02).abs() < 1e-12);
    assert!(
        (stalled.t_s - before.t_s - 0.021).abs() < 1e-9,
        "{} -> {}",
        before.t_s,
        stalled.t_s
    );
    // Program time advanced by exactly one period over the stall.
    assert_eq!(stalled.segment, before.segment);
    let advanced = stalled.segment_t_s - before.segment_t_s;
    assert!(
        (advanced - DT).abs() < 1e-12,
        "segment time {} -> {} s: advanced {advanced} s",
        before.segment_t_s,
        stalled.segment_t_s
    );
    assert_eq!(recs(&ls).last().unwrap().overruns, 1);
    // And the whole sweep is the unstalled one, tick for tick.
    let requests =
        |s: &[Rec]| -> Vec<[f64; 2]> { program_samples(s).iter().map(|s| s.requested_m).collect() };
    assert_eq!(requests(&recs(&ls)), requests(&recs(&reference)));
    assert_in_envelope(&cfg, &recs(&ls));
}
