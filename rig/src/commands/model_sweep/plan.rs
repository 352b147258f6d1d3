//! The validated definition of a model sweep: parameters, motions and signals.

use std::path::Path;

use hisrig_model::his::{HisParams, MIN_RESIDUAL_VOLUME_FRACTION};
use hisrig_model::signals::{Motion, SteppedSine};

use super::{MotionChoice, SweepArgs};
use crate::exit::CommandError;

/// Fewest samples per cycle at which the first-harmonic analysis is trusted.
pub const MIN_SAMPLES_PER_CYCLE: f64 = 20.0;

/// Everything a sweep needs, checked.
#[derive(Debug, Clone)]
pub struct SweepPlan {
    /// HIS parameters (validated).
    pub params: HisParams,
    /// Where they came from, for the record.
    pub params_source: String,
    /// One stepped sine per motion, run in this order.
    pub signals: Vec<SteppedSine>,
    /// Model step rate (Hz).
    pub rate_hz: f64,
}

fn usage(
    field: &str,
    value: impl std::fmt::Display,
    allowed: impl std::fmt::Display,
) -> CommandError {
    CommandError::Usage(format!("{field} = {value}: {allowed}"))
}

/// Reads and validates a `[his]` parameter file; errors name the file and the key.
pub fn load_params(path: &Path) -> Result<HisParams, CommandError> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        CommandError::Usage(format!("--params {}: cannot read: {e}", path.display()))
    })?;
    HisParams::from_toml_str(&text)
        .map_err(|e| CommandError::Usage(format!("--params {}: {e}", path.display())))
}

impl SweepPlan {
    /// Validates the command line; every error names the option, its value and the
    /// allowed range, and nothing has been written when it is returned.
    pub fn from_args(args: &SweepArgs) -> Result<SweepPlan, CommandError> {
        let (params, params_source) = match &args.params {
            Some(path) => (load_params(path)?, path.display().to_string()),
            None => (HisParams::default(), "defaults (his-model.md)".to_string()),
        };
        if !(args.rate_hz.is_finite() && (100.0..=20_000.0).contains(&args.rate_hz)) {
            return Err(usage(
                "--rate-hz",
                args.rate_hz,
                "must be in [100, 20000] Hz",
            ));
        }
        let max_mm =
            params.chamber_stroke_capacity_m() * (1.0 - MIN_RESIDUAL_VOLUME_FRACTION) * 1e3;
        if !(args.amplitude_mm.is_finite()
            && args.amplitude_mm > 0.0
            && args.amplitude_mm <= max_mm)
        {
            return Err(usage(
                "--amplitude-mm",
                args.amplitude_mm,
                format!(
                    "must be in (0, {max_mm:.1}] mm: beyond, a chamber of this unit would empty"
                ),
            ));
        }
        let max_hz = args.rate_hz / MIN_SAMPLES_PER_CYCLE;
        if args.freqs.is_empty() {
            return Err(usage("--freqs", "(empty)", "needs at least one frequency"));
        }
        for (i, &f) in args.freqs.iter().enumerate() {
            if !(f.is_finite() && f > 0.0 && f <= max_hz) {
                return Err(usage(
                    &format!("--freqs[{i}]"),
                    f,
                    format!(
                        "must be in (0, {max_hz}] Hz (at least {MIN_SAMPLES_PER_CYCLE} samples per \
                         cycle at --rate-hz {})",
                        args.rate_hz
                    ),
                ));
            }
        }
        if !(1..=1000).contains(&args.cycles) {
            return Err(usage("--cycles", args.cycles, "must be in [1, 1000]"));
        }
        if !(args.fade_cycles.is_finite() && (0.25..=100.0).contains(&args.fade_cycles)) {
            return Err(usage(
                "--fade-cycles",
                args.fade_cycles,
                "must be in [0.25, 100] (a shorter fade would jerk the unit)",
            ));
        }
        let motions: &[Motion] = match args.motion {
            MotionChoice::Roll => &[Motion::Roll],
            MotionChoice::Heave => &[Motion::Heave],
            MotionChoice::Both => &Motion::ALL,
        };
        let signals = motions
            .iter()
            .map(|&m| {
                SteppedSine::new(
                    m,
                    args.amplitude_mm * 1e-3,
                    &args.freqs,
                    args.cycles,
                    args.fade_cycles,
                )
                .map_err(|e| CommandError::Usage(e.to_string()))
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(SweepPlan {
            params,
            params_source,
            signals,
            rate_hz: args.rate_hz,
        })
    }

    /// Things that will run but that an engineer should know before looking at results.
    pub fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        let capacity_m = self.params.roll_stroke_capacity_m();
        for s in &self.signals {
            if s.motion() == Motion::Roll && s.amplitude_m() > capacity_m {
                out.push(format!(
                    "--amplitude-mm {} exceeds this unit's roll capacity of {:.1} mm: an accumulator \
                     will run empty and the model will clamp (flagged per frequency)",
                    s.amplitude_m() * 1e3,
                    capacity_m * 1e3
                ));
            }
        }
        out
    }

    /// Total simulated time (s).
    pub fn duration_s(&self) -> f64 {
        use hisrig_model::signals::Excitation;
        self.signals.iter().map(|s| s.duration_s()).sum()
    }
}
