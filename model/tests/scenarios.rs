//! The offline scenarios against what the physics says they must show: stiffer
//! suspensions roll less in a crosswind, the HIS roll stiffness cuts the roll of
//! the soft car it starts from, more wind unloads more, rougher track is less
//! comfortable, and a run is reproducible.

use hisrig_model::scenario::{run_crosswind, run_ride, CrosswindSettings, RideSettings};
use hisrig_model::track::Level;
use hisrig_model::vehicle::{TrainType, VehicleParams};
use hisrig_model::wind::CrosswindConfig;

fn crosswind(train: TrainType, peak_mps: f64) -> (f64, f64) {
    let mut wind = CrosswindConfig::default();
    wind.gust.peak_wind_mps = peak_mps;
    let settings = CrosswindSettings {
        duration_s: 13.0,
        ..CrosswindSettings::default()
    };
    let r = run_crosswind(
        &VehicleParams::default(),
        &train.config(),
        &wind,
        &settings,
        &mut |_| {},
    )
    .unwrap();
    (r.ui_max, r.roll_max_deg)
}

#[test]
fn stiffer_primary_springs_and_the_his_roll_less_in_a_crosswind() {
    let (_, roll1) = crosswind(TrainType::Type1, 50.0);
    let (_, roll5) = crosswind(TrainType::Type5, 50.0);
    let (_, roll9) = crosswind(TrainType::Type9, 50.0);
    let (_, roll_his) = crosswind(TrainType::His, 50.0);
    assert!(roll1 > roll5 && roll5 > roll9, "{roll1} {roll5} {roll9}");
    // The HIS keeps Type 1's soft springs but adds roll stiffness.
    assert!(
        roll_his < 0.6 * roll1,
        "HIS {roll_his} deg against Type 1 {roll1} deg"
    );
    // The study's ratios (soft/standard about 1.7, stiff/standard about 0.79).
    assert!((roll1 / roll5 - 1.7).abs() < 0.25, "{}", roll1 / roll5);
    assert!((roll9 / roll5 - 0.79).abs() < 0.1, "{}", roll9 / roll5);
}

#[test]
fn a_stronger_gust_unloads_more_and_rolls_more() {
    let (ui_a, roll_a) = crosswind(TrainType::Type5, 40.0);
    let (ui_b, roll_b) = crosswind(TrainType::Type5, 50.0);
    assert!(
        ui_b > ui_a && roll_b > roll_a,
        "{ui_a} {ui_b} {roll_a} {roll_b}"
    );
    assert!(ui_a > 0.0 && ui_b < 1.0);
}

fn ride(level: Level, seed: u64) -> f64 {
    let settings = RideSettings {
        duration_s: 25.0,
        level,
        seed,
        ..RideSettings::default()
    };
    run_ride(
        &VehicleParams::default(),
        &TrainType::Type5.config(),
        &settings,
        &mut |_| {},
    )
    .unwrap()
    .comfort
    .nmv_mean
}

#[test]
fn ride_comfort_is_reproducible_and_worse_on_rougher_track() {
    let low = ride(Level::Low, 7);
    assert_eq!(low, ride(Level::Low, 7));
    let high = ride(Level::High, 7);
    assert!(low > 0.0 && high > 1.3 * low, "low {low}, high {high}");
}
