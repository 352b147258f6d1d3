//! The hydraulic power unit (HPU) and the interlock chain, as the safety layer sees
//! them: an optional part of the observation. Without an HPU configured nothing
//! here runs and the supervisor behaves exactly as without it.
//!
//! With one: arming (and starting) needs the HPU link fresh, the interlock chain
//! closed, no HPU alarm and the supply at pressure; while the device is in use a
//! stale link, an open interlock, an alarm or the supply below its minimum is a
//! fault (safe stop).

use serde::{Deserialize, Serialize};

use crate::cause::{Cause, Causes};
use crate::limits::LimitsError;
use crate::observation::age_s;

/// The latest HPU state the poller delivered, in the loop's time.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HpuObservation {
    /// When the latest complete status was read (loop time, s); `None` if never.
    pub received_s: Option<f64>,
    /// Supply (pressure line) pressure (Pa).
    pub supply_pressure_pa: f64,
    /// HPU alarm bits (any set bit is an alarm: filter, oil level, temperature, motor).
    pub alarm_bits: u16,
    /// The e-stop chain and the door interlock are both closed.
    pub interlock_closed: bool,
    /// The pump reports running.
    pub pump_running: bool,
}

/// Limits of the HPU checks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HpuLimits {
    /// Oldest HPU status accepted (s), [0.05, 10].
    pub link_timeout_s: f64,
    /// Lowest supply pressure to arm and to keep running (Pa), (0, 40e6].
    pub min_supply_pressure_pa: f64,
}

impl Default for HpuLimits {
    fn default() -> Self {
        HpuLimits {
            link_timeout_s: 0.5,
            min_supply_pressure_pa: 12.0e6,
        }
    }
}

impl HpuLimits {
    /// Checks every field; the error names the key (as `hpu.KEY`), value and range.
    pub fn validate(&self) -> Result<(), LimitsError> {
        let bad = |key: &'static str, value: f64, reason: &str| {
            Err(LimitsError::Hpu {
                key,
                value,
                reason: reason.to_string(),
            })
        };
        if !(self.link_timeout_s.is_finite() && (0.05..=10.0).contains(&self.link_timeout_s)) {
            return bad(
                "link_timeout_s",
                self.link_timeout_s,
                "must be in [0.05, 10] s",
            );
        }
        let p = self.min_supply_pressure_pa;
        if !(p.is_finite() && p > 0.0 && p <= 40e6) {
            return bad("min_supply_pressure_pa", p, "must be in (0, 40e6] Pa");
        }
        Ok(())
    }
}

/// The HPU causes present in `obs` at `now_s` (link first: without a fresh link
/// the rest says nothing).
pub fn check_hpu(limits: &HpuLimits, obs: &HpuObservation, now_s: f64, causes: &mut Causes) {
    let age = age_s(obs.received_s, now_s);
    // A NaN age is stale too.
    if age.is_nan() || age > limits.link_timeout_s {
        causes.push(Cause::HpuLinkLost {
            age_s: age,
            limit_s: limits.link_timeout_s,
        });
        return;
    }
    if !obs.interlock_closed {
        causes.push(Cause::HpuInterlockOpen);
    }
    if obs.alarm_bits != 0 {
        causes.push(Cause::HpuAlarm {
            bits: obs.alarm_bits,
        });
    }
    let p = obs.supply_pressure_pa;
    if !obs.pump_running || p.is_nan() || p < limits.min_supply_pressure_pa {
        causes.push(Cause::HpuPressureLow {
            pressure_pa: p,
            min_pa: limits.min_supply_pressure_pa,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn healthy(t: f64) -> HpuObservation {
        HpuObservation {
            received_s: Some(t),
            supply_pressure_pa: 16e6,
            alarm_bits: 0,
            interlock_closed: true,
            pump_running: true,
        }
    }

    fn causes(o: &HpuObservation, now: f64) -> Vec<Cause> {
        let mut c = Causes::new();
        check_hpu(&HpuLimits::default(), o, now, &mut c);
        c.iter().collect()
    }

    #[test]
    fn a_healthy_hpu_raises_nothing() {
        assert!(causes(&healthy(1.0), 1.2).is_empty());
    }

    #[test]
    fn each_condition_is_named() {
        let c = causes(&healthy(1.0), 1.6);
        assert!(matches!(c[..], [Cause::HpuLinkLost { .. }]), "{c:?}");
        assert!(c[0].to_string().contains("HPU link"), "{}", c[0]);
        let c = causes(&HpuObservation::default(), 0.0);
        assert_eq!(c[0].to_string(), "no HPU status");
        let mut o = healthy(1.0);
        o.interlock_closed = false;
        o.alarm_bits = 0b10;
        o.supply_pressure_pa = 3e6;
        let c = causes(&o, 1.0);
        assert_eq!(c.len(), 3, "{c:?}");
        assert_eq!(c[0], Cause::HpuInterlockOpen);
        assert_eq!(c[1].to_string(), "HPU alarm (bits 0x0002)");
        assert_eq!(
            c[2].to_string(),
            "HPU supply pressure 3.00 MPa below 12.00 MPa"
        );
        let mut o = healthy(1.0);
        o.pump_running = false;
        assert!(matches!(
            causes(&o, 1.0)[..],
            [Cause::HpuPressureLow { .. }]
        ));
        let mut o = healthy(1.0);
        o.supply_pressure_pa = f64::NAN;
        assert!(matches!(
            causes(&o, 1.0)[..],
            [Cause::HpuPressureLow { .. }]
        ));
    }

    #[test]
    fn limits_are_validated_by_key() {
        HpuLimits::default().validate().unwrap();
        let l = HpuLimits {
            link_timeout_s: 0.0,
            ..Default::default()
        };
        assert_eq!(
            l.validate().unwrap_err().to_string(),
            "hpu.link_timeout_s = 0: must be in [0.05, 10] s"
        );
        let l = HpuLimits {
            min_supply_pressure_pa: -1.0,
            ..Default::default()
        };
        assert!(l
            .validate()
            .unwrap_err()
            .to_string()
            .starts_with("hpu.min_supply_pressure_pa = -1"));
    }
}
