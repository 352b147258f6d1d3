//! The fixed-rate loop: sleeps to absolute deadlines, runs one task tick per
//! period and measures wake-up latency, compute time and overruns.
//!
//! Everything is allocated before the first tick; the loop itself only reads the
//! clock, sleeps and calls the task.

use std::sync::atomic::{AtomicBool, Ordering};

use hisrig_drivers::clock;

use super::stats::{Histogram, Summary};

/// Timing of the current cycle, handed to the task.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CycleTiming {
    /// Cycle number from 0.
    pub cycle: u64,
    /// Loop time of this wake-up (s since the first deadline): when the tick really
    /// runs, so ages computed against it stay true after a late wake-up.
    pub t_s: f64,
    /// The deadline this tick was scheduled for (s since the first deadline).
    pub deadline_s: f64,
    /// How late this wake-up was against its deadline (s).
    pub wake_latency_s: f64,
    /// Compute time of the previous tick (s).
    pub last_compute_s: f64,
    /// Cycles so far whose tick ended after the next deadline.
    pub overruns: u64,
    /// The monotonic clock's reading at loop time 0 (s): what turns a monotonic
    /// time stamped elsewhere (an HPU status) into loop time, so the tick never
    /// reads the clock itself. 0 on a synthetic clock.
    pub clock_origin_s: f64,
}

/// What the task wants after a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Control {
    /// Keep going.
    Continue,
    /// End the loop after this tick.
    Stop,
}

/// One tick of work per period.
pub trait Task {
    /// Runs one cycle. Must not block, allocate or do I/O other than its bus.
    fn tick(&mut self, timing: &CycleTiming) -> Control;
}

/// How the loop ran.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopReport {
    /// Cycles run.
    pub cycles: u64,
    /// Ticks that ended after the next deadline (the next wake-up was then late).
    pub overruns: u64,
    /// Wake-up latency against the absolute deadline.
    pub wake_latency: Summary,
    /// Compute time of a tick.
    pub compute: Summary,
    /// The period (s).
    pub period_s: f64,
}

/// Runs `task` every `period_s` until it says stop or `stop` is set.
pub fn run(period_s: f64, task: &mut impl Task, stop: &AtomicBool) -> LoopReport {
    let mut wake = Histogram::default();
    let mut compute = Histogram::default();
    let mut timing = CycleTiming::default();
    let start = clock::now_s() + period_s;
    timing.clock_origin_s = start;
    let mut deadline = start;
    loop {
        clock::sleep_until(deadline);
        let woke = clock::now_s();
        timing.deadline_s = deadline - start;
        timing.t_s = woke - start;
        timing.wake_latency_s = woke - deadline;
        wake.record(timing.wake_latency_s);
        let control = task.tick(&timing);
        let done = clock::now_s();
        timing.last_compute_s = done - woke;
        compute.record(timing.last_compute_s);
        timing.cycle += 1;
        deadline += period_s;
        if done > deadline {
            timing.overruns += 1;
            // Skip the deadlines already missed rather than running a burst of
            // late ticks: the loop's time base stays aligned to the period.
            let missed = ((done - deadline) / period_s).ceil();
            deadline += missed * period_s;
        }
        if control == Control::Stop || stop.load(Ordering::Relaxed) {
            break;
        }
    }
    LoopReport {
        cycles: timing.cycle,
        overruns: timing.overruns,
        wake_latency: wake.summary(),
        compute: compute.summary(),
        period_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Count {
        n: u64,
        stop_at: u64,
        times: Vec<f64>,
    }

    impl Task for Count {
        fn tick(&mut self, t: &CycleTiming) -> Control {
            self.n += 1;
            self.times.push(t.deadline_s);
            assert!(t.t_s >= t.deadline_s);
            if self.n >= self.stop_at {
                Control::Stop
            } else {
                Control::Continue
            }
        }
    }

    #[test]
    fn ticks_on_the_period_grid_and_measures_itself() {
        let mut task = Count {
            n: 0,
            stop_at: 200,
            times: Vec::with_capacity(200),
        };
        // (records deadlines: they sit on the period grid)
        let stop = AtomicBool::new(false);
        let start = clock::now_s();
        let r = run(1e-3, &mut task, &stop);
        let elapsed = clock::now_s() - start;
        assert_eq!(r.cycles, 200);
        // Loop times sit on the 1 ms grid (overruns skip whole periods).
        for w in task.times.windows(2) {
            let k = (w[1] - w[0]) / 1e-3;
            assert!((k - k.round()).abs() < 1e-6 && k.round() >= 1.0);
        }
        // Absolute deadlines: no drift beyond the skipped periods.
        assert!(elapsed >= 0.2, "{elapsed}");
        assert_eq!(r.wake_latency.count, 200);
        assert!(r.wake_latency.max_s >= r.wake_latency.p50_s);
    }
}
