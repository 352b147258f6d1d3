//! Compute cost of one adaptive (`ats`) compensator `step` at 1 kHz (target: well
//! under 5 us median).
//!
//! Criterion measures one `step` on a 2 Hz, 5 mm sine through a crude actuator
//! (the command 11 cycles late at 0.9 gain, so the compensator re-estimates every
//! 50 cycles as in a run); afterwards a plain timing loop times single steps and
//! prints the median and the tail, where the re-estimating cycles show.

use std::f64::consts::TAU;
use std::hint::black_box;
use std::time::Instant;

use criterion::{criterion_group, Criterion};
use hisrig_model::compensation::{CompensationSettings, Compensator};

const DT_S: f64 = 1e-3;
const LATE_CYCLES: usize = 11;

/// The compensator, its actuator's last commands, and the cycle count.
struct Loop {
    comp: Compensator,
    late_m: [f64; LATE_CYCLES],
    k: usize,
}

impl Loop {
    fn new() -> Loop {
        let mut l = Loop {
            comp: Compensator::new(&CompensationSettings::default(), DT_S).unwrap(),
            late_m: [0.0; LATE_CYCLES],
            k: 0,
        };
        // Past the first window, so every run re-estimates.
        for _ in 0..3000 {
            l.cycle();
        }
        l
    }

    fn cycle(&mut self) -> f64 {
        let t = self.k as f64 * DT_S;
        let w = TAU * 2.0;
        let (xd, vd) = (0.005 * (w * t).sin(), 0.005 * w * (w * t).cos());
        let slot = self.k % LATE_CYCLES;
        let u = self.comp.step(
            black_box(xd),
            black_box(vd),
            black_box(0.9 * self.late_m[slot]),
        );
        self.late_m[slot] = u;
        self.k += 1;
        u
    }
}

fn bench(c: &mut Criterion) {
    let mut l = Loop::new();
    c.bench_function("compensation_ats_step_1khz (one cycle)", |b| {
        b.iter(|| black_box(l.cycle()))
    });
}

fn print_figure() {
    let mut l = Loop::new();
    let mut step_us: Vec<f64> = (0..20_000)
        .map(|_| {
            let start = Instant::now();
            black_box(l.cycle());
            start.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    step_us.sort_by(f64::total_cmp);
    let pct = |q: f64| step_us[((step_us.len() - 1) as f64 * q) as usize];
    println!(
        "ats compensator at 1 kHz: median {:.3} us per step (p90 {:.3}, p99 {:.3}, max {:.3}; one step in 50 re-estimates; target: median well under 5)",
        pct(0.5),
        pct(0.9),
        pct(0.99),
        pct(1.0)
    );
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
    print_figure();
}
