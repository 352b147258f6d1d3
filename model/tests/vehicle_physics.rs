//! Physics of the vehicle model checked against invariants (equilibrium, symmetry,
//! energy balance) and independent hand calculations, never against numbers taken
//! from the code.

use std::f64::consts::{PI, TAU};

use hisrig_model::vehicle::geometry::{
    bending_shape, bogie, wheelset, CB_PITCH, CB_ROLL, CB_TORSION, CB_VB, CB_Y, CB_YAW, CB_Z,
    N_DOF, ROLL, WS_YAW, Y, YAW, Z,
};
use hisrig_model::vehicle::modes::{
    match_reference, modes, static_state, HisLinearisation, NOT_MODELLED,
};
use hisrig_model::vehicle::{
    CarBodyLoads, HisSource, TrainType, Vehicle, VehicleInput, VehicleParams, GRAVITY_M_S2, N_STATE,
};

const DT_S: f64 = 1e-3;

fn vehicle(t: TrainType) -> Vehicle {
    Vehicle::new(&VehicleParams::default(), &t.config()).unwrap()
}

#[test]
fn zero_input_keeps_the_car_at_rest_with_static_wheel_loads() {
    let mut v = vehicle(TrainType::Type5);
    let input = VehicleInput::default();
    for _ in 0..2000 {
        v.step(&input, DT_S);
    }
    assert!(v.state().iter().all(|x| x.abs() < 1e-14), "{:?}", v.state());
    assert!(v.accelerations().iter().all(|a| a.abs() < 1e-12));
    // Each wheel carries an eighth of the whole car's weight (hand calculation).
    let p = VehicleParams::default();
    let q0 = (p.car_body_mass_kg + 2.0 * p.bogie_mass_kg + 4.0 * p.wheelset_mass_kg) * GRAVITY_M_S2
        / 8.0;
    for w in v.last_output().wheel_forces_n {
        for q in w {
            assert!((q - q0).abs() < 1e-6 * q0, "{q} vs {q0}");
        }
    }
    let fp = v.floor_point(10.0, 1.2);
    assert!(v.floor_acceleration(&fp).iter().all(|a| a.abs() < 1e-12));
}

/// A smooth vertical bump the same under both rails, reaching each wheelset when
/// the car has travelled to it.
fn symmetric_bump_input(v: &Vehicle, t_s: f64) -> VehicleInput {
    let speed = v.params().speed_m_s();
    let mut input = VehicleInput::default();
    let (len_m, depth_m) = (10.0, 0.005);
    for (j, tr) in input.track.iter_mut().enumerate() {
        // The leading wheelset (largest x) meets the bump first.
        let delay_m = v.layout().x_wheelset_m[0] - v.layout().x_wheelset_m[j];
        let s = speed * t_s - delay_m;
        if (0.0..len_m).contains(&s) {
            let ph = TAU * s / len_m;
            tr.z_m = 0.5 * depth_m * (1.0 - ph.cos());
            tr.v_z_m_s = 0.5 * depth_m * ph.sin() * TAU / len_m * speed;
        }
    }
    input
}

#[test]
fn a_symmetric_vertical_input_gives_no_lateral_roll_or_yaw_response() {
    let mut v = vehicle(TrainType::Type5);
    let antisymmetric = {
        let mut d = vec![
            CB_Y,
            CB_ROLL,
            CB_YAW,
            CB_TORSION,
            hisrig_model::vehicle::geometry::CB_LB,
        ];
        for i in 0..2 {
            d.extend([bogie(i) + Y, bogie(i) + ROLL, bogie(i) + YAW]);
        }
        for j in 0..4 {
            d.extend([wheelset(j) + Y, wheelset(j) + WS_YAW]);
        }
        d
    };
    let mut max_vertical: f64 = 0.0;
    for k in 1..=3000 {
        let input = symmetric_bump_input(&v, k as f64 * DT_S);
        let out = *v.step(&input, DT_S);
        let x = v.state();
        max_vertical = max_vertical.max(x[CB_Z].abs()).max(x[bogie(0) + Z].abs());
        for &i in &antisymmetric {
            assert!(
                x[i].abs() < 1e-15 && x[N_DOF + i].abs() < 1e-13,
                "dof {i}: {}",
                x[i]
            );
        }
        for j in 0..4 {
            let [ql, qr] = out.wheel_forces_n[j];
            assert!((ql - qr).abs() < 1e-6, "wheelset {j}: {ql} vs {qr}");
            let s = out.strokes[j];
            assert!((s.z_l_m - s.z_r_m).abs() < 1e-15);
        }
        let fp = v.floor_point(5.0, 1.0);
        let fm = v.floor_point(5.0, -1.0);
        let (a, b) = (v.floor_acceleration(&fp), v.floor_acceleration(&fm));
        assert!(a[1].abs() < 1e-12 && (a[2] - b[2]).abs() < 1e-12);
    }
    // The bump did move the car vertically.
    assert!(max_vertical > 1e-3, "{max_vertical}");
}

#[test]
fn without_input_the_energy_never_grows_beyond_the_contact_work() {
    let mut v = vehicle(TrainType::Type5);
    let mut x = [0.0; N_STATE];
    // A perturbation in every rigid and flexible group, positions and velocities.
    x[CB_Y] = 0.01;
    x[CB_Z] = -0.01;
    x[CB_ROLL] = 0.005;
    x[CB_PITCH] = 0.001;
    x[CB_YAW] = 0.0008;
    x[CB_VB] = 0.002;
    x[CB_TORSION] = 0.001;
    x[bogie(0) + Y] = 0.004;
    x[bogie(1) + ROLL] = -0.003;
    x[wheelset(2) + Y] = 0.002;
    x[N_DOF + CB_Y] = 0.05;
    x[N_DOF + bogie(0) + Z] = 0.1;
    x[N_DOF + wheelset(0) + WS_YAW] = 0.01;
    v.set_state(&x);
    let e0 = v.mechanical_energy_j();
    assert!(e0 > 10.0, "{e0}");
    let input = VehicleInput::default();
    let mut prev = e0;
    for _ in 0..5000 {
        v.step(&input, DT_S);
        // Springs and dampers are passive: what the energy gains, only the wheel-rail
        // contact (driven by the forward speed) can have supplied.
        let balance = v.mechanical_energy_j() - v.contact_work_j();
        assert!(balance <= prev + 1e-9 * e0, "{balance} > {prev}");
        prev = balance;
    }
    assert!(v.mechanical_energy_j() < 1e-2 * e0);
}

#[test]
fn a_static_lift_compresses_secondary_and_primary_in_series() {
    let p = VehicleParams::default();
    let mut v = vehicle(TrainType::Type5);
    let f_n = 10e3;
    let mut input = VehicleInput::default();
    for k in 1..=20000 {
        let t = k as f64 * DT_S;
        input.car_body_loads = CarBodyLoads {
            fz_n: f_n * (t / 2.0).min(1.0),
            ..CarBodyLoads::default()
        };
        v.step(&input, DT_S);
    }
    let x = v.state();
    // At the bogie pivot the car body rises by F/(4 k2z) + F/(8 k1z).
    let expected = f_n / (4.0 * p.k2z_n_per_m) + f_n / (8.0 * p.k1z_n_per_m);
    let pivot = x[CB_Z] + bending_shape(p.bogie_semi_spacing_m, p.car_body_length_m) * x[CB_VB];
    assert!(
        (pivot / expected - 1.0).abs() < 1e-3,
        "{pivot} vs {expected}"
    );
    // Each bogie rises by F/(8 k1z).
    assert!((x[bogie(0) + Z] / (f_n / (8.0 * p.k1z_n_per_m)) - 1.0).abs() < 1e-3);
    // A uniform lift does no work on the bending mode; the supports bend it by
    // -phi(a) F / k_vb, with k_vb = (m/4) w^2.
    let k_vb = 0.25 * p.car_body_mass_kg * (TAU * p.vertical_bending_hz).powi(2);
    let phi_a = bending_shape(p.bogie_semi_spacing_m, p.car_body_length_m);
    assert!((x[CB_VB] / (-phi_a * f_n / k_vb) - 1.0).abs() < 1e-3);
    // The wheel loads fall by F/8 each.
    for w in v.last_output().wheel_forces_n {
        for q in w {
            assert!((p.static_wheel_load_n() - f_n / 8.0 - q).abs() < 1.0, "{q}");
        }
    }
}

#[test]
fn bounce_is_at_the_series_spring_frequency_of_the_reference() {
    // Reference check: four 0.3e6 N/m air springs in series with eight 1e6 N/m
    // primary springs under 33630 kg: 0.89 Hz.
    let k = 1.0 / (1.0 / (4.0 * 0.3e6) + 1.0 / (8.0 * 1.0e6));
    let f_hand = (k / 33630.0f64).sqrt() / TAU;
    assert!((f_hand - 0.89).abs() < 0.005, "{f_hand}");
    let v = vehicle(TrainType::Type5);
    let m = modes(&v, HisLinearisation::Omit, 30.0);
    let bounce = m.iter().find(|m| m.name == "car body bounce").unwrap();
    // The bogies' own mass and the bending mode shift it by a few per mille only.
    assert!(
        (bounce.undamped_hz / f_hand - 1.0).abs() < 0.02,
        "{} vs {f_hand}",
        bounce.undamped_hz
    );
}

#[test]
fn bogie_bounce_matches_the_reference_hand_check() {
    // Reference: bogie bounce 5.77 Hz undamped (four primary springs and two air
    // springs on 3500 kg), 5.42 Hz with the std primary dampers.
    let p = VehicleParams::default();
    let f_hand = ((4.0 * p.k1z_n_per_m + 2.0 * p.k2z_n_per_m) / p.bogie_mass_kg).sqrt() / TAU;
    assert!((f_hand - 5.77).abs() < 0.01, "{f_hand}");
    let m = modes(&vehicle(TrainType::Type5), HisLinearisation::Omit, 30.0);
    for b in m.iter().filter(|m| m.name == "bogie bounce") {
        assert!(
            (b.undamped_hz / f_hand - 1.0).abs() < 0.02,
            "{}",
            b.undamped_hz
        );
        assert!((b.freq_hz / 5.42 - 1.0).abs() < 0.02, "{}", b.freq_hz);
    }
    // Halving k1z (Type 2) lowers it as the square root of the stiffness predicts.
    let f_soft = ((2.0 * p.k1z_n_per_m + 2.0 * p.k2z_n_per_m) / p.bogie_mass_kg).sqrt() / TAU;
    let m = modes(&vehicle(TrainType::Type2), HisLinearisation::Omit, 30.0);
    let b = m.iter().find(|m| m.name == "bogie bounce").unwrap();
    assert!(
        (b.undamped_hz / f_soft - 1.0).abs() < 0.02,
        "{} vs {f_soft}",
        b.undamped_hz
    );
}

#[test]
fn every_modelled_reference_mode_is_within_ten_percent() {
    let v = vehicle(TrainType::Type5);
    let m = modes(&v, HisLinearisation::Omit, 30.0);
    for (name, f_ref, found) in match_reference(&m) {
        if NOT_MODELLED.contains(&name) {
            assert!(found.is_none());
            continue;
        }
        let found = found.unwrap_or_else(|| panic!("no {name} mode in {m:#?}"));
        assert!(
            (found.freq_hz / f_ref - 1.0).abs() <= 0.10,
            "{name}: {} Hz vs {f_ref} Hz",
            found.freq_hz
        );
        assert!(found.damping_ratio > 0.0, "{name} unstable");
    }
    // Not only the closest: every mode bearing a Table 1 name (both bogies' hunting
    // and bounce, in and out of phase) is within 10 %.
    for mode in &m {
        if let Some(f_ref) = mode.reference_hz() {
            assert!(
                (mode.freq_hz / f_ref - 1.0).abs() <= 0.10,
                "{}: {} Hz vs {f_ref} Hz",
                mode.name,
                mode.freq_hz
            );
        }
    }
    // The model is stable: no eigenvalue in the right half plane.
    let a = hisrig_model::vehicle::modes::state_matrix(&v, HisLinearisation::Omit);
    assert!(a.complex_eigenvalues().iter().all(|l| l.re < 0.0));
}

/// Steady car body roll under a roll moment ramped in over 1 s, after `hold_s`.
fn roll_under_moment(mut v: Vehicle, mx_nm: f64, hold_s: f64) -> Vehicle {
    let n = ((1.0 + hold_s) / DT_S) as usize;
    let mut input = VehicleInput::default();
    for k in 1..=n {
        let t = k as f64 * DT_S;
        input.car_body_loads.mx_nm = mx_nm * t.min(1.0);
        v.step(&input, DT_S);
    }
    v
}

#[test]
fn his_roll_stiffness_reduces_car_body_roll_and_strokes_have_the_his_sign() {
    let mx = 60e3;
    let soft = roll_under_moment(vehicle(TrainType::Type1), mx, 3.0);
    let his = roll_under_moment(vehicle(TrainType::His), mx, 3.0);
    let (r_soft, r_his) = (
        soft.last_output().car_body_roll_rad,
        his.last_output().car_body_roll_rad,
    );
    // A positive roll moment lifts the left side.
    assert!(r_soft > 0.0 && r_his > 0.0);
    assert!(r_his < 0.9 * r_soft, "HIS {r_his} vs Type 1 {r_soft}");
    for j in 0..4 {
        let out = his.last_output();
        let s = out.strokes[j];
        // Left side up: the left primary extends (negative stroke, the piston moves
        // down), the right compresses.
        assert!(s.z_l_m < 0.0 && s.z_r_m > 0.0, "{s:?}");
        // The HIS answers as the reference says a roll motion does: forces opposing
        // the strokes (F_L = A (p2 - p1) > 0 when the upper-left chamber expands).
        let [fl, fr] = out.his_forces_n[j];
        assert!(fl > 0.0 && fr < 0.0, "{fl} {fr}");
        assert!(out.his_limits[j].is_empty(), "{:?}", out.his_limits[j]);
    }
}

#[test]
fn external_his_forces_equal_to_the_numerical_ones_reproduce_the_numerical_run() {
    let p = VehicleParams::default();
    let mut numerical = vehicle(TrainType::His);
    let ext_cfg = TrainType::His.config_with_his(HisSource::External, Default::default());
    let mut external = Vehicle::new(&p, &ext_cfg).unwrap();
    for k in 1..=1500 {
        let t = k as f64 * DT_S;
        let mut input = symmetric_bump_input(&numerical, t);
        input.car_body_loads.mx_nm = 40e3 * (PI * t).sin();
        for j in 0..4 {
            assert!(external.set_external_his_forces(j, numerical.his_forces(j)));
        }
        let a = *numerical.step(&input, DT_S);
        let b = *external.step(&input, DT_S);
        assert_eq!(numerical.state(), external.state(), "step {k}");
        assert_eq!(a.wheel_forces_n, b.wheel_forces_n);
        assert_eq!(a.strokes, b.strokes);
    }
    // Refused: non-finite forces, a wheelset without an external unit.
    assert!(!external.set_external_his_forces(0, [f64::NAN, 0.0]));
    assert!(!numerical.set_external_his_forces(0, [1.0, 1.0]));
    // The numerical units did work: the strokes moved and forces arose.
    assert!(numerical.his_forces(0)[0].abs() > 100.0);
}

#[test]
fn static_roll_ratios_between_train_types_follow_the_study() {
    // The study's quasi-static roll-angle ratios (vehicle-and-scenarios.md): soft
    // primary springs (Types 1-3) about 1.7 times the standard car's roll, stiff
    // ones (Types 7-9) about 0.79 times.
    let loads = CarBodyLoads {
        mx_nm: 50e3,
        ..CarBodyLoads::default()
    };
    let roll =
        |t: TrainType| static_state(&vehicle(t), &loads, HisLinearisation::Omit).unwrap()[CB_ROLL];
    let (soft, std, stiff) = (
        roll(TrainType::Type2),
        roll(TrainType::Type5),
        roll(TrainType::Type8),
    );
    assert!(std > 0.0);
    assert!(
        (soft / std / 1.7 - 1.0).abs() < 0.10,
        "soft/std {}",
        soft / std
    );
    assert!(
        (stiff / std / 0.79 - 1.0).abs() < 0.05,
        "stiff/std {}",
        stiff / std
    );
    // The damper curve has no static effect.
    assert!((roll(TrainType::Type1) / soft - 1.0).abs() < 1e-9);
}

#[test]
fn the_static_solution_agrees_with_the_time_simulation() {
    // Two independent routes to the same equilibrium: the linear solve, and 25 s of
    // RK4 under a ramped-in moment with the standard dampers (the lower sway mode,
    // 6-7 % damped, needs about 20 s to settle to 0.1 %).
    let loads = CarBodyLoads {
        mx_nm: 50e3,
        fy_n: 5e3,
        ..CarBodyLoads::default()
    };
    let v = vehicle(TrainType::Type5);
    let x_static = static_state(&v, &loads, HisLinearisation::Omit).unwrap();
    let mut sim = v.clone();
    let mut input = VehicleInput::default();
    for k in 1..=25000 {
        let s = (k as f64 * DT_S).min(1.0);
        input.car_body_loads = CarBodyLoads {
            mx_nm: loads.mx_nm * s,
            fy_n: loads.fy_n * s,
            ..CarBodyLoads::default()
        };
        sim.step(&input, DT_S);
    }
    for i in [CB_Y, CB_ROLL, bogie(0) + ROLL, bogie(1) + Y] {
        let (a, b) = (sim.state()[i], x_static[i]);
        assert!(
            (a - b).abs() < 0.01 * b.abs().max(1e-6),
            "dof {i}: {a} vs {b}"
        );
    }
}
