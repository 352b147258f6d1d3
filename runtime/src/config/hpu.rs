//! `[hpu]`: the hydraulic power unit on a serial port (Modbus RTU).

use hisrig_drivers::hpu::HpuPort;
use hisrig_safety::HpuLimits;
use serde::{Deserialize, Serialize};

use super::{bad, ConfigError};

/// `[hpu]`.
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
