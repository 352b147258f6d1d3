//! Running the plan on the numerical model and characterising each frequency.

use std::collections::BTreeMap;

use hisrig_model::characterise::{characterise_cycle, CycleCharacteristics};
use hisrig_model::his::{HisModel, RunSample};
use hisrig_model::signals::{Excitation, Motion, SteppedSine};
use indicatif::{ProgressBar, ProgressStyle};

use super::SweepPlan;

/// All samples of one motion.
#[derive(Debug, Clone)]
pub struct MotionRecord {
    /// The signal that drove it.
    pub signal: SteppedSine,
    /// One sample per step, from t = 0.
    pub samples: Vec<RunSample>,
}

/// The analysis of one frequency of one motion.
#[derive(Debug, Clone)]
pub struct CycleResult {
    /// Roll or heave.
    pub motion: Motion,
    /// Frequency (Hz).
    pub freq_hz: f64,
    /// Left cylinder over the last full-amplitude cycle (applied force = -F_L).
    pub left: CycleCharacteristics,
    /// Physical limits reached anywhere in this frequency's segment: name -> samples.
    pub limit_counts: BTreeMap<&'static str, usize>,
    /// Samples in the segment.
    pub samples: usize,
    /// Index range of the segment's samples in its motion record.
    pub segment: std::ops::Range<usize>,
    /// Index range of the first full-amplitude cycle.
    pub first_cycle: std::ops::Range<usize>,
    /// Index range of the analysed (last full-amplitude) cycle.
    pub last_cycle: std::ops::Range<usize>,
}

/// The whole sweep.
#[derive(Debug, Clone)]
pub struct SweepResult {
    /// One record per motion, in run order.
    pub records: Vec<MotionRecord>,
    /// One result per motion and frequency, in run order.
    pub cycles: Vec<CycleResult>,
}

/// Runs every motion of the plan on one model (continuously, as a rig would) and
/// analyses each frequency. Shows a progress bar on a terminal when `progress`.
pub fn simulate(plan: &SweepPlan, progress: bool) -> anyhow::Result<SweepResult> {
    let dt = 1.0 / plan.rate_hz;
    let total: u64 = plan
        .signals
        .iter()
        .map(|s| (s.duration_s() * plan.rate_hz).ceil() as u64)
        .sum();
    let bar = if progress {
        ProgressBar::new(total)
    } else {
        ProgressBar::hidden()
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{msg:>14} [{bar:40}] {percent:>3}% of {len} steps, eta {eta}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let mut model = HisModel::new(&plan.params)?;
    let mut records = Vec::new();
    let mut cycles = Vec::new();
    for signal in &plan.signals {
        let mut segment = usize::MAX;
        let samples = model.run_with(signal, plan.rate_hz, |s| {
            if s.input.segment != segment {
                segment = s.input.segment;
                bar.set_message(format!("{} {} Hz", signal.motion(), s.input.freq_hz));
            }
            bar.inc(1);
        });
        cycles.extend(analyse(signal, &samples, dt));
        records.push(MotionRecord {
            signal: signal.clone(),
            samples,
        });
    }
    bar.finish_and_clear();
    Ok(SweepResult { records, cycles })
}

/// Index range of the samples whose segment time lies in [from, to] within `range`.
fn window(
    samples: &[RunSample],
    range: &std::ops::Range<usize>,
    from: f64,
    to: f64,
) -> std::ops::Range<usize> {
    let eps = 1e-9;
    let s = &samples[range.clone()];
    let start = s.partition_point(|x| x.input.segment_t_s < from - eps);
    let end = s.partition_point(|x| x.input.segment_t_s <= to + eps);
    range.start + start..range.start + end.max(start)
}

/// Index range of the last cycle of `period` ending at the last sample at or
/// before `steady_end_s`, starting at the last sample at or before one period
/// earlier, so the record always spans a whole period and the analysis can
/// interpolate the cycle's exact start. (A window of segment times alone missed
/// the period by a rounding when `steady_end_s` fell between two samples.)
fn last_full_cycle(
    samples: &[RunSample],
    segment: &std::ops::Range<usize>,
    steady_end_s: f64,
    period: f64,
    dt: f64,
) -> std::ops::Range<usize> {
    let eps = 1e-9 * dt;
    let s = &samples[segment.clone()];
    let end = s.partition_point(|x| x.input.segment_t_s <= steady_end_s + eps);
    let Some(last) = end.checked_sub(1) else {
        return segment.start..segment.start;
    };
    let t_end = s[last].input.segment_t_s;
    let start = s
        .partition_point(|x| x.input.segment_t_s <= t_end - period + eps)
        .saturating_sub(1);
    segment.start + start..segment.start + end
}

fn analyse(signal: &SteppedSine, samples: &[RunSample], dt: f64) -> Vec<CycleResult> {
    let mut out = Vec::new();
    for (i, seg) in signal.segments().iter().enumerate() {
        let lo = samples.partition_point(|s| s.input.segment < i);
        let hi = samples.partition_point(|s| s.input.segment <= i);
        let segment = lo..hi;
        let period = 1.0 / seg.freq_hz;
        let first_cycle = window(
            samples,
            &segment,
            seg.steady_start_s,
            seg.steady_start_s + period,
        );
        let last_cycle = last_full_cycle(samples, &segment, seg.steady_end_s, period, dt);
        let cyc = &samples[last_cycle.clone()];
        let t: Vec<f64> = cyc.iter().map(|s| s.input.segment_t_s).collect();
        let z: Vec<f64> = cyc.iter().map(|s| s.input.strokes.z_l_m).collect();
        let f: Vec<f64> = cyc.iter().map(|s| -s.output.f_l_n).collect();
        let left = match characterise_cycle(&t, &z, &f, seg.freq_hz) {
            Ok(c) => c,
            // The plan guarantees enough samples per cycle; a failure here is a bug
            // worth seeing in the results rather than a crash.
            Err(e) => {
                tracing::error!(
                    "{} {} Hz: cannot characterise: {e}",
                    signal.motion(),
                    seg.freq_hz
                );
                CycleCharacteristics {
                    freq_hz: seg.freq_hz,
                    ..CycleCharacteristics::NAN
                }
            }
        };
        let mut limit_counts = BTreeMap::new();
        for s in &samples[segment.clone()] {
            for name in s.output.limits.names() {
                *limit_counts.entry(name).or_insert(0) += 1;
            }
        }
        out.push(CycleResult {
            motion: signal.motion(),
            freq_hz: seg.freq_hz,
            left,
            limit_counts,
            samples: segment.len(),
            segment,
            first_cycle,
            last_cycle,
        });
    }
    out
}
