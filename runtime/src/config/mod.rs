//! The rig config (TOML): device, loop, safety limits, the simulated device and
//! HIS parameters, the HPU, and the tables of the test programs (`[sweep]`,
//! `[hil]`). Every field has a default; unknown keys and out-of-range values are
//! refused with the field, the value and the range.

mod hil;
mod hpu;
pub mod plan;
mod sensors;
mod sweep;

use std::path::Path;

use hisrig_drivers::canopen::master::CanopenConfig;
use hisrig_drivers::device::DeviceSpec;
use hisrig_drivers::simdev::SimDeviceConfig;
use hisrig_model::his::HisParams;
use hisrig_safety::Limits;
use serde::{Deserialize, Serialize};

pub use hil::{HilSection, Mapping};
pub use hpu::HpuSection;
pub use plan::{PlanFile, PlanTest};
pub use sensors::{ForceChannel, PositionChannel, SensorResponses, SensorsSection};
pub use sweep::{
    max_freq_hz, FvMode, FvSine, ResolvedTest, SweepSection, TestKind, MIN_SAMPLES_PER_CYCLE,
};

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
    pub hil: HilSection,
    /// The CANopen nodes, when `rig.device` is `canopen:IFACE` or `sim:canopen`.
    pub canopen: CanopenConfig,
    /// The measurement channels' known dynamics, which the report corrects for.
    pub sensors: SensorsSection,
}

/// `[rig]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RigSection {
    /// Control loop rate (Hz), 100..=5000.
    pub rate_hz: f64,
    /// The device: `sim` (in-process simulated device), `sim:canopen` (the
    /// simulated CANopen rig, in-process), `hisrig-can:IFACE` (the hisrig CAN
    /// protocol on SocketCAN; `can:IFACE` is the same) or `canopen:IFACE`
    /// (CiA 402 drives, see `[canopen]`).
    pub device: DeviceSpec,
    /// SCHED_FIFO priority of the loop thread, 1..=99.
    pub priority: i32,
    /// CPU to pin the loop to; -1 = the last CPU.
    pub cpu: i32,
}

impl Default for RigSection {
    fn default() -> Self {
        RigSection {
            rate_hz: 1000.0,
            device: DeviceSpec::Sim,
            priority: 80,
            cpu: -1,
        }
    }
}

/// A config that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct ConfigError(pub String);

/// The refusal of `field = value`, saying what is `allowed`.
pub(crate) fn bad(field: &str, value: impl std::fmt::Display, allowed: &str) -> ConfigError {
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
        self.sweep.validate()?;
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
        self.canopen
            .validate()
            .map_err(|e| ConfigError(e.to_string()))?;
        self.sensors.validate()?;
        if r.device.is_canopen() {
            let load =
                hisrig_drivers::canopen::master::busload::canopen_busload(&self.canopen, r.rate_hz);
            if !load.within_budget() {
                return Err(ConfigError(format!(
                    "rig.rate_hz = {}: the CANopen PDO set takes {:.1} % of the {} kbit/s bus at this rate, \
                     above canopen.busload_budget = {:.0} % (see `hisrig can busload --protocol canopen`)",
                    r.rate_hz,
                    load.total * 100.0,
                    self.canopen.bitrate_bps / 1000,
                    load.budget * 100.0
                )));
            }
        }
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
        let text = include_str!("../../../rig/rig.example.toml");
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
        let e = toml::from_str::<RigConfig>("[rig]\ndevice = \"usb\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("usb: must be \"sim\""), "{e}");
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
