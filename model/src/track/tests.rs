//! Generated tracks against the formulas: PSD, variance, reproducibility,
//! interpolation and validation.

use std::f64::consts::{PI, TAU};

use rand::rngs::Xoshiro256PlusPlus;
use rand::{Rng, SeedableRng};

use super::*;

fn spec(level: Level, length_m: f64, dx_m: f64, seed: u64) -> TrackSpec {
    TrackSpec {
        level,
        length_m,
        dx_m,
        band_m: Band::default(),
        seed,
    }
}

fn mean_square(s: &[f64]) -> f64 {
    s.iter().map(|z| z * z).sum::<f64>() / s.len() as f64
}

/// The requirement of the issue: Welch PSD of generated tracks, averaged over
/// seeds, within 10 % of the ERRI formula over the band. Compared in bands of a
/// fifth of an octave (the mean of the estimate over the lines of a band against
/// the mean of the formula over the same lines), leaving out four Welch lines at
/// each band edge where the Hann window's main lobe straddles the sharp cut-off.
#[test]
fn welch_psd_of_generated_tracks_matches_the_formulas_within_10_percent() {
    let (dx, seg) = (0.5, 8192);
    let seeds = 12;
    for level in [Level::Low, Level::High] {
        let mut avg: Vec<Vec<f64>> = vec![Vec::new(); 4];
        let mut omega = Vec::new();
        for seed in 0..seeds {
            let track = spec(level, 40_000.0, dx, 1000 + seed).generate().unwrap();
            for (c, acc) in Channel::ALL.iter().zip(avg.iter_mut()) {
                let est = welch_psd(track.samples(*c), dx, seg).unwrap();
                if acc.is_empty() {
                    *acc = vec![0.0; est.psd.len()];
                    omega = est.omega_rad_per_m.clone();
                }
                for (a, p) in acc.iter_mut().zip(&est.psd) {
                    *a += p / seeds as f64;
                }
            }
        }
        let band = Band::default();
        let d_omega = TAU / (seg as f64 * dx);
        let lo = band.omega_min_rad_per_m() + 4.0 * d_omega;
        let hi = band.omega_max_rad_per_m() - 4.0 * d_omega;
        let ratio = 2f64.powf(0.2);
        for (c, est) in Channel::ALL.iter().zip(&avg) {
            let mut edge = lo;
            let mut worst = 0.0_f64;
            while edge < hi {
                let top = (edge * ratio).min(hi);
                let lines: Vec<usize> = (0..omega.len())
                    .filter(|&i| omega[i] >= edge && omega[i] < top)
                    .collect();
                if !lines.is_empty() {
                    let got: f64 = lines.iter().map(|&i| est[i]).sum();
                    let want: f64 = lines.iter().map(|&i| psd(level, *c, omega[i])).sum();
                    let err = got / want - 1.0;
                    worst = worst.max(err.abs());
                    assert!(
                        err.abs() < 0.10,
                        "{level} {c:?} {edge:.4}-{top:.4} rad/m ({} lines): {:+.1} %",
                        lines.len(),
                        100.0 * err
                    );
                }
                edge = top;
            }
            eprintln!("{level} {c:?}: worst band error {:.1} %", 100.0 * worst);
        }
    }
}

#[test]
fn variance_of_every_channel_is_the_band_integral() {
    for (level, length, dx, band) in [
        (Level::Low, 29_200.0, 0.25, Band::default()),
        (Level::High, 1_000.0, 0.1, Band::default()),
        (
            Level::Low,
            777.7,
            0.3,
            Band {
                min_wavelength_m: 1.3,
                max_wavelength_m: 70.0,
            },
        ),
    ] {
        let track = TrackSpec {
            level,
            length_m: length,
            dx_m: dx,
            band_m: band,
            seed: 7,
        }
        .generate()
        .unwrap();
        for c in Channel::ALL {
            let s = track.samples(c);
            let mean = s.iter().sum::<f64>() / s.len() as f64;
            let var = mean_square(s);
            let want = band.variance(level, c);
            assert!(mean.abs() < 1e-9 * want.sqrt(), "{c:?} mean {mean}");
            assert!(
                (var / want - 1.0).abs() < 1e-9,
                "{level} {c:?} {length}: {var} vs {want}"
            );
        }
    }
}

#[test]
fn same_seed_same_track_other_seed_another() {
    let a = spec(Level::Low, 2_000.0, 0.25, 42).generate().unwrap();
    let b = spec(Level::Low, 2_000.0, 0.25, 42).generate().unwrap();
    assert_eq!(a, b);
    let c = spec(Level::Low, 2_000.0, 0.25, 43).generate().unwrap();
    for ch in Channel::ALL {
        let (x, y) = (a.samples(ch), c.samples(ch));
        assert_ne!(x, y);
        // Independent phases: the two realisations are nearly uncorrelated.
        let corr = x.iter().zip(y).map(|(p, q)| p * q).sum::<f64>()
            / (mean_square(x) * mean_square(y)).sqrt()
            / x.len() as f64;
        assert!(corr.abs() < 0.3, "{ch:?}: correlation {corr}");
    }
    // The four channels of one track are independent too.
    let v = a.samples(Channel::Vertical);
    let l = a.samples(Channel::Lateral);
    assert_ne!(v, l);
}

#[test]
fn samples_run_from_zero_to_the_length() {
    let t = spec(Level::Low, 300.0, 0.25, 1).generate().unwrap();
    assert_eq!(t.len(), 1201);
    assert_eq!(t.x_m(1200), 300.0);
    assert_eq!(t.period_m(), 300.25);
    let t = spec(Level::Low, 300.1, 0.25, 1).generate().unwrap();
    assert_eq!(t.len(), 1201);
}

/// Band-limited (trigonometric) interpolation of periodic samples by a naive DFT:
/// the continuous signal the samples stand for, independent of `Track::at`.
fn trig_interp(s: &[f64], u: f64) -> f64 {
    let n = s.len();
    let mut sum = 0.0;
    for k in 1..n.div_ceil(2) {
        let (mut re, mut im) = (0.0, 0.0);
        for (j, z) in s.iter().enumerate() {
            let a = TAU * (k * j) as f64 / n as f64;
            re += z * a.cos();
            im -= z * a.sin();
        }
        let a = TAU * k as f64 * u / n as f64;
        sum += 2.0 / n as f64 * (re * a.cos() - im * a.sin());
    }
    sum
}

#[test]
fn at_is_exact_on_samples_periodic_and_close_to_the_continuous_signal() {
    let t = spec(Level::High, 200.0, 0.25, 5).generate().unwrap();
    let n = t.len();
    for i in [0, 1, 17, n - 1] {
        let (a, s) = (t.at(t.x_m(i)), t.sample(i));
        for c in Channel::ALL {
            assert!((a.get(c) - s.get(c)).abs() <= 1e-15 + 1e-12 * s.get(c).abs());
        }
    }
    // Periodic: before the start is the end, one period on is the same.
    let p = t.period_m();
    for x in [-0.1, -3.7, 12.34] {
        let (a, b) = (t.at(x), t.at(x + p));
        for c in Channel::ALL {
            assert!((a.get(c) - b.get(c)).abs() < 1e-12 * t.samples(c)[0].abs().max(1e-6));
        }
    }
    assert_eq!(t.at(-t.dx_m()), t.sample(n - 1));
    // Between samples: against the band-limited signal, 12 samples per shortest
    // wavelength.
    for c in Channel::ALL {
        let s = t.samples(c);
        let rms = mean_square(s).sqrt();
        let mut err2 = 0.0;
        let points = 40;
        for j in 0..points {
            let u = 13.5 + 19.0 * j as f64;
            let e = t.at(u * t.dx_m()).get(c) - trig_interp(s, u);
            err2 += e * e / points as f64;
        }
        assert!(
            err2.sqrt() < 0.005 * rms,
            "{c:?}: rms error {} of {rms}",
            err2.sqrt()
        );
    }
}

#[test]
fn slope_is_the_derivative_of_at() {
    let t = spec(Level::Low, 500.0, 0.25, 9).generate().unwrap();
    let h = 1e-5;
    for x in [-1.3, 0.0, 0.1, 7.77, 250.05, 499.9] {
        let (p, m, d) = (t.at(x + h), t.at(x - h), t.slope_at(x));
        for c in Channel::ALL {
            let fd = (p.get(c) - m.get(c)) / (2.0 * h);
            let scale = t.samples(c).iter().fold(0.0_f64, |a, z| a.max(z.abs())) / t.dx_m();
            assert!(
                (fd - d.get(c)).abs() < 1e-6 * scale,
                "{c:?} {x}: {fd} vs {}",
                d.get(c)
            );
        }
    }
}

#[test]
fn rails_follow_the_reference_formulas() {
    let i = Irregularity {
        vertical_m: 1e-3,
        lateral_m: -2e-3,
        cross_level_rad: 4e-4,
        gauge_m: 1e-3,
    };
    let r = Rails::from(i);
    // Height difference = angle x contact-point spacing 1.5 m.
    assert!((r.z_left_m - r.z_right_m - 1.5 * 4e-4).abs() < 1e-15);
    assert!((0.5 * (r.z_left_m + r.z_right_m) - 1e-3).abs() < 1e-15);
    assert!((r.y_left_m - r.y_right_m - 1e-3).abs() < 1e-15);
    assert!((0.5 * (r.y_left_m + r.y_right_m) + 2e-3).abs() < 1e-15);
}

#[test]
fn bad_specs_name_the_field() {
    let ok = spec(Level::Low, 1000.0, 0.25, 1);
    assert!(ok.validate().is_ok());
    let cases = [
        (
            TrackSpec {
                length_m: 0.0,
                ..ok
            },
            "length_m",
        ),
        (
            TrackSpec {
                length_m: f64::NAN,
                ..ok
            },
            "length_m",
        ),
        (
            TrackSpec {
                length_m: 1e7,
                ..ok
            },
            "length_m",
        ),
        (
            TrackSpec {
                length_m: 100.0,
                ..ok
            },
            "length_m",
        ),
        (TrackSpec { dx_m: 0.8, ..ok }, "dx_m"),
        (TrackSpec { dx_m: -0.1, ..ok }, "dx_m"),
        (
            TrackSpec {
                length_m: 190_000.0,
                dx_m: 0.01,
                ..ok
            },
            "dx_m",
        ),
        (
            TrackSpec {
                band_m: Band {
                    min_wavelength_m: 10.0,
                    max_wavelength_m: 5.0,
                },
                ..ok
            },
            "band_m",
        ),
    ];
    for (s, field) in cases {
        match s.generate() {
            Err(TrackError::Invalid { field: f, .. }) => assert_eq!(f, field, "{s:?}"),
            Ok(_) => panic!("accepted {s:?}"),
        }
    }
}

#[test]
fn welch_of_white_noise_is_flat_at_variance_dx_over_pi() {
    // Uniform noise in [-1, 1): variance 1/3, spread evenly over 0..pi/dx rad/m.
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(3);
    let dx = 0.2;
    let z: Vec<f64> = (0..200_000)
        .map(|_| (rng.next_u64() >> 11) as f64 / (1u64 << 52) as f64 - 1.0)
        .collect();
    let est = welch_psd(&z, dx, 1024).unwrap();
    let mean = est.psd.iter().sum::<f64>() / est.psd.len() as f64;
    let want = (1.0 / 3.0) * dx / PI;
    assert!((mean / want - 1.0).abs() < 0.02, "{mean} vs {want}");
    assert!(est.omega_rad_per_m[0] > 0.0);
    assert!(*est.omega_rad_per_m.last().unwrap() < PI / dx);
}

#[test]
fn welch_of_a_sinusoid_integrates_to_its_variance() {
    let dx = 0.25;
    let z: Vec<f64> = (0..65_536)
        .map(|i| 2e-3 * (0.37 * i as f64 * dx + 0.4).cos())
        .collect();
    let est = welch_psd(&z, dx, 4096).unwrap();
    let d_omega = est.omega_rad_per_m[1] - est.omega_rad_per_m[0];
    let total: f64 = est.psd.iter().sum::<f64>() * d_omega;
    assert!((total / 2e-6 - 1.0).abs() < 0.01, "{total}");
    assert!(welch_psd(&z, dx, 4).is_err());
    assert!(welch_psd(&z, 0.0, 64).is_err());
}
