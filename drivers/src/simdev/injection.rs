//! Fault injection state of the simulated device: what the start-up config and the
//! SIM_FAULT frames (or `SimDevice::set_fault`) have switched on.

use super::config::SimDeviceConfig;
use crate::protocol::SimFaultKind;

/// Largest added latency (s); the transmit queue is sized for it at construction.
pub const MAX_ADDED_LATENCY_S: f64 = 0.1;

/// The faults being injected.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Injection {
    /// Probability of dropping a received (other than SIM_FAULT) or sent frame.
    pub drop_probability: f64,
    /// Latency added to every sent frame (s).
    pub added_latency_s: f64,
    /// Sensors frozen, left then right.
    pub frozen: [bool; 2],
    /// Bias added to both measured forces (N).
    pub force_bias_n: f64,
    /// Nothing is sent.
    pub silence: bool,
    /// Probability that a sent frame gets a bit of its CRC byte flipped.
    pub corrupt_crc_probability: f64,
}

impl Injection {
    /// The start-up faults of a configuration.
    pub fn from_config(cfg: &SimDeviceConfig) -> Injection {
        Injection {
            drop_probability: cfg.drop_probability,
            added_latency_s: cfg.added_latency_s,
            frozen: [cfg.frozen_sensor_left, cfg.frozen_sensor_right],
            force_bias_n: cfg.force_bias_n,
            silence: cfg.silence,
            corrupt_crc_probability: cfg.corrupt_crc_probability,
        }
    }

    /// Switches one fault on (with `value` in the kind's unit, see `SimFaultKind`)
    /// or off (`active` false: the fault is off whatever `value` says). Values
    /// outside what the fault can mean are clamped: ppm to [0, 1e6], latency to
    /// [0, 100 ms].
    pub fn apply(&mut self, kind: SimFaultKind, active: bool, value: i32) {
        let ppm = |v: i32| (v as f64 / 1e6).clamp(0.0, 1.0);
        match kind {
            SimFaultKind::DropFrames => {
                self.drop_probability = if active { ppm(value) } else { 0.0 };
            }
            SimFaultKind::AddLatency => {
                self.added_latency_s = if active {
                    (value as f64 * 1e-6).clamp(0.0, MAX_ADDED_LATENCY_S)
                } else {
                    0.0
                };
            }
            SimFaultKind::FreezeSensor => {
                self.frozen = if active {
                    [value & 1 != 0, value & 2 != 0]
                } else {
                    [false, false]
                };
            }
            SimFaultKind::ForceBias => {
                self.force_bias_n = if active { value as f64 } else { 0.0 };
            }
            SimFaultKind::Silence => self.silence = active,
            SimFaultKind::CorruptCrc => {
                self.corrupt_crc_probability = if active { ppm(value) } else { 0.0 };
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_switch_on_and_off_in_their_units() {
        let mut i = Injection::from_config(&SimDeviceConfig::default());
        i.apply(SimFaultKind::DropFrames, true, 250_000);
        i.apply(SimFaultKind::AddLatency, true, 3_000);
        i.apply(SimFaultKind::FreezeSensor, true, 2);
        i.apply(SimFaultKind::ForceBias, true, -1500);
        i.apply(SimFaultKind::CorruptCrc, true, 5_000_000);
        assert_eq!(i.drop_probability, 0.25);
        assert!((i.added_latency_s - 0.003).abs() < 1e-15);
        assert_eq!(i.frozen, [false, true]);
        assert_eq!(i.force_bias_n, -1500.0);
        assert_eq!(i.corrupt_crc_probability, 1.0, "clamped to a probability");
        i.apply(SimFaultKind::AddLatency, true, i32::MAX);
        assert_eq!(i.added_latency_s, MAX_ADDED_LATENCY_S);
        for kind in [
            SimFaultKind::DropFrames,
            SimFaultKind::AddLatency,
            SimFaultKind::FreezeSensor,
            SimFaultKind::ForceBias,
            SimFaultKind::CorruptCrc,
        ] {
            i.apply(kind, false, 123);
        }
        assert_eq!(i, Injection::from_config(&SimDeviceConfig::default()));
    }
}
