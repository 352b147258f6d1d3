//! `Vehicle::step` (with four numerical HIS units), `floor_acceleration` and the
//! external-force hook never allocate: a counting global allocator (per thread)
//! watches them.

use hisrig_model::vehicle::{HisSource, TrainType, Vehicle, VehicleInput, VehicleParams};

mod allocation {
    //! A counting global allocator (per thread: the test harness's allocations on
    //! other threads do not count).

    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    struct Counting;

    thread_local! {
        static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
    }

    // SAFETY: forwards to the system allocator unchanged; it only counts.
    unsafe impl GlobalAlloc for Counting {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            ALLOCATIONS.with(|c| c.set(c.get() + 1));
            // SAFETY: same contract as the caller's.
            unsafe { System.alloc(layout) }
        }
        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            // SAFETY: same contract as the caller's.
            unsafe { System.dealloc(ptr, layout) }
        }
        unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
            ALLOCATIONS.with(|c| c.set(c.get() + 1));
            // SAFETY: same contract as the caller's.
            unsafe { System.realloc(ptr, layout, new_size) }
        }
    }

    #[global_allocator]
    static GLOBAL: Counting = Counting;

    pub fn count() -> u64 {
        ALLOCATIONS.with(|c| c.get())
    }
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
