//! The delay compensators against an independent actuator simulation: a pure
//! delay line of whole cycles, then a 2nd-order servo x/x_ref = wn^2 / (s^2 +
//! 2 zeta wn s + wn^2) integrated by fine-step RK4 with the delayed command held
//! over each 1 ms cycle, measured once per cycle (quantised, optionally noisy).
//! A command sent at cycle k first shows in the measurement of cycle k+1.
//!
//! The plant's effective low-frequency delay, command to measurement, is
//! (D + 1/2) dt + 2 zeta / wn: the held command lags half a cycle on average.
//! That is 11.07 ms for D = 5 cycles and the default 40 Hz, 0.7 servo; the
//! hand estimate tau + 2 zeta / wn + one cycle gives 11.57 ms. Both are checked.
//!
//! Measured figures (RMS |x_m - x_d| / RMS x_d over the last 2 s of 6 s, 5 mm
//! sine, delay 5 ms + 40 Hz servo + one cycle, plant gain 1, 1 um quantisation),
//! printed by the tests with `--nocapture`:
//!
//! | compensator                   | 1 Hz   | 5 Hz    |
//! |-------------------------------|--------|---------|
//! | none                          | 6.95 % | 34.70 % |
//! | poly, order 2, delay 11.07 ms | 0.01 % | 0.81 %  |
//! | poly, order 2, default 11 ms  | 0.04 % | 0.60 %  |
//! | ats (default settings)        | 0.01 % | 0.01 %  |
//!
//! (0.01 % is the 1 um quantisation.) The `ats` delay estimate, plant gain 0.9
//! (amplitude 1.111 expected): 11.06 ms at 1 Hz, 10.90 ms at 5 Hz, 10.78 ms on
//! the 0.5-8 Hz broadband motion (10.77 ms with 2 um noise, 0.44 % error), for
//! 11.07 ms simulated; amplitude 1.109-1.111. After the plant delay steps from
//! 5 to 8 ms it is within 0.5 ms of the new 14.07 ms 0.95 s later.

use std::f64::consts::{PI, TAU};

use hisrig_model::compensation::{CompensationKind, CompensationSettings, Compensator, Estimate};
use proptest::prelude::*;

const DT_S: f64 = 1e-3;

/// Seeded normal noise: splitmix64 and Box-Muller, so the test needs no crate.
struct Noise(u64);

impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn normal(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (TAU * u2).cos()
    }
}

/// The actuator: delay line, servo, measurement.
struct Plant {
    delay_cycles: usize,
    wn_rad_s: f64,
    zeta: f64,
    gain: f64,
    /// Commands, newest at `head`.
    history_m: Vec<f64>,
    head: usize,
    x_m: f64,
    v_m_s: f64,
    quantum_m: f64,
    noise_rms_m: f64,
    noise: Noise,
}

impl Plant {
    /// Delay `delay_ms` (whole cycles), servo `fn_hz` with damping 0.7, 1 um
    /// position quantisation, no noise.
    fn new(delay_ms: usize, fn_hz: f64, gain: f64) -> Plant {
        Plant {
            delay_cycles: delay_ms,
            wn_rad_s: TAU * fn_hz,
            zeta: 0.7,
            gain,
            history_m: vec![0.0; 64],
            head: 0,
            x_m: 0.0,
            v_m_s: 0.0,
            quantum_m: 1e-6,
            noise_rms_m: 0.0,
            noise: Noise(7),
        }
    }

    fn with_noise(mut self, rms_m: f64) -> Plant {
        self.noise_rms_m = rms_m;
        self
    }

    /// Effective delay at low frequency as simulated, and the hand estimate.
    fn effective_delay_s(&self) -> (f64, f64) {
        let servo_s = 2.0 * self.zeta / self.wn_rad_s;
        let pure_s = self.delay_cycles as f64 * DT_S;
        (pure_s + 0.5 * DT_S + servo_s, pure_s + DT_S + servo_s)
    }

    /// This cycle's measurement.
    fn measure(&mut self) -> f64 {
        let x = self.x_m + self.noise_rms_m * self.noise.normal();
        (x / self.quantum_m).round() * self.quantum_m
    }

    /// Sends this cycle's command and runs the servo to the next cycle.
    fn advance(&mut self, command_m: f64) {
        let n = self.history_m.len();
        self.head = (self.head + 1) % n;
        self.history_m[self.head] = command_m;
        let reference_m = self.gain * self.history_m[(self.head + n - self.delay_cycles) % n];
        let (wn, zeta) = (self.wn_rad_s, self.zeta);
        let f = |x: f64, v: f64| (v, wn * wn * (reference_m - x) - 2.0 * zeta * wn * v);
        let substeps = 20;
        let h = DT_S / substeps as f64;
        for _ in 0..substeps {
            let (x, v) = (self.x_m, self.v_m_s);
            let k1 = f(x, v);
            let k2 = f(x + 0.5 * h * k1.0, v + 0.5 * h * k1.1);
            let k3 = f(x + 0.5 * h * k2.0, v + 0.5 * h * k2.1);
            let k4 = f(x + h * k3.0, v + h * k3.1);
            self.x_m += h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
            self.v_m_s += h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
        }
    }
}

/// A desired motion: displacement and exact velocity at time t.
type Motion = dyn Fn(f64) -> (f64, f64);

fn sine(amplitude_m: f64, f_hz: f64) -> impl Fn(f64) -> (f64, f64) {
    let w = TAU * f_hz;
    move |t| (amplitude_m * (w * t).sin(), amplitude_m * w * (w * t).cos())
}

/// Twelve sines, 0.5 to 8 Hz log-spaced, fixed pseudo-random phases, 1 mm each
/// (about 3.5 mm RMS).
fn broadband(t: f64) -> (f64, f64) {
    let mut phases = Noise(42);
    (0..12).fold((0.0, 0.0), |(x, v), i| {
        let w = TAU * 0.5 * 16f64.powf(i as f64 / 11.0);
        let p = TAU * phases.uniform();
        (
            x + 1e-3 * (w * t + p).sin(),
            v + 1e-3 * w * (w * t + p).cos(),
        )
    })
}

/// What a run measured.
struct Run {
    /// RMS |x_m - x_d| / RMS x_d over the evaluation span.
    error_ratio: f64,
    estimate: Estimate,
    /// Largest |command| over the run (m).
    max_command_m: f64,
}

/// Runs `motion` through `comp` and `plant` for `duration_s`, evaluating from
/// `eval_from_s`; `at` is called every cycle with the time (to change the plant
/// or check the estimate).
fn run_with(
    comp: &mut Compensator,
    plant: &mut Plant,
    motion: &Motion,
    duration_s: f64,
    eval_from_s: f64,
    mut at: impl FnMut(f64, &mut Plant, &Compensator),
) -> Run {
    let (mut err2, mut ref2, mut max_command_m) = (0.0, 0.0, 0.0f64);
    let n = (duration_s / DT_S).round() as usize;
    for k in 0..n {
        let t = k as f64 * DT_S;
        at(t, plant, comp);
        let (xd, vd) = motion(t);
        let xm = plant.measure();
        let u = comp.step(xd, vd, xm);
        if t >= eval_from_s {
            err2 += (xm - xd) * (xm - xd);
            ref2 += xd * xd;
        }
        max_command_m = max_command_m.max(u.abs());
        plant.advance(u);
    }
    Run {
        error_ratio: (err2 / ref2).sqrt(),
        estimate: comp.estimate(),
        max_command_m,
    }
}

fn run(settings: &CompensationSettings, plant: &mut Plant, motion: &Motion) -> Run {
    let mut comp = Compensator::new(settings, DT_S).unwrap();
    run_with(&mut comp, plant, motion, 6.0, 4.0, |_, _, _| {})
}

fn settings(kind: CompensationKind) -> CompensationSettings {
    CompensationSettings {
        kind,
        ..Default::default()
    }
}

#[test]
fn none_passes_the_desired_displacement_through() {
    let mut comp = Compensator::new(&settings(CompensationKind::None), DT_S).unwrap();
    let mut noise = Noise(3);
    for _ in 0..1000 {
        let x = noise.normal() * 0.01;
        assert_eq!(comp.step(x, noise.normal(), noise.normal()), x);
    }
    assert_eq!(
        comp.estimate(),
        Estimate {
            delay_s: 0.0,
            amplitude: 1.0,
            second_order_s2: 0.0
        }
    );
}

#[test]
fn poly_of_order_n_extrapolates_a_degree_n_polynomial_exactly() {
    let delay_s = 0.0073;
    let coefficients = [0.002, -0.03, 0.4, -1.5];
    for order in 1..=3u8 {
        let s = CompensationSettings {
            kind: CompensationKind::Poly,
            poly_order: order,
            delay_s,
            ..Default::default()
        };
        let mut comp = Compensator::new(&s, DT_S).unwrap();
        let p = |t: f64| {
            coefficients[..=order as usize]
                .iter()
                .rev()
                .fold(0.0, |acc, c| acc * t + c)
        };
        for k in 0..200 {
            let t = 0.1 + k as f64 * DT_S;
            let u = comp.step(p(t), f64::NAN, f64::NAN);
            if k >= order as usize {
                let want = p(t + delay_s);
                assert!(
                    (u - want).abs() < 1e-12,
                    "order {order}, cycle {k}: {u} vs {want}"
                );
            }
        }
        assert_eq!(comp.estimate().delay_s, delay_s);
        assert_eq!(comp.estimate().amplitude, 1.0);
    }
}

#[test]
fn sine_tracking_per_compensator() {
    let effective_s = Plant::new(5, 40.0, 1.0).effective_delay_s().0;
    let poly = CompensationSettings {
        kind: CompensationKind::Poly,
        delay_s: effective_s,
        ..Default::default()
    };
    for f_hz in [1.0, 5.0] {
        let motion = sine(0.005, f_hz);
        let none = run(
            &settings(CompensationKind::None),
            &mut Plant::new(5, 40.0, 1.0),
            &motion,
        );
        let poly = run(&poly, &mut Plant::new(5, 40.0, 1.0), &motion);
        let poly_default = run(
            &settings(CompensationKind::Poly),
            &mut Plant::new(5, 40.0, 1.0),
            &motion,
        );
        let ats = run(
            &settings(CompensationKind::Ats),
            &mut Plant::new(5, 40.0, 1.0),
            &motion,
        );
        println!(
            "{f_hz} Hz: error / RMS: none {:.2} %, poly {:.2} % (at the default 11 ms {:.2} %), ats {:.2} % (ats delay {:.2} ms, amplitude {:.4}, c2 {:.1} ms^2)",
            100.0 * none.error_ratio,
            100.0 * poly.error_ratio,
            100.0 * poly_default.error_ratio,
            100.0 * ats.error_ratio,
            1e3 * ats.estimate.delay_s,
            ats.estimate.amplitude,
            1e6 * ats.estimate.second_order_s2,
        );
        assert!(ats.error_ratio < 0.02, "{f_hz} Hz: ats {}", ats.error_ratio);
        assert!(ats.error_ratio < none.error_ratio / 5.0);
        assert!(poly.error_ratio < none.error_ratio / 2.0);
        // Uncompensated, an 11 ms delay is ~7 % at 1 Hz and ~35 % at 5 Hz.
        let none_floor = if f_hz < 2.0 { 0.05 } else { 0.2 };
        assert!(
            none.error_ratio > none_floor,
            "{f_hz} Hz: none {}",
            none.error_ratio
        );
    }
}

/// Delay within 1.5 ms of both the simulated and the hand-estimated effective
/// delay, amplitude within 5 % of 1 / gain.
fn assert_estimate(e: Estimate, plant: &Plant, what: &str) {
    assert_estimate_within(e, plant, 1.5e-3, what);
}

fn assert_estimate_within(e: Estimate, plant: &Plant, delay_tolerance_s: f64, what: &str) {
    let (simulated_s, hand_s) = plant.effective_delay_s();
    assert!(
        (e.delay_s - simulated_s).abs() < delay_tolerance_s
            && (e.delay_s - hand_s).abs() < delay_tolerance_s,
        "{what}: delay {:.2} ms, plant {:.2} ms (hand {:.2} ms)",
        1e3 * e.delay_s,
        1e3 * simulated_s,
        1e3 * hand_s
    );
    let want = 1.0 / plant.gain;
    assert!(
        (e.amplitude - want).abs() < 0.05 * want,
        "{what}: amplitude {} for 1 / gain {want}",
        e.amplitude
    );
}

#[test]
fn ats_estimates_delay_and_gain() {
    let s = settings(CompensationKind::Ats);
    let motions: [(&str, Box<Motion>); 3] = [
        ("1 Hz", Box::new(sine(0.005, 1.0))),
        ("5 Hz", Box::new(sine(0.005, 5.0))),
        ("broadband", Box::new(broadband)),
    ];
    for (what, motion) in &motions {
        for (delay_ms, fn_hz) in [(5, 40.0), (3, 60.0), (10, 30.0)] {
            let mut plant = Plant::new(delay_ms, fn_hz, 0.9);
            let r = run(&s, &mut plant, motion.as_ref());
            println!(
                "{what}, {delay_ms} ms + {fn_hz} Hz, gain 0.9: delay {:.2} ms (plant {:.2}), amplitude {:.4} (1 / gain {:.4}), error {:.2} %",
                1e3 * r.estimate.delay_s,
                1e3 * plant.effective_delay_s().0,
                r.estimate.amplitude,
                1.0 / 0.9,
                100.0 * r.error_ratio
            );
            // a1 / a0 is the slope of the fitted inverse model over the band, not
            // the delay at 0 Hz: with 18 ms and content up to 8 Hz (w tau ~ 0.9)
            // the second-order model reads it ~1.3 ms short. The command is still
            // right over the band (1.7 % error).
            let tolerance_s = if *what == "broadband" && delay_ms == 10 {
                2.5e-3
            } else {
                1.5e-3
            };
            let what = format!("{what}, {delay_ms} ms, {fn_hz} Hz");
            assert_estimate_within(r.estimate, &plant, tolerance_s, &what);
            assert!(r.error_ratio < 0.03, "{what}: error {}", r.error_ratio);
        }
    }
}

#[test]
fn ats_follows_a_change_of_the_plant_delay() {
    let mut comp = Compensator::new(&settings(CompensationKind::Ats), DT_S).unwrap();
    let mut plant = Plant::new(5, 40.0, 1.0);
    let after = Plant::new(8, 40.0, 1.0);
    let (mut before, mut converged_s) = (None, None);
    let r = run_with(
        &mut comp,
        &mut plant,
        &sine(0.005, 2.0),
        8.0,
        7.0,
        |t, plant, comp| {
            if (t - 4.0).abs() < DT_S / 2.0 {
                before = Some(comp.estimate());
                plant.delay_cycles = 8;
            }
            let d = comp.estimate().delay_s - after.effective_delay_s().0;
            if t > 4.0 && converged_s.is_none() && d.abs() < 0.5e-3 {
                converged_s = Some(t - 4.0);
            }
        },
    );
    let before = before.unwrap();
    assert_estimate(before, &Plant::new(5, 40.0, 1.0), "before the change");
    let converged_s = converged_s.expect("converges to the new delay");
    println!(
        "delay 5 -> 8 ms at 4 s: estimate {:.2} ms before, {:.2} ms at 8 s (plant {:.2}), within 0.5 ms {:.2} s after the change, error {:.2} % over the last s",
        1e3 * before.delay_s,
        1e3 * r.estimate.delay_s,
        1e3 * plant.effective_delay_s().0,
        converged_s,
        100.0 * r.error_ratio
    );
    // One 1 s window holds only the new plant from then on.
    assert!(converged_s < 1.1, "{converged_s} s");
    assert_estimate(r.estimate, &plant, "after the change");
    assert!(r.error_ratio < 0.02);
}

#[test]
fn ats_with_broadband_motion_and_noise_converges_and_stays_bounded() {
    let mut comp = Compensator::new(&settings(CompensationKind::Ats), DT_S).unwrap();
    let mut plant = Plant::new(5, 40.0, 0.9).with_noise(2e-6);
    let mut worst_delay_s = [f64::INFINITY, 0.0f64];
    let r = run_with(
        &mut comp,
        &mut plant,
        &broadband,
        20.0,
        5.0,
        |t, _, comp| {
            if t >= 5.0 {
                let d = comp.estimate().delay_s;
                worst_delay_s = [worst_delay_s[0].min(d), worst_delay_s[1].max(d)];
            }
        },
    );
    println!(
        "broadband, 2 um noise: delay {:.2} ms (from 5 s: {:.2} to {:.2}), amplitude {:.4}, error {:.2} %, largest command {:.2} mm",
        1e3 * r.estimate.delay_s,
        1e3 * worst_delay_s[0],
        1e3 * worst_delay_s[1],
        r.estimate.amplitude,
        100.0 * r.error_ratio,
        1e3 * r.max_command_m
    );
    assert_estimate(r.estimate, &plant, "broadband with noise");
    assert!(worst_delay_s[1] - worst_delay_s[0] < 1e-3);
    assert!(r.error_ratio < 0.05);
    assert!(r.max_command_m < 0.02);
}

#[test]
fn ats_at_rest_does_not_drift() {
    // From the start: zero desired, only noise: the estimate never moves.
    let s = settings(CompensationKind::Ats);
    let mut comp = Compensator::new(&s, DT_S).unwrap();
    let initial = comp.estimate();
    let mut plant = Plant::new(5, 40.0, 0.9).with_noise(2e-6);
    run_with(
        &mut comp,
        &mut plant,
        &|_| (0.0, 0.0),
        10.0,
        0.0,
        |_, _, _| {},
    );
    assert_eq!(comp.estimate(), initial);
    // After motion stops: the last windows holding motion may still update, then
    // the estimate stays where it was.
    let mut comp = Compensator::new(&s, DT_S).unwrap();
    let mut plant = Plant::new(5, 40.0, 0.9).with_noise(2e-6);
    let mut settled = None;
    // A raised-cosine fade over 4.5-5 s: a jump in the model's velocity would
    // put a one-cycle spike of c2 dv / dt into the command.
    let stop = |t: f64| {
        let (x, v) = sine(0.005, 2.0)(t);
        let r = ((t - 4.5) / 0.5).clamp(0.0, 1.0);
        let (e, de) = if (0.0..1.0).contains(&r) && t > 4.5 {
            (
                0.5 * (1.0 + (PI * r).cos()),
                -0.5 * PI / 0.5 * (PI * r).sin(),
            )
        } else if t <= 4.5 {
            (1.0, 0.0)
        } else {
            (0.0, 0.0)
        };
        (e * x, e * v + de * x)
    };
    run_with(&mut comp, &mut plant, &stop, 15.0, 0.0, |t, _, comp| {
        if (t - 7.0).abs() < DT_S / 2.0 {
            settled = Some(comp.estimate());
        }
    });
    assert_eq!(Some(comp.estimate()), settled);
    assert_estimate(comp.estimate(), &plant, "after the motion stopped");
}

#[test]
fn non_finite_inputs_give_a_finite_command_and_leave_the_estimate_alone() {
    for kind in [
        CompensationKind::None,
        CompensationKind::Poly,
        CompensationKind::Ats,
    ] {
        let mut comp = Compensator::new(&settings(kind), DT_S).unwrap();
        let mut plant = Plant::new(5, 40.0, 1.0);
        let motion = sine(0.005, 2.0);
        let mut last = 0.0;
        for k in 0..6000 {
            let t = k as f64 * DT_S;
            let (mut xd, mut vd) = motion(t);
            let mut xm = plant.measure();
            match k % 397 {
                0 => xd = f64::NAN,
                1 => vd = f64::INFINITY,
                2 => xm = f64::NAN,
                3 => (xd, vd, xm) = (f64::NAN, f64::NAN, f64::NEG_INFINITY),
                _ => {}
            }
            let u = comp.step(xd, vd, xm);
            assert!(u.is_finite(), "{kind:?} cycle {k}");
            if !xd.is_finite() {
                assert_eq!(u, last, "{kind:?} holds the last command");
            } else if !vd.is_finite() && kind == CompensationKind::Ats {
                assert_eq!(u, xd, "ats falls back to the desired displacement");
            }
            last = u;
            plant.advance(u);
        }
        let e = comp.estimate();
        assert!(e.delay_s.is_finite() && e.amplitude.is_finite() && e.second_order_s2.is_finite());
    }
    // The identification restarts on each bad sample, so with one every 397
    // cycles it never fills a 1 s window; with a shorter window it still converges.
    let s = CompensationSettings {
        ats_window_s: 0.2,
        ats_update_interval_s: 0.02,
        ..Default::default()
    };
    let mut comp = Compensator::new(&s, DT_S).unwrap();
    let mut plant = Plant::new(5, 40.0, 0.9);
    let motion = sine(0.005, 2.0);
    for k in 0..6000 {
        let (xd, vd) = motion(k as f64 * DT_S);
        let xm = if k % 397 == 2 {
            f64::NAN
        } else {
            plant.measure()
        };
        let u = comp.step(xd, vd, xm);
        plant.advance(u);
    }
    assert_estimate(
        comp.estimate(),
        &plant,
        "with a bad sample every 397 cycles",
    );
}

#[test]
fn reset_returns_to_the_initial_state() {
    let s = settings(CompensationKind::Ats);
    let mut comp = Compensator::new(&s, DT_S).unwrap();
    let initial = comp.estimate();
    let mut plant = Plant::new(5, 40.0, 0.9);
    run_with(
        &mut comp,
        &mut plant,
        &sine(0.005, 2.0),
        3.0,
        0.0,
        |_, _, _| {},
    );
    assert_ne!(comp.estimate(), initial);
    comp.reset();
    assert_eq!(comp.estimate(), initial);
    let mut fresh = Compensator::new(&s, DT_S).unwrap();
    let mut noise = Noise(5);
    for _ in 0..2000 {
        let (a, b, c) = (noise.normal(), noise.normal(), noise.normal());
        assert_eq!(
            comp.step(a * 0.01, b * 0.1, c * 0.01),
            fresh.step(a * 0.01, b * 0.1, c * 0.01)
        );
    }
    assert_eq!(comp.estimate(), fresh.estimate());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Any finite bounded inputs, any kind and bounds: the command is finite and
    /// the estimate within its bounds, even when the "measurement" has nothing to
    /// do with the command.
    #[test]
    fn commands_are_finite_and_estimates_bounded(
        kind in prop_oneof![Just(CompensationKind::None), Just(CompensationKind::Poly), Just(CompensationKind::Ats)],
        order in 1u8..=3,
        delay_s in 0.0..0.02f64,
        max_delay_s in 0.02..0.1f64,
        lo in 0.1..1.0f64,
        hi in 1.0..10.0f64,
        seed in any::<u64>(),
        scale_m in prop_oneof![Just(1e-5), Just(1e-3), Just(1.0)],
        coupled in any::<bool>(),
    ) {
        let s = CompensationSettings {
            kind,
            poly_order: order,
            delay_s,
            ats_window_s: 0.1,
            ats_update_interval_s: 0.005,
            ats_min_rms_m: 0.0,
            ats_max_delay_s: max_delay_s,
            ats_amplitude_range: [lo, hi],
        };
        let mut comp = Compensator::new(&s, DT_S).unwrap();
        let mut noise = Noise(seed);
        let mut last_u = 0.0;
        for _ in 0..1500 {
            let xd = scale_m * noise.normal().clamp(-4.0, 4.0);
            let vd = 100.0 * scale_m * noise.normal().clamp(-4.0, 4.0);
            // Either the last command echoed with noise, or unrelated noise.
            let xm = if coupled { last_u + 0.01 * scale_m * noise.normal() } else { scale_m * noise.normal() };
            let u = comp.step(xd, vd, xm);
            prop_assert!(u.is_finite());
            last_u = u;
            let e = comp.estimate();
            match kind {
                CompensationKind::Ats => {
                    prop_assert!((lo..=hi).contains(&e.amplitude), "{e:?}");
                    prop_assert!((0.0..=max_delay_s).contains(&e.delay_s), "{e:?}");
                    prop_assert!((0.0..=max_delay_s * max_delay_s).contains(&e.second_order_s2), "{e:?}");
                }
                CompensationKind::Poly => prop_assert_eq!(e.delay_s, delay_s),
                CompensationKind::None => prop_assert_eq!(e.delay_s, 0.0),
            }
        }
    }
}
