//! The loop-timing and communication summary of a recorded run.

use hisrig_runtime::record::log::Row;
use hisrig_runtime::rt::stats::{Histogram, Summary};

/// How the loop kept time and what the bus and the recorder lost.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TimingSummary {
    /// Cycles recorded.
    pub cycles: u64,
    /// Cycles missing between the first and last recorded (dropped or lost in a kill).
    pub missing_cycles: u64,
    /// Wake-up latency.
    pub wake_latency: Summary,
    /// Compute time per tick.
    pub compute: Summary,
    /// Deadline overruns (the loop's count at the last recorded cycle).
    pub overruns: u64,
    /// CAN frames accepted / refused / lost (totals at the last recorded cycle).
    pub rx_accepted: u64,
    /// Refused frames (CRC, alive counter, range).
    pub rx_refused: u64,
    /// Frames lost (alive-counter gaps).
    pub rx_lost: u64,
    /// Sends refused by a full transmit queue.
    pub tx_queue_full: u64,
    /// Samples the recorder queue refused (the loop's count).
    pub queue_full_drops: u64,
    /// Loop period (s), from the median spacing of the recorded cycles.
    pub period_s: f64,
}

/// Summarises `rows` (in cycle order).
pub fn summarise(rows: &[Row]) -> TimingSummary {
    let mut wake = Histogram::default();
    let mut compute = Histogram::default();
    for r in rows {
        if r.timing.wake_latency_s.is_finite() {
            wake.record(r.timing.wake_latency_s);
        }
        // The first tick reports no compute time yet (0).
        if r.timing.compute_s.is_finite() && r.cycle() > 0 {
            compute.record(r.timing.compute_s);
        }
    }
    let last = rows.last().copied();
    let span = match (rows.first(), rows.last()) {
        (Some(a), Some(b)) => b.cycle() - a.cycle() + 1,
        _ => 0,
    };
    let mut steps: Vec<f64> = rows
        .windows(2)
        .filter(|w| w[1].cycle() == w[0].cycle() + 1)
        .map(|w| w[1].t_s() - w[0].t_s())
        .filter(|d| d.is_finite())
        .collect();
    steps.sort_by(f64::total_cmp);
    TimingSummary {
        cycles: rows.len() as u64,
        missing_cycles: span.saturating_sub(rows.len() as u64),
        wake_latency: wake.summary(),
        compute: compute.summary(),
        overruns: last.map_or(0, |r| r.timing.overruns),
        rx_accepted: last.map_or(0, |r| r.timing.rx_accepted),
        rx_refused: last.map_or(0, |r| r.timing.rx_refused),
        rx_lost: last.map_or(0, |r| r.timing.rx_lost),
        tx_queue_full: last.map_or(0, |r| r.timing.tx_queue_full),
        queue_full_drops: last.map_or(0, |r| r.timing.queue_full_drops),
        period_s: steps.get(steps.len() / 2).copied().unwrap_or(f64::NAN),
    }
}
