//! Acceptance test of the HIS model's accuracy: at the default step (1 kHz) the force
//! histories must agree with an independent tight-tolerance solution within 1 % of
//! the peak force over a full steady cycle, for roll and heave, 0.1-10 Hz at
//! 0.5-5 mm and up to 12 mm at 2 Hz and below, for the default parameters and for
//! three very different parameter sets.
//!
//! Run with `--nocapture` to see the table of worst errors. Besides the model's
//! default substep (the asserted column) the table shows one and two substeps per
//! 1 ms, to inform the choice of the default.

use hisrig_model::his::{HisModel, HisParams, LimitFlags, VAPOUR_PRESSURE_PA};
use hisrig_tests::his_harness::{assert_cases, Case, SAMPLE_DT_S};
use hisrig_tests::his_reference::{self, Mode, Sinusoid, StrokeMotion, Tolerance};

/// Substeps shown in the tables; the first (the model's default) is asserted.
const SUBSTEPS: [Option<f64>; 3] = [None, Some(1e-3), Some(0.5e-3)];
const SUBSTEP_NAMES: [&str; 3] = ["default sub", "1 sub/ms", "2 sub/ms"];

fn cases(
    set: &'static str,
    params: HisParams,
    mode: Mode,
    grid: &[(f64, &[f64])], // (frequency Hz, amplitudes mm)
) -> Vec<Case> {
    params.validate().unwrap_or_else(|e| panic!("{set}: {e}"));
    grid.iter()
        .flat_map(|&(f, amps)| {
            amps.iter().map(move |&a_mm| Case {
                set,
                params,
                mode,
                amplitude_m: a_mm * 1e-3,
                frequency_hz: f,
            })
        })
        .collect()
}

const AMPLITUDES_MM: &[f64] = &[0.5, 2.0, 5.0];
const WITH_12_MM: &[f64] = &[0.5, 2.0, 5.0, 12.0];

/// The default-parameter grid at 0.1-1 Hz (with 12 mm), for one motion.
fn default_low(mode: Mode) -> Vec<Case> {
    cases(
        "default",
        HisParams::default(),
        mode,
        &[(0.1, WITH_12_MM), (0.5, AMPLITUDES_MM), (1.0, WITH_12_MM)],
    )
}

/// The default-parameter grid at 2-10 Hz (12 mm at 2 Hz), for one motion. Roll at
/// 10 Hz stops at 4 mm: at 5 mm the unit cavitates (see the test below).
fn default_high(mode: Mode) -> Vec<Case> {
    let top: &[f64] = match mode {
        Mode::Heave => AMPLITUDES_MM,
        Mode::Roll => &[0.5, 2.0, 4.0],
    };
    cases(
        "default",
        HisParams::default(),
        mode,
        &[(2.0, WITH_12_MM), (5.0, AMPLITUDES_MM), (10.0, top)],
    )
}

#[test]
fn default_params_roll_low_frequency() {
    assert_cases(
        "default roll 0.1-1 Hz",
        &default_low(Mode::Roll),
        &SUBSTEPS,
        &SUBSTEP_NAMES,
    );
}

#[test]
fn default_params_roll_high_frequency() {
    assert_cases(
        "default roll 2-10 Hz",
        &default_high(Mode::Roll),
        &SUBSTEPS,
        &SUBSTEP_NAMES,
    );
}

#[test]
fn default_params_heave_low_frequency() {
    assert_cases(
        "default heave 0.1-1 Hz",
        &default_low(Mode::Heave),
        &SUBSTEPS,
        &SUBSTEP_NAMES,
    );
}

#[test]
fn default_params_heave_high_frequency() {
    assert_cases(
        "default heave 2-10 Hz",
        &default_high(Mode::Heave),
        &SUBSTEPS,
        &SUBSTEP_NAMES,
    );
}

/// The unit cannot follow a 5 mm roll at 10 Hz with the default parameters: the
/// accumulator orifices need about 8 MPa to pass 2 A a omega = 2.7e-3 m^3/s, more
/// than the 6.5 MPa mean pressure, so the expanding chambers cavitate within the
/// first few milliseconds. That corner of the range (0.5-5 mm at 10 Hz) is
/// outside the physics; the largest roll at 10 Hz in range is 4.15 mm (4 mm is in
/// the grid above). Here: the reference leaves the range, and the model says so.
#[test]
fn default_params_roll_10_hz_5_mm_cavitates_and_the_model_flags_it() {
    let params = HisParams::default();
    let motion = Sinusoid::new(Mode::Roll, 0.005, 10.0);
    let pm = params.mean_pressure_pa;
    let reference = his_reference::solve(
        &params,
        &motion,
        [pm; 6],
        SAMPLE_DT_S,
        100,
        Tolerance::default(),
    )
    .unwrap();
    assert!(reference.min_chamber_pressure_pa() < VAPOUR_PRESSURE_PA);
    let mut model = HisModel::new(&params).unwrap();
    let flagged = (1..=100).any(|k| {
        let out = model.step(motion.at(k as f64 * SAMPLE_DT_S), SAMPLE_DT_S);
        out.limits.contains(LimitFlags::CAVITATION)
    });
    assert!(flagged, "the model must flag cavitation");
}

/// Soft unit: large, low-pressure accumulators, large piston and chambers, big
/// orifice, long wide lines, softer oil.
fn soft() -> HisParams {
    HisParams {
        piston_area_m2: 5.0e-3,
        chamber_volume_m3: 4.0e-4,
        bulk_modulus_pa: 1.2e9,
        internal_leakage_m3_per_s_pa: 5e-14,
        external_leakage_m3_per_s_pa: 0.0,
        mean_pressure_pa: 4.0e6,
        gas_precharge_pa: 2.5e6,
        gas_volume_m3: 1.5e-3,
        polytropic_index: 1.4,
        discharge_coefficient: 0.65,
        orifice_area_m2: 5.0e-5,
        orifice_transition_pa: 2.0e3,
        valve_resistance_pa_s_per_m3: 3.0e8,
        oil_density_kg_m3: 860.0,
        oil_kinematic_viscosity_m2_s: 3.2e-5,
        pipe_length_m: 3.0,
        pipe_diameter_m: 0.016,
    }
}

/// Stiff unit: high pressure, small accumulators close to their precharge, small
/// piston and chambers, stiff oil, 4 mm orifice with a sharp (300 Pa) transition,
/// high valve resistance, viscous oil in narrow lines.
fn stiff() -> HisParams {
    HisParams {
        piston_area_m2: 3.0e-3,
        chamber_volume_m3: 1.5e-4,
        bulk_modulus_pa: 1.8e9,
        internal_leakage_m3_per_s_pa: 1e-14,
        external_leakage_m3_per_s_pa: 0.0,
        mean_pressure_pa: 1.2e7,
        gas_precharge_pa: 9.0e6,
        gas_volume_m3: 2.0e-4,
        polytropic_index: 1.4,
        discharge_coefficient: 0.75,
        orifice_area_m2: 1.26e-5,
        orifice_transition_pa: 300.0,
        valve_resistance_pa_s_per_m3: 1.5e9,
        oil_density_kg_m3: 880.0,
        oil_kinematic_viscosity_m2_s: 6.0e-5,
        pipe_length_m: 1.5,
        pipe_diameter_m: 0.010,
    }
}

/// Leaky, lightly damped unit: isothermal gas (gamma = 1), internal leakage a
/// hundred times the default, nonzero external leakage, a small valve resistance,
/// thin oil in short wide lines.
fn leaky() -> HisParams {
    HisParams {
        piston_area_m2: 4.32e-3,
        chamber_volume_m3: 2.7e-4,
        bulk_modulus_pa: 1.4e9,
        internal_leakage_m3_per_s_pa: 1e-11,
        external_leakage_m3_per_s_pa: 2e-14,
        mean_pressure_pa: 5.0e6,
        gas_precharge_pa: 3.0e6,
        gas_volume_m3: 6.0e-4,
        polytropic_index: 1.0,
        discharge_coefficient: 0.6,
        orifice_area_m2: 5.0e-5,
        orifice_transition_pa: 1.0e3,
        valve_resistance_pa_s_per_m3: 5.0e7,
        oil_density_kg_m3: 850.0,
        oil_kinematic_viscosity_m2_s: 2.0e-5,
        pipe_length_m: 1.0,
        pipe_diameter_m: 0.020,
    }
}

/// Asserts a representative subset for one motion of a non-default set: the
/// extremes of frequency and amplitude plus a mid point.
fn check_subset(set: &'static str, params: HisParams, mode: Mode, grid: &[(f64, &[f64])]) {
    let title = format!("{set} set {}", mode.name());
    assert_cases(
        &title,
        &cases(set, params, mode, grid),
        &SUBSTEPS,
        &SUBSTEP_NAMES,
    );
}

const HEAVE_SUBSET: &[(f64, &[f64])] = &[(0.1, &[0.5, 12.0]), (1.0, &[5.0]), (10.0, &[0.5, 5.0])];

#[test]
fn soft_params_roll() {
    let roll: &[(f64, &[f64])] = &[(0.1, &[0.5, 12.0]), (1.0, &[5.0]), (10.0, &[0.5, 4.0])];
    check_subset("soft", soft(), Mode::Roll, roll);
}

#[test]
fn soft_params_heave() {
    check_subset("soft", soft(), Mode::Heave, HEAVE_SUBSET);
}

#[test]
fn stiff_params_roll() {
    // Its small accumulators take about 6 mm of quasi-static roll (8 mm empties
    // one); its small orifice makes a 4 mm roll at 10 Hz cavitate.
    let roll: &[(f64, &[f64])] = &[(0.1, &[0.5, 5.0]), (1.0, &[3.0]), (10.0, &[0.5, 3.0])];
    check_subset("stiff", stiff(), Mode::Roll, roll);
}

#[test]
fn stiff_params_heave() {
    check_subset("stiff", stiff(), Mode::Heave, HEAVE_SUBSET);
}

#[test]
fn leaky_params_roll() {
    let roll: &[(f64, &[f64])] = &[(0.1, &[0.5, 12.0]), (1.0, &[5.0]), (10.0, &[0.5, 4.0])];
    check_subset("leaky", leaky(), Mode::Roll, roll);
}

#[test]
fn leaky_params_heave() {
    check_subset("leaky", leaky(), Mode::Heave, HEAVE_SUBSET);
}
