//! Measurement times (issue 14): the report's analysis and model overlay use the
//! instant each value was measured on the device (its frame number at its fixed
//! period), not when the loop read it, so a stall of the PC does not show in the
//! model curves. The real sweep program against the simulated device on the
//! synthetic clock (`hisrig_runtime::lockstep`), with the PC stalled twice in the
//! middle of an 8 Hz roll and every frame on the bus 2 ms late.

use hisrig::programs::sweep::{Program, SweepProgram};
use hisrig::report::analysis::model_forces;
use hisrig_model::sensors::SensorResponse;
use hisrig_runtime::config::RigConfig;
use hisrig_runtime::lockstep::Lockstep;
use hisrig_runtime::record::log::{measured_at_s, measurement_times, Row, TimeSource};
use hisrig_runtime::task::Outcome;

const RUNNING: u8 = 2;
const LATENCY_S: f64 = 0.002;

fn config() -> RigConfig {
    let mut cfg = RigConfig::default();
    cfg.rig.rate_hz = 1000.0;
    cfg.sweep.motion = "roll".into();
    cfg.sweep.amplitude_mm = 2.0;
    cfg.sweep.freqs_hz = vec![8.0];
    cfg.sweep.cycles = 3;
    cfg.sweep.fade_cycles = 1.0;
    // Stalls of 12.5 ms within the timeouts (as the lockstep stall test).
    cfg.safety.feedback_timeout_s = 0.05;
    cfg.simdev.watchdog_s = 0.05;
    cfg.simdev.added_latency_s = LATENCY_S;
    // The load cell close to the rod force itself, so the model (the same HIS model
    // as the simulated unit's) can be compared with it row by row.
    cfg.simdev.load_cell_noise_n = 0.0;
    cfg.simdev.load_cell_bandwidth_hz = 1000.0;
    cfg
}

/// Runs the sweep, stalling the PC by `stall_s` at each of the program times
/// `at_s` (into the 8 Hz segment); returns the recorded rows.
fn run(cfg: &RigConfig, stalls: &[(f64, f64)]) -> Vec<Row> {
    let program = Program::from_section(&cfg.sweep).unwrap();
    let mut ls = Lockstep::new(cfg, SweepProgram::new(program, cfg.rig.rate_hz), false).unwrap();
    for &(at_s, stall_s) in stalls {
        let got = ls.run_until(20_000, |l| {
            l.samples
                .last()
                .is_some_and(|s| s.state.run_state == RUNNING && s.state.segment_t_s >= at_s)
        });
        assert!(got, "never reached {at_s} s: {:?}", ls.events);
        ls.stall(stall_s);
    }
    assert_eq!(ls.run(20_000), Outcome::Completed, "{:?}", ls.events);
    ls.samples
        .iter()
        .map(|s| Row {
            setpoint: s.setpoint,
            measured: s.measured,
            state: s.state,
            timing: s.timing,
        })
        .collect()
}

/// Largest |model - measured| left force (N) over the fresh feedback of the
/// running program, and the cycle where it is. Frames next to a gap in the frame
/// numbers are left out: the loop reads only the latest frame, so a stall leaves
/// the frames sampled during it unread, and the model steps across the gap on a
/// straight line whatever the times (the analysis refuses a cycle with a gap over a
/// tenth of its period).
fn largest_gap(rows: &[Row], model: &[[f64; 2]]) -> (f64, u64) {
    let seq = |i: usize| rows[i].measured.feedback_seq()[0];
    let mut fresh: Vec<usize> = Vec::new();
    for i in 0..rows.len() {
        let new = fresh.last().is_none_or(|&j| seq(i) > seq(j));
        if new && seq(i).is_finite() {
            fresh.push(i);
        }
    }
    let mut worst = (0.0, 0);
    for w in fresh.windows(3) {
        let (a, i, b) = (w[0], w[1], w[2]);
        let r = &rows[i];
        if seq(i) - seq(a) > 1.0 || seq(b) - seq(i) > 1.0 {
            continue;
        }
        if !(r.state.run_state == RUNNING && r.state.segment_t_s.is_finite()) {
            continue;
        }
        let d = (model[i][0] - r.measured.force_n()[0]).abs();
        if d > worst.0 {
            worst = (d, r.cycle());
        }
    }
    worst
}

#[test]
fn a_stall_of_the_pc_does_not_show_in_the_model_curves() {
    let cfg = config();
    // Stalls of 12.5 and 7.5 ms: not whole loop periods, at two phases of the roll.
    let rows = run(&cfg, &[(0.30, 0.0125), (0.41, 0.0075)]);
    assert!(
        rows.iter().any(|r| r.timing.wake_latency_s > 0.01),
        "stalled"
    );
    let times = measurement_times(&rows);
    // The device's frame k is sampled at k ms on its clock (the loop's, here).
    for side in 0..2 {
        match times.source[side] {
            TimeSource::FrameNumbers { period_s } => {
                assert!((period_s - 1e-3).abs() < 1e-12, "{period_s}")
            }
            other => panic!("side {side}: {other:?}"),
        }
    }
    let mut late_reads = 0;
    for (r, t) in rows.iter().zip(&times.t_s) {
        let seq = r.measured.feedback_seq()[0];
        if seq.is_finite() {
            // Anchored by the soonest frames: the sample instant plus the bus's 2 ms.
            let expected = seq * 1e-3 + LATENCY_S;
            assert!(
                (t[0] - expected).abs() < 1e-9,
                "cycle {}: {} vs {expected}",
                r.cycle(),
                t[0]
            );
            if measured_at_s(r, 0) - expected > 1e-4 {
                late_reads += 1;
            }
        }
    }
    assert!(late_reads > 0, "the stalls delayed some reads");

    let identity = [SensorResponse::IDENTITY; 2];
    let by_device = model_forces(&cfg.his, &rows, &times.t_s, &identity).unwrap();
    let receive: Vec<[f64; 2]> = rows
        .iter()
        .map(|r| [measured_at_s(r, 0), measured_at_s(r, 1)])
        .collect();
    let by_receive = model_forces(&cfg.his, &rows, &receive, &identity).unwrap();
    let (gap, at) = largest_gap(&rows, &by_device);
    let (gap_rx, at_rx) = largest_gap(&rows, &by_receive);
    let reference = run(&cfg, &[]);
    let ref_times = measurement_times(&reference);
    let (gap_ref, _) = largest_gap(
        &reference,
        &model_forces(&cfg.his, &reference, &ref_times.t_s, &identity).unwrap(),
    );
    eprintln!(
        "largest |model - measured| force: {gap:.0} N (cycle {at}) at the device's times, \
         {gap_rx:.0} N (cycle {at_rx}) at the receive times; {gap_ref:.0} N without a stall"
    );
    // At the device's times the stalled run's model follows the unit about as
    // closely as the unstalled one's (seen: 210 N against 152 N; the stall jerks the
    // motion itself, as the device holds its last setpoint through it, and the model
    // follows a jerk only at the feedback's 1 kHz); at the receive times the frames
    // read late after the stall spike it (seen: 2333 N).
    assert!(
        gap < 2.0 * gap_ref,
        "{gap} N vs {gap_ref} N without a stall"
    );
    assert!(
        gap_rx > 5.0 * gap,
        "the receive times show the stall: {gap_rx} N"
    );
}
