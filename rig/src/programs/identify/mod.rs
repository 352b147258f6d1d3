//! Actuator identification as a test program: the periodic multisine of
//! `hisrig_model::identify` on both actuators, faded in over one period, held
//! for the measured periods and faded out over one more; the identification of
//! the recording ([`analysis`]) and the files it writes ([`files`]).

pub mod analysis;
pub mod files;

use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::Arc;

use hisrig_drivers::device::Measurements;
use hisrig_model::identify::IdentMultisine;
use hisrig_runtime::record::topics::ProgramPosition;
use hisrig_runtime::task::{ProgramStep, TestProgram};

/// What the program shares with the display thread (atomics only).
#[derive(Debug, Default)]
pub struct Display {
    /// The present period: 0 the fade-in, 1..=steady the full ones, then the fade-out.
    pub period: AtomicU32,
}

/// The identification program: the multisine's periods, recorded as segments
/// (segment `p` = period `p`, 0 the fade-in; `segment_t_s` the time into it).
pub struct IdentifyProgram {
    signal: IdentMultisine,
    steady_periods: u32,
    rate_hz: f64,
    display: Arc<Display>,
    current: ProgramPosition,
}

impl IdentifyProgram {
    /// `steady_periods` full periods of `signal` at loop rate `rate_hz`, with a
    /// period of fade on either side.
    pub fn new(signal: IdentMultisine, steady_periods: u32, rate_hz: f64) -> Self {
        IdentifyProgram {
            signal,
            steady_periods,
            rate_hz,
            display: Arc::new(Display::default()),
            current: ProgramPosition::NONE,
        }
    }

    /// The excitation.
    pub fn signal(&self) -> &IdentMultisine {
        &self.signal
    }

    /// What the display thread reads while the program runs.
    pub fn display(&self) -> Arc<Display> {
        self.display.clone()
    }

    /// Periods in all: fade-in, the steady ones, fade-out.
    pub fn total_periods(&self) -> u32 {
        self.steady_periods + 2
    }

    /// Program samples in all.
    pub fn total_samples(&self) -> u64 {
        u64::from(self.total_periods()) * self.signal.period_samples() as u64
    }

    /// Program duration (s).
    pub fn duration_s(&self) -> f64 {
        self.total_samples() as f64 / self.rate_hz
    }

    /// The request of program sample `n` (`None` after the end): the multisine
    /// times a raised-cosine fade over the first and the last period.
    pub fn sample(&self, n: u64) -> Option<[f64; 2]> {
        if n >= self.total_samples() {
            return None;
        }
        let period = self.signal.period_samples() as u64;
        let p = n / period;
        let frac = (n % period) as f64 / period as f64;
        let e = if p == 0 {
            0.5 * (1.0 - (std::f64::consts::PI * frac).cos())
        } else if p == u64::from(self.total_periods()) - 1 {
            0.5 * (1.0 + (std::f64::consts::PI * frac).cos())
        } else {
            1.0
        };
        let x = self.signal.sample(n);
        Some([e * x[0], e * x[1]])
    }

    /// Largest |position|, |velocity| and |acceleration| of the requests, as the
    /// safety envelope sees them (differences of consecutive requests, from rest
    /// at zero), to check before anything moves.
    pub fn extremes(&self) -> (f64, f64, f64) {
        let dt = 1.0 / self.rate_hz;
        let (mut z, mut v, mut a) = (0.0f64, 0.0f64, 0.0f64);
        let mut prev = [0.0; 2];
        let mut prev_v = [0.0; 2];
        for n in 0..=self.total_samples() {
            let x = self.sample(n).unwrap_or([0.0; 2]);
            for s in 0..2 {
                let vs = (x[s] - prev[s]) / dt;
                z = z.max(x[s].abs());
                v = v.max(vs.abs());
                a = a.max(((vs - prev_v[s]) / dt).abs());
                prev[s] = x[s];
                prev_v[s] = vs;
            }
        }
        (z, v, a)
    }
}

impl TestProgram for IdentifyProgram {
    type Topics = ();

    fn step(&mut self, tick: u64, _now_s: f64, _m: &Measurements) -> ProgramStep {
        let Some(x) = self.sample(tick) else {
            return ProgramStep::Finished;
        };
        let period = self.signal.period_samples() as u64;
        let p = (tick / period) as u32;
        self.current = ProgramPosition {
            motion: 0,
            segment: p,
            freq_hz: 0.0,
            segment_t_s: (tick % period) as f64 / self.rate_hz,
        };
        self.display.period.store(p, Ordering::Relaxed);
        ProgramStep::Request(x)
    }

    fn position(&self, running: bool) -> ProgramPosition {
        if running {
            self.current
        } else {
            ProgramPosition::NONE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_program_fades_in_and_out_and_ends() {
        let s = IdentMultisine::new(1000.0, 0.2, 10.0, 100.0, 10, 1e-4).unwrap();
        let p = IdentifyProgram::new(s, 3, 1000.0);
        assert_eq!(p.total_samples(), 1000);
        assert_eq!(p.sample(0), Some([0.0, 0.0]));
        assert_eq!(p.sample(1000), None);
        // Full amplitude in the steady periods: exactly the multisine.
        assert_eq!(p.sample(450), Some(p.signal().sample(450)));
        let last = p.sample(999).unwrap();
        assert!(last[0].abs() < 1e-8 && last[1].abs() < 1e-8, "{last:?}");
        let (z, v, a) = p.extremes();
        assert!((z - 1e-4).abs() < 1e-12 && v > 0.0 && a > 0.0);
    }
}
