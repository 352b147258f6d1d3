//! Compute cost of one whole-car step (1 ms) with four numerical HIS units (the HIS
//! layout), target at most 50 us.
//!
//! Criterion measures one `step`; afterwards a plain timing loop prints the median
//! over batches of 1000 steps, the figure the target is stated in.

use std::f64::consts::TAU;
use std::hint::black_box;
use std::time::Instant;

use criterion::{criterion_group, Criterion};
use hisrig_model::vehicle::{TrainType, Vehicle, VehicleInput, VehicleParams};

const DT_S: f64 = 1e-3;

/// Two seconds of track and wind: vertical and lateral sines with cross-level,
/// each wheelset delayed by its position, and a roll moment.
fn inputs(v: &Vehicle) -> Vec<VehicleInput> {
    let speed = v.params().speed_m_s();
    (1..=2000)
        .map(|k| {
            let t = k as f64 * DT_S;
            let mut input = VehicleInput::default();
            for (j, tr) in input.track.iter_mut().enumerate() {
                let s = speed * t - (v.layout().x_wheelset_m[0] - v.layout().x_wheelset_m[j]);
                let (w, a) = (TAU * speed / 30.0, 0.003);
                tr.z_m = a * (w * s / speed).sin();
                tr.v_z_m_s = a * w * (w * s / speed).cos();
                tr.y_m = 0.5 * tr.z_m;
                tr.v_y_m_s = 0.5 * tr.v_z_m_s;
                tr.roll_rad = tr.z_m / 1.5;
                tr.roll_rate_rad_s = tr.v_z_m_s / 1.5;
            }
            input.car_body_loads.mx_nm = 30e3 * (TAU * 0.5 * t).sin();
            input
        })
        .collect()
}

fn vehicle() -> Vehicle {
    Vehicle::new(&VehicleParams::default(), &TrainType::His.config()).unwrap()
}

fn bench(c: &mut Criterion) {
    let mut v = vehicle();
    let inputs = inputs(&v);
    let mut k = 0;
    c.bench_function("vehicle_step_1khz_4_his (one simulated ms)", |b| {
        b.iter(|| {
            k = (k + 1) % inputs.len();
            black_box(*v.step(black_box(&inputs[k]), DT_S))
        })
    });
}

fn print_figure() {
    let mut v = vehicle();
    let inputs = inputs(&v);
    let batch = 1000;
    let mut per_step_us: Vec<f64> = (0..100)
        .map(|b| {
            let start = Instant::now();
            for i in 0..batch {
                black_box(*v.step(&inputs[(b * batch + i) % inputs.len()], DT_S));
            }
            start.elapsed().as_secs_f64() * 1e6 / batch as f64
        })
        .collect();
    per_step_us.sort_by(f64::total_cmp);
    let pct = |q: f64| per_step_us[((per_step_us.len() - 1) as f64 * q) as usize];
    println!(
        "Vehicle with 4 HIS units at 1 kHz: median {:.2} us per step (p10 {:.2}, p90 {:.2}; target <= 50)",
        pct(0.5),
        pct(0.1),
        pct(0.9)
    );
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    print_figure();
}
