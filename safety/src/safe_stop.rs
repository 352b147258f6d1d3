//! The safe-stop trajectory: from wherever the setpoints are (position and
//! velocity) back to zero at rest, within the velocity and acceleration limits,
//! one sample per cycle, and a bound on how many cycles that takes.
//!
//! It is the envelope limiter aimed at a fixed target of zero: bang-bang
//! (full acceleration, cruise at the velocity limit, braking along the curve that
//! just stops at zero) with a dead-beat final settle that lands on exactly zero,
//! so "done" is an exact test. Reusing the limiter means the stop inherits its
//! guarantee (never outside the stroke, never a velocity jump) from any state the
//! limiter produced, including mid-motion at full speed.

use crate::envelope::{AxisEnvelope, Envelope, Setpoint};

/// A safe stop of both actuators.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafeStop {
    axes: [AxisEnvelope; 2],
    state: [Setpoint; 2],
}

impl SafeStop {
    /// A safe stop with the limits of `envelope`, done (at zero) until started.
    pub fn new(envelope: &Envelope) -> SafeStop {
        SafeStop {
            axes: *envelope.axes(),
            state: [Setpoint::ZERO; 2],
        }
    }

    /// Starts a stop from `from` (the last setpoints sent).
    pub fn start(&mut self, from: [Setpoint; 2]) {
        self.state = from;
    }

    /// The next setpoints towards zero; zero at rest once done.
    pub fn step(&mut self) -> [Setpoint; 2] {
        for (axis, sp) in self.axes.iter().zip(self.state.iter_mut()) {
            *sp = axis.step(*sp, 0.0, 0.0).setpoint;
        }
        self.state
    }

    /// The setpoints of the last step (or the start).
    pub fn setpoints(&self) -> [Setpoint; 2] {
        self.state
    }

    /// True when both actuators' setpoints are exactly zero at rest.
    pub fn is_done(&self) -> bool {
        self.state.iter().all(|sp| *sp == Setpoint::ZERO)
    }

    /// The most cycles a stop can take from any state the envelope limiter
    /// produces (the larger of the two actuators' [`stop_bound_cycles`]).
    pub fn max_cycles(envelope: &Envelope) -> u32 {
        envelope
            .axes()
            .iter()
            .map(stop_bound_cycles)
            .max()
            .unwrap_or(0)
    }
}

/// Cycles allowed beyond the continuous time-optimal stop: one of rounding per
/// motion phase (see [`stop_bound_cycles`]).
pub const STOP_SLACK_CYCLES: u32 = 4;

/// The most cycles a safe stop of one actuator can take, from any feasible state
/// (|z| <= Z, |v| <= V, able to brake within the stroke) to exactly zero at rest.
///
/// The continuous time-optimal worst case is moving away from zero at full speed
/// `V`: brake (`V/A`), then travel back the whole stroke `Z` from rest (a trapezoid,
/// `Z/V + V/A`, or a triangle, `2 sqrt(Z/A)`, when `Z < V^2/A`):
/// `T = V/A + (Z/V + V/A | 2 sqrt(Z/A))`, so `ceil(T / dt)` cycles. The discrete
/// limiter is time-optimal up to sampling, because it brakes along the exact
/// discrete braking curve (full `A dt` per cycle, no conservative margin): each of
/// the at most four phases (brake, accelerate, cruise, brake) ends on a whole
/// cycle, one cycle of rounding each at most, hence the slack of
/// [`STOP_SLACK_CYCLES`]. The unit tests sweep the state space (including the
/// worst states, on the braking curve) for several limit sets and periods, a
/// search over 200 random limit sets found at most 2 cycles beyond `ceil(T / dt)`,
/// and `tests/properties.rs` checks the bound from states reached by random
/// driving under random limits and periods.
pub fn stop_bound_cycles(axis: &AxisEnvelope) -> u32 {
    let (z, v, a, dt) = (
        axis.stroke_m(),
        axis.velocity_m_s(),
        axis.acceleration_m_s2(),
        axis.dt_s(),
    );
    let back = if z >= v * v / a {
        z / v + v / a
    } else {
        2.0 * (z / a).sqrt()
    };
    let t = v / a + back;
    // Saturating float-to-int cast: validated limits give a few thousand at most.
    ((t / dt).ceil() as u32).saturating_add(STOP_SLACK_CYCLES)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::limits::{ActuatorLimits, Limits};

    const DT: f64 = 1e-3;

    fn limits_with(a: ActuatorLimits) -> Limits {
        Limits {
            left: a,
            right: a,
            ..Limits::default()
        }
    }

    /// Cycles from `from` until done, checking the envelope on the way.
    fn cycles_to_stop(axis: &AxisEnvelope, from: Setpoint, cap: u32) -> u32 {
        let mut sp = from;
        for n in 0..=cap {
            if sp == Setpoint::ZERO {
                return n;
            }
            let next = axis.step(sp, 0.0, 0.0).setpoint;
            assert!(next.position_m.abs() <= axis.stroke_m());
            assert!(next.velocity_m_s.abs() <= axis.velocity_m_s() * (1.0 + 1e-12));
            assert!(
                (next.velocity_m_s - sp.velocity_m_s).abs()
                    <= axis.max_velocity_step_m_s() * (1.0 + 1e-9)
            );
            sp = next;
        }
        panic!("no stop from {from:?} within {cap} cycles");
    }

    /// The worst case over a grid of feasible states.
    fn worst(axis: &AxisEnvelope, bound: u32) -> u32 {
        let n = 60;
        let mut worst = 0;
        for i in 0..=n {
            for j in 0..=n {
                let z = axis.stroke_m() * (2.0 * i as f64 / n as f64 - 1.0);
                let v = axis.velocity_m_s() * (2.0 * j as f64 / n as f64 - 1.0);
                let sp = Setpoint {
                    position_m: z,
                    velocity_m_s: v,
                };
                if axis.is_feasible(sp) {
                    worst = worst.max(cycles_to_stop(axis, sp, bound));
                }
            }
        }
        // States on the braking curve, moving away from zero: the hardest ones.
        for j in 0..=4 * n {
            let v = axis.velocity_m_s() * j as f64 / (4 * n) as f64;
            let z = axis.stroke_m() - v * v / (2.0 * axis.acceleration_m_s2());
            for sign in [1.0, -1.0] {
                let sp = Setpoint {
                    position_m: sign * z,
                    velocity_m_s: sign * v,
                };
                if axis.is_feasible(sp) {
                    worst = worst.max(cycles_to_stop(axis, sp, bound));
                }
            }
        }
        worst
    }

    #[test]
    fn the_bound_holds_over_the_state_space_and_is_not_loose() {
        let cases = [
            ActuatorLimits::default(),
            // Short stroke: the way back is a triangle.
            ActuatorLimits {
                stroke_m: 0.002,
                ..Default::default()
            },
            // Slow and gentle.
            ActuatorLimits {
                velocity_m_s: 0.05,
                acceleration_m_s2: 1.0,
                ..Default::default()
            },
            // Violent: A dt comparable to V.
            ActuatorLimits {
                velocity_m_s: 2.0,
                acceleration_m_s2: 500.0,
                stroke_m: 0.065,
                ..Default::default()
            },
        ];
        for (k, a) in cases.iter().enumerate() {
            for dt in [DT, 0.005, 2.5e-4] {
                let e = Envelope::new(&limits_with(*a), dt);
                let axis = e.axis(crate::observation::Side::Left);
                let bound = stop_bound_cycles(axis);
                let w = worst(axis, bound);
                assert!(w <= bound, "case {k} dt {dt}: {w} > {bound}");
                assert!(
                    w + 6 >= bound,
                    "case {k} dt {dt}: bound {bound} loose for {w}"
                );
            }
        }
    }

    #[test]
    fn default_rig_stops_within_the_stated_bound() {
        // V/A + Z/V + V/A = 16.7 + 30 + 16.7 ms = 63.3 ms -> 64 + 4 = 68 cycles.
        let e = Envelope::new(&Limits::default(), DT);
        assert_eq!(SafeStop::max_cycles(&e), 68);
    }

    #[test]
    fn stops_both_actuators_and_knows_when_done() {
        let e = Envelope::new(&Limits::default(), DT);
        let mut s = SafeStop::new(&e);
        assert!(s.is_done());
        assert_eq!(s.step(), [Setpoint::ZERO; 2], "done stays at zero");
        let from = [
            Setpoint {
                position_m: 0.01,
                velocity_m_s: 0.3,
            },
            Setpoint {
                position_m: -0.004,
                velocity_m_s: 0.0,
            },
        ];
        s.start(from);
        assert_eq!(s.setpoints(), from);
        assert!(!s.is_done());
        let mut n = 0;
        let mut peak = 0.0f64;
        while !s.is_done() {
            let sp = s.step();
            peak = peak.max(sp[0].position_m);
            n += 1;
            assert!(n <= SafeStop::max_cycles(&e));
        }
        // Braking from 0.3 m/s at 30 m/s^2 carries it 1.5 mm further first.
        assert!(peak > 0.011 && peak < 0.0116, "{peak}");
        assert_eq!(s.setpoints(), [Setpoint::ZERO; 2]);
    }
}
