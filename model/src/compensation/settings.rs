//! The compensator's settings (the rig's `[hil.compensation]` table), their
//! defaults and their validation, with errors that name the key, its value and the
//! allowed range.

use serde::{Deserialize, Serialize};

/// Which compensator drives the actuator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CompensationKind {
    /// No compensation: the command is the desired displacement.
    None,
    /// Polynomial extrapolation of the desired displacement a fixed delay ahead.
    Poly,
    /// Adaptive time-series compensation (Chae et al. 2013): the delay and the
    /// amplitude error are estimated online.
    Ats,
}

/// Settings of one actuator's compensator. Missing keys take the defaults,
/// unknown keys are rejected.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CompensationSettings {
    /// Which compensator, default `ats`.
    pub kind: CompensationKind,
    /// Delay the `poly` compensator extrapolates over, and the `ats` compensator's
    /// estimate before its first update (s). Default 0.011: 5 ms of valve delay, a
    /// 40 Hz servo (about 5.6 ms) and the loop's cycle. Allowed [0, 0.05].
    pub delay_s: f64,
    /// Order of the `poly` extrapolation, 1 to 3, default 2.
    pub poly_order: u8,
    /// Length of the least-squares window of the `ats` compensator (s), default 1.
    /// Allowed [0.1, 10]; rounded to a whole number of update intervals.
    pub ats_window_s: f64,
    /// How often the `ats` coefficients are re-estimated (s), default 0.05.
    /// Allowed [ats_window_s / 1000, ats_window_s], and at least one cycle.
    pub ats_update_interval_s: f64,
    /// No `ats` update while the RMS of the window's measured displacement about its
    /// mean is below this (m): at rest the fit only sees noise. Default 2e-4,
    /// allowed [0, 0.1].
    pub ats_min_rms_m: f64,
    /// Upper bound on the `ats` delay estimate (s), default 0.05, allowed
    /// [0.001, 0.1]. The second-order coefficient is bounded by its square (s^2).
    pub ats_max_delay_s: f64,
    /// Bounds on the `ats` amplitude factor, default [0.5, 2]; must hold 1 (the
    /// start) within [0.1, 10].
    pub ats_amplitude_range: [f64; 2],
}

impl Default for CompensationSettings {
    fn default() -> Self {
        CompensationSettings {
            kind: CompensationKind::Ats,
            delay_s: 0.011,
            poly_order: 2,
            ats_window_s: 1.0,
            ats_update_interval_s: 0.05,
            ats_min_rms_m: 2e-4,
            ats_max_delay_s: 0.05,
            ats_amplitude_range: [0.5, 2.0],
        }
    }
}

/// Why a compensator cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CompensationError {
    /// A setting (or the loop step) is out of range.
    #[error("{key} = {value}: {allowed}")]
    Invalid {
        /// The key, with its table (`compensation.delay_s`).
        key: &'static str,
        /// Its value as given.
        value: String,
        /// What is allowed.
        allowed: String,
    },
}

fn invalid(
    key: &'static str,
    value: impl std::fmt::Display,
    allowed: impl Into<String>,
) -> CompensationError {
    CompensationError::Invalid {
        key,
        value: value.to_string(),
        allowed: allowed.into(),
    }
}

/// `Ok` if `v` is finite and within `[lo, hi]`, else the error naming `key`.
fn check_range(
    key: &'static str,
    v: f64,
    lo: f64,
    hi: f64,
    unit: &str,
) -> Result<(), CompensationError> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(invalid(key, v, format!("must be in [{lo}, {hi}]{unit}")))
    }
}

/// Range of the loop step a compensator accepts (s): 200 Hz to 10 kHz.
pub const DT_RANGE_S: [f64; 2] = [1e-4, 5e-3];

impl CompensationSettings {
    /// Checks every key, including the `ats` ones when another kind is chosen (a
    /// file that switches kinds should not hide a bad value until then), except
    /// that `delay_s` must not exceed `ats_max_delay_s` only for `ats`.
    pub fn validate(&self) -> Result<(), CompensationError> {
        check_range("compensation.delay_s", self.delay_s, 0.0, 0.05, " s")?;
        if !(1..=3).contains(&self.poly_order) {
            return Err(invalid(
                "compensation.poly_order",
                self.poly_order,
                "must be 1, 2 or 3",
            ));
        }
        check_range(
            "compensation.ats_window_s",
            self.ats_window_s,
            0.1,
            10.0,
            " s",
        )?;
        // At most 1000 blocks per window keeps one update's cost bounded.
        check_range(
            "compensation.ats_update_interval_s",
            self.ats_update_interval_s,
            self.ats_window_s / 1000.0,
            self.ats_window_s,
            " s (ats_window_s / 1000 to ats_window_s)",
        )?;
        check_range(
            "compensation.ats_min_rms_m",
            self.ats_min_rms_m,
            0.0,
            0.1,
            " m",
        )?;
        check_range(
            "compensation.ats_max_delay_s",
            self.ats_max_delay_s,
            0.001,
            0.1,
            " s",
        )?;
        let [lo, hi] = self.ats_amplitude_range;
        if !((0.1..=1.0).contains(&lo) && (1.0..=10.0).contains(&hi)) {
            return Err(invalid(
                "compensation.ats_amplitude_range",
                format!("[{lo}, {hi}]"),
                "must be [lo, hi] with 0.1 <= lo <= 1 <= hi <= 10",
            ));
        }
        if self.kind == CompensationKind::Ats && self.delay_s > self.ats_max_delay_s {
            return Err(invalid(
                "compensation.delay_s",
                self.delay_s,
                format!(
                    "must be in [0, ats_max_delay_s = {}] s for kind = \"ats\" (the initial estimate)",
                    self.ats_max_delay_s
                ),
            ));
        }
        Ok(())
    }

    /// [`validate`](Self::validate), and the loop step `dt_s`: within
    /// [`DT_RANGE_S`] and no longer than the update interval.
    pub(crate) fn validate_with_step(&self, dt_s: f64) -> Result<(), CompensationError> {
        self.validate()?;
        check_range(
            "compensation dt_s (loop step)",
            dt_s,
            DT_RANGE_S[0],
            DT_RANGE_S[1],
            " s",
        )?;
        if self.ats_update_interval_s < dt_s {
            return Err(invalid(
                "compensation.ats_update_interval_s",
                self.ats_update_interval_s,
                format!("must be >= the loop step ({dt_s} s)"),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_parse_from_an_empty_table() {
        CompensationSettings::default().validate().unwrap();
        let s: CompensationSettings = toml::from_str("").unwrap();
        assert_eq!(s, CompensationSettings::default());
        let s: CompensationSettings =
            toml::from_str("kind = \"poly\"\npoly_order = 3\nats_amplitude_range = [0.8, 1.25]")
                .unwrap();
        assert_eq!(s.kind, CompensationKind::Poly);
        assert_eq!(s.poly_order, 3);
        assert_eq!(s.ats_amplitude_range, [0.8, 1.25]);
    }

    #[test]
    fn unknown_keys_and_kinds_are_rejected() {
        assert!(toml::from_str::<CompensationSettings>("delay_ms = 5").is_err());
        assert!(toml::from_str::<CompensationSettings>("kind = \"smith\"").is_err());
    }

    #[test]
    fn errors_name_the_key_the_value_and_the_range() {
        let s = CompensationSettings {
            delay_s: 0.2,
            ..Default::default()
        };
        assert_eq!(
            s.validate().unwrap_err().to_string(),
            "compensation.delay_s = 0.2: must be in [0, 0.05] s"
        );
        let s = CompensationSettings {
            poly_order: 4,
            ..Default::default()
        };
        assert_eq!(
            s.validate().unwrap_err().to_string(),
            "compensation.poly_order = 4: must be 1, 2 or 3"
        );
        let s = CompensationSettings {
            ats_amplitude_range: [1.1, 2.0],
            ..Default::default()
        };
        assert!(s
            .validate()
            .unwrap_err()
            .to_string()
            .starts_with("compensation.ats_amplitude_range = [1.1, 2]: "));
        let s = CompensationSettings {
            ats_window_s: f64::NAN,
            ..Default::default()
        };
        assert!(s
            .validate()
            .unwrap_err()
            .to_string()
            .starts_with("compensation.ats_window_s = NaN"));
        let s = CompensationSettings {
            delay_s: 0.03,
            ats_max_delay_s: 0.02,
            ..Default::default()
        };
        assert!(s.validate().is_err());
        let poly = CompensationSettings {
            kind: CompensationKind::Poly,
            ..s
        };
        poly.validate().unwrap();
        let e = CompensationSettings::default()
            .validate_with_step(0.1)
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "compensation dt_s (loop step) = 0.1: must be in [0.0001, 0.005] s"
        );
        let s = CompensationSettings {
            ats_update_interval_s: 0.001,
            ..Default::default()
        };
        assert!(s.validate_with_step(0.002).is_err());
        s.validate_with_step(0.001).unwrap();
    }
}
