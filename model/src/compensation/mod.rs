//! Actuator delay compensation for real-time hybrid simulation: one compensator
//! per actuator turns the model's desired displacement into the command that
//! makes the lagging servo-hydraulic actuator arrive there on time.
//!
//! The actuator's pure delay, servo lag and the loop's own cycle add up to about
//! 11 ms at low frequency; against a stiff specimen a delay acts as negative
//! damping. Three compensators ([`CompensationKind`]): none, polynomial
//! extrapolation over a fixed delay (Horiuchi et al. 1999), and the adaptive
//! time-series compensator (Chae, Kazemibidokhti & Ricles 2013), which
//! estimates the delay and the amplitude error online.
//!
//! Timing convention of [`Compensator::step`]: at cycle k it gets the desired
//! displacement for cycle k and the displacement measured at cycle k (which the
//! command of cycle k cannot have affected yet), and returns the command for
//! cycle k. The adaptive fit is of that discrete chain, so its delay includes
//! the cycle between a command and its first measurement.

mod ats;
mod filter;
mod fit;
mod poly;
mod settings;
mod window;

pub use filter::IDENTIFICATION_FILTER_HZ;
pub use settings::{CompensationError, CompensationKind, CompensationSettings, DT_RANGE_S};

use ats::Ats;
use poly::Poly;

/// A compensator's present view of its actuator: the inverse model the command
/// applies, u = amplitude (x_d + delay x_d' + second_order x_d'').
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Effective delay from command to measurement (s).
    pub delay_s: f64,
    /// Factor the desired motion is scaled by: 1 / the actuator's gain, so 1 means
    /// no amplitude error.
    pub amplitude: f64,
    /// Second-order term (s^2); 0 except for `ats` (a pure delay tau gives tau^2 / 2).
    pub second_order_s2: f64,
}

#[derive(Debug, Clone)]
enum Law {
    None,
    Poly(Poly),
    // Boxed: the filters and window make it ten times the others' size.
    Ats(Box<Ats>),
}

/// One actuator's compensator; built once before the run, then [`step`](Self::step)
/// once per cycle (no allocation, no panic).
#[derive(Debug, Clone)]
pub struct Compensator {
    law: Law,
    poly_delay_s: f64,
    /// Last command returned, for a cycle whose inputs leave nothing finite.
    last_command_m: f64,
}

impl Compensator {
    /// Validates `settings` and the loop step `dt_s` (s), and allocates every buffer.
    pub fn new(
        settings: &CompensationSettings,
        dt_s: f64,
    ) -> Result<Compensator, CompensationError> {
        settings.validate_with_step(dt_s)?;
        let law = match settings.kind {
            CompensationKind::None => Law::None,
            CompensationKind::Poly => Law::Poly(Poly::new(
                settings.poly_order as usize,
                settings.delay_s / dt_s,
            )),
            CompensationKind::Ats => Law::Ats(Box::new(Ats::new(settings, dt_s))),
        };
        Ok(Compensator {
            law,
            poly_delay_s: settings.delay_s,
            last_command_m: 0.0,
        })
    }

    /// One cycle: `desired_m` the model's desired displacement for this cycle,
    /// `desired_velocity_m_s` its rate (exact, from the model; only `ats` uses
    /// it), `measured_m` the latest measured displacement (only `ats` uses it).
    /// Returns the command to send.
    ///
    /// Always finite: if the inputs leave the compensator nothing finite to
    /// send, the command is the desired displacement when that is finite, else
    /// the last command. A non-finite input restarts the history it would have
    /// entered (the desired samples, the velocity, the identification window)
    /// and never reaches the estimate.
    pub fn step(&mut self, desired_m: f64, desired_velocity_m_s: f64, measured_m: f64) -> f64 {
        let raw = match &mut self.law {
            Law::None => desired_m,
            Law::Poly(p) => p.command(desired_m),
            Law::Ats(a) => a.command(desired_m, desired_velocity_m_s),
        };
        let command = if raw.is_finite() {
            raw
        } else if desired_m.is_finite() {
            desired_m
        } else {
            self.last_command_m
        };
        if let Law::Ats(a) = &mut self.law {
            a.observe(command, measured_m);
        }
        self.last_command_m = command;
        command
    }

    /// The present estimate: for `ats` the fitted one (the initial `delay_s`,
    /// amplitude 1 until the first update), for `poly` the configured delay
    /// and 1, for `none` 0 and 1.
    pub fn estimate(&self) -> Estimate {
        match &self.law {
            Law::None => Estimate {
                delay_s: 0.0,
                amplitude: 1.0,
                second_order_s2: 0.0,
            },
            Law::Poly(_) => Estimate {
                delay_s: self.poly_delay_s,
                amplitude: 1.0,
                second_order_s2: 0.0,
            },
            Law::Ats(a) => a.estimate(),
        }
    }

    /// Back to the state `new` left: no history, the initial estimate, last command 0.
    pub fn reset(&mut self) {
        match &mut self.law {
            Law::None => {}
            Law::Poly(p) => p.reset(),
            Law::Ats(a) => a.reset(),
        }
        self.last_command_m = 0.0;
    }
}
