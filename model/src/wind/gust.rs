//! The crosswind gust as a parametric 'Chinese hat' on a ramped mean wind,
//! averaged over the car length.
//!
//! EN 14067-6 Annex I defines a deterministic mean gust (after Bierbooms and
//! Cheng) whose exact constants were not available (reference confidence L). This
//! is a documented stand-in with the same features: a mean wind that ramps up
//! smoothly, a gust peak with exponential flanks (the cusped 'hat') and a spatial
//! filter over the car length. Every constant is a [`GustParams`] field, so a run
//! records what it used.

use serde::{Deserialize, Serialize};

use super::WindError;

/// The gust definition: the `[gust]` TOML table. Wind blows perpendicular to the
/// track, towards +y; speeds are in the ground frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GustParams {
    /// Peak wind speed of the gust, before the spatial filter (m/s). Default 50, the
    /// scenario's value.
    pub peak_wind_mps: f64,
    /// Mean wind the gust sits on (m/s). Default 35: a gust amplitude of 0.43 of
    /// the mean, about three standard deviations at 14 % turbulence intensity (L).
    pub mean_wind_mps: f64,
    /// When the mean wind starts to ramp up from calm (s). Default 1.
    pub ramp_start_s: f64,
    /// Duration of the ramp, a C2 smoothstep, so the loads start without a jerk
    /// (s). Default 4.
    pub ramp_duration_s: f64,
    /// Time of the gust peak (s); the ramp must be over by then. Default 10.
    pub peak_time_s: f64,
    /// e-folding time T of both flanks, w - mean = amplitude exp(-|t - t_peak| / T)
    /// (s). The 10-90 % rise time is T ln 9 (2.2 s at the default 1 s) (L).
    pub gust_time_scale_s: f64,
    /// Length the wind is averaged over, the car length (m); 0 switches the filter
    /// off. A moving average over the length the train passes in that time.
    pub filter_length_m: f64,
    /// Train speed (m/s), for the filter: the window is filter_length / speed in
    /// time. Default 350 km/h.
    pub train_speed_mps: f64,
}

impl Default for GustParams {
    fn default() -> Self {
        GustParams {
            peak_wind_mps: 50.0,
            mean_wind_mps: 35.0,
            ramp_start_s: 1.0,
            ramp_duration_s: 4.0,
            peak_time_s: 10.0,
            gust_time_scale_s: 1.0,
            filter_length_m: 25.0,
            train_speed_mps: 350.0 / 3.6,
        }
    }
}

impl GustParams {
    /// Checks every key; errors name the key, its value and the allowed range.
    pub fn validate(&self) -> Result<(), WindError> {
        let finite = [
            ("peak_wind_mps", self.peak_wind_mps),
            ("mean_wind_mps", self.mean_wind_mps),
            ("ramp_start_s", self.ramp_start_s),
            ("ramp_duration_s", self.ramp_duration_s),
            ("peak_time_s", self.peak_time_s),
            ("gust_time_scale_s", self.gust_time_scale_s),
            ("filter_length_m", self.filter_length_m),
            ("train_speed_mps", self.train_speed_mps),
        ];
        for (field, v) in finite {
            if !v.is_finite() {
                return Err(WindError::invalid(field, v, "must be a finite number"));
            }
        }
        if self.mean_wind_mps < 0.0 {
            return Err(WindError::invalid(
                "mean_wind_mps",
                self.mean_wind_mps,
                "must be >= 0 m/s",
            ));
        }
        if self.peak_wind_mps < self.mean_wind_mps {
            return Err(WindError::invalid(
                "peak_wind_mps",
                self.peak_wind_mps,
                format!("must be >= mean_wind_mps ({} m/s)", self.mean_wind_mps),
            ));
        }
        for (field, v) in [
            ("ramp_duration_s", self.ramp_duration_s),
            ("gust_time_scale_s", self.gust_time_scale_s),
            ("train_speed_mps", self.train_speed_mps),
        ] {
            if v <= 0.0 {
                return Err(WindError::invalid(field, v, "must be > 0"));
            }
        }
        if self.ramp_start_s < 0.0 {
            return Err(WindError::invalid(
                "ramp_start_s",
                self.ramp_start_s,
                "must be >= 0 s",
            ));
        }
        // A ramp still rising after the peak would break the falling flank.
        let ramp_end_s = self.ramp_start_s + self.ramp_duration_s;
        if self.peak_time_s < ramp_end_s {
            return Err(WindError::invalid(
                "peak_time_s",
                self.peak_time_s,
                format!("must be >= ramp_start_s + ramp_duration_s ({ramp_end_s} s)"),
            ));
        }
        if self.filter_length_m < 0.0 {
            return Err(WindError::invalid(
                "filter_length_m",
                self.filter_length_m,
                "must be >= 0 m (0: no filter)",
            ));
        }
        Ok(())
    }
}

/// A validated gust: wind speed against time, evaluated in closed form.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gust {
    p: GustParams,
}

impl Gust {
    /// Validates the parameters.
    pub fn new(params: GustParams) -> Result<Gust, WindError> {
        params.validate()?;
        Ok(Gust { p: params })
    }

    /// The parameters.
    pub fn params(&self) -> &GustParams {
        &self.p
    }

    /// Width of the moving-average window in time, filter length / speed (s).
    pub fn filter_window_s(&self) -> f64 {
        self.p.filter_length_m / self.p.train_speed_mps
    }

    /// Wind speed before the spatial filter (m/s).
    pub fn raw_wind_mps(&self, t_s: f64) -> f64 {
        let u = ((t_s - self.p.ramp_start_s) / self.p.ramp_duration_s).clamp(0.0, 1.0);
        let ramp = u * u * u * (10.0 + u * (6.0 * u - 15.0));
        let hat = (-(t_s - self.p.peak_time_s).abs() / self.p.gust_time_scale_s).exp();
        self.p.mean_wind_mps * ramp + self.amplitude_mps() * hat
    }

    /// Wind speed the car body sees (m/s): the raw wind averaged over
    /// [t - W/2, t + W/2], W = [`Gust::filter_window_s`], by the exact
    /// antiderivatives of the ramp and the hat (no quadrature error at the cusp).
    pub fn wind_mps(&self, t_s: f64) -> f64 {
        let h = 0.5 * self.filter_window_s();
        if h <= 0.0 {
            return self.raw_wind_mps(t_s);
        }
        let mean = (self.ramp_integral(t_s + h) - self.ramp_integral(t_s - h)) / (2.0 * h);
        let hat = (self.hat_integral(t_s + h) - self.hat_integral(t_s - h)) / (2.0 * h);
        self.p.mean_wind_mps * mean + self.amplitude_mps() * hat
    }

    /// Gust amplitude above the mean (m/s).
    pub fn amplitude_mps(&self) -> f64 {
        self.p.peak_wind_mps - self.p.mean_wind_mps
    }

    /// Integral of the unit ramp from -inf to t (s).
    fn ramp_integral(&self, t_s: f64) -> f64 {
        let d = self.p.ramp_duration_s;
        let u = (t_s - self.p.ramp_start_s) / d;
        if u <= 0.0 {
            0.0
        } else if u <= 1.0 {
            // Antiderivative of 10u^3 - 15u^4 + 6u^5.
            d * u * u * u * u * (2.5 + u * (u - 3.0))
        } else {
            d * 0.5 + (t_s - self.p.ramp_start_s - d)
        }
    }

    /// Integral of exp(-|t - t_peak| / T) from t_peak to t (s), odd about the peak.
    fn hat_integral(&self, t_s: f64) -> f64 {
        let tau = t_s - self.p.peak_time_s;
        let big_t = self.p.gust_time_scale_s;
        tau.signum() * big_t * -(-tau.abs() / big_t).exp_m1()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gust() -> Gust {
        Gust::new(GustParams::default()).unwrap()
    }

    #[test]
    fn raw_peak_is_the_peak_wind_at_the_peak_time() {
        let g = gust();
        assert_eq!(g.raw_wind_mps(10.0), 50.0);
        for i in 0..20_000 {
            let t = i as f64 * 1e-3;
            if (t - 10.0).abs() > 1e-6 {
                assert!(g.raw_wind_mps(t) < 50.0, "{t}");
            }
        }
        // Calm before the ramp; the mean wind once the gust has passed.
        assert!((g.raw_wind_mps(0.5) - 15.0 * (-9.5f64).exp()).abs() < 1e-12);
        assert!((g.raw_wind_mps(40.0) - 35.0).abs() < 1e-9);
    }

    /// Time where the rising flank crosses `level` (bisection on the raw wind).
    fn crossing(g: &Gust, level: f64) -> f64 {
        let (mut lo, mut hi) = (1.0, 10.0);
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if g.raw_wind_mps(mid) < level {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    }

    #[test]
    fn rise_time_10_to_90_percent_is_t_ln_9() {
        for scale in [0.5, 1.0, 2.0] {
            let g = Gust::new(GustParams {
                gust_time_scale_s: scale,
                ramp_start_s: 0.0,
                ramp_duration_s: 1.0,
                ..GustParams::default()
            })
            .unwrap();
            // 10 % and 90 % of the amplitude above the mean.
            let t10 = crossing(&g, 35.0 + 0.1 * 15.0);
            let t90 = crossing(&g, 35.0 + 0.9 * 15.0);
            let want = scale * 9f64.ln();
            assert!(
                (t90 - t10 - want).abs() < 1e-6 * want + 1e-9,
                "{scale}: {}",
                t90 - t10
            );
        }
    }

    #[test]
    fn both_flanks_are_monotonic_raw_and_filtered() {
        let g = gust();
        let mut prev = (g.raw_wind_mps(0.0), g.wind_mps(0.0));
        for i in 1..=30_000 {
            let t = i as f64 * 1e-3;
            let now = (g.raw_wind_mps(t), g.wind_mps(t));
            if t <= 10.0 {
                assert!(now.0 >= prev.0 && now.1 >= prev.1 - 1e-12, "rising at {t}");
            } else {
                assert!(now.0 <= prev.0 && now.1 <= prev.1 + 1e-12, "falling at {t}");
            }
            prev = now;
        }
    }

    #[test]
    fn filtered_wind_is_the_moving_average_of_the_raw_wind() {
        let g = gust();
        let w = g.filter_window_s();
        assert!((w - 25.0 / (350.0 / 3.6)).abs() < 1e-12);
        for t in [0.9, 1.0, 2.5, 5.0, 9.9, 10.0, 10.05, 13.0] {
            // Midpoint rule with many points, independent of the antiderivatives.
            let n = 20_000;
            let avg = (0..n)
                .map(|i| g.raw_wind_mps(t - w / 2.0 + w * (i as f64 + 0.5) / n as f64))
                .sum::<f64>()
                / n as f64;
            assert!(
                (g.wind_mps(t) - avg).abs() < 1e-6,
                "{t}: {} vs {avg}",
                g.wind_mps(t)
            );
        }
        // At the peak: mean + A (2T/W)(1 - exp(-W/(2T))), below the raw peak.
        let peak = 35.0 + 15.0 * (2.0 / w) * (1.0 - (-w / 2.0).exp());
        assert!((g.wind_mps(10.0) - peak).abs() < 1e-9);
        assert!(g.wind_mps(10.0) < 50.0);
        let off = Gust::new(GustParams {
            filter_length_m: 0.0,
            ..GustParams::default()
        })
        .unwrap();
        assert_eq!(off.wind_mps(10.0), 50.0);
    }

    #[test]
    fn bad_parameters_name_the_key() {
        let d = GustParams::default();
        for (p, key) in [
            (
                GustParams {
                    peak_wind_mps: 20.0,
                    ..d
                },
                "peak_wind_mps",
            ),
            (
                GustParams {
                    mean_wind_mps: -1.0,
                    ..d
                },
                "mean_wind_mps",
            ),
            (
                GustParams {
                    peak_time_s: 3.0,
                    ..d
                },
                "peak_time_s",
            ),
            (
                GustParams {
                    gust_time_scale_s: 0.0,
                    ..d
                },
                "gust_time_scale_s",
            ),
            (
                GustParams {
                    train_speed_mps: f64::NAN,
                    ..d
                },
                "train_speed_mps",
            ),
            (
                GustParams {
                    filter_length_m: -2.0,
                    ..d
                },
                "filter_length_m",
            ),
        ] {
            match Gust::new(p) {
                Err(WindError::Invalid { field, .. }) => assert_eq!(field, key),
                other => panic!("{key}: {other:?}"),
            }
        }
    }
}
