//! Running a whole prescribed motion through an HIS model (offline convenience).

use super::{HisModel, HisOutput};
use crate::signals::{Excitation, SignalSample};

/// One sample of a prescribed-motion run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSample {
    /// Time from the start of the motion (s).
    pub t_s: f64,
    /// The excitation at that instant.
    pub input: SignalSample,
    /// The model's output at that instant.
    pub output: HisOutput,
}

impl HisModel {
    /// Steps the model through `signal` at `rate_hz`, from t = 0 to the end of the
    /// signal, and returns every sample (the first is the state before any step).
    /// The model continues from its current state and input, so consecutive calls
    /// chain; the first step interpolates from wherever the previous one ended.
    pub fn run(&mut self, signal: &dyn Excitation, rate_hz: f64) -> Vec<RunSample> {
        self.run_with(signal, rate_hz, |_| {})
    }

    /// As `run`, calling `on_step` with every sample as it is produced (progress
    /// displays, early inspection).
    pub fn run_with(
        &mut self,
        signal: &dyn Excitation,
        rate_hz: f64,
        mut on_step: impl FnMut(&RunSample),
    ) -> Vec<RunSample> {
        let dt = 1.0 / rate_hz;
        let n = (signal.duration_s() * rate_hz - 1e-9).ceil().max(0.0) as usize;
        let mut out = Vec::with_capacity(n + 1);
        let first = signal.sample(0.0);
        out.push(RunSample {
            t_s: 0.0,
            input: first,
            output: *self.last_output(),
        });
        for k in 1..=n {
            let t_s = k as f64 * dt;
            let input = signal.sample(t_s);
            let output = self.step(input.strokes, dt);
            let sample = RunSample { t_s, input, output };
            on_step(&sample);
            out.push(sample);
        }
        out
    }
}
