//! `[sensors]`: the known transfer function of each measurement channel
//! (position and force, left and right: low-pass, pure delay, gain, offset), by
//! which the report corrects the measured first harmonics. The defaults are the
//! simulated device's sensors as shipped: the position read as it is, the load
//! cell a first-order low-pass at 100 Hz (`[simdev] load_cell_bandwidth_hz`).

use hisrig_model::sensors::{LowPass, SensorResponse};
use serde::{Deserialize, Serialize};

use super::{bad, ConfigError};

/// `[sensors]`: one table per channel.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorsSection {
    /// `[sensors.position_left]`.
    pub position_left: PositionChannel,
    /// `[sensors.position_right]`.
    pub position_right: PositionChannel,
    /// `[sensors.force_left]`.
    pub force_left: ForceChannel,
    /// `[sensors.force_right]`.
    pub force_right: ForceChannel,
}

/// A position channel (LVDT or encoder and its conditioning).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PositionChannel {
    /// Low-pass order: 0 none, 1 first-order, 2 second-order.
    pub low_pass_order: u8,
    /// Low-pass cutoff (order 1) or natural frequency (order 2), Hz.
    pub low_pass_hz: f64,
    /// Damping ratio of a second-order low-pass.
    pub damping_ratio: f64,
    /// Pure delay from the stroke to the reading, s.
    pub delay_s: f64,
    /// Static gain, reading per true metre.
    pub gain: f64,
    /// Reading at zero stroke, m.
    pub offset_m: f64,
}

impl Default for PositionChannel {
    fn default() -> Self {
        PositionChannel {
            low_pass_order: 0,
            low_pass_hz: 1000.0,
            damping_ratio: 0.707,
            delay_s: 0.0,
            gain: 1.0,
            offset_m: 0.0,
        }
    }
}

/// A force channel (load cell and its amplifier).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ForceChannel {
    /// Low-pass order: 0 none, 1 first-order, 2 second-order.
    pub low_pass_order: u8,
    /// Low-pass cutoff (order 1) or natural frequency (order 2), Hz.
    pub low_pass_hz: f64,
    /// Damping ratio of a second-order low-pass.
    pub damping_ratio: f64,
    /// Pure delay from the force to the reading, s.
    pub delay_s: f64,
    /// Static gain, reading per true newton.
    pub gain: f64,
    /// Reading at zero force, N.
    pub offset_n: f64,
}

impl Default for ForceChannel {
    fn default() -> Self {
        ForceChannel {
            low_pass_order: 1,
            low_pass_hz: 100.0,
            damping_ratio: 0.707,
            delay_s: 0.0,
            gain: 1.0,
            offset_n: 0.0,
        }
    }
}

/// Allowed ranges (closed), shared by both kinds of channel.
const LOW_PASS_HZ: (f64, f64) = (1.0, 100_000.0);
const DAMPING_RATIO: (f64, f64) = (0.05, 5.0);
const DELAY_S: (f64, f64) = (0.0, 0.1);
const GAIN: (f64, f64) = (0.1, 10.0);
const OFFSET_M: (f64, f64) = (-0.1, 0.1);
const OFFSET_N: (f64, f64) = (-100_000.0, 100_000.0);

fn in_range(key: &str, value: f64, (lo, hi): (f64, f64), unit: &str) -> Result<(), ConfigError> {
    // NaN fails both comparisons and is refused too.
    if value >= lo && value <= hi {
        Ok(())
    } else {
        Err(bad(key, value, &format!("must be in [{lo}, {hi}]{unit}")))
    }
}

/// Checks the keys common to both kinds and builds the response.
fn channel(
    name: &str,
    order: u8,
    low_pass_hz: f64,
    damping_ratio: f64,
    delay_s: f64,
    gain: f64,
) -> Result<SensorResponse, ConfigError> {
    let key = |k: &str| format!("sensors.{name}.{k}");
    if order > 2 {
        return Err(bad(
            &key("low_pass_order"),
            order,
            "must be 0 (none), 1 (first-order) or 2 (second-order)",
        ));
    }
    in_range(&key("low_pass_hz"), low_pass_hz, LOW_PASS_HZ, " Hz")?;
    in_range(&key("damping_ratio"), damping_ratio, DAMPING_RATIO, "")?;
    in_range(&key("delay_s"), delay_s, DELAY_S, " s")?;
    in_range(&key("gain"), gain, GAIN, "")?;
    let low_pass = match order {
        0 => LowPass::None,
        1 => LowPass::FirstOrder {
            cutoff_hz: low_pass_hz,
        },
        _ => LowPass::SecondOrder {
            natural_freq_hz: low_pass_hz,
            damping_ratio,
        },
    };
    Ok(SensorResponse {
        gain,
        offset: 0.0,
        low_pass,
        delay_s,
    })
}

impl PositionChannel {
    /// The channel's transfer function, its keys checked (`sensors.NAME.KEY`).
    pub fn response(&self, name: &str) -> Result<SensorResponse, ConfigError> {
        let r = channel(
            name,
            self.low_pass_order,
            self.low_pass_hz,
            self.damping_ratio,
            self.delay_s,
            self.gain,
        )?;
        in_range(
            &format!("sensors.{name}.offset_m"),
            self.offset_m,
            OFFSET_M,
            " m",
        )?;
        Ok(SensorResponse {
            offset: self.offset_m,
            ..r
        })
    }
}

impl ForceChannel {
    /// The channel's transfer function, its keys checked (`sensors.NAME.KEY`).
    pub fn response(&self, name: &str) -> Result<SensorResponse, ConfigError> {
        let r = channel(
            name,
            self.low_pass_order,
            self.low_pass_hz,
            self.damping_ratio,
            self.delay_s,
            self.gain,
        )?;
        in_range(
            &format!("sensors.{name}.offset_n"),
            self.offset_n,
            OFFSET_N,
            " N",
        )?;
        Ok(SensorResponse {
            offset: self.offset_n,
            ..r
        })
    }
}

/// The four channels' transfer functions, `[left, right]` each.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorResponses {
    /// Position channels.
    pub position: [SensorResponse; 2],
    /// Force channels.
    pub force: [SensorResponse; 2],
}

impl SensorsSection {
    /// Every channel's transfer function; the first bad key is named with its value
    /// and range.
    pub fn responses(&self) -> Result<SensorResponses, ConfigError> {
        Ok(SensorResponses {
            position: [
                self.position_left.response("position_left")?,
                self.position_right.response("position_right")?,
            ],
            force: [
                self.force_left.response("force_left")?,
                self.force_right.response("force_right")?,
            ],
        })
    }

    /// Checks every key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.responses().map(|_| ())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_the_simulated_devices_sensors() {
        let r = SensorsSection::default().responses().unwrap();
        assert!(r.position.iter().all(SensorResponse::is_identity));
        let sim = hisrig_drivers::simdev::SimDeviceConfig::default();
        for f in r.force {
            assert_eq!(
                f.low_pass,
                LowPass::FirstOrder {
                    cutoff_hz: sim.load_cell_bandwidth_hz
                }
            );
            assert_eq!((f.gain, f.offset, f.delay_s), (1.0, 0.0, 0.0));
        }
    }

    #[test]
    fn bad_keys_are_named_with_their_value_and_range() {
        let parse = |t: &str| toml::from_str::<SensorsSection>(t).unwrap();
        let e = parse("[force_left]\nlow_pass_order = 3\n")
            .validate()
            .unwrap_err();
        assert!(
            e.0.starts_with("sensors.force_left.low_pass_order = 3: must be 0"),
            "{e}"
        );
        let e = parse("[position_right]\ndelay_s = -0.001\n")
            .validate()
            .unwrap_err();
        assert_eq!(
            e.0,
            "sensors.position_right.delay_s = -0.001: must be in [0, 0.1] s"
        );
        let e = parse("[force_right]\ngain = 0\n").validate().unwrap_err();
        assert!(e.0.starts_with("sensors.force_right.gain = 0"), "{e}");
        let e = parse("[position_left]\noffset_m = nan\n")
            .validate()
            .unwrap_err();
        assert!(
            e.0.starts_with("sensors.position_left.offset_m = NaN"),
            "{e}"
        );
        assert!(toml::from_str::<SensorsSection>("[force_left]\noffset_m = 0\n").is_err());
        let r = parse("[force_left]\nlow_pass_order = 2\nlow_pass_hz = 300\ndamping_ratio = 0.5\n")
            .responses()
            .unwrap();
        assert_eq!(
            r.force[0].low_pass,
            LowPass::SecondOrder {
                natural_freq_hz: 300.0,
                damping_ratio: 0.5
            }
        );
    }
}
