//! Pre-run checks: what must hold before the rig may arm (and start): the device
//! present and ready, every sensor valid and in range, no load and no motion at
//! rest, a healthy link. Also the rest detector they use.

use crate::cause::{Cause, Causes, Sensor};
use crate::limits::Limits;
use crate::observation::{ActuatorObservation, DeviceState, Observation, Side};
use crate::watchdog::{check_device, check_freshness, LinkWatchdog};

/// One pre-run check.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Check {
    /// Both actuators' feedback, the status and the pressures are fresh.
    DevicePresent,
    /// The device reports Disabled or Enabled, with no fault bit of the mask.
    DeviceReady,
    /// The device reports Enabled (required to start; arming is what enables it).
    DeviceEnabled,
    /// Every position, force and pressure reading is valid and finite.
    SensorsValid,
    /// Positions within the stroke (no margin), forces within their limit,
    /// pressures within range.
    SensorsInRange,
    /// Forces within `zero_load_tolerance_n`.
    LoadsNearZero,
    /// Both actuators have stayed within `rest_band_m` for `rest_time_s`.
    AtRest,
    /// No receive-error watchdog has tripped.
    LinkHealthy,
    /// Only with an HPU configured: its link fresh, the interlock chain closed, no
    /// alarm, the pump running and the supply at pressure.
    HpuReady,
}

impl Check {
    /// Every check, in the order they are reported.
    pub const ALL: [Check; 9] = [
        Check::DevicePresent,
        Check::DeviceReady,
        Check::DeviceEnabled,
        Check::SensorsValid,
        Check::SensorsInRange,
        Check::LoadsNearZero,
        Check::AtRest,
        Check::LinkHealthy,
        Check::HpuReady,
    ];

    fn index(self) -> usize {
        self as usize
    }

    /// What the check asks, for reports.
    pub fn description(self) -> &'static str {
        match self {
            Check::DevicePresent => "device present",
            Check::DeviceReady => "device ready",
            Check::DeviceEnabled => "device enabled",
            Check::SensorsValid => "sensors valid",
            Check::SensorsInRange => "sensors in range",
            Check::LoadsNearZero => "loads near zero",
            Check::AtRest => "actuators at rest",
            Check::LinkHealthy => "link healthy",
            Check::HpuReady => "HPU at pressure, interlock closed",
        }
    }
}

/// A set of checks (a bit set).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct CheckSet(u16);

impl CheckSet {
    /// True when `check` is in the set.
    pub fn contains(self, check: Check) -> bool {
        self.0 & (1 << check.index()) != 0
    }

    /// True when the set is empty.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The checks in the set, in [`Check::ALL`] order.
    pub fn iter(self) -> impl Iterator<Item = Check> {
        Check::ALL.into_iter().filter(move |c| self.contains(*c))
    }

    fn insert(&mut self, check: Check) {
        self.0 |= 1 << check.index();
    }
}

impl std::fmt::Display for CheckSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut sep = "";
        for c in self.iter() {
            write!(f, "{sep}{}", c.description())?;
            sep = ", ";
        }
        Ok(())
    }
}

/// The outcome of the pre-run checks: for each failed check, the first reason.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PreflightReport {
    findings: [Option<Cause>; 9],
}

impl PreflightReport {
    /// True when every check passed.
    pub fn passed(&self) -> bool {
        self.findings.iter().all(Option::is_none)
    }

    /// Why `check` failed, or `None` if it passed.
    pub fn finding(&self, check: Check) -> Option<Cause> {
        self.findings[check.index()]
    }

    /// The failed checks with their reasons, in [`Check::ALL`] order.
    pub fn failed(&self) -> impl Iterator<Item = (Check, Cause)> + '_ {
        Check::ALL
            .into_iter()
            .filter_map(|c| self.findings[c.index()].map(|f| (c, f)))
    }

    /// The failed checks.
    pub fn failed_checks(&self) -> CheckSet {
        let mut set = CheckSet::default();
        for (c, _) in self.failed() {
            set.insert(c);
        }
        set
    }

    /// The first failed check (in [`Check::ALL`] order) and its reason.
    pub fn first_failure(&self) -> Option<(Check, Cause)> {
        self.failed().next()
    }

    /// The same report with `check` counted as passed.
    pub fn waive(mut self, check: Check) -> PreflightReport {
        self.findings[check.index()] = None;
        self
    }

    /// Records `cause` against `check`, keeping the first reason.
    pub(crate) fn fail(&mut self, check: Check, cause: Cause) {
        let slot = &mut self.findings[check.index()];
        if slot.is_none() {
            *slot = Some(cause);
        }
    }
}

impl std::fmt::Display for PreflightReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.passed() {
            return f.write_str("pre-run checks passed");
        }
        f.write_str("pre-run checks failed")?;
        let mut sep = ": ";
        for (check, cause) in self.failed() {
            write!(f, "{sep}{} ({cause})", check.description())?;
            sep = "; ";
        }
        Ok(())
    }
}

/// Runs every pre-run check on the latest observation, the rest detectors and
/// the link watchdog.
pub fn preflight(
    limits: &Limits,
    obs: &Observation,
    now_s: f64,
    rest: &[RestDetector; 2],
    link: &LinkWatchdog,
) -> PreflightReport {
    let mut report = PreflightReport::default();
    let mut causes = Causes::new();

    check_freshness(limits, obs, now_s, &mut causes);
    if let Some(c) = causes.first() {
        report.fail(Check::DevicePresent, c);
    }

    match obs.device {
        None => report.fail(Check::DeviceReady, Cause::DeviceNotReady { state: None }),
        Some(d) => {
            if let Some(c) = check_device(Some(&d), limits.device_fault_mask) {
                report.fail(Check::DeviceReady, c);
            }
        }
    }
    if let Some(alarm) = obs.node_alarms.iter().find(|a| a.condition.is_fault()) {
        report.fail(Check::DeviceReady, Cause::Node(alarm));
    }
    let state = obs.device.map(|d| d.state);
    if state != Some(DeviceState::Enabled) {
        report.fail(Check::DeviceEnabled, Cause::DeviceNotEnabled { state });
    }

    for side in Side::BOTH {
        let l = limits.actuator(side);
        let a = obs.actuator(side);
        match a.position_m {
            // The setpoints start from here: it must be inside the setpoint
            // envelope itself, not just within the measurement margin.
            Some(z) if z.is_finite() => {
                if z.abs() > l.stroke_m {
                    report.fail(
                        Check::SensorsInRange,
                        Cause::StrokeExceeded {
                            side,
                            position_m: z,
                            limit_m: l.stroke_m,
                        },
                    );
                }
            }
            _ => report.fail(
                Check::SensorsValid,
                Cause::SensorInvalid {
                    sensor: Sensor::Position(side),
                },
            ),
        }
        match a.force_n {
            Some(f) if f.is_finite() => {
                if f.abs() > l.force_n {
                    report.fail(
                        Check::SensorsInRange,
                        Cause::ForceExceeded {
                            side,
                            force_n: f,
                            limit_n: l.force_n,
                        },
                    );
                }
                if f.abs() > limits.zero_load_tolerance_n {
                    report.fail(
                        Check::LoadsNearZero,
                        Cause::LoadNotNearZero {
                            side,
                            force_n: f,
                            tolerance_n: limits.zero_load_tolerance_n,
                        },
                    );
                }
            }
            _ => report.fail(
                Check::SensorsValid,
                Cause::SensorInvalid {
                    sensor: Sensor::Force(side),
                },
            ),
        }
        if !rest[side.index()].at_rest(now_s, limits.rest_time_s) {
            report.fail(Check::AtRest, Cause::NotAtRest { side });
        }
    }
    // Pressures: the measurement check knows them; positions and forces were done
    // above with the stricter pre-run rules.
    causes.clear();
    crate::envelope::check_measurements(limits, obs, &mut causes);
    for c in causes.iter() {
        match c {
            Cause::SensorInvalid {
                sensor: Sensor::Pressure(_),
            } => report.fail(Check::SensorsValid, c),
            Cause::PressureOutOfRange { .. } => report.fail(Check::SensorsInRange, c),
            _ => {}
        }
    }

    causes.clear();
    link.check(&mut causes);
    if let Some(c) = causes.first() {
        report.fail(Check::LinkHealthy, c);
    }
    report
}

/// Tells whether an actuator is at rest: its measured position has stayed within
/// `band` of an anchor for a while. The anchor moves to the latest sample whenever
/// a sample leaves the band, so this needs no history buffer. Only new samples
/// (a changed receive time) count; an invalid sample means "not at rest".
/// Freshness is not its business: a silent device keeps its last verdict, and the
/// freshness check refuses it separately.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RestDetector {
    anchor_m: f64,
    since_s: Option<f64>,
    last_received_s: Option<f64>,
}

impl RestDetector {
    /// Takes in the latest feedback of the actuator.
    pub fn update(&mut self, feedback: &ActuatorObservation, band_m: f64) {
        match (feedback.position_m, feedback.received_s) {
            (Some(z), Some(t)) if z.is_finite() && t.is_finite() => {
                if self.last_received_s == Some(t) {
                    return;
                }
                self.last_received_s = Some(t);
                let within = self.since_s.is_some() && (z - self.anchor_m).abs() <= band_m;
                if !within {
                    self.anchor_m = z;
                    self.since_s = Some(t);
                }
            }
            _ => {
                self.since_s = None;
                self.last_received_s = feedback.received_s;
            }
        }
    }

    /// True when the position has stayed in the band for at least `rest_time_s`
    /// up to `now_s`.
    pub fn at_rest(&self, now_s: f64, rest_time_s: f64) -> bool {
        self.since_s.is_some_and(|s| now_s - s >= rest_time_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observation::{DeviceStatus, LinkCounters};

    fn healthy(t: f64, state: DeviceState) -> Observation {
        let a = ActuatorObservation {
            position_m: Some(0.001),
            force_n: Some(100.0),
            received_s: Some(t),
        };
        Observation {
            actuators: [a, a],
            pressures_pa: [6.5e6; 6],
            pressures_received_s: Some(t),
            pressures_absent: false,
            device: Some(DeviceStatus {
                state,
                fault_bits: 0,
                crc_errors: 0,
                sequence_errors: 0,
                received_s: t,
            }),
            link: LinkCounters::default(),
            node_alarms: Default::default(),
        }
    }

    /// Rest detectors fed a still actuator for `secs`, ending at `t`.
    fn rested(t: f64, secs: f64) -> [RestDetector; 2] {
        let mut r = [RestDetector::default(); 2];
        let n = (secs * 1e3) as usize;
        for k in 0..=n {
            let o = healthy(t - secs + k as f64 * 1e-3, DeviceState::Disabled);
            for s in Side::BOTH {
                r[s.index()].update(o.actuator(s), 0.0005);
            }
        }
        r
    }

    #[test]
    fn a_healthy_rig_passes_except_for_enabled_until_enabled() {
        let l = Limits::default();
        let link = LinkWatchdog::new(&l);
        let rest = rested(1.0, 0.3);
        let r = preflight(&l, &healthy(1.0, DeviceState::Disabled), 1.0, &rest, &link);
        assert_eq!(
            r.failed().map(|(c, _)| c).collect::<Vec<_>>(),
            vec![Check::DeviceEnabled]
        );
        assert!(r.waive(Check::DeviceEnabled).passed());
        assert!(r.failed_checks().contains(Check::DeviceEnabled));
        assert_eq!(r.failed_checks().to_string(), "device enabled");
        assert!(matches!(
            r.first_failure(),
            Some((Check::DeviceEnabled, Cause::DeviceNotEnabled { .. }))
        ));
        assert!(r.waive(Check::DeviceEnabled).failed_checks().is_empty());
        let r = preflight(&l, &healthy(1.0, DeviceState::Enabled), 1.0, &rest, &link);
        assert!(r.passed(), "{r}");
        assert_eq!(r.to_string(), "pre-run checks passed");
    }

    #[test]
    fn each_check_fails_for_its_own_reason() {
        let l = Limits::default();
        let link = LinkWatchdog::new(&l);
        let rest = rested(1.0, 0.3);
        let run = |o: &Observation, now: f64| {
            preflight(&l, o, now, &rest, &link).waive(Check::DeviceEnabled)
        };
        let base = healthy(1.0, DeviceState::Disabled);

        let r = run(&base, 1.01);
        assert!(matches!(
            r.finding(Check::DevicePresent),
            Some(Cause::FeedbackStale { .. })
        ));

        let mut o = base;
        o.device.as_mut().unwrap().state = DeviceState::Fault;
        assert!(matches!(
            run(&o, 1.0).finding(Check::DeviceReady),
            Some(Cause::DeviceFault { .. })
        ));
        o.device.as_mut().unwrap().state = DeviceState::EStop;
        assert_eq!(
            run(&o, 1.0).finding(Check::DeviceReady),
            Some(Cause::DeviceEStop)
        );
        o.device.as_mut().unwrap().state = DeviceState::Disabled;
        o.device.as_mut().unwrap().fault_bits = 1 << 7; // HYDRAULIC_LIMIT: not a fault
        assert!(run(&o, 1.0).passed());
        o.device = None;
        let r = run(&o, 1.0);
        assert_eq!(
            r.finding(Check::DeviceReady),
            Some(Cause::DeviceNotReady { state: None })
        );

        let mut o = base;
        o.actuators[1].position_m = None;
        o.pressures_pa[4] = f64::NAN;
        let r = run(&o, 1.0);
        assert_eq!(
            r.finding(Check::SensorsValid),
            Some(Cause::SensorInvalid {
                sensor: Sensor::Position(Side::Right)
            })
        );

        let mut o = base;
        o.actuators[0].position_m = Some(0.016); // inside the measurement margin, outside the stroke
        let r = run(&o, 1.0);
        assert!(matches!(
            r.finding(Check::SensorsInRange),
            Some(Cause::StrokeExceeded { side: Side::Left, limit_m, .. }) if limit_m == 0.015
        ));
        let mut o = base;
        o.pressures_pa[1] = 50e3;
        assert!(matches!(
            run(&o, 1.0).finding(Check::SensorsInRange),
            Some(Cause::PressureOutOfRange { channel: 1, .. })
        ));
        let mut o = base;
        o.actuators[1].force_n = Some(-41_000.0);
        let r = run(&o, 1.0);
        assert!(matches!(
            r.finding(Check::SensorsInRange),
            Some(Cause::ForceExceeded { .. })
        ));
        assert!(matches!(
            r.finding(Check::LoadsNearZero),
            Some(Cause::LoadNotNearZero {
                side: Side::Right,
                ..
            })
        ));
        let mut o = base;
        o.actuators[0].force_n = Some(501.0);
        let r = run(&o, 1.0);
        assert_eq!(r.failed().count(), 1);
        assert!(r
            .to_string()
            .starts_with("pre-run checks failed: loads near zero (left load 501 N"));

        let fresh = [RestDetector::default(); 2];
        let r = preflight(&l, &base, 1.0, &fresh, &link).waive(Check::DeviceEnabled);
        assert_eq!(
            r.finding(Check::AtRest),
            Some(Cause::NotAtRest { side: Side::Left })
        );

        let mut bad_link = LinkWatchdog::new(&l);
        bad_link.update(0.999, &base);
        let mut o = base;
        o.link.crc_errors = 50;
        bad_link.update(1.0, &o);
        let r = preflight(&l, &o, 1.0, &rest, &bad_link).waive(Check::DeviceEnabled);
        assert!(matches!(
            r.finding(Check::LinkHealthy),
            Some(Cause::CrcErrors { .. })
        ));
        assert_eq!(r.failed().count(), 1);
    }

    #[test]
    fn rest_needs_the_band_for_the_whole_time() {
        let mut r = RestDetector::default();
        let fb = |z: f64, t: f64| ActuatorObservation {
            position_m: Some(z),
            force_n: Some(0.0),
            received_s: Some(t),
        };
        assert!(!r.at_rest(0.0, 0.2));
        r.update(&fb(0.0, 0.0), 0.0005);
        assert!(!r.at_rest(0.1, 0.2));
        r.update(&fb(0.0004, 0.1), 0.0005);
        assert!(r.at_rest(0.2, 0.2));
        // Out of the band: the clock starts again from there.
        r.update(&fb(0.0011, 0.25), 0.0005);
        assert!(!r.at_rest(0.3, 0.2));
        assert!(r.at_rest(0.45, 0.2));
        // The same sample again changes nothing, a new invalid one resets.
        r.update(&fb(0.0011, 0.25), 0.0005);
        assert!(r.at_rest(0.45, 0.2));
        r.update(
            &ActuatorObservation {
                position_m: None,
                force_n: None,
                received_s: Some(0.46),
            },
            0.0005,
        );
        assert!(!r.at_rest(10.0, 0.2));
        r.update(&fb(f64::NAN, 0.47), 0.0005);
        assert!(!r.at_rest(10.0, 0.2));
    }
}
