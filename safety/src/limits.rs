//! The safety limits: the `[safety]` table of the rig config, its defaults for the
//! HIS rig, and validation whose errors name the key, the value and the allowed
//! range.

use serde::{Deserialize, Serialize};

use crate::observation::Side;

/// Why a set of limits (or the cycle period) was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LimitsError {
    /// A `[safety]` key has a value outside its allowed range.
    #[error("safety.{key} = {value}: {reason}")]
    Invalid {
        /// The key at fault, e.g. `left.stroke_m`.
        key: &'static str,
        /// Its value.
        value: f64,
        /// Why it is refused, with the allowed range.
        reason: String,
    },
    /// An `[hpu]` key has a value outside its allowed range.
    #[error("hpu.{key} = {value}: {reason}")]
    Hpu {
        /// The key at fault, e.g. `link_timeout_s`.
        key: &'static str,
        /// Its value.
        value: f64,
        /// Why it is refused, with the allowed range.
        reason: String,
    },
    /// The loop's cycle period cannot work with these limits.
    #[error("cycle period dt_s = {dt_s}: {reason}")]
    Period {
        /// The period given (s).
        dt_s: f64,
        /// Why it is refused.
        reason: String,
    },
}

/// Limits of one actuator. Setpoints never leave stroke, velocity and
/// acceleration; measurements beyond stroke (plus margin) or force are faults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActuatorLimits {
    /// Symmetric stroke limit |z| of setpoints (m, each way from centre), default
    /// 0.015, allowed (0, 0.065] (the device's own travel limit is larger).
    pub stroke_m: f64,
    /// How far a *measured* position may exceed `stroke_m` before it is a fault (m),
    /// default 0.002, allowed [0, 0.02]: the servo overshoots its setpoint a little.
    pub stroke_margin_m: f64,
    /// Setpoint velocity limit |dz/dt| (m/s), default 0.5, allowed (0, 2].
    pub velocity_m_s: f64,
    /// Setpoint acceleration limit |d2z/dt2| (m/s^2), default 30, allowed [0.1, 500].
    pub acceleration_m_s2: f64,
    /// Measured load-cell force limit |F| (N), default 40000, allowed (0, 65535]
    /// (the feedback signal's range).
    pub force_n: f64,
}

impl Default for ActuatorLimits {
    fn default() -> Self {
        ActuatorLimits {
            stroke_m: 0.015,
            stroke_margin_m: 0.002,
            velocity_m_s: 0.5,
            acceleration_m_s2: 30.0,
            force_n: 40_000.0,
        }
    }
}

/// Every limit of the safety layer (`[safety]` table; `[safety.left]` and
/// `[safety.right]` for the actuators). SI units, as the names say; missing keys
/// take the defaults, unknown keys are refused.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Limits {
    /// Left actuator.
    pub left: ActuatorLimits,
    /// Right actuator.
    pub right: ActuatorLimits,
    /// Lowest allowed measured pressure, any channel (Pa), default 0.1e6, allowed
    /// [0, 40e6] and below `pressure_max_pa`. Lower means cavitation or a leak.
    pub pressure_min_pa: f64,
    /// Highest allowed measured pressure, any channel (Pa), default 20e6, allowed
    /// (0, 40e6].
    pub pressure_max_pa: f64,
    /// Oldest acceptable actuator feedback while the device is in use (s), default
    /// 0.005, allowed [0.001, 0.1] and not below the cycle period.
    pub feedback_timeout_s: f64,
    /// Oldest acceptable device status and pressures (s), default 0.1, allowed
    /// [0.02, 2] (the device sends them every 20 ms).
    pub status_timeout_s: f64,
    /// Receive errors per second tolerated indefinitely, per kind (CRC; alive
    /// counter), default 20, allowed [0, 1000].
    pub errors_per_s: f64,
    /// Errors beyond that rate tolerated before a fault (leaky bucket depth),
    /// default 10, allowed [1, 10000].
    pub error_burst: f64,
    /// Largest measured force counted as "no load" before arming (N), default 500,
    /// allowed (0, 10000] and below each actuator's `force_n`.
    pub zero_load_tolerance_n: f64,
    /// Band an actuator's measured position must stay within to count as at rest
    /// (m, peak to anchor), default 0.0005, allowed (0, 0.005].
    pub rest_band_m: f64,
    /// How long it must stay within that band (s), default 0.2, allowed [0.01, 5].
    pub rest_time_s: f64,
    /// Time the device has to report Enabled after arming (s), default 0.2,
    /// allowed [0.02, 5].
    pub enable_timeout_s: f64,
    /// Time the device has to confirm a reset (report Disabled without faults) (s),
    /// default 0.5, allowed [0.05, 10].
    pub reset_timeout_s: f64,
    /// Device fault bits that are faults, default 0xFF7F: every bit but bit 7
    /// (HYDRAULIC_LIMIT, the specimen reaching its own limit: reported, not a rig
    /// failure).
    pub device_fault_mask: u16,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            left: ActuatorLimits::default(),
            right: ActuatorLimits::default(),
            pressure_min_pa: 0.1e6,
            pressure_max_pa: 20e6,
            feedback_timeout_s: 0.005,
            status_timeout_s: 0.1,
            errors_per_s: 20.0,
            error_burst: 10.0,
            zero_load_tolerance_n: 500.0,
            rest_band_m: 0.0005,
            rest_time_s: 0.2,
            enable_timeout_s: 0.2,
            reset_timeout_s: 0.5,
            device_fault_mask: 0xFF7F,
        }
    }
}

/// The per-actuator keys, in the order `validate` checks them.
const LEFT_KEYS: [&str; 5] = [
    "left.stroke_m",
    "left.stroke_margin_m",
    "left.velocity_m_s",
    "left.acceleration_m_s2",
    "left.force_n",
];
const RIGHT_KEYS: [&str; 5] = [
    "right.stroke_m",
    "right.stroke_margin_m",
    "right.velocity_m_s",
    "right.acceleration_m_s2",
    "right.force_n",
];

/// `[lo, hi]` or `(lo, hi]` with the unit, for checking and for the message.
struct Range {
    key: &'static str,
    lo: f64,
    lo_open: bool,
    hi: f64,
    unit: &'static str,
}

const fn closed(key: &'static str, lo: f64, hi: f64, unit: &'static str) -> Range {
    Range {
        key,
        lo,
        lo_open: false,
        hi,
        unit,
    }
}

const fn open(key: &'static str, lo: f64, hi: f64, unit: &'static str) -> Range {
    Range {
        key,
        lo,
        lo_open: true,
        hi,
        unit,
    }
}

impl Range {
    fn check(&self, value: f64) -> Result<(), LimitsError> {
        // Written so that NaN fails (TOML can spell nan and inf).
        let lo_ok = if self.lo_open {
            value > self.lo
        } else {
            value >= self.lo
        };
        if lo_ok && value <= self.hi {
            return Ok(());
        }
        let bracket = if self.lo_open { '(' } else { '[' };
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        Err(LimitsError::Invalid {
            key: self.key,
            value,
            reason: format!("must be in {bracket}{}, {}]{unit}", self.lo, self.hi),
        })
    }
}

impl Limits {
    /// The limits of `side`.
    pub fn actuator(&self, side: Side) -> &ActuatorLimits {
        match side {
            Side::Left => &self.left,
            Side::Right => &self.right,
        }
    }

    /// Both actuators' limits, left first.
    pub fn actuators(&self) -> [ActuatorLimits; 2] {
        [self.left, self.right]
    }

    /// Checks every key against its range and the combinations that cannot work.
    /// The error names the key, its value and the allowed range, e.g.
    /// `safety.left.stroke_m = 0.1: must be in (0, 0.065] m`.
    pub fn validate(&self) -> Result<(), LimitsError> {
        for (keys, a) in [(LEFT_KEYS, &self.left), (RIGHT_KEYS, &self.right)] {
            let checks = [
                (open(keys[0], 0.0, 0.065, "m"), a.stroke_m),
                (closed(keys[1], 0.0, 0.02, "m"), a.stroke_margin_m),
                (open(keys[2], 0.0, 2.0, "m/s"), a.velocity_m_s),
                (closed(keys[3], 0.1, 500.0, "m/s^2"), a.acceleration_m_s2),
                (open(keys[4], 0.0, 65_535.0, "N"), a.force_n),
            ];
            for (range, value) in checks {
                range.check(value)?;
            }
        }
        let checks = [
            (
                closed("pressure_min_pa", 0.0, 40e6, "Pa"),
                self.pressure_min_pa,
            ),
            (
                open("pressure_max_pa", 0.0, 40e6, "Pa"),
                self.pressure_max_pa,
            ),
            (
                closed("feedback_timeout_s", 0.001, 0.1, "s"),
                self.feedback_timeout_s,
            ),
            (
                closed("status_timeout_s", 0.02, 2.0, "s"),
                self.status_timeout_s,
            ),
            (
                closed("errors_per_s", 0.0, 1000.0, "1/s"),
                self.errors_per_s,
            ),
            (closed("error_burst", 1.0, 10_000.0, ""), self.error_burst),
            (
                open("zero_load_tolerance_n", 0.0, 10_000.0, "N"),
                self.zero_load_tolerance_n,
            ),
            (open("rest_band_m", 0.0, 0.005, "m"), self.rest_band_m),
            (closed("rest_time_s", 0.01, 5.0, "s"), self.rest_time_s),
            (
                closed("enable_timeout_s", 0.02, 5.0, "s"),
                self.enable_timeout_s,
            ),
            (
                closed("reset_timeout_s", 0.05, 10.0, "s"),
                self.reset_timeout_s,
            ),
        ];
        for (range, value) in checks {
            range.check(value)?;
        }
        if self.pressure_min_pa >= self.pressure_max_pa {
            return Err(LimitsError::Invalid {
                key: "pressure_min_pa",
                value: self.pressure_min_pa,
                reason: format!(
                    "must be below pressure_max_pa = {} Pa",
                    self.pressure_max_pa
                ),
            });
        }
        for (key, a) in [("left.force_n", &self.left), ("right.force_n", &self.right)] {
            // Otherwise a load that passes the zero check could already be a fault.
            if a.force_n <= self.zero_load_tolerance_n {
                return Err(LimitsError::Invalid {
                    key,
                    value: a.force_n,
                    reason: format!(
                        "must exceed zero_load_tolerance_n = {} N",
                        self.zero_load_tolerance_n
                    ),
                });
            }
        }
        Ok(())
    }

    /// Checks the loop's cycle period `dt_s` against these limits: in [1e-5, 0.1] s
    /// and not above `feedback_timeout_s` (feedback arrives once a cycle; a longer
    /// period would make every feedback look stale).
    pub fn validate_period(&self, dt_s: f64) -> Result<(), LimitsError> {
        // Written so that NaN fails.
        if !(1e-5..=0.1).contains(&dt_s) {
            return Err(LimitsError::Period {
                dt_s,
                reason: "must be in [1e-5, 0.1] s".to_string(),
            });
        }
        if dt_s > self.feedback_timeout_s {
            return Err(LimitsError::Period {
                dt_s,
                reason: format!(
                    "must not exceed safety.feedback_timeout_s = {} s",
                    self.feedback_timeout_s
                ),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_his_rig_values_and_valid() {
        let l = Limits::default();
        l.validate().unwrap();
        l.validate_period(0.001).unwrap();
        assert_eq!(l.left, l.right);
        assert_eq!(l.left.stroke_m, 0.015);
        assert_eq!(l.left.velocity_m_s, 0.5);
        assert_eq!(l.left.acceleration_m_s2, 30.0);
        assert_eq!(l.left.force_n, 40_000.0);
        assert_eq!((l.pressure_min_pa, l.pressure_max_pa), (0.1e6, 20e6));
        assert_eq!(l.feedback_timeout_s, 0.005);
        assert_eq!(l.zero_load_tolerance_n, 500.0);
        assert_eq!(*l.actuator(Side::Right), l.right);
        assert_eq!(l.actuators(), [l.left, l.right]);
    }

    #[test]
    fn errors_name_the_key_the_value_and_the_range() {
        let mut l = Limits::default();
        l.left.stroke_m = 0.1;
        assert_eq!(
            l.validate().unwrap_err().to_string(),
            "safety.left.stroke_m = 0.1: must be in (0, 0.065] m"
        );
        let mut l = Limits::default();
        l.right.acceleration_m_s2 = 0.0;
        assert_eq!(
            l.validate().unwrap_err().to_string(),
            "safety.right.acceleration_m_s2 = 0: must be in [0.1, 500] m/s^2"
        );
        let l = Limits {
            feedback_timeout_s: f64::NAN,
            ..Limits::default()
        };
        assert_eq!(
            l.validate().unwrap_err().to_string(),
            "safety.feedback_timeout_s = NaN: must be in [0.001, 0.1] s"
        );
        let l = Limits {
            error_burst: 0.5,
            ..Limits::default()
        };
        assert_eq!(
            l.validate().unwrap_err().to_string(),
            "safety.error_burst = 0.5: must be in [1, 10000]"
        );
    }

    #[test]
    fn every_key_is_range_checked() {
        // One out-of-range value per key: each must be caught, under its own name.
        type Setter = fn(&mut Limits);
        let cases: [(&str, Setter); 26] = [
            ("left.stroke_m", |l| l.left.stroke_m = -1.0),
            ("left.stroke_margin_m", |l| l.left.stroke_margin_m = 0.5),
            ("left.velocity_m_s", |l| l.left.velocity_m_s = f64::INFINITY),
            ("left.acceleration_m_s2", |l| l.left.acceleration_m_s2 = 1e9),
            ("left.force_n", |l| l.left.force_n = 1e6),
            ("right.stroke_m", |l| l.right.stroke_m = 0.0),
            ("right.stroke_margin_m", |l| l.right.stroke_margin_m = -0.1),
            ("right.velocity_m_s", |l| l.right.velocity_m_s = 0.0),
            ("right.acceleration_m_s2", |l| {
                l.right.acceleration_m_s2 = f64::NAN
            }),
            ("right.force_n", |l| l.right.force_n = 0.0),
            ("pressure_min_pa", |l| l.pressure_min_pa = -1.0),
            ("pressure_max_pa", |l| l.pressure_max_pa = 1e9),
            ("feedback_timeout_s", |l| l.feedback_timeout_s = 1.0),
            ("status_timeout_s", |l| l.status_timeout_s = 0.001),
            ("errors_per_s", |l| l.errors_per_s = -1.0),
            ("error_burst", |l| l.error_burst = 1e6),
            ("zero_load_tolerance_n", |l| l.zero_load_tolerance_n = 0.0),
            ("rest_band_m", |l| l.rest_band_m = 0.1),
            ("rest_time_s", |l| l.rest_time_s = 0.0),
            ("enable_timeout_s", |l| l.enable_timeout_s = 100.0),
            ("reset_timeout_s", |l| l.reset_timeout_s = 0.0),
            // Combinations.
            ("pressure_min_pa", |l| l.pressure_min_pa = l.pressure_max_pa),
            ("left.force_n", |l| l.left.force_n = 400.0),
            ("right.force_n", |l| l.right.force_n = 500.0),
            ("pressure_min_pa", |l| {
                l.pressure_min_pa = 30e6;
                l.pressure_max_pa = 25e6;
            }),
            ("zero_load_tolerance_n", |l| {
                l.zero_load_tolerance_n = f64::NAN
            }),
        ];
        for (key, set) in cases {
            let mut l = Limits::default();
            set(&mut l);
            match l.validate() {
                Err(LimitsError::Invalid { key: k, .. }) => assert_eq!(k, key),
                other => panic!("{key}: {other:?}"),
            }
        }
    }

    /// The rig config's shape: a `[safety]` table among others.
    #[derive(Debug, Deserialize)]
    struct RigConfig {
        #[serde(default)]
        safety: Limits,
    }

    #[test]
    fn loads_from_the_safety_table_with_defaults_for_missing_keys() {
        let cfg: RigConfig = toml::from_str(
            "[safety]\nfeedback_timeout_s = 0.004\ndevice_fault_mask = 0xFFFF\n\
             [safety.left]\nstroke_m = 0.012\n",
        )
        .unwrap();
        let l = cfg.safety;
        assert_eq!(l.feedback_timeout_s, 0.004);
        assert_eq!(l.device_fault_mask, 0xFFFF);
        assert_eq!(l.left.stroke_m, 0.012);
        assert_eq!(l.left.velocity_m_s, 0.5, "missing keys take the default");
        assert_eq!(l.right, ActuatorLimits::default());
        l.validate().unwrap();
        let cfg: RigConfig = toml::from_str("").unwrap();
        assert_eq!(cfg.safety, Limits::default());
        // What is written reads back the same.
        let text = toml::to_string(&Limits::default()).unwrap();
        assert_eq!(toml::from_str::<Limits>(&text).unwrap(), Limits::default());
    }

    #[test]
    fn unknown_keys_and_wrong_types_are_refused() {
        let e = toml::from_str::<RigConfig>("[safety]\nstroke_m = 0.01\n").unwrap_err();
        assert!(e.to_string().contains("unknown field `stroke_m`"), "{e}");
        let e = toml::from_str::<RigConfig>("[safety.right]\nforce = 1.0\n").unwrap_err();
        assert!(e.to_string().contains("unknown field `force`"), "{e}");
        let e = toml::from_str::<RigConfig>("[safety]\nrest_time_s = \"long\"\n").unwrap_err();
        assert!(
            e.to_string().contains("rest_time_s") || e.to_string().contains("invalid type"),
            "{e}"
        );
        // TOML can spell nan and inf; validation refuses them.
        let cfg: RigConfig = toml::from_str("[safety.left]\nvelocity_m_s = nan\n").unwrap();
        assert!(cfg.safety.validate().is_err());
    }

    #[test]
    fn the_period_must_fit_the_feedback_timeout() {
        let l = Limits::default();
        for bad in [0.0, -0.001, 1e-6, f64::NAN, 0.2, 0.006] {
            assert!(l.validate_period(bad).is_err(), "{bad}");
        }
        assert_eq!(
            l.validate_period(0.006).unwrap_err().to_string(),
            "cycle period dt_s = 0.006: must not exceed safety.feedback_timeout_s = 0.005 s"
        );
        l.validate_period(0.005).unwrap();
    }
}
