//! `Vehicle::step` (with four numerical HIS units), `floor_acceleration` and the
//! external-force hook never allocate: a counting global allocator (per thread)
//! watches them.

use hisrig_model::vehicle::{HisSource, TrainType, Vehicle, VehicleInput, VehicleParams};

mod allocation {
    //! The counting global allocator (per thread), shared by the no-allocation tests.
    hisrig_alloc_count::install!();
    pub use hisrig_alloc_count::count;
}

#[test]
fn step_does_not_allocate() {
    let p = VehicleParams::default();
    let mut numerical = Vehicle::new(&p, &TrainType::His.config()).unwrap();
    let ext = TrainType::His.config_with_his(HisSource::External, Default::default());
    let mut external = Vehicle::new(&p, &ext).unwrap();
    let point = numerical.floor_point(6.0, 1.0);
    let mut input = VehicleInput::default();
    let mut sum = 0.0;
    let before = allocation::count();
    for k in 0..2000 {
        let t = k as f64 * 1e-3;
        for tr in input.track.iter_mut() {
            tr.z_m = 0.002 * (7.0 * t).sin();
            tr.v_z_m_s = 0.014 * (7.0 * t).cos();
            tr.roll_rad = 0.001 * (5.0 * t).sin();
        }
        input.car_body_loads.mx_nm = 20e3 * (3.0 * t).sin();
        numerical.step(&input, 1e-3);
        for j in 0..4 {
            external.set_external_his_forces(j, numerical.his_forces(j));
        }
        external.step(&input, 1e-3);
        sum += numerical.floor_acceleration(&point)[2] + numerical.primary_strokes(1).z_l_m;
    }
    assert_eq!(allocation::count() - before, 0);
    assert!(sum.is_finite());
}
