//! The rig config (TOML): device, loop, excitation, safety limits, and the
//! simulated device and HIS parameters. Every field has a default; unknown keys
//! and out-of-range values are refused with the field, the value and the range.

use std::path::Path;

use hisrig_drivers::hpu::HpuPort;
use hisrig_drivers::simdev::SimDeviceConfig;
use hisrig_model::his::HisParams;
use hisrig_safety::{HpuLimits, Limits};
use serde::{Deserialize, Serialize};

/// The whole rig config.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct RigConfig {
    /// Loop and device.
    pub rig: RigSection,
    /// The characterisation sweep.
    pub sweep: SweepSection,
    /// Safety limits (`[safety]`, `[safety.left]`, `[safety.right]`).
    pub safety: Limits,
    /// The simulated device, when `rig.device = "sim"`.
    pub simdev: SimDeviceConfig,
    /// The HIS unit (the simulated device's, and the model's prediction).
    pub his: HisParams,
    /// The hydraulic power unit and interlock chain over Modbus RTU.
    pub hpu: HpuSection,
    /// Hardware-in-the-loop co-simulation (`hisrig hil`).
    pub hil: crate::hil::HilSection,
}

/// `[hpu]`: the hydraulic power unit on a serial port (Modbus RTU).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HpuSection {
    /// Watch the HPU during sweeps (arming needs it at pressure, its loss faults).
    pub enabled: bool,
    /// Serial device of the RS-485 adapter.
    pub port: String,
    /// Baud rate (8N1), 1200..=921600.
    pub baud: u32,
    /// Modbus unit id of the HPU, 1..=247.
    pub unit: u8,
    /// Status polls per second, [1, 100].
    pub poll_hz: f64,
    /// Longest wait for one reply (s), [0.01, 2].
    pub reply_timeout_s: f64,
    /// Oldest HPU status the safety layer accepts (s), [0.05, 10], above
    /// the poll period plus the reply timeout.
    pub link_timeout_s: f64,
    /// Lowest supply pressure to arm and keep running (Pa), (0, 40e6].
    pub min_supply_pressure_pa: f64,
}

impl Default for HpuSection {
    fn default() -> Self {
        let l = HpuLimits::default();
        HpuSection {
            enabled: false,
            port: "/dev/ttyUSB0".into(),
            baud: 115_200,
            unit: 1,
            poll_hz: 20.0,
            reply_timeout_s: 0.1,
            link_timeout_s: l.link_timeout_s,
            min_supply_pressure_pa: l.min_supply_pressure_pa,
        }
    }
}

impl HpuSection {
    /// The safety layer's HPU limits.
    pub fn limits(&self) -> HpuLimits {
        HpuLimits {
            link_timeout_s: self.link_timeout_s,
            min_supply_pressure_pa: self.min_supply_pressure_pa,
        }
    }

    /// The serial port and unit.
    pub fn port(&self) -> HpuPort {
        HpuPort {
            path: self.port.clone(),
            baud: self.baud,
            unit: self.unit,
            reply_timeout_s: self.reply_timeout_s,
        }
    }

    /// Checks every key (as `hpu.KEY`).
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.port.is_empty() {
            return Err(bad("hpu.port", "\"\"", "must name a serial device"));
        }
        if !(1200..=921_600).contains(&self.baud) {
            return Err(bad("hpu.baud", self.baud, "must be in [1200, 921600]"));
        }
        if !(1..=247).contains(&self.unit) {
            return Err(bad("hpu.unit", self.unit, "must be in [1, 247]"));
        }
        if !(self.poll_hz.is_finite() && (1.0..=100.0).contains(&self.poll_hz)) {
            return Err(bad("hpu.poll_hz", self.poll_hz, "must be in [1, 100] Hz"));
        }
        let r = self.reply_timeout_s;
        if !(r.is_finite() && (0.01..=2.0).contains(&r)) {
            return Err(bad("hpu.reply_timeout_s", r, "must be in [0.01, 2] s"));
        }
        self.limits()
            .validate()
            .map_err(|e| ConfigError(e.to_string()))?;
        // One lost reply must not trip the link watchdog by itself.
        let need = 1.0 / self.poll_hz + r;
        if self.link_timeout_s <= need {
            return Err(bad(
                "hpu.link_timeout_s",
                self.link_timeout_s,
                &format!(
                    "must exceed one poll period plus the reply timeout ({need} s at hpu.poll_hz = {} and hpu.reply_timeout_s = {r})",
                    self.poll_hz
                ),
            ));
        }
        Ok(())
    }
}

/// `[rig]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RigSection {
    /// Control loop rate (Hz), 100..=5000.
    pub rate_hz: f64,
    /// `sim` (in-process simulated device) or `can:IFACE` (SocketCAN).
    pub device: String,
    /// SCHED_FIFO priority of the loop thread, 1..=99.
    pub priority: i32,
    /// CPU to pin the loop to; -1 = the last CPU.
    pub cpu: i32,
}

impl Default for RigSection {
    fn default() -> Self {
        RigSection {
            rate_hz: 1000.0,
            device: "sim".into(),
            priority: 80,
            cpu: -1,
        }
    }
}

/// `[sweep]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SweepSection {
    /// `roll`, `heave` or `both` (roll, then heave).
    pub motion: String,
    /// Stroke amplitude (mm, peak).
    pub amplitude_mm: f64,
    /// Stepped-sine frequencies (Hz), in order; ignored when a chirp is given.
    pub freqs_hz: Vec<f64>,
    /// Full-amplitude cycles per frequency.
    pub cycles: u32,
    /// Fade-in and fade-out cycles around each frequency.
    pub fade_cycles: f64,
    /// A chirp instead of stepped sines: `"F0:F1:DURATION"` (Hz, Hz, s), logarithmic.
    pub chirp: Option<String>,
}

impl Default for SweepSection {
    fn default() -> Self {
        SweepSection {
            motion: "both".into(),
            amplitude_mm: 2.0,
            freqs_hz: vec![0.5, 1.0, 2.0, 4.0, 8.0],
            cycles: 5,
            fade_cycles: 1.0,
            chirp: None,
        }
    }
}

/// A config that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct ConfigError(pub String);

fn bad(field: &str, value: impl std::fmt::Display, allowed: &str) -> ConfigError {
    ConfigError(format!("{field} = {value}: {allowed}"))
}

impl RigConfig {
    /// Reads and validates a rig config file.
    pub fn load(path: &Path) -> Result<RigConfig, ConfigError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ConfigError(format!("--config {}: cannot read: {e}", path.display())))?;
        RigConfig::from_toml_str(&text)
            .map_err(|e| ConfigError(format!("--config {}: {}", path.display(), e.0)))
    }

    /// Parses and validates the text of a rig config (a file, or the copy a recording
    /// keeps in its `config` metadata).
    pub fn from_toml_str(text: &str) -> Result<RigConfig, ConfigError> {
        let cfg: RigConfig = toml::from_str(text).map_err(|e| ConfigError(e.to_string()))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Checks every section.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let r = &self.rig;
        if !(r.rate_hz.is_finite() && (100.0..=5000.0).contains(&r.rate_hz)) {
            return Err(bad("rig.rate_hz", r.rate_hz, "must be in [100, 5000] Hz"));
        }
        if r.device != "sim" && r.device.strip_prefix("can:").is_none_or(|i| i.is_empty()) {
            return Err(bad(
                "rig.device",
                &r.device,
                "must be \"sim\" or \"can:IFACE\" (e.g. can:vcan0)",
            ));
        }
        if !(1..=99).contains(&r.priority) {
            return Err(bad("rig.priority", r.priority, "must be in [1, 99]"));
        }
        if r.cpu < -1 {
            return Err(bad(
                "rig.cpu",
                r.cpu,
                "must be -1 (last CPU) or a CPU index",
            ));
        }
        let s = &self.sweep;
        if !["roll", "heave", "both"].contains(&s.motion.as_str()) {
            return Err(bad(
                "sweep.motion",
                &s.motion,
                "must be roll, heave or both",
            ));
        }
        if !(s.amplitude_mm.is_finite() && s.amplitude_mm > 0.0) {
            return Err(bad(
                "sweep.amplitude_mm",
                s.amplitude_mm,
                "must be positive",
            ));
        }
        self.safety
            .validate()
            .map_err(|e| ConfigError(e.to_string()))?;
        self.safety
            .validate_period(1.0 / r.rate_hz)
            .map_err(|e| ConfigError(e.to_string()))?;
        self.simdev
            .validate()
            .map_err(|e| ConfigError(e.to_string()))?;
        self.his
            .validate()
            .map_err(|e| ConfigError(e.to_string()))?;
        self.hpu.validate()?;
        self.hil.validate()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_round_trip() {
        let c = RigConfig::default();
        c.validate().unwrap();
        let text = toml::to_string(&c).unwrap();
        let back: RigConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn the_example_config_is_the_defaults() {
        let text = include_str!("../../rig.example.toml");
        assert_eq!(
            RigConfig::from_toml_str(text).unwrap(),
            RigConfig::default()
        );
    }

    #[test]
    fn bad_fields_are_named() {
        let e = toml::from_str::<RigConfig>("[rig]\nrate = 1\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("rate"), "{e}");
        let c: RigConfig = toml::from_str("[rig]\nrate_hz = 50000\n").unwrap();
        assert!(c
            .validate()
            .unwrap_err()
            .0
            .starts_with("rig.rate_hz = 50000"));
        let c: RigConfig = toml::from_str("[rig]\ndevice = \"usb\"\n").unwrap();
        assert!(c.validate().unwrap_err().0.starts_with("rig.device = usb"));
        let c: RigConfig = toml::from_str("[hpu]\nunit = 0\n").unwrap();
        assert_eq!(
            c.validate().unwrap_err().0,
            "hpu.unit = 0: must be in [1, 247]"
        );
        let c: RigConfig = toml::from_str("[hpu]\nlink_timeout_s = 0.1\n").unwrap();
        assert!(
            c.validate()
                .unwrap_err()
                .0
                .starts_with("hpu.link_timeout_s = 0.1: must exceed one poll period"),
            "{:?}",
            c.validate()
        );
        let c: RigConfig = toml::from_str("[hpu]\nmin_supply_pressure_pa = 0\n").unwrap();
        assert!(c
            .validate()
            .unwrap_err()
            .0
            .starts_with("hpu.min_supply_pressure_pa = 0"));
        let c: RigConfig = toml::from_str("[safety.left]\nstroke_m = 0.5\n").unwrap();
        assert!(
            c.validate().unwrap_err().0.contains("safety.left.stroke_m"),
            "{:?}",
            c.validate()
        );
    }
}
