//! The setpoint envelope: a position/velocity/acceleration limiter that can never
//! leave |z| <= stroke, |v| <= velocity, |dv| <= acceleration * dt, and the check
//! of measurements against the limits.
//!
//! # How the limiter stays inside
//!
//! Setpoints are integrated semi-implicitly, `v' = v + a dt`, `z' = z + v' dt`,
//! so consecutive positions differ by exactly the reported velocity times `dt`
//! and consecutive velocities by at most `A dt` (`A` the acceleration limit).
//! Each step picks `v'` inside the interval
//!
//! ```text
//! F = [max(v - A dt, v_down(z), -V), min(v + A dt, v_up(z), V)]
//! v_up(z)   = largest v' from which z + (v' + (v' - A dt) + (v' - 2 A dt) + ...) dt <= +Z
//! v_down(z) = the same towards -Z
//! ```
//!
//! i.e. a velocity from which braking at full deceleration, one velocity step of
//! `A dt` per cycle, still stops inside the stroke: the exact *discrete* braking
//! curve, counting the next step's own motion. A naive limiter (clamp the
//! position, clamp the acceleration) runs into the stroke at speed and then
//! either overshoots or needs an infinite deceleration; this one starts braking
//! exactly in time. If the last step chose `v <= v_up(z_prev)`, then
//! `v - A dt <= v_up(z)` (the braking sequence from `v` is the step at `v - A dt`
//! followed by the braking sequence from `v - A dt`), so `F` is never empty for a
//! state this limiter produced, and every state inside the stroke with `v = 0` is
//! such a state. Inside `F` the limiter aims at the request: exactly (dead-beat)
//! when that is reachable and leaves a relative velocity it can cancel next step,
//! otherwise along the same braking curve towards the request (moving with the
//! request's own velocity). So a feasible trajectory passes unchanged, a step
//! arrives time-optimally without overshoot, and braking is always at the full
//! `A`: the curve being exact, no time is lost to a conservative approximation
//! (a continuous `v^2 / 2A` curve would lose about `ln(V / A dt)` cycles per stop).

use crate::cause::{Cause, Causes, Sensor};
use crate::limits::{ActuatorLimits, Limits};
use crate::observation::{Observation, Side};

/// A setpoint of one actuator: position and the velocity feed-forward that goes
/// with it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Setpoint {
    /// Position (m, positive up).
    pub position_m: f64,
    /// Velocity (m/s): the difference to the previous setpoint over the period.
    pub velocity_m_s: f64,
}

impl Setpoint {
    /// At rest at zero.
    pub const ZERO: Setpoint = Setpoint {
        position_m: 0.0,
        velocity_m_s: 0.0,
    };

    /// At rest at `position_m`.
    pub fn at_rest(position_m: f64) -> Setpoint {
        Setpoint {
            position_m,
            velocity_m_s: 0.0,
        }
    }
}

pub use crate::limit_flags::LimitFlags;

/// A setpoint with the limits that shaped it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limited {
    /// The setpoint to send: always finite and inside the envelope.
    pub setpoint: Setpoint,
    /// Which limits applied; empty when the setpoint is the request.
    pub flags: LimitFlags,
}

impl Limited {
    /// True when the setpoint differs from the request.
    pub fn is_limited(&self) -> bool {
        !self.flags.is_empty()
    }
}

/// A setpoint within this distance of the request counts as the request (m):
/// rounding in the arithmetic, far below the position resolution (1 um).
pub const LANDED_TOLERANCE_M: f64 = 1e-12;

/// The envelope of one actuator at the loop's cycle period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisEnvelope {
    stroke_m: f64,
    velocity_m_s: f64,
    acceleration_m_s2: f64,
    dt_s: f64,
    /// The largest velocity change in one cycle, `A dt` (m/s).
    dv_m_s: f64,
}

impl AxisEnvelope {
    /// The envelope of an actuator with `limits` (assumed validated) at period
    /// `dt_s`.
    pub fn new(limits: &ActuatorLimits, dt_s: f64) -> AxisEnvelope {
        AxisEnvelope {
            stroke_m: limits.stroke_m,
            velocity_m_s: limits.velocity_m_s,
            acceleration_m_s2: limits.acceleration_m_s2,
            dt_s,
            dv_m_s: limits.acceleration_m_s2 * dt_s,
        }
    }

    /// Stroke limit |z| (m).
    pub fn stroke_m(&self) -> f64 {
        self.stroke_m
    }

    /// Velocity limit |v| (m/s).
    pub fn velocity_m_s(&self) -> f64 {
        self.velocity_m_s
    }

    /// Acceleration limit (m/s^2).
    pub fn acceleration_m_s2(&self) -> f64 {
        self.acceleration_m_s2
    }

    /// The cycle period (s).
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// The largest velocity change between consecutive setpoints (m/s).
    pub fn max_velocity_step_m_s(&self) -> f64 {
        self.dv_m_s
    }

    /// The largest next velocity `v'` from which braking at full deceleration stops
    /// within distance `d_m`, counting the next step's own motion.
    ///
    /// In units of `a = A dt` (velocity) and `a dt` (distance), with `u = v' / a =
    /// n + f` (`n` whole, `0 <= f < 1`): the step moves `u`, the braking after it
    /// `u - 1, u - 2, ..., f`, then 0. That totals `S(u) = n (n + 1) / 2 + f (n + 1)`,
    /// continuous and increasing in `u`; this inverts it for `S(u) = d / (a dt)`.
    fn braking_velocity_m_s(&self, d_m: f64) -> f64 {
        let a = self.dv_m_s;
        // `max` also turns NaN into 0.
        let d = d_m.max(0.0) / (a * self.dt_s);
        let tri = |n: f64| n * (n + 1.0) / 2.0;
        let mut n = (((8.0 * d + 1.0).sqrt() - 1.0) / 2.0).floor();
        // The square root may round across a whole number: settle n exactly.
        if tri(n) > d {
            n -= 1.0;
        } else if tri(n + 1.0) <= d {
            n += 1.0;
        }
        let f = ((d - tri(n)) / (n + 1.0)).clamp(0.0, 1.0);
        (n + f) * a
    }

    /// The distance braking at full deceleration covers after a step at velocity
    /// `v_m_s` (the steps at `|v| - a, |v| - 2a, ...` down to zero), m.
    pub fn stopping_distance_m(&self, v_m_s: f64) -> f64 {
        let a = self.dv_m_s;
        let u = v_m_s.abs() / a;
        let n = u.floor();
        let f = u - n;
        (n * f + n * (n - 1.0) / 2.0).max(0.0) * a * self.dt_s
    }

    /// True when `sp` is finite, inside the box and can still stop inside the
    /// stroke under full braking: the states this limiter produces.
    pub fn is_feasible(&self, sp: Setpoint) -> bool {
        let (z, v) = (sp.position_m, sp.velocity_m_s);
        let tol = LANDED_TOLERANCE_M;
        let stop_m = self.stopping_distance_m(v);
        z.is_finite()
            && v.is_finite()
            && z.abs() <= self.stroke_m + tol
            && v.abs() <= self.velocity_m_s * (1.0 + 1e-12)
            && if v >= 0.0 {
                z + stop_m <= self.stroke_m + tol
            } else {
                z - stop_m >= -self.stroke_m - tol
            }
    }

    /// At rest at `position_m` clamped into the stroke (zero if not finite): a
    /// feasible state to start from or to hold.
    pub fn hold(&self, position_m: f64) -> Setpoint {
        let z = if position_m.is_finite() {
            position_m.clamp(-self.stroke_m, self.stroke_m)
        } else {
            0.0
        };
        Setpoint::at_rest(z)
    }

    /// The next setpoint after `last` towards `target_m`, which moves at
    /// `target_velocity_m_s` (the request's own rate, for tracking a moving
    /// request without lag; 0 for a fixed target). Always finite and inside the
    /// envelope; a non-finite target brakes to a stop. `last` should be a state
    /// this limiter produced (or at rest inside the stroke): from any other state
    /// the stroke and velocity limits still hold and the acceleration limit gives
    /// way (flagged).
    pub fn step(&self, last: Setpoint, target_m: f64, target_velocity_m_s: f64) -> Limited {
        let zmax = self.stroke_m;
        let vmax = self.velocity_m_s;
        let a = self.dv_m_s;
        let dt = self.dt_s;
        // A foreign state could be anything: bring it into the box so the
        // arithmetic below stays finite.
        let finite_or_zero = |x: f64| if x.is_finite() { x } else { 0.0 };
        let z = finite_or_zero(last.position_m).clamp(-zmax, zmax);
        let v = finite_or_zero(last.velocity_m_s).clamp(-vmax, vmax);

        let mut flags = LimitFlags::NONE;
        let (r, vr) = if target_m.is_finite() {
            if target_m.abs() > zmax {
                flags |= LimitFlags::STROKE;
            }
            let vr = finite_or_zero(target_velocity_m_s);
            (target_m.clamp(-zmax, zmax), vr.clamp(-vmax, vmax))
        } else {
            flags |= LimitFlags::NON_FINITE;
            (z, 0.0)
        };

        // Where to aim: dead-beat onto the request when the relative velocity left
        // afterwards can be cancelled in one step, else along the braking curve
        // towards it (in the frame moving with the request).
        let v_deadbeat = (r - z) / dt;
        let use_deadbeat = (v_deadbeat - vr).abs() <= a;
        let v_aim = if use_deadbeat {
            v_deadbeat
        } else {
            let e = r - vr * dt - z;
            vr + e.signum() * self.braking_velocity_m_s(e.abs())
        };

        // The feasible interval, each bound labelled with the limit it stands for.
        let up = self.braking_velocity_m_s(zmax - z);
        let down = -self.braking_velocity_m_s(zmax + z);
        let (mut hi, mut hi_flag) = (v + a, LimitFlags::ACCELERATION);
        if up < hi {
            (hi, hi_flag) = (up, LimitFlags::STROKE);
        }
        if vmax < hi {
            (hi, hi_flag) = (vmax, LimitFlags::VELOCITY);
        }
        let (mut lo, mut lo_flag) = (v - a, LimitFlags::ACCELERATION);
        if down > lo {
            (lo, lo_flag) = (down, LimitFlags::STROKE);
        }
        if -vmax > lo {
            (lo, lo_flag) = (-vmax, LimitFlags::VELOCITY);
        }
        let mut v_aim = v_aim;
        let forced = lo > hi;
        if forced {
            // Only from a state this limiter did not produce (or by a rounding
            // error): keep stroke and velocity, give up acceleration, and change the
            // velocity as little as possible.
            lo = down.max(-vmax);
            hi = up.min(vmax);
            v_aim = v;
        }
        let (v_new, bound) = if v_aim > hi {
            (hi, hi_flag)
        } else if v_aim < lo {
            (lo, lo_flag)
        } else {
            (v_aim, LimitFlags::NONE)
        };
        let z_new = if use_deadbeat && bound.is_empty() && flags.is_empty() {
            // Exactly the request, not z + v dt rounded: a feasible trajectory
            // passes bit for bit.
            r
        } else {
            (z + v_new * dt).clamp(-zmax, zmax)
        };

        let landed = target_m.is_finite() && (z_new - target_m).abs() <= LANDED_TOLERANCE_M;
        if forced {
            // The acceleration limit gave way: say so even if the request was met.
            flags |= bound | LimitFlags::ACCELERATION;
        } else if landed {
            flags = LimitFlags::NONE;
        } else {
            flags |= bound;
            if flags.is_empty() {
                // Inside the interval but short of the request: either the request
                // moves faster than allowed or the braking curve towards it.
                flags = if target_velocity_m_s.abs() > vmax {
                    LimitFlags::VELOCITY
                } else {
                    LimitFlags::ACCELERATION
                };
            }
        }
        Limited {
            setpoint: Setpoint {
                position_m: z_new,
                velocity_m_s: v_new,
            },
            flags,
        }
    }
}

/// The envelopes of both actuators.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Envelope {
    axes: [AxisEnvelope; 2],
}

impl Envelope {
    /// The envelopes for `limits` (assumed validated) at period `dt_s`.
    pub fn new(limits: &Limits, dt_s: f64) -> Envelope {
        Envelope {
            axes: [
                AxisEnvelope::new(&limits.left, dt_s),
                AxisEnvelope::new(&limits.right, dt_s),
            ],
        }
    }

    /// The envelope of `side`.
    pub fn axis(&self, side: Side) -> &AxisEnvelope {
        &self.axes[side.index()]
    }

    /// Both, left first.
    pub fn axes(&self) -> &[AxisEnvelope; 2] {
        &self.axes
    }
}

/// Checks the measurements of `obs` against `limits`: every position and force
/// valid and within stroke (plus margin) and force limit, every pressure finite and
/// within range. Violations are appended to `out`, in that order.
pub fn check_measurements(limits: &Limits, obs: &Observation, out: &mut Causes) {
    for side in Side::BOTH {
        let l = limits.actuator(side);
        let a = obs.actuator(side);
        match a.position_m {
            Some(z) if z.is_finite() => {
                let limit_m = l.stroke_m + l.stroke_margin_m;
                if z.abs() > limit_m {
                    out.push(Cause::StrokeExceeded {
                        side,
                        position_m: z,
                        limit_m,
                    });
                }
            }
            _ => {
                out.push(Cause::SensorInvalid {
                    sensor: Sensor::Position(side),
                });
            }
        }
        match a.force_n {
            Some(f) if f.is_finite() => {
                if f.abs() > l.force_n {
                    out.push(Cause::ForceExceeded {
                        side,
                        force_n: f,
                        limit_n: l.force_n,
                    });
                }
            }
            _ => {
                out.push(Cause::SensorInvalid {
                    sensor: Sensor::Force(side),
                });
            }
        }
    }
    let pressures: &[f64] = if obs.pressures_absent {
        &[]
    } else {
        &obs.pressures_pa
    };
    for (channel, &p) in pressures.iter().enumerate() {
        let channel = channel as u8;
        if !p.is_finite() {
            out.push(Cause::SensorInvalid {
                sensor: Sensor::Pressure(channel),
            });
        } else if p < limits.pressure_min_pa || p > limits.pressure_max_pa {
            out.push(Cause::PressureOutOfRange {
                channel,
                pressure_pa: p,
                min_pa: limits.pressure_min_pa,
                max_pa: limits.pressure_max_pa,
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observation::ActuatorObservation;

    const DT: f64 = 1e-3;

    fn axis() -> AxisEnvelope {
        AxisEnvelope::new(&ActuatorLimits::default(), DT)
    }

    /// Runs `n` steps towards `target(k)` (with its finite-difference velocity),
    /// checking the envelope at every step; returns the setpoints and flags.
    fn run(
        e: &AxisEnvelope,
        start: Setpoint,
        n: usize,
        target: impl Fn(usize) -> f64,
    ) -> Vec<Limited> {
        let mut sp = start;
        let mut out = Vec::with_capacity(n);
        let mut prev = target(0);
        for k in 1..=n {
            let r = target(k);
            let vr = if r.is_finite() && prev.is_finite() {
                (r - prev) / e.dt_s()
            } else {
                0.0
            };
            prev = r;
            let l = e.step(sp, r, vr);
            assert_inside(e, sp, l.setpoint);
            sp = l.setpoint;
            out.push(l);
        }
        out
    }

    fn assert_inside(e: &AxisEnvelope, last: Setpoint, next: Setpoint) {
        let (z, v) = (next.position_m, next.velocity_m_s);
        assert!(z.is_finite() && v.is_finite(), "{next:?}");
        assert!(z.abs() <= e.stroke_m(), "stroke: {next:?}");
        assert!(
            v.abs() <= e.velocity_m_s() * (1.0 + 1e-12),
            "velocity: {next:?}"
        );
        let dv = (v - last.velocity_m_s).abs();
        assert!(
            dv <= e.max_velocity_step_m_s() * (1.0 + 1e-9),
            "acceleration: {last:?} -> {next:?}"
        );
        let dz = (z - last.position_m) / e.dt_s();
        assert!((dz - v).abs() <= 1e-9, "consistency: {last:?} -> {next:?}");
        assert!(e.is_feasible(next), "brakeable: {next:?}");
    }

    #[test]
    fn a_feasible_trajectory_passes_bit_for_bit() {
        let e = axis();
        // 8 mm at 5 Hz: 0.25 m/s peak, 7.9 m/s^2 peak.
        let w = 2.0 * std::f64::consts::PI * 5.0;
        let r = |k: usize| 0.008 * (w * k as f64 * DT).cos() - 0.004;
        // Started at rest at the first sample (a cosine starts at rest).
        let out = run(&e, Setpoint::at_rest(r(0)), 2000, r);
        for (k, l) in (1..).zip(&out) {
            assert!(!l.is_limited(), "step {k}: {l:?}");
            assert_eq!(l.setpoint.position_m, r(k));
        }
    }

    #[test]
    fn a_step_arrives_without_overshoot_and_then_passes() {
        let e = axis();
        let out = run(&e, Setpoint::ZERO, 200, |_| 0.01);
        let arrived = out.iter().position(|l| !l.is_limited()).unwrap();
        // Time-optimal 10 mm at 0.5 m/s, 30 m/s^2 (trapezoid): d/V + V/A = 36.7 ms;
        // sampled, a cycle or two less (each cycle moves at its end velocity).
        assert!((34..=38).contains(&arrived), "{arrived}");
        for l in &out[..arrived] {
            assert!(l.setpoint.position_m <= 0.01);
            assert!(l.is_limited(), "{l:?}");
        }
        // Lands dead-beat (with the velocity of the last approach step), then rests.
        assert_eq!(out[arrived].setpoint.position_m, 0.01);
        assert!(out[arrived + 1..]
            .iter()
            .all(|l| l.setpoint == Setpoint::at_rest(0.01)));
        let out = run(&e, Setpoint::ZERO, 100, |_| -0.002);
        // 2 mm is a triangle, 2 sqrt(d / A) = 16.3 ms, limited by acceleration only.
        let arrived = out.iter().position(|l| !l.is_limited()).unwrap();
        assert!((14..=18).contains(&arrived), "{arrived}");
        assert!(out[..arrived]
            .iter()
            .all(|l| l.flags == LimitFlags::ACCELERATION && l.setpoint.position_m >= -0.002));
        assert!(out[arrived + 1..]
            .iter()
            .all(|l| l.setpoint == Setpoint::at_rest(-0.002)));
    }

    #[test]
    fn a_long_step_is_velocity_limited() {
        let e = axis();
        let out = run(&e, Setpoint::at_rest(-0.015), 200, |_| 0.015);
        assert!(out
            .iter()
            .any(|l| l.flags.contains(LimitFlags::VELOCITY) && l.setpoint.velocity_m_s == 0.5));
        assert_eq!(out.last().unwrap().setpoint, Setpoint::at_rest(0.015));
        assert!(out.iter().all(|l| l.setpoint.position_m <= 0.015));
    }

    #[test]
    fn brakes_in_time_for_the_stroke_where_a_naive_limiter_overshoots() {
        let e = axis();
        // Full speed towards the stroke with a request far beyond it.
        let start = Setpoint {
            position_m: 0.0,
            velocity_m_s: 0.5,
        };
        assert!(e.is_feasible(start));
        let out = run(&e, start, 200, |_| 1.0);
        assert!(out.iter().all(|l| l.flags.contains(LimitFlags::STROKE)));
        let last = out.last().unwrap().setpoint;
        assert_eq!(last, Setpoint::at_rest(0.015));

        // The naive limiter: clamp acceleration, then velocity, then position.
        let (mut z, mut v) = (0.0f64, 0.5f64);
        let mut worst_dv = 0.0f64;
        for _ in 0..200 {
            let v_want = ((0.015f64.min(1.0) - z) / DT).clamp(-0.5, 0.5);
            let v_new = v_want.clamp(v - 30.0 * DT, v + 30.0 * DT);
            let z_new = (z + v_new * DT).clamp(-0.015, 0.015);
            worst_dv = worst_dv.max(((z_new - z) / DT - v).abs());
            v = (z_new - z) / DT;
            z = z_new;
        }
        // It hits the stroke at speed: a velocity jump far beyond A dt = 0.03 m/s.
        assert!(worst_dv > 0.1, "{worst_dv}");
    }

    #[test]
    fn non_finite_requests_brake_to_a_stop() {
        let e = axis();
        let start = Setpoint {
            position_m: 0.005,
            velocity_m_s: -0.4,
        };
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let out = run(&e, start, 100, |_| bad);
            assert!(out.iter().all(|l| l.flags.contains(LimitFlags::NON_FINITE)));
            assert_eq!(out.last().unwrap().setpoint.velocity_m_s, 0.0);
        }
        // A non-finite velocity of the request is taken as zero.
        let l = e.step(Setpoint::ZERO, 0.0, f64::NAN);
        assert_eq!(l.setpoint, Setpoint::ZERO);
        assert!(!l.is_limited());
    }

    #[test]
    fn wild_requests_are_clamped_and_flagged() {
        let e = axis();
        let out = run(&e, Setpoint::ZERO, 300, |k| {
            if k % 2 == 0 {
                1e300
            } else {
                -1e300
            }
        });
        assert!(out.iter().all(|l| l.flags.contains(LimitFlags::STROKE)));
    }

    #[test]
    fn a_foreign_state_keeps_stroke_and_velocity_and_flags_acceleration() {
        let e = axis();
        let bad = Setpoint {
            position_m: 0.015,
            velocity_m_s: 0.5,
        };
        assert!(!e.is_feasible(bad));
        let l = e.step(bad, 0.015, 0.0);
        assert!(l.setpoint.position_m <= 0.015);
        assert!(l.flags.contains(LimitFlags::ACCELERATION));
        // Non-finite state: taken as zero.
        let l = e.step(
            Setpoint {
                position_m: f64::NAN,
                velocity_m_s: f64::INFINITY,
            },
            0.0,
            0.0,
        );
        assert!(l.setpoint.position_m.is_finite() && l.setpoint.velocity_m_s.is_finite());
    }

    #[test]
    fn tracks_a_request_moving_faster_than_allowed_at_the_velocity_limit() {
        let e = axis();
        // 1 m/s ramp from zero: twice the limit.
        let out = run(&e, Setpoint::ZERO, 25, |k| k as f64 * 1e-3);
        let l = out.last().unwrap();
        assert!(l.flags.contains(LimitFlags::VELOCITY), "{l:?}");
        assert!((l.setpoint.velocity_m_s - 0.5).abs() < 1e-12);
    }

    #[test]
    fn hold_and_feasibility() {
        let e = axis();
        assert_eq!(e.hold(0.02), Setpoint::at_rest(0.015));
        assert_eq!(e.hold(-0.02), Setpoint::at_rest(-0.015));
        assert_eq!(e.hold(f64::NAN), Setpoint::ZERO);
        assert!(e.is_feasible(e.hold(0.015)));
        // From 0.5 m/s at 30 m/s^2 and 1 kHz: steps at 0.47, 0.44, ... 0.02 m/s, 3.92 mm
        // (the continuous v^2 / 2A is 4.17 mm).
        assert!((e.stopping_distance_m(0.5) - 0.00392).abs() < 1e-12);
        assert_eq!(e.stopping_distance_m(0.03), 0.0);
        assert_eq!(e.stopping_distance_m(0.0), 0.0);
        let sp = |z, v| Setpoint {
            position_m: z,
            velocity_m_s: v,
        };
        assert!(e.is_feasible(sp(0.01108, 0.5)));
        assert!(!e.is_feasible(sp(0.01109, 0.5)));
        assert!(e.is_feasible(sp(-0.01108, -0.5)));
        assert!(!e.is_feasible(sp(-0.01109, -0.5)));
        assert!(e.is_feasible(sp(-0.01109, 0.5)));
        assert!(!e.is_feasible(sp(0.0, 0.6)));
        assert!(!e.is_feasible(sp(f64::NAN, 0.0)));
        assert_eq!(e.max_velocity_step_m_s(), 0.03);
        assert_eq!(e.acceleration_m_s2(), 30.0);
    }

    #[test]
    fn flags_print_their_names() {
        assert_eq!(LimitFlags::NONE.to_string(), "none");
        assert_eq!(
            (LimitFlags::STROKE | LimitFlags::ACCELERATION).to_string(),
            "stroke+acceleration"
        );
        let mut f = LimitFlags::NONE;
        f |= LimitFlags::NON_FINITE;
        assert_eq!(f.bits(), 8);
        assert!(f.contains(LimitFlags::NON_FINITE) && !f.contains(LimitFlags::STROKE));
    }

    fn healthy() -> Observation {
        let a = ActuatorObservation {
            position_m: Some(0.0),
            force_n: Some(0.0),
            received_s: Some(0.0),
        };
        Observation {
            actuators: [a, a],
            pressures_pa: [6.5e6; 6],
            ..Default::default()
        }
    }

    #[test]
    fn measurements_are_checked_against_the_limits() {
        let l = Limits::default();
        let mut out = Causes::new();
        check_measurements(&l, &healthy(), &mut out);
        assert!(out.is_empty(), "{out:?}");

        let mut o = healthy();
        o.actuators[0].position_m = Some(0.0171);
        o.actuators[1].position_m = Some(-0.0169); // within the 2 mm margin
        o.actuators[1].force_n = Some(-40_001.0);
        o.pressures_pa[2] = 0.05e6;
        o.pressures_pa[5] = 21e6;
        check_measurements(&l, &o, &mut out);
        let got: Vec<_> = out.iter().collect();
        assert_eq!(
            got,
            vec![
                Cause::StrokeExceeded {
                    side: Side::Left,
                    position_m: 0.0171,
                    limit_m: 0.017
                },
                Cause::ForceExceeded {
                    side: Side::Right,
                    force_n: -40_001.0,
                    limit_n: 40_000.0
                },
                Cause::PressureOutOfRange {
                    channel: 2,
                    pressure_pa: 0.05e6,
                    min_pa: 0.1e6,
                    max_pa: 20e6
                },
                Cause::PressureOutOfRange {
                    channel: 5,
                    pressure_pa: 21e6,
                    min_pa: 0.1e6,
                    max_pa: 20e6
                },
            ]
        );

        let mut o = healthy();
        o.actuators[0].position_m = None;
        o.actuators[1].force_n = Some(f64::NAN);
        o.pressures_pa[0] = f64::INFINITY;
        out.clear();
        check_measurements(&l, &o, &mut out);
        let got: Vec<_> = out.iter().collect();
        assert_eq!(
            got,
            vec![
                Cause::SensorInvalid {
                    sensor: Sensor::Position(Side::Left)
                },
                Cause::SensorInvalid {
                    sensor: Sensor::Force(Side::Right)
                },
                Cause::SensorInvalid {
                    sensor: Sensor::Pressure(0)
                },
            ]
        );
    }
}
