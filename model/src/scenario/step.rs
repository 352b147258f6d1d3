//! What one step of a scenario run reports, shared by both scenarios so the
//! real-time loop can drive either the same way.

use super::ScenarioError;

/// A few signals of the step just taken, for recording and display; `NaN` where a
/// scenario does not have them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Signals {
    /// Simulated time at the end of the step (s).
    pub t_s: f64,
    /// Car body roll angle (rad, left side up).
    pub roll_rad: f64,
    /// Lateral specific force at the floor's centre (m/s^2; ride).
    pub ay_centre_mps2: f64,
    /// Vertical acceleration at the floor's centre (m/s^2; ride).
    pub az_centre_mps2: f64,
    /// Wind speed the car body sees (m/s; crosswind).
    pub wind_mps: f64,
    /// Unloading index of the front bogie, the larger side (crosswind).
    pub ui: f64,
}

impl Signals {
    /// Every signal unknown.
    pub const NAN: Signals = Signals {
        t_s: f64::NAN,
        roll_rad: f64::NAN,
        ay_centre_mps2: f64::NAN,
        az_centre_mps2: f64::NAN,
        wind_mps: f64::NAN,
        ui: f64::NAN,
    };
}

/// The outcome of asking a run for its next step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Step {
    /// A step was taken.
    Stepped(Signals),
    /// Every step of the run has been taken; nothing happened.
    Done,
    /// The vehicle model refused its input at `t_s` (not finite); the run cannot go on.
    Rejected {
        /// Simulated time of the refused step (s).
        t_s: f64,
    },
}

/// Takes the steps of a run of `steps` to its end, calling `progress` with the
/// fraction done every `every` steps and with 1 at the end; the offline driver of
/// both scenarios.
pub(crate) fn drive(
    step: &mut dyn FnMut() -> Step,
    steps: usize,
    every: usize,
    progress: &mut dyn FnMut(f64),
) -> Result<(), ScenarioError> {
    let mut k = 0usize;
    loop {
        match step() {
            Step::Stepped(_) => {
                k += 1;
                if k.is_multiple_of(every) {
                    progress(k as f64 / steps as f64);
                }
            }
            Step::Done => break,
            Step::Rejected { t_s } => return Err(rejected(t_s)),
        }
    }
    progress(1.0);
    Ok(())
}

/// The error of a refused step.
pub(crate) fn rejected(t_s: f64) -> ScenarioError {
    ScenarioError::Model(format!(
        "the vehicle model refused its input at t = {t_s} s (not finite)"
    ))
}
