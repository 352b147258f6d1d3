//! The identification of a recorded run: the command (the setpoint the safety
//! layer sent) and the measured position of each actuator over the analysed
//! periods, their line-by-line response, and the fitted models, with the loop's
//! own share of the delay taken out for the actuator's.

use std::f64::consts::TAU;

use hisrig_model::identify::{
    fit_actuator, line_response, ActuatorFit, Complex, FitError, FrfPoint,
};
use hisrig_runtime::record::log::{measurement_times, Row, TimeSource};

use super::IdentifyProgram;

/// Lines with less coherence than this are left out of the fits.
pub const MIN_COHERENCE: f64 = 0.9;

/// The two actuators, in the order of the recorded pairs.
pub const SIDES: [&str; 2] = ["left", "right"];

/// How `source` dated the measurements, in words.
pub fn time_source_text(source: &TimeSource) -> String {
    match source {
        TimeSource::DeviceTimestamp => "the device's own sample times".into(),
        TimeSource::FrameNumbers { period_s } => format!(
            "the device's frame numbers on its {:.4} ms period",
            period_s * 1e3
        ),
        TimeSource::ReceiveTime => {
            "when the loop received it (the device's sampling and transport stay in the actuator)"
                .into()
        }
    }
}

/// What the identification found for one actuator.
#[derive(Debug, Clone)]
pub struct SideResult {
    /// Command -> measured position as the loop sees it (setpoint sent in cycle k
    /// against the position received by cycle k), at the side's lines.
    pub points: Vec<FrfPoint>,
    /// The model fitted to `points`: the loop's whole chain, what a delay
    /// compensator in this loop works against (`[hil.compensation]`).
    pub chain: Result<ActuatorFit, FitError>,
    /// The model fitted to `points` with the loop's own share removed (the
    /// setpoint held for one cycle, half a cycle of delay, and the mean age of
    /// the position when used): the actuator itself (`[simdev]`).
    pub actuator: Result<ActuatorFit, FitError>,
    /// The loop's share removed for `actuator` (s).
    pub loop_delay_s: f64,
    /// Mean age of the position used over the analysed cycles (s): since the
    /// device measured it, as `time_source` dates it (with the receive time, the
    /// device's own sampling and transport before it stay in the actuator's
    /// delay).
    pub feedback_age_s: f64,
    /// How the measurement instants were found.
    pub time_source: TimeSource,
    /// Largest |sent - requested| over the analysed cycles (m): the safety
    /// envelope's shaping (0 when it passed the excitation unchanged).
    pub limited_max_m: f64,
}

/// The identification of a run.
#[derive(Debug, Clone)]
pub struct Identification {
    /// Per side, `[left, right]`.
    pub sides: [SideResult; 2],
    /// Periods analysed (the first full one is discarded as the transient).
    pub periods: usize,
    /// Line spacing (Hz).
    pub resolution_hz: f64,
    /// Deadline overruns of the loop during the analysed periods: the response
    /// takes the cycles as evenly spaced, and a stall breaks that (the program
    /// resumes where it was while the actuator ran on), which shows as a lower
    /// coherence.
    pub overruns: u64,
}

/// Identifies the run of `program` at `rate_hz` from its recorded rows: the
/// full periods 2..=steady (program segments), each sample placed by its
/// segment and time into it. An error says what the recording lacks.
pub fn identify(
    program: &IdentifyProgram,
    rows: &[Row],
    rate_hz: f64,
) -> Result<Identification, String> {
    let n = program.signal().period_samples();
    let first = 2u32;
    let last = program.total_periods() - 2;
    if last < first {
        return Err("fewer than two full periods: nothing left once the first is discarded".into());
    }
    let periods = (last - first + 1) as usize;
    let len = periods * n;
    let mut u = [vec![f64::NAN; len], vec![f64::NAN; len]];
    let mut y = [vec![f64::NAN; len], vec![f64::NAN; len]];
    let mut age_sum = [(0.0, 0usize); 2];
    let mut limited_max_m = [0.0f64; 2];
    let mut overruns = (u64::MAX, 0u64);
    let times = measurement_times(rows);
    for (row, r) in rows.iter().enumerate() {
        let st = &r.state;
        if !(st.segment >= first && st.segment <= last && st.segment_t_s.is_finite()) {
            continue;
        }
        let m = (st.segment_t_s * rate_hz).round() as usize;
        if m >= n {
            continue;
        }
        let i = (st.segment - first) as usize * n + m;
        overruns = (
            overruns.0.min(r.timing.overruns),
            overruns.1.max(r.timing.overruns),
        );
        let sp = &r.setpoint;
        let me = &r.measured;
        let sent = [sp.setpoint_left_m, sp.setpoint_right_m];
        let limited = [sp.limited_left_m, sp.limited_right_m];
        let pos = [me.position_left_m, me.position_right_m];
        // How old the position is: since the device measured it, as the
        // recording dates it (the device's timestamp, else its frame numbers on
        // its fixed period, else when the loop received it).
        let age = [0, 1].map(|s| r.t_s() - times.t_s[row][s]);
        for s in 0..2 {
            u[s][i] = sent[s];
            y[s][i] = pos[s];
            if age[s].is_finite() {
                age_sum[s] = (age_sum[s].0 + age[s], age_sum[s].1 + 1);
            }
            if limited[s].is_finite() {
                limited_max_m[s] = limited_max_m[s].max(limited[s].abs());
            }
        }
    }
    for s in 0..2 {
        let missing = u[s]
            .iter()
            .zip(&y[s])
            .filter(|(a, b)| !(a.is_finite() && b.is_finite()))
            .count();
        if missing > 0 {
            return Err(format!(
                "the recording lacks {missing} of the {len} {} command or position samples of the \
                 analysed periods (run stopped early, or feedback lost)",
                SIDES[s]
            ));
        }
    }
    let period_s = n as f64 / rate_hz;
    let sides = [0, 1].map(|s| {
        let points =
            line_response(&u[s], &y[s], n, rate_hz, program.signal().bins(s)).unwrap_or_default();
        let feedback_age_s = age_sum[s].0 / age_sum[s].1.max(1) as f64;
        // Holding each setpoint for a cycle is a delay of half a cycle (its
        // 1 - sinc gain droop is under 1 % below rate / 8); the feedback arrives
        // `age` after the device sent it.
        let loop_delay_s = 0.5 / rate_hz + feedback_age_s;
        let actuator_points: Vec<FrfPoint> = points
            .iter()
            .map(|p| {
                let x = std::f64::consts::PI * p.freq_hz / rate_hz;
                let hold = x.sin() / x;
                FrfPoint {
                    response: p.response
                        * Complex::from_polar(1.0 / hold, TAU * p.freq_hz * loop_delay_s),
                    ..*p
                }
            })
            .collect();
        SideResult {
            chain: fit_actuator(&points, MIN_COHERENCE),
            actuator: fit_actuator(&actuator_points, MIN_COHERENCE),
            points,
            loop_delay_s,
            feedback_age_s,
            time_source: times.source[s],
            limited_max_m: limited_max_m[s],
        }
    });
    Ok(Identification {
        sides,
        periods,
        resolution_hz: 1.0 / period_s,
        overruns: overruns.1.saturating_sub(overruns.0),
    })
}
