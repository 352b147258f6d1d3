//! Compute cost of one HIS unit stepping at 1 kHz (target: at most 5 us per simulated ms).
//!
//! Criterion measures one `step` (one simulated millisecond); afterwards a plain
//! timing loop prints the median over one-second batches in the figure the target
//! is stated in, so it can be read without criterion's report.

use std::hint::black_box;
use std::time::Instant;

use criterion::{criterion_group, Criterion};
use hisrig_model::his::{HisModel, HisParams};
use hisrig_model::signals::{Excitation, Motion, SteppedSine};
use hisrig_model::Strokes;

const RATE_HZ: f64 = 1000.0;

/// One second of inputs per motion: 5 mm at 2 Hz, both motions one after the other.
fn inputs() -> Vec<Strokes> {
    let mut v = Vec::new();
    for motion in Motion::ALL {
        let sig = SteppedSine::new(motion, 0.005, &[2.0], 2, 1.0).unwrap();
        let n = (sig.duration_s() * RATE_HZ) as usize;
        v.extend((1..=n).map(|k| sig.sample(k as f64 / RATE_HZ).strokes));
    }
    v
}

fn bench(c: &mut Criterion) {
    let inputs = inputs();
    let mut model = HisModel::new(&HisParams::default()).unwrap();
    let mut k = 0;
    c.bench_function("his_step_1khz (one simulated ms)", |b| {
        b.iter(|| {
            k = (k + 1) % inputs.len();
            black_box(model.step(black_box(inputs[k]), 1.0 / RATE_HZ))
        })
    });
}

fn print_figure() {
    let inputs = inputs();
    let mut model = HisModel::new(&HisParams::default()).unwrap();
    let batch = 1000;
    let mut per_ms_us: Vec<f64> = (0..300)
        .map(|b| {
            let start = Instant::now();
            for i in 0..batch {
                black_box(model.step(inputs[(b * batch + i) % inputs.len()], 1.0 / RATE_HZ));
            }
            start.elapsed().as_secs_f64() * 1e6 / batch as f64
        })
        .collect();
    per_ms_us.sort_by(f64::total_cmp);
    let pct = |q: f64| per_ms_us[((per_ms_us.len() - 1) as f64 * q) as usize];
    println!(
        "HIS unit at 1 kHz: median {:.2} us of compute per simulated ms (p10 {:.2}, p90 {:.2}; target <= 5)",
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
