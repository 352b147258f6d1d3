//! The physics of a simulated rig: two delayed second-order servo actuators
//! driving the nonlinear HIS model, and a load cell on each rod, stepped at a
//! fixed internal rate. No protocol, no device states: a simulated device (such
//! as `SimDevice`) is a protocol and behaviour front end over a `Plant`.

use hisrig_model::his::{HisModel, HisOutput, HisParams};
use hisrig_model::Strokes;
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;

use super::config::{ConfigError, SimDeviceConfig};
use super::load_cell::LoadCell;
use super::servo::{DelayLine, Servo};
use crate::protocol::Actuator;

/// Seed of the load-cell noise stream, combined with the configuration's seed.
/// A stream of its own, so that what a front end draws for its injections (frame
/// drops, CRC corruption) never changes the noise.
const STREAM_NOISE: u64 = 0x6E6F_6973_6500_0001;

/// How an actuator's position reference moves at each internal step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Motion {
    /// Takes the target (`Plant::set_target_m`) as the reference at every step.
    /// Switching to Follow from another mode first sets the target to the present
    /// reference, so the actuator does not move until a new target is set.
    Follow,
    /// Stays where it is.
    Hold,
    /// Stays where it is until the plant time given (s, as `Plant::time_s`), then
    /// ramps to zero as `Ramp`. A time that is not a number holds for ever.
    HoldUntil(f64),
    /// Moves to zero at `ramp_velocity_m_s`, then switches to `Hold` at zero.
    Ramp,
    /// Hydraulically locked where it is: setting it stops the actuator dead
    /// (velocity zero, reference and target at its position, delay flushed), and
    /// the servo is not stepped while it lasts.
    Locked,
}

/// One actuator: motion mode, reference, delay, servo and its sensors.
#[derive(Debug, Clone)]
struct Axis {
    motion: Motion,
    reference_m: f64,
    target_m: f64,
    delay: DelayLine,
    servo: Servo,
    cell: LoadCell,
    frozen: bool,
    force_bias_n: f64,
    /// The position and the load cell's reading on their way to the sensed ones
    /// (`position_delay_s`, `force_delay_s`).
    position_delay: DelayLine,
    force_delay: DelayLine,
    sensed_position_m: f64,
    sensed_force_n: f64,
}

impl Axis {
    /// One step of the ramp to zero; holds at zero.
    fn ramp(&mut self, dx_m: f64) {
        let r = self.reference_m;
        self.reference_m = if r.abs() <= dx_m {
            0.0
        } else {
            r - dx_m * r.signum()
        };
        if self.reference_m == 0.0 {
            self.motion = Motion::Hold;
        }
    }

    /// Reference and target at the actuator's present position, delay flushed.
    fn settle_at_position(&mut self) {
        let x = self.servo.position_m();
        self.reference_m = x;
        self.target_m = x;
        self.delay.fill(x);
    }
}

/// The physics a simulated device runs: two servo-hydraulic actuators (left,
/// right), the HIS model they drive and a load cell on each rod.
///
/// # Contract
///
/// **Time.** The plant starts at time 0 at rest and advances only by `step`, one
/// internal step of `1 / internal_rate_hz` each; `time_s` is the end of the last
/// step (`steps() * step_s()`). Everything set between two steps (targets, motion
/// modes, injections) takes effect in the next step. `step` does not allocate and
/// no input panics: non-finite targets and references are ignored.
///
/// **Actuators.** Each actuator follows its position reference through a pure
/// delay (`delay_s`, ring buffer) and a second-order servo (`natural_freq_hz`,
/// `damping_ratio`), integrated exactly at the internal rate. At each step the
/// reference first moves according to the axis's `Motion` (Follow: the target;
/// Hold; HoldUntil: hold, then ramp; Ramp: towards zero by `ramp_velocity_m_s *
/// step_s()`, then Hold at zero; Locked: neither the reference nor the servo
/// moves), then the delay and the servo advance. There is no travel limit here:
/// a front end clamps its targets. The actuator positions and velocities are the
/// HIS strokes (positive up) at every step.
///
/// **HIS.** At every step the HIS model is advanced by `step_s()` to the strokes
/// just computed; `his_output` is its output at the end of the last step (rod
/// forces, pressures, flows, the limits reached during the step).
///
/// **Sensors.** Each load cell reads the HIS rod force (`F = A (p_lower -
/// p_upper)`) through a first-order low-pass at `load_cell_bandwidth_hz`, plus
/// Gaussian noise of `load_cell_noise_n` RMS (one sample per cell per step, left
/// first, from a stream seeded by `seed`, drawn whatever the injections, so the
/// same seed gives the same noise), plus the force bias, saturated at
/// `load_cell_range_n`, minus the zero offset, delayed by `force_delay_s`
/// (`measured_forces_n`). A raw
/// reading beyond the range, or not a number, is `force_over_range`. The sensed
/// position is the actuator position delayed by `position_delay_s` (both delays
/// are ring buffers at the internal step, fractions of a step interpolated). A
/// frozen sensor keeps its last sensed position and force (at start-up: position 0, the initial rod force plus the
/// bias). `zero_load_cells` takes the present filtered reading, bias included,
/// as the offset. The start-up freezes and bias are those of the configuration.
#[derive(Debug, Clone)]
pub struct Plant {
    dt_s: f64,
    steps: u64,
    ramp_step_m: f64,
    noise_n: f64,
    his: HisModel,
    his_out: HisOutput,
    axes: [Axis; 2],
    rng_noise: Xoshiro256PlusPlus,
}

impl Plant {
    /// A plant at rest: actuators centred and holding, the HIS at equilibrium,
    /// the load cells settled on the initial rod forces, the start-up sensor
    /// freezes and force bias of `cfg`. Both configurations are validated (the
    /// `[simdev]` one first).
    pub fn new(cfg: &SimDeviceConfig, his: HisParams) -> Result<Plant, ConfigError> {
        cfg.validate()?;
        let model = HisModel::new(&his)?;
        let his_out = *model.last_output();
        let dt_s = 1.0 / cfg.internal_rate_hz;
        let forces = [his_out.f_l_n, his_out.f_r_n];
        let frozen = [cfg.frozen_sensor_left, cfg.frozen_sensor_right];
        let axis = |i: usize| Axis {
            motion: Motion::Hold,
            reference_m: 0.0,
            target_m: 0.0,
            delay: DelayLine::new(cfg.delay_s, dt_s, 0.0),
            servo: Servo::new(cfg.natural_freq_hz, cfg.damping_ratio, dt_s),
            cell: LoadCell::new(
                cfg.load_cell_bandwidth_hz,
                dt_s,
                cfg.load_cell_range_n,
                forces[i],
            ),
            frozen: frozen[i],
            force_bias_n: cfg.force_bias_n,
            position_delay: DelayLine::new(cfg.position_delay_s, dt_s, 0.0),
            force_delay: DelayLine::new(cfg.force_delay_s, dt_s, forces[i] + cfg.force_bias_n),
            sensed_position_m: 0.0,
            sensed_force_n: forces[i] + cfg.force_bias_n,
        };
        Ok(Plant {
            dt_s,
            steps: 0,
            ramp_step_m: cfg.ramp_velocity_m_s * dt_s,
            noise_n: cfg.load_cell_noise_n,
            his: model,
            his_out,
            axes: [axis(0), axis(1)],
            rng_noise: Xoshiro256PlusPlus::seed_from_u64(cfg.seed ^ STREAM_NOISE),
        })
    }

    /// The internal step (s): `1 / internal_rate_hz`.
    pub fn step_s(&self) -> f64 {
        self.dt_s
    }

    /// Internal steps made so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The plant time (s): the end of the last internal step.
    pub fn time_s(&self) -> f64 {
        self.steps as f64 * self.dt_s
    }

    /// One internal step: references (by motion mode), delays and servos, the
    /// HIS model, then the load cells and sensors. No allocation.
    pub fn step(&mut self) {
        let t_s = self.time_s();
        let dx_m = self.ramp_step_m;
        for a in &mut self.axes {
            match a.motion {
                Motion::Follow => a.reference_m = a.target_m,
                Motion::Hold | Motion::Locked => {}
                Motion::HoldUntil(until_s) => {
                    if t_s >= until_s {
                        a.motion = Motion::Ramp;
                        a.ramp(dx_m);
                    }
                }
                Motion::Ramp => a.ramp(dx_m),
            }
            if a.motion != Motion::Locked {
                let u = a.delay.push(a.reference_m);
                a.servo.step(u);
            }
        }
        let strokes = Strokes {
            z_l_m: self.axes[0].servo.position_m(),
            z_r_m: self.axes[1].servo.position_m(),
            v_l_m_s: self.axes[0].servo.velocity_m_s(),
            v_r_m_s: self.axes[1].servo.velocity_m_s(),
        };
        self.his_out = self.his.step(strokes, self.dt_s);
        let forces = [self.his_out.f_l_n, self.his_out.f_r_n];
        for (i, a) in self.axes.iter_mut().enumerate() {
            // Drawn whether or not the sensor is frozen, so the noise stream does
            // not depend on the injections.
            let z: f64 = self.rng_noise.sample(StandardNormal);
            a.cell.step(forces[i], self.noise_n * z, a.force_bias_n);
            // Delayed whether or not frozen, so a release shows the present reading.
            let position_m = a.position_delay.push(a.servo.position_m());
            let force_n = a.force_delay.push(a.cell.reading_n());
            if !a.frozen {
                a.sensed_position_m = position_m;
                a.sensed_force_n = force_n;
            }
        }
        self.steps += 1;
    }

    /// How `actuator`'s reference moves now.
    pub fn motion(&self, actuator: Actuator) -> Motion {
        self.axes[actuator.index()].motion
    }

    /// Sets how `actuator`'s reference moves from the next step (see `Motion`
    /// for what switching to Follow and to Locked does at once).
    pub fn set_motion(&mut self, actuator: Actuator, motion: Motion) {
        let a = &mut self.axes[actuator.index()];
        match motion {
            Motion::Follow if a.motion != Motion::Follow => a.target_m = a.reference_m,
            Motion::Locked => {
                a.servo.lock();
                a.settle_at_position();
            }
            _ => {}
        }
        a.motion = motion;
    }

    /// Holds `actuator` where it actually is (reference and target at its
    /// position, delay flushed; motion Hold), not where its reference had got to:
    /// the servo settles from its present state without a new move.
    pub fn hold_at_position(&mut self, actuator: Actuator) {
        let a = &mut self.axes[actuator.index()];
        a.settle_at_position();
        a.motion = Motion::Hold;
    }

    /// The position `actuator` follows in Follow mode (m). Ignored when not finite.
    pub fn set_target_m(&mut self, actuator: Actuator, position_m: f64) {
        if position_m.is_finite() {
            self.axes[actuator.index()].target_m = position_m;
        }
    }

    /// Moves `actuator`'s reference, and its target, to `position_m` at once
    /// (a step into the delay and the servo, not a ramp), e.g. to start a ramp
    /// from there. Ignored when not finite.
    pub fn set_reference_m(&mut self, actuator: Actuator, position_m: f64) {
        if position_m.is_finite() {
            let a = &mut self.axes[actuator.index()];
            a.reference_m = position_m;
            a.target_m = position_m;
        }
    }

    /// `actuator`'s target (m).
    pub fn target_m(&self, actuator: Actuator) -> f64 {
        self.axes[actuator.index()].target_m
    }

    /// `actuator`'s position reference before the delay (m).
    pub fn reference_m(&self, actuator: Actuator) -> f64 {
        self.axes[actuator.index()].reference_m
    }

    /// `actuator`'s reference is exactly zero (e.g. a ramp to zero is complete;
    /// the actuator itself may still be settling through the delay and servo).
    pub fn at_zero(&self, actuator: Actuator) -> bool {
        self.axes[actuator.index()].reference_m == 0.0
    }

    /// The true actuator positions (m), left then right (not the sensors').
    pub fn positions_m(&self) -> [f64; 2] {
        self.axes.each_ref().map(|a| a.servo.position_m())
    }

    /// The true actuator velocities (m/s), left then right.
    pub fn velocities_m_s(&self) -> [f64; 2] {
        self.axes.each_ref().map(|a| a.servo.velocity_m_s())
    }

    /// The sensed actuator positions (m), left then right: the true ones, or the
    /// last one before a sensor was frozen.
    pub fn sensed_positions_m(&self) -> [f64; 2] {
        self.axes.each_ref().map(|a| a.sensed_position_m)
    }

    /// The forces the load cells report (N), left then right: filtered, noisy,
    /// biased, saturated, zeroed, possibly frozen.
    pub fn measured_forces_n(&self) -> [f64; 2] {
        self.axes.each_ref().map(|a| a.sensed_force_n)
    }

    /// Whether each load cell's raw reading (filtered force, noise and bias,
    /// before saturation and zeroing) is beyond its range or not a number, left
    /// then right. Not affected by a frozen sensor.
    pub fn force_over_range(&self) -> [bool; 2] {
        self.axes.each_ref().map(|a| a.cell.overloaded())
    }

    /// The HIS model's output at the end of the last internal step.
    pub fn his_output(&self) -> &HisOutput {
        &self.his_out
    }

    /// Takes the present filtered reading of both load cells, bias included, as
    /// their zero offset.
    pub fn zero_load_cells(&mut self) {
        for a in &mut self.axes {
            a.cell.zero();
        }
    }

    /// Freezes (true) or releases `actuator`'s sensors (position and force).
    pub fn set_sensor_frozen(&mut self, actuator: Actuator, frozen: bool) {
        self.axes[actuator.index()].frozen = frozen;
    }

    /// Whether `actuator`'s sensors are frozen.
    pub fn sensor_frozen(&self, actuator: Actuator) -> bool {
        self.axes[actuator.index()].frozen
    }

    /// The bias added to `actuator`'s load cell reading (N) from the next step.
    /// Ignored when not finite.
    pub fn set_force_bias_n(&mut self, actuator: Actuator, bias_n: f64) {
        if bias_n.is_finite() {
            self.axes[actuator.index()].force_bias_n = bias_n;
        }
    }

    /// The bias on `actuator`'s load cell (N).
    pub fn force_bias_n(&self, actuator: Actuator) -> f64 {
        self.axes[actuator.index()].force_bias_n
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const L: Actuator = Actuator::Left;
    const R: Actuator = Actuator::Right;

    fn quiet() -> Plant {
        let cfg = SimDeviceConfig {
            load_cell_noise_n: 0.0,
            ..SimDeviceConfig::default()
        };
        Plant::new(&cfg, HisParams::default()).unwrap()
    }

    fn run(p: &mut Plant, duration_s: f64) {
        let n = (duration_s / p.step_s()).round() as usize;
        for _ in 0..n {
            p.step();
        }
    }

    #[test]
    fn time_is_whole_steps_and_the_plant_starts_at_rest() {
        let mut p = quiet();
        assert_eq!(p.time_s(), 0.0);
        assert_eq!(p.motion(L), Motion::Hold);
        run(&mut p, 0.1);
        assert_eq!(p.steps(), 200);
        assert_eq!(p.time_s(), 200.0 * p.step_s());
        assert_eq!(p.positions_m(), [0.0, 0.0]);
        assert!(p.force_over_range().iter().all(|o| !o));
    }

    #[test]
    fn each_axis_moves_in_its_own_mode() {
        let mut p = quiet();
        p.set_target_m(L, 0.002);
        p.set_motion(L, Motion::Follow);
        // Entering Follow starts from the reference, not from a stale target.
        assert_eq!(p.target_m(L), 0.0);
        p.set_target_m(L, 0.002);
        p.set_target_m(L, f64::NAN);
        p.set_target_m(R, 0.003);
        run(&mut p, 0.5);
        let x = p.positions_m();
        assert!((x[0] - 0.002).abs() < 1e-6, "{x:?}");
        assert_eq!(x[1], 0.0, "the right axis holds: its target is not used");
        assert!(p.sensed_positions_m()[0] == x[0]);

        p.set_motion(L, Motion::HoldUntil(p.time_s() + 0.05));
        run(&mut p, 0.05);
        assert_eq!(p.reference_m(L), 0.002);
        // 2 mm at 10 mm/s: 0.2 s, then Hold at zero.
        run(&mut p, 0.1);
        assert_eq!(p.motion(L), Motion::Ramp);
        run(&mut p, 0.15);
        assert_eq!(p.motion(L), Motion::Hold);
        assert!(p.at_zero(L));
        run(&mut p, 0.3);
        assert!(p.positions_m()[0].abs() < 1e-6);
    }

    #[test]
    fn locked_stops_dead_and_hold_at_position_settles_where_it_is() {
        let mut p = quiet();
        p.set_motion(L, Motion::Follow);
        p.set_target_m(L, 0.004);
        run(&mut p, 0.015);
        assert!(p.velocities_m_s()[0] > 0.01, "{:?}", p.velocities_m_s());
        p.set_motion(L, Motion::Locked);
        let x = p.positions_m()[0];
        assert_eq!(p.velocities_m_s()[0], 0.0);
        assert_eq!(p.reference_m(L), x);
        run(&mut p, 0.1);
        assert_eq!(p.positions_m()[0], x);
        p.hold_at_position(L);
        assert_eq!(p.motion(L), Motion::Hold);
        run(&mut p, 0.1);
        let moved = (p.positions_m()[0] - x).abs();
        assert!(
            moved < 1e-12,
            "no new move: reference and delay at x ({moved})"
        );
    }

    #[test]
    fn frozen_sensors_bias_and_zeroing() {
        let mut p = quiet();
        let f0 = p.measured_forces_n();
        p.set_force_bias_n(R, 100.0);
        p.set_force_bias_n(R, f64::INFINITY);
        assert_eq!(p.force_bias_n(R), 100.0);
        run(&mut p, 0.1);
        assert!((p.measured_forces_n()[1] - f0[1] - 100.0).abs() < 1e-6);
        assert_eq!(p.measured_forces_n()[0], f0[0]);
        p.set_sensor_frozen(L, true);
        p.set_motion(L, Motion::Follow);
        p.set_target_m(L, 0.001);
        run(&mut p, 0.3);
        assert!(p.sensor_frozen(L));
        assert_eq!(p.sensed_positions_m()[0], 0.0);
        assert_eq!(p.measured_forces_n()[0], f0[0]);
        assert!(
            p.his_output().f_l_n != f0[0],
            "the rod force itself changed"
        );
        p.set_motion(L, Motion::Hold);
        p.set_sensor_frozen(L, false);
        run(&mut p, 0.5);
        p.zero_load_cells();
        run(&mut p, 0.01);
        let f = p.measured_forces_n();
        assert!(f[0].abs() < 1.0 && f[1].abs() < 1.0, "{f:?}");
        assert_eq!(p.sensed_positions_m()[0], p.positions_m()[0]);
    }

    #[test]
    fn the_sensor_delays_skew_the_readings_by_whole_steps() {
        let cfg = SimDeviceConfig {
            load_cell_noise_n: 0.0,
            position_delay_s: 0.002,
            force_delay_s: 0.005,
            ..SimDeviceConfig::default()
        };
        let mut p = Plant::new(&cfg, HisParams::default()).unwrap();
        let mut quiet = quiet();
        for x in [&mut p, &mut quiet] {
            x.set_motion(L, Motion::Follow);
            x.set_target_m(L, 0.003);
        }
        let (mut pos, mut force) = (Vec::new(), Vec::new());
        for _ in 0..200 {
            p.step();
            quiet.step();
            pos.push((p.sensed_positions_m()[0], quiet.sensed_positions_m()[0]));
            force.push((p.measured_forces_n()[0], quiet.measured_forces_n()[0]));
        }
        // 2 ms = 4 steps, 5 ms = 10 steps at 2 kHz.
        for k in 10..200 {
            assert_eq!(pos[k].0, pos[k - 4].1, "step {k}");
            assert_eq!(force[k].0, force[k - 10].1, "step {k}");
        }
        assert!(pos[150].1 > 1e-3, "it moved");
    }
}
