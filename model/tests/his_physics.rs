//! Physics of the HIS model checked against invariants and the linearised design
//! formulas of the reference note, never against numbers taken from the code.

use std::f64::consts::{PI, TAU};

use hisrig_model::characterise::characterise_cycle;
use hisrig_model::his::{HisModel, HisParams, LimitFlags, RunSample};
use hisrig_model::signals::{Excitation, Motion, Phase, SteppedSine};
use hisrig_model::Strokes;

const RATE_HZ: f64 = 1000.0;

fn run(
    params: &HisParams,
    motion: Motion,
    amplitude_m: f64,
    freqs: &[f64],
    cycles: u32,
) -> Vec<RunSample> {
    let signal = SteppedSine::new(motion, amplitude_m, freqs, cycles, 1.0).unwrap();
    HisModel::new(params).unwrap().run(&signal, RATE_HZ)
}

/// Samples of the last full-amplitude cycle of segment `index`.
fn last_steady_cycle(samples: &[RunSample], index: usize) -> Vec<RunSample> {
    let steady: Vec<RunSample> = samples
        .iter()
        .filter(|s| s.input.segment == index && s.input.phase == Phase::Steady)
        .copied()
        .collect();
    let f = steady[0].input.freq_hz;
    let t_end = steady.last().unwrap().t_s;
    samples
        .iter()
        .filter(|s| s.t_s >= t_end - 1.0 / f - 1e-9 && s.t_s <= t_end + 1e-9)
        .copied()
        .collect()
}

/// Characterises the left cylinder over one cycle (applied force = -rod force).
fn left(cycle: &[RunSample]) -> hisrig_model::characterise::CycleCharacteristics {
    let t: Vec<f64> = cycle.iter().map(|s| s.t_s).collect();
    let z: Vec<f64> = cycle.iter().map(|s| s.input.strokes.z_l_m).collect();
    let f: Vec<f64> = cycle.iter().map(|s| -s.output.f_l_n).collect();
    characterise_cycle(&t, &z, &f, cycle[0].input.freq_hz).unwrap()
}

fn right(cycle: &[RunSample]) -> hisrig_model::characterise::CycleCharacteristics {
    let t: Vec<f64> = cycle.iter().map(|s| s.t_s).collect();
    let z: Vec<f64> = cycle.iter().map(|s| s.input.strokes.z_r_m).collect();
    let f: Vec<f64> = cycle.iter().map(|s| -s.output.f_r_n).collect();
    characterise_cycle(&t, &z, &f, cycle[0].input.freq_hz).unwrap()
}

#[test]
fn equilibrium_stays_put() {
    let p = HisParams::default();
    let mut m = HisModel::new(&p).unwrap();
    for _ in 0..10_000 {
        let out = m.step(Strokes::REST, 1e-3);
        assert!(out.limits.is_empty());
    }
    let out = m.last_output();
    for pressure in [
        out.pressures.ul_pa,
        out.pressures.ll_pa,
        out.pressures.ur_pa,
        out.pressures.lr_pa,
        out.pressures.g1_pa,
        out.pressures.g2_pa,
    ] {
        assert!((pressure - p.mean_pressure_pa).abs() < 1e-6, "{pressure}");
    }
    assert_eq!(out.f_l_n, 0.0);
    assert_eq!(out.f_r_n, 0.0);
    // Any piston position at uniform mean pressure is an equilibrium too.
    let offset = Strokes {
        z_l_m: 0.004,
        z_r_m: -0.002,
        ..Strokes::REST
    };
    m.reset_at(offset);
    for _ in 0..2000 {
        m.step(offset, 1e-3);
    }
    assert!((m.pressures().ul_pa - p.mean_pressure_pa).abs() < 1e-6);
}

/// Oil inventory: the volume the oil would occupy at mean pressure, in the four
/// chambers (linearised compressibility) plus the two accumulators' oil (their
/// gas capacity minus the gas volume), up to a constant.
fn inventory_m3(p: &HisParams, s: &RunSample) -> f64 {
    let a = p.piston_area_m2;
    let v0 = p.chamber_volume_m3;
    let z = s.input.strokes;
    let pr = s.output.pressures;
    let chamber = |v: f64, pa: f64| v * (1.0 + (pa - p.mean_pressure_pa) / p.bulk_modulus_pa);
    // Gas volume from the polytropic law, computed here from the parameters.
    let gas = |pg: f64| p.gas_volume_m3 * (p.gas_precharge_pa / pg).powf(1.0 / p.polytropic_index);
    chamber(v0 - a * z.z_l_m, pr.ul_pa)
        + chamber(v0 + a * z.z_l_m, pr.ll_pa)
        + chamber(v0 - a * z.z_r_m, pr.ur_pa)
        + chamber(v0 + a * z.z_r_m, pr.lr_pa)
        - gas(pr.g1_pa)
        - gas(pr.g2_pa)
}

/// With constant bulk modulus the reference equations conserve the inventory above
/// except for one exact source term: d(inventory)/dt = (F_L v_L + F_R v_R)/beta
/// - external leakage. Check that balance over many cycles of both motions.
fn check_volume_balance(p: &HisParams, tolerance_fraction: f64) {
    for motion in Motion::ALL {
        let amplitude = 0.005;
        let samples = run(p, motion, amplitude, &[0.5, 2.0, 8.0], 4);
        let i0 = inventory_m3(p, &samples[0]);
        let mut source = 0.0;
        let mut worst: f64 = 0.0;
        for w in samples.windows(2) {
            let (a, b) = (&w[0], &w[1]);
            let dt = b.t_s - a.t_s;
            let power = |s: &RunSample| {
                s.output.f_l_n * s.input.strokes.v_l_m_s + s.output.f_r_n * s.input.strokes.v_r_m_s
            };
            source += 0.5 * dt * (power(a) + power(b)) / p.bulk_modulus_pa;
            source -= 0.5
                * dt
                * (a.output.flows.leakage_external_m3_s + b.output.flows.leakage_external_m3_s);
            worst = worst.max((inventory_m3(p, b) - i0 - source).abs());
            // A clamped limit creates or destroys oil by construction: not this test.
            assert!(
                b.output.limits.is_empty(),
                "{motion}: limit reached at {} s",
                b.t_s
            );
        }
        // Against the volume one piston face sweeps.
        let swept = p.piston_area_m2 * amplitude;
        assert!(
            worst < tolerance_fraction * swept,
            "{motion}: oil balance off by {worst:e} m^3 ({:.2e} of the swept volume)",
            worst / swept
        );
    }
}

#[test]
fn oil_volume_is_conserved_without_leakage() {
    let p = HisParams {
        internal_leakage_m3_per_s_pa: 0.0,
        external_leakage_m3_per_s_pa: 0.0,
        ..HisParams::default()
    };
    check_volume_balance(&p, 1e-4);
}

#[test]
fn external_leakage_is_the_only_loss_of_oil() {
    let p = HisParams {
        external_leakage_m3_per_s_pa: 2e-14,
        ..HisParams::default()
    };
    check_volume_balance(&p, 1e-4);
}

#[test]
fn heave_is_exactly_symmetric() {
    let samples = run(&HisParams::default(), Motion::Heave, 0.005, &[1.0, 8.0], 3);
    let peak = samples
        .iter()
        .map(|s| s.output.f_l_n.abs())
        .fold(0.0, f64::max);
    for s in &samples {
        assert!(
            (s.output.f_l_n - s.output.f_r_n).abs() <= 1e-9 * peak,
            "{s:?}"
        );
    }
}

/// Roll is antisymmetric only to first order: the accumulators sit at the upper
/// chambers' ends of their lines, so compressing line 1 and expanding line 2 are
/// not mirror images once the gas law and orifice are nonlinear. The residual
/// F_L + F_R must stay small against the force itself.
#[test]
fn roll_is_antisymmetric() {
    for (amplitude, freq, tol) in [(0.002, 1.0, 0.01), (0.005, 8.0, 0.03), (0.012, 1.0, 0.05)] {
        let samples = run(&HisParams::default(), Motion::Roll, amplitude, &[freq], 3);
        let peak = samples
            .iter()
            .map(|s| s.output.f_l_n.abs())
            .fold(0.0, f64::max);
        let worst = samples
            .iter()
            .map(|s| (s.output.f_l_n + s.output.f_r_n).abs())
            .fold(0.0, f64::max);
        assert!(
            worst <= tol * peak,
            "{amplitude} m at {freq} Hz: |F_L + F_R| = {worst} of peak {peak}"
        );
    }
}

#[test]
fn compressing_the_upper_left_chamber_gives_a_negative_left_force() {
    let mut m = HisModel::new(&HisParams::default()).unwrap();
    // Push the left piston up by 3 mm over 3 s and hold, right piston fixed.
    let mut out = *m.last_output();
    for k in 1..=5000 {
        let t = k as f64 * 1e-3;
        let (z, v) = if t < 3.0 {
            (0.001 * t, 0.001)
        } else {
            (0.003, 0.0)
        };
        out = m.step(
            Strokes {
                z_l_m: z,
                v_l_m_s: v,
                ..Strokes::REST
            },
            1e-3,
        );
        if k > 10 {
            assert!(out.f_l_n < 0.0, "t = {t}: F_L = {}", out.f_l_n);
        }
    }
    assert!(out.pressures.ul_pa > out.pressures.ll_pa);
}

#[test]
fn every_cycle_dissipates_energy() {
    let freqs = [0.5, 1.0, 2.0, 4.0, 8.0];
    for motion in Motion::ALL {
        for amplitude in [0.0005, 0.002, 0.005] {
            let samples = run(&HisParams::default(), motion, amplitude, &freqs, 3);
            for (i, freq) in freqs.iter().enumerate() {
                let cycle = last_steady_cycle(&samples, i);
                let e = left(&cycle).energy_per_cycle_j + right(&cycle).energy_per_cycle_j;
                assert!(e > 0.0, "{motion} {amplitude} m at {freq} Hz: {e} J");
            }
        }
    }
}

/// Per-side roll stiffness k = 4 gamma p_m A^2 / V_Gm (gas springs of both lines in
/// series with each cylinder's two faces), heave damping c = A^2 (R_V + K).
fn linearised(p: &HisParams) -> (f64, f64) {
    let a2 = p.piston_area_m2 * p.piston_area_m2;
    let v_gm =
        p.gas_volume_m3 * (p.gas_precharge_pa / p.mean_pressure_pa).powf(1.0 / p.polytropic_index);
    let k_roll = 4.0 * p.polytropic_index * p.mean_pressure_pa * a2 / v_gm;
    let mu = p.oil_density_kg_m3 * p.oil_kinematic_viscosity_m2_s;
    let k_pipe = 128.0 * mu * p.pipe_length_m / (PI * p.pipe_diameter_m.powi(4));
    let c_heave = a2 * (p.valve_resistance_pa_s_per_m3 + k_pipe);
    (k_roll, c_heave)
}

#[test]
fn roll_is_elastic_and_heave_dissipative_as_the_linearised_formulas_say() {
    let p = HisParams::default();
    let (k_roll, c_heave) = linearised(&p);
    // The reference quotes about 1.9e6 N/m and 1.6e4 N s/m for these parameters.
    assert!((k_roll / 1.9e6 - 1.0).abs() < 0.05 && (c_heave / 1.6e4 - 1.0).abs() < 0.05);
    let freqs = [0.5, 1.0, 2.0];
    let roll = run(&p, Motion::Roll, 0.002, &freqs, 3);
    let heave = run(&p, Motion::Heave, 0.002, &freqs, 3);
    for (i, freq) in freqs.iter().enumerate() {
        let w = TAU * freq;
        let r = left(&last_steady_cycle(&roll, i));
        let h = left(&last_steady_cycle(&heave, i));
        assert!(r.loss_angle_deg < 30.0, "roll at {freq} Hz: {r:?}");
        assert!(h.loss_angle_deg > 75.0, "heave at {freq} Hz: {h:?}");
        // Oil compliance (~1.5 % of the gas's) and the orifice soften roll slightly.
        assert!(
            (r.k_storage_n_per_m / k_roll - 1.0).abs() < 0.05,
            "roll K' {} vs {k_roll}",
            r.k_storage_n_per_m
        );
        assert!(
            (h.k_loss_n_per_m / w / c_heave - 1.0).abs() < 0.05,
            "heave c {} vs {c_heave}",
            h.k_loss_n_per_m / w
        );
    }
}

#[test]
fn emptying_an_accumulator_is_flagged_not_hidden() {
    let p = HisParams::default();
    // Roll beyond the stroke at which accumulator 2 runs out of oil.
    let amplitude = 1.5 * p.roll_stroke_capacity_m();
    let samples = run(&p, Motion::Roll, amplitude, &[0.5], 1);
    let flags = samples
        .iter()
        .fold(LimitFlags::NONE, |f, s| f | s.output.limits);
    assert!(
        flags.contains(LimitFlags::GAS_2_BOTTOMED) && flags.contains(LimitFlags::GAS_1_BOTTOMED),
        "{flags:?}"
    );
    // Clamped: the gas never expands beyond the accumulator.
    for s in &samples {
        assert!(s.output.gas_volume_1_m3 <= p.gas_volume_m3 * (1.0 + 1e-12));
        assert!(s.output.gas_volume_2_m3 <= p.gas_volume_m3 * (1.0 + 1e-12));
    }
    // Within capacity nothing is flagged.
    let samples = run(&p, Motion::Roll, 0.012, &[0.5], 1);
    assert!(samples.iter().all(|s| s.output.limits.is_empty()));
}

#[test]
fn cavitation_is_flagged_and_clamped() {
    let p = HisParams {
        mean_pressure_pa: 1.0e6,
        gas_precharge_pa: 0.6e6,
        ..HisParams::default()
    };
    // Heave at 0.63 m/s: the valve drop (R A v, about 2.3 MPa) exceeds the mean pressure.
    let samples = run(&p, Motion::Heave, 0.010, &[10.0], 2);
    assert!(samples
        .iter()
        .any(|s| s.output.limits.contains(LimitFlags::CAVITATION)));
    for s in &samples {
        let pr = s.output.pressures;
        assert!(
            pr.ul_pa.min(pr.ll_pa).min(pr.ur_pa).min(pr.lr_pa)
                >= hisrig_model::his::VAPOUR_PRESSURE_PA
        );
    }
}

#[test]
fn strokes_beyond_the_chamber_are_flagged() {
    let p = HisParams::default();
    let mut m = HisModel::new(&p).unwrap();
    let z = p.chamber_stroke_capacity_m();
    let mut flags = LimitFlags::NONE;
    for k in 1..=2000 {
        let zk = z * k as f64 / 1000.0;
        flags |= m
            .step(
                Strokes {
                    z_l_m: zk,
                    v_l_m_s: z,
                    ..Strokes::REST
                },
                1e-3,
            )
            .limits;
    }
    assert!(flags.contains(LimitFlags::STROKE_LEFT) && !flags.contains(LimitFlags::STROKE_RIGHT));
    assert!(m.last_output().f_l_n.is_finite());
}

#[test]
fn a_motion_in_two_runs_equals_one_run() {
    // Chaining runs continues the state: the run API must not reset anything.
    let p = HisParams::default();
    let sig = SteppedSine::new(Motion::Roll, 0.002, &[2.0], 2, 1.0).unwrap();
    let mut a = HisModel::new(&p).unwrap();
    let first = a.run(&sig, RATE_HZ);
    let second = a.run(&sig, RATE_HZ);
    let mut b = HisModel::new(&p).unwrap();
    let once = b.run(&sig, RATE_HZ);
    assert_eq!(first.last().unwrap().output, once.last().unwrap().output);
    assert_eq!(second.len(), once.len());
    assert!((sig.duration_s() * RATE_HZ).round() as usize + 1 == once.len());
}
