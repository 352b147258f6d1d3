//! The simulated device's configuration: the `[simdev]` TOML table, its defaults,
//! ranges and validation, and loading it together with the `[his]` table.

use hisrig_model::his::{HisParams, ParamsError};
use serde::{Deserialize, Serialize};

/// Why a simulated-device configuration was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// A `[simdev]` key has a value outside its allowed range.
    #[error("simdev.{key} = {value}: {reason}")]
    Invalid {
        /// The `[simdev]` key at fault.
        key: &'static str,
        /// Its value.
        value: f64,
        /// Why it is refused, with the allowed range.
        reason: String,
    },
    /// The text is not TOML, or `[simdev]` has an unknown key or a wrong type.
    #[error("{0}")]
    Toml(String),
    /// The `[his]` parameters were refused.
    #[error(transparent)]
    His(#[from] ParamsError),
}

/// Configuration of the simulated HIS device (`[simdev]` table). SI units, as the
/// names say; missing keys take the defaults, unknown keys are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimDeviceConfig {
    /// Servo-actuator natural frequency f_n (Hz), default 40, allowed [30, 60].
    pub natural_freq_hz: f64,
    /// Servo-actuator damping ratio zeta, default 0.7, allowed [0.3, 1.5].
    pub damping_ratio: f64,
    /// Servo-actuator pure transport delay tau (s), default 0.005, allowed [0.003, 0.010].
    pub delay_s: f64,
    /// Rate of the internal physics steps (Hz), default 2000, allowed [2000, 20000].
    pub internal_rate_hz: f64,
    /// FEEDBACK_L/R cadence (Hz), default 1000, allowed [100, 5000] and not above
    /// `internal_rate_hz`.
    pub feedback_rate_hz: f64,
    /// Symmetric actuator travel limit (m, each way from centre), default 0.05,
    /// allowed (0, 0.065].
    pub travel_limit_m: f64,
    /// Load-cell (first-order low-pass) bandwidth (Hz), default 100, allowed [10, 1000].
    pub load_cell_bandwidth_hz: f64,
    /// Pure delay from the actuator position to its sensed reading (s), default 0,
    /// allowed [0, 0.05]: with `force_delay_s`, a skew between the channels.
    pub position_delay_s: f64,
    /// Pure delay from the load cell's filtered force to its reading (s), default 0,
    /// allowed [0, 0.05].
    pub force_delay_s: f64,
    /// Load-cell Gaussian noise (N RMS), default 5, allowed [0, 1000].
    pub load_cell_noise_n: f64,
    /// Load-cell range (N, each way), default 60000, allowed (0, 65535] (the
    /// FEEDBACK force signal's range). Beyond it: FORCE_OVERLOAD fault.
    pub load_cell_range_n: f64,
    /// Setpoint watchdog (s) while enabled, default 0.020, allowed [0.002, 1.0].
    pub watchdog_s: f64,
    /// Time the actuators hold position after a watchdog or heartbeat trip before
    /// ramping to zero (s), default 0.05, allowed [0, 1.0].
    pub watchdog_hold_s: f64,
    /// Speed of the ramp to zero on disable, after a watchdog trip or a fault
    /// (m/s), default 0.01, allowed (0, 0.1].
    pub ramp_velocity_m_s: f64,
    /// Controller heartbeat timeout while enabled (s), default 0.2, allowed
    /// [0.05, 5.0] (the heartbeat period is 20 ms).
    pub heartbeat_timeout_s: f64,
    /// Seed of every random stream (load-cell noise, frame drops, CRC corruption),
    /// default 1. The same seed and inputs give the same frames.
    pub seed: u64,
    /// Start-up fault injection: probability of dropping each received and each
    /// sent frame, default 0, allowed [0, 1].
    pub drop_probability: f64,
    /// Start-up fault injection: latency added to every sent frame (s), default 0,
    /// allowed [0, 0.1].
    pub added_latency_s: f64,
    /// Start-up fault injection: the left sensors (position and force) are frozen
    /// at their initial readings, default false.
    pub frozen_sensor_left: bool,
    /// Start-up fault injection: the right sensors are frozen, default false.
    pub frozen_sensor_right: bool,
    /// Start-up fault injection: bias added to both measured forces (N), default 0,
    /// allowed [-1e6, 1e6].
    pub force_bias_n: f64,
    /// Start-up fault injection: the device sends nothing at all, default false.
    pub silence: bool,
    /// Start-up fault injection: probability that a sent frame has a bit of its
    /// CRC byte flipped, default 0, allowed [0, 1].
    pub corrupt_crc_probability: f64,
}

impl Default for SimDeviceConfig {
    fn default() -> Self {
        SimDeviceConfig {
            natural_freq_hz: 40.0,
            damping_ratio: 0.7,
            delay_s: 0.005,
            internal_rate_hz: 2000.0,
            feedback_rate_hz: 1000.0,
            travel_limit_m: 0.05,
            load_cell_bandwidth_hz: 100.0,
            position_delay_s: 0.0,
            force_delay_s: 0.0,
            load_cell_noise_n: 5.0,
            load_cell_range_n: 60_000.0,
            watchdog_s: 0.020,
            watchdog_hold_s: 0.05,
            ramp_velocity_m_s: 0.01,
            heartbeat_timeout_s: 0.2,
            seed: 1,
            drop_probability: 0.0,
            added_latency_s: 0.0,
            frozen_sensor_left: false,
            frozen_sensor_right: false,
            force_bias_n: 0.0,
            silence: false,
            corrupt_crc_probability: 0.0,
        }
    }
}

/// Whether the ends of a range are included.
#[derive(Clone, Copy)]
enum Lo {
    Closed(f64),
    Open(f64),
}

/// `[lo, hi]` or `(lo, hi]`, with the unit for the message.
struct Range {
    key: &'static str,
    lo: Lo,
    hi: f64,
    unit: &'static str,
}

impl Range {
    fn check(&self, value: f64) -> Result<(), ConfigError> {
        // NaN fails every comparison, so it is refused here too (TOML has nan/inf).
        let lo_ok = match self.lo {
            Lo::Closed(lo) => value >= lo,
            Lo::Open(lo) => value > lo,
        };
        if lo_ok && value <= self.hi {
            return Ok(());
        }
        let (open, lo) = match self.lo {
            Lo::Closed(lo) => ('[', lo),
            Lo::Open(lo) => ('(', lo),
        };
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        Err(ConfigError::Invalid {
            key: self.key,
            value,
            reason: format!("must be in {open}{lo}, {}]{unit}", self.hi),
        })
    }
}

const fn closed(key: &'static str, lo: f64, hi: f64, unit: &'static str) -> Range {
    Range {
        key,
        lo: Lo::Closed(lo),
        hi,
        unit,
    }
}

const fn open(key: &'static str, lo: f64, hi: f64, unit: &'static str) -> Range {
    Range {
        key,
        lo: Lo::Open(lo),
        hi,
        unit,
    }
}

impl SimDeviceConfig {
    /// Checks every key against its range and the combinations that cannot work.
    /// The error names the key, its value and the allowed range, e.g.
    /// `simdev.natural_freq_hz = 80: must be in [30, 60] Hz`.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let checks = [
            (
                closed("natural_freq_hz", 30.0, 60.0, "Hz"),
                self.natural_freq_hz,
            ),
            (closed("damping_ratio", 0.3, 1.5, ""), self.damping_ratio),
            (closed("delay_s", 0.003, 0.010, "s"), self.delay_s),
            (
                closed("internal_rate_hz", 2000.0, 20_000.0, "Hz"),
                self.internal_rate_hz,
            ),
            (
                closed("feedback_rate_hz", 100.0, 5000.0, "Hz"),
                self.feedback_rate_hz,
            ),
            (open("travel_limit_m", 0.0, 0.065, "m"), self.travel_limit_m),
            (
                closed("load_cell_bandwidth_hz", 10.0, 1000.0, "Hz"),
                self.load_cell_bandwidth_hz,
            ),
            (
                closed("position_delay_s", 0.0, 0.05, "s"),
                self.position_delay_s,
            ),
            (closed("force_delay_s", 0.0, 0.05, "s"), self.force_delay_s),
            (
                closed("load_cell_noise_n", 0.0, 1000.0, "N"),
                self.load_cell_noise_n,
            ),
            (
                open("load_cell_range_n", 0.0, 65_535.0, "N"),
                self.load_cell_range_n,
            ),
            (closed("watchdog_s", 0.002, 1.0, "s"), self.watchdog_s),
            (
                closed("watchdog_hold_s", 0.0, 1.0, "s"),
                self.watchdog_hold_s,
            ),
            (
                open("ramp_velocity_m_s", 0.0, 0.1, "m/s"),
                self.ramp_velocity_m_s,
            ),
            (
                closed("heartbeat_timeout_s", 0.05, 5.0, "s"),
                self.heartbeat_timeout_s,
            ),
            (
                closed("drop_probability", 0.0, 1.0, ""),
                self.drop_probability,
            ),
            (
                closed("added_latency_s", 0.0, 0.1, "s"),
                self.added_latency_s,
            ),
            (closed("force_bias_n", -1e6, 1e6, "N"), self.force_bias_n),
            (
                closed("corrupt_crc_probability", 0.0, 1.0, ""),
                self.corrupt_crc_probability,
            ),
        ];
        for (range, value) in checks {
            range.check(value)?;
        }
        // Feedback is sampled at internal steps: a faster cadence would repeat samples.
        if self.feedback_rate_hz > self.internal_rate_hz {
            return Err(ConfigError::Invalid {
                key: "feedback_rate_hz",
                value: self.feedback_rate_hz,
                reason: format!(
                    "must not exceed internal_rate_hz = {} Hz",
                    self.internal_rate_hz
                ),
            });
        }
        Ok(())
    }

    /// Parses a TOML document: the `[simdev]` table (defaults if absent) and the
    /// `[his]` table (with `HisParams::from_toml_str` semantics; defaults if
    /// absent). Other tables are ignored, so a whole rig config can be passed. Both
    /// are validated.
    pub fn from_toml_str(text: &str) -> Result<(SimDeviceConfig, HisParams), ConfigError> {
        let doc: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| ConfigError::Toml(e.to_string()))?;
        let cfg = match doc.get("simdev") {
            Some(table) => table
                .clone()
                .try_into()
                .map_err(|e: toml::de::Error| ConfigError::Toml(format!("in [simdev]: {e}")))?,
            None => SimDeviceConfig::default(),
        };
        cfg.validate()?;
        let his = if doc.contains_key("his") {
            HisParams::from_toml_str(text)?
        } else {
            HisParams::default()
        };
        Ok((cfg, his))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_an_empty_document_gives_them() {
        SimDeviceConfig::default().validate().unwrap();
        let (cfg, his) = SimDeviceConfig::from_toml_str("").unwrap();
        assert_eq!(cfg, SimDeviceConfig::default());
        assert_eq!(his, HisParams::default());
    }

    #[test]
    fn errors_name_the_key_the_value_and_the_range() {
        let cfg = SimDeviceConfig {
            natural_freq_hz: 80.0,
            ..Default::default()
        };
        assert_eq!(
            cfg.validate().unwrap_err().to_string(),
            "simdev.natural_freq_hz = 80: must be in [30, 60] Hz"
        );
        let cfg = SimDeviceConfig {
            travel_limit_m: 0.0,
            ..Default::default()
        };
        assert_eq!(
            cfg.validate().unwrap_err().to_string(),
            "simdev.travel_limit_m = 0: must be in (0, 0.065] m"
        );
        let cfg = SimDeviceConfig {
            delay_s: f64::NAN,
            ..Default::default()
        };
        assert!(cfg.validate().unwrap_err().to_string().contains("delay_s"));
        let cfg = SimDeviceConfig {
            feedback_rate_hz: 5000.0,
            ..Default::default()
        };
        let e = cfg.validate().unwrap_err().to_string();
        assert!(e.contains("feedback_rate_hz = 5000") && e.contains("internal_rate_hz"));
    }

    #[test]
    fn toml_tables_are_read_and_unknown_keys_refused() {
        let text = "[simdev]\nnatural_freq_hz = 50.0\nseed = 7\nsilence = true\n\
                    [his]\nmean_pressure_pa = 7.0e6\n[other]\nx = 1\n";
        let (cfg, his) = SimDeviceConfig::from_toml_str(text).unwrap();
        assert_eq!(cfg.natural_freq_hz, 50.0);
        assert_eq!(cfg.seed, 7);
        assert!(cfg.silence);
        assert_eq!(cfg.damping_ratio, 0.7);
        assert_eq!(his.mean_pressure_pa, 7.0e6);

        let e = SimDeviceConfig::from_toml_str("[simdev]\nnatrual_freq_hz = 50.0\n").unwrap_err();
        assert!(matches!(e, ConfigError::Toml(_)), "{e}");
        assert!(e.to_string().contains("natrual_freq_hz"), "{e}");

        let e = SimDeviceConfig::from_toml_str("[simdev]\ndelay_s = 0.02\n").unwrap_err();
        assert!(e.to_string().starts_with("simdev.delay_s = 0.02"), "{e}");

        let e = SimDeviceConfig::from_toml_str("[his]\nbulk_modulus_pa = -1.0\n").unwrap_err();
        assert!(matches!(e, ConfigError::His(_)), "{e}");
        assert!(e.to_string().contains("his.bulk_modulus_pa"), "{e}");
    }
}
