//! The adaptive time-series compensator (Chae, Kazemibidokhti & Ricles 2013):
//! the command is an inverse actuator model applied to the desired motion,
//! u = a0 (x_d + tau x_d' + c2 x_d''), whose coefficients a least-squares fit of
//! the sent commands to the measured displacement and its derivatives keeps
//! up to date.
//!
//! Stored normalised, as amplitude a0, delay tau = a1 / a0 and second-order
//! term c2 = a2 / a0, because those are what the bounds are about.

use nalgebra::Vector3;

use super::filter::DerivativeFilter;
use super::fit;
use super::settings::CompensationSettings;
use super::window::Window;
use super::Estimate;

/// Samples left out after the identification (re)starts, while the
/// identification filters forget their start (s): several of their ~20 ms time
/// constants.
const SETTLE_S: f64 = 0.1;

/// One actuator's adaptive compensator.
#[derive(Debug, Clone)]
pub(crate) struct Ats {
    dt_s: f64,
    initial: Estimate,
    estimate: Estimate,
    /// The coefficients the command uses: they follow `estimate` with a time
    /// constant of one update interval, so an update never steps the command (a
    /// step of c2 times the acceleration was 1 mm at once in a ride).
    applied: Estimate,
    /// Fraction of the way `applied` moves towards `estimate` per cycle.
    follow: f64,
    amplitude_range: [f64; 2],
    max_delay_s: f64,
    min_rms_m: f64,
    /// The model's last two velocities (newest first), for its acceleration.
    velocity_m_s: [f64; 2],
    velocities: usize,
    command_filter: DerivativeFilter,
    measured_filter: DerivativeFilter,
    settle_cycles: usize,
    settle_left: usize,
    window: Window,
}

impl Ats {
    /// Allocates the window; `settings` and `dt_s` are validated by the caller.
    pub(crate) fn new(settings: &CompensationSettings, dt_s: f64) -> Ats {
        let block_len = (settings.ats_update_interval_s / dt_s).round().max(1.0) as usize;
        let n_blocks = (settings.ats_window_s / settings.ats_update_interval_s)
            .round()
            .max(1.0) as usize;
        let settle_cycles = (SETTLE_S / dt_s).round() as usize;
        // The second-order term of a pure delay, the fit's own prior: the first
        // update then changes it little.
        let initial = Estimate {
            delay_s: settings.delay_s,
            amplitude: 1.0,
            second_order_s2: 0.5 * settings.delay_s * settings.delay_s,
        };
        Ats {
            dt_s,
            initial,
            estimate: initial,
            applied: initial,
            follow: 1.0 / block_len as f64,
            amplitude_range: settings.ats_amplitude_range,
            max_delay_s: settings.ats_max_delay_s,
            min_rms_m: settings.ats_min_rms_m,
            velocity_m_s: [0.0; 2],
            velocities: 0,
            command_filter: DerivativeFilter::new(dt_s),
            measured_filter: DerivativeFilter::new(dt_s),
            settle_cycles,
            settle_left: settle_cycles,
            window: Window::new(block_len, n_blocks),
        }
    }

    /// The command for this cycle's desired displacement and (exact) velocity;
    /// NaN if either is not finite.
    pub(crate) fn command(&mut self, desired_m: f64, desired_velocity_m_s: f64) -> f64 {
        let acceleration_m_s2 = self.desired_acceleration(desired_velocity_m_s);
        let (t, k) = (self.estimate, self.follow);
        let a = &mut self.applied;
        a.amplitude += k * (t.amplitude - a.amplitude);
        a.delay_s += k * (t.delay_s - a.delay_s);
        a.second_order_s2 += k * (t.second_order_s2 - a.second_order_s2);
        let e = &self.applied;
        e.amplitude
            * (desired_m + e.delay_s * desired_velocity_m_s + e.second_order_s2 * acceleration_m_s2)
    }

    /// The model gives no acceleration: a second-order backward difference of
    /// its exact velocity, accurate to second order with no half-step lag, and
    /// only scaled by c2 (~1e-4 s^2), so its noise gain stays small. The first
    /// cycles use what history there is; a non-finite velocity restarts it.
    fn desired_acceleration(&mut self, v_m_s: f64) -> f64 {
        if !v_m_s.is_finite() {
            self.velocities = 0;
            return f64::NAN;
        }
        let [v1, v2] = self.velocity_m_s;
        let a = match self.velocities {
            0 => 0.0,
            1 => (v_m_s - v1) / self.dt_s,
            _ => (3.0 * v_m_s - 4.0 * v1 + v2) / (2.0 * self.dt_s),
        };
        self.velocity_m_s = [v_m_s, v1];
        self.velocities = (self.velocities + 1).min(2);
        a
    }

    /// Records the command actually sent this cycle with the displacement
    /// measured this cycle, and re-estimates when a block completes. A
    /// non-finite sample restarts the identification (the estimate is kept):
    /// the filters would otherwise carry it for ever, and a held value would
    /// be a fiction the fit takes for the plant.
    pub(crate) fn observe(&mut self, command_m: f64, measured_m: f64) {
        if !(command_m.is_finite() && measured_m.is_finite()) {
            self.restart_identification();
            return;
        }
        let u = self.command_filter.push(command_m);
        let x = self.measured_filter.push(measured_m);
        let (Some(u), Some(x)) = (u, x) else {
            self.restart_identification();
            return;
        };
        if self.settle_left > 0 {
            self.settle_left -= 1;
            return;
        }
        if let Some(sums) = self.window.push(Vector3::from(x), u[0], measured_m) {
            // At rest the window only holds noise, and a fit of noise to noise
            // would walk the estimate anywhere.
            let rms_m = sums.rms_about_mean_m();
            if rms_m.is_nan() || rms_m < self.min_rms_m {
                return;
            }
            let e = self.estimate;
            let a2_prior = e.amplitude * e.delay_s * e.delay_s / 2.0;
            if let Some(a) = fit::solve(&sums, a2_prior) {
                self.accept(a);
            }
        }
    }

    /// Takes a fitted (a0, a1, a2) into the bounds.
    fn accept(&mut self, a: Vector3<f64>) {
        // A non-positive gain is no actuator; the ratios below would flip sign.
        if !a[0].is_finite() || a[0] <= 0.0 {
            return;
        }
        let [lo, hi] = self.amplitude_range;
        self.estimate = Estimate {
            amplitude: a[0].clamp(lo, hi),
            delay_s: (a[1] / a[0]).clamp(0.0, self.max_delay_s),
            second_order_s2: (a[2] / a[0]).clamp(0.0, self.max_delay_s * self.max_delay_s),
        };
    }

    fn restart_identification(&mut self) {
        self.command_filter.reset();
        self.measured_filter.reset();
        self.settle_left = self.settle_cycles;
        self.window.reset();
    }

    /// The present estimate.
    pub(crate) fn estimate(&self) -> Estimate {
        self.estimate
    }

    /// Back to the initial estimate, with no history.
    pub(crate) fn reset(&mut self) {
        self.estimate = self.initial;
        self.applied = self.initial;
        self.velocities = 0;
        self.restart_identification();
    }
}
