//! The all-numerical prediction of a hardware-in-the-loop run: the same scenario
//! and vehicle with every wheelset's HIS numerical. It gives the indices the HIL
//! run is compared with, and, before anything moves, the strokes, rates and
//! forces the physical wheelset will ask of the rig, checked against its envelope.

use hisrig_model::scenario::{CrosswindRun, RideRun, Step};
use hisrig_model::vehicle::{HisSource, PrimaryVertical, TrainType, Vehicle, VehicleConfig};
use hisrig_safety::Limits;

use super::program::{CommandShaper, ScenarioRun};
use crate::scenario::{RunOutcome, Scenario, ScenarioFile};
use hisrig_model::compensation::Compensator;
use hisrig_runtime::config::HilSection;

/// The vehicle configuration of a run: the HIS layout with the file's HIS
/// parameters, `external` wheelset (0 leading) supplied from outside, if any.
pub fn vehicle_config(file: &ScenarioFile, external: Option<usize>) -> VehicleConfig {
    let mut c = TrainType::His.config_with_his(HisSource::Numerical, file.his);
    if let Some(j) = external {
        c.primary[j] = PrimaryVertical::SpringHis(HisSource::External);
    }
    c
}

/// A fresh scenario run for `vehicle`.
pub fn scenario_run(
    file: &ScenarioFile,
    scenario: Scenario,
    vehicle: &Vehicle,
) -> anyhow::Result<ScenarioRun> {
    Ok(match scenario {
        Scenario::Ride => {
            ScenarioRun::Ride(Box::new(RideRun::new(&file.vehicle, vehicle, &file.ride)?))
        }
        Scenario::Crosswind => ScenarioRun::Crosswind(Box::new(CrosswindRun::new(
            &file.vehicle,
            &file.wind,
            &file.crosswind,
        )?)),
    })
}

/// The extremes the physical wheelset reached in the prediction, per side, with the
/// simulated time of each.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Extremes {
    /// Largest |stroke| (m) and when.
    pub stroke_m: [(f64, f64); 2],
    /// Largest |stroke rate| (m/s) and when.
    pub velocity_m_s: [(f64, f64); 2],
    /// Largest |stroke acceleration| (m/s^2, by differences) and when.
    pub acceleration_m_s2: [(f64, f64); 2],
    /// Largest |HIS force| (N) and when.
    pub force_n: [(f64, f64); 2],
    /// The compensated command's largest |stroke| (m), |rate| (m/s) and
    /// |acceleration| (m/s^2), by differences as the envelope sees setpoints, with
    /// when; the actuator taken as the configured delay.
    pub command_m: [[(f64, f64); 3]; 2],
    /// Lowest and highest HIS pressure (Pa) and when.
    pub pressure_min_pa: (f64, f64),
    /// Highest.
    pub pressure_max_pa: (f64, f64),
}

fn keep(slot: &mut (f64, f64), value: f64, t_s: f64) {
    if value.abs() > slot.0 {
        *slot = (value.abs(), t_s);
    }
}

/// Runs the prediction, with the commands `hil`'s compensation would send for it,
/// for at most `max_steps` steps (`None`: the whole scenario; a run that stopped
/// early is compared over the same stretch of the same track); `progress` gets
/// the fraction done.
pub fn predict(
    file: &ScenarioFile,
    scenario: Scenario,
    hil: &HilSection,
    max_steps: Option<usize>,
    progress: &mut dyn FnMut(f64),
) -> anyhow::Result<(RunOutcome, Extremes)> {
    let wheelset = hil.wheelset_index();
    let mut vehicle = Vehicle::new(&file.vehicle, &vehicle_config(file, None))?;
    let mut run = scenario_run(file, scenario, &vehicle)?;
    let steps = run.steps().max(1);
    let dt = file.step_s(scenario);
    let comp = || Compensator::new(&hil.compensation, dt);
    let mut shaper = CommandShaper::new([comp()?, comp()?], hil.compensation_band_hz, 1.0 / dt)?;
    // The actuator as a pure delay of the configured length.
    let lag = (hil.compensation.delay_s / dt).round() as usize;
    let mut history: std::collections::VecDeque<[f64; 2]> = std::collections::VecDeque::new();
    let mut commands: [Option<(f64, f64)>; 2] = [None; 2];
    let mut ext = Extremes {
        pressure_min_pa: (f64::INFINITY, 0.0),
        pressure_max_pa: (f64::NEG_INFINITY, 0.0),
        ..Extremes::default()
    };
    let mut previous_v: Option<[f64; 2]> = None;
    let mut k = 0usize;
    loop {
        if max_steps.is_some_and(|m| k >= m) {
            break;
        }
        let t = match run.step_vehicle(&mut vehicle) {
            Step::Stepped(s) => s.t_s,
            Step::Done => break,
            Step::Rejected { t_s } => {
                anyhow::bail!("the vehicle model refused its input at t = {t_s} s")
            }
        };
        let s = vehicle.primary_strokes(wheelset);
        let f = vehicle.his_forces(wheelset);
        let v = [s.v_l_m_s, s.v_r_m_s];
        // The actuator's position: the command of `lag` cycles ago.
        let measured = if history.len() > lag {
            history.pop_front().unwrap_or([0.0; 2])
        } else {
            [0.0; 2]
        };
        let desired = [s.z_l_m, s.z_r_m];
        let c = shaper.command(desired, v, measured, k == 0);
        history.push_back(c);
        for i in 0..2 {
            keep(&mut ext.command_m[i][0], c[i], t);
            if let Some((c1, v1)) = commands[i] {
                let vc = (c[i] - c1) / dt;
                keep(&mut ext.command_m[i][1], vc, t);
                keep(&mut ext.command_m[i][2], (vc - v1) / dt, t);
                commands[i] = Some((c[i], vc));
            } else {
                commands[i] = Some((c[i], 0.0));
            }
        }
        if let Some(out) = vehicle.his_output(wheelset) {
            let p = out.pressures;
            for x in [p.ul_pa, p.ll_pa, p.ur_pa, p.lr_pa, p.g1_pa, p.g2_pa] {
                if x < ext.pressure_min_pa.0 {
                    ext.pressure_min_pa = (x, t);
                }
                if x > ext.pressure_max_pa.0 {
                    ext.pressure_max_pa = (x, t);
                }
            }
        }
        for i in 0..2 {
            keep(&mut ext.stroke_m[i], [s.z_l_m, s.z_r_m][i], t);
            keep(&mut ext.velocity_m_s[i], v[i], t);
            keep(&mut ext.force_n[i], f[i], t);
            if let Some(p) = previous_v {
                keep(&mut ext.acceleration_m_s2[i], (v[i] - p[i]) / dt, t);
            }
        }
        previous_v = Some(v);
        k += 1;
        if k.is_multiple_of(10_000) {
            progress(k as f64 / steps as f64);
        }
    }
    progress(1.0);
    Ok((run.finish()?, ext))
}

/// Checks the prediction's extremes, mapped to the rig, against the envelope and
/// the force limit; the error names the side, the quantity, the need, the limit
/// and when in the scenario it happens.
pub fn check_envelope(ext: &Extremes, hil: &HilSection, limits: &Limits) -> Result<(), String> {
    let m = &hil.mapping;
    for (i, (side, l)) in [("left", &limits.left), ("right", &limits.right)]
        .into_iter()
        .enumerate()
    {
        // The start position plus the largest excursion either way.
        let (z, tz) = ext.stroke_m[i];
        let reach = m.stroke_offset_m.abs() + m.stroke_scale.abs() * z;
        // The compensated command moves a little more than the wish.
        let [(zc, tzc), (v, tv), (a, ta)] = ext.command_m[i];
        let (z, tz) = if zc > z { (zc, tzc) } else { (z, tz) };
        let reach = reach.max(m.stroke_offset_m.abs() + m.stroke_scale.abs() * z);
        let (f, tf) = ext.force_n[i];
        let load = (f / m.force_scale).abs() + m.force_offset_n.abs();
        let checks = [
            ("stroke_m", reach, l.stroke_m, "m", tz),
            (
                "velocity_m_s",
                m.stroke_scale.abs() * v,
                l.velocity_m_s,
                "m/s",
                tv,
            ),
            (
                "acceleration_m_s2",
                m.stroke_scale.abs() * a,
                l.acceleration_m_s2,
                "m/s^2",
                ta,
            ),
            ("force_n", load, l.force_n, "N", tf),
        ];
        for (key, need, limit, unit, t) in checks {
            if need > limit {
                return Err(format!(
                    "the scenario (its compensated command) needs {need:.4} {unit} on the {side} actuator at t = {t:.2} s \
                     (the all-numerical prediction, through [hil.mapping]) but safety.{side}.{key} = {limit}: \
                     shorten or soften the scenario, change the mapping, or raise the limit (nothing moved)"
                ));
            }
        }
    }
    let (lo, tlo) = ext.pressure_min_pa;
    let (hi, thi) = ext.pressure_max_pa;
    if lo < limits.pressure_min_pa {
        return Err(format!(
            "the numerical HIS of the physical wheelset falls to {lo:.0} Pa at t = {tlo:.2} s (the all-numerical prediction) \
             but safety.pressure_min_pa = {}: the prototype would do the same (nothing moved)",
            limits.pressure_min_pa
        ));
    }
    if hi > limits.pressure_max_pa {
        return Err(format!(
            "the numerical HIS of the physical wheelset reaches {hi:.0} Pa at t = {thi:.2} s (the all-numerical prediction) \
             but safety.pressure_max_pa = {}: the prototype would do the same (nothing moved)",
            limits.pressure_max_pa
        ));
    }
    Ok(())
}
