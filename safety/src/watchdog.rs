//! Watchdogs: how old the feedback, status and pressures are; receive errors
//! (CRC, alive counter) above a tolerated rate; and the device's own fault and
//! e-stop reports.

use crate::cause::{Cause, Causes};
use crate::limits::Limits;
use crate::observation::{age_s, BusState, DeviceState, DeviceStatus, Observation, Side};

/// Appends a cause for each actuator feedback older than `feedback_timeout_s`, and
/// for a status or pressures older than `status_timeout_s` (never received counts
/// as infinitely old).
pub fn check_freshness(limits: &Limits, obs: &Observation, now_s: f64, out: &mut Causes) {
    for side in Side::BOTH {
        let age = age_s(obs.actuator(side).received_s, now_s);
        // `age_s` is never NaN (infinite when unknown), so `>` decides.
        if age > limits.feedback_timeout_s {
            out.push(Cause::FeedbackStale {
                side,
                age_s: age,
                limit_s: limits.feedback_timeout_s,
            });
        }
    }
    let age = age_s(obs.device.map(|d| d.received_s), now_s);
    if age > limits.status_timeout_s {
        out.push(Cause::StatusStale {
            age_s: age,
            limit_s: limits.status_timeout_s,
        });
    }
    let age = age_s(obs.pressures_received_s, now_s);
    if !obs.pressures_absent && age > limits.status_timeout_s {
        out.push(Cause::PressuresStale {
            age_s: age,
            limit_s: limits.status_timeout_s,
        });
    }
}

/// What the device's status says about itself: `Some(DeviceEStop)` when it is
/// emergency-stopped, `Some(DeviceFault)` when its state is Fault or a bit of
/// `fault_mask` is set, `None` otherwise (also when there is no status: that is
/// the freshness watchdog's business).
pub fn check_device(status: Option<&DeviceStatus>, fault_mask: u16) -> Option<Cause> {
    let s = status?;
    match s.state {
        DeviceState::EStop => Some(Cause::DeviceEStop),
        DeviceState::Fault => Some(Cause::DeviceFault {
            state: s.state,
            bits: s.fault_bits,
        }),
        _ if s.fault_bits & fault_mask != 0 => Some(Cause::DeviceFault {
            state: s.state,
            bits: s.fault_bits,
        }),
        _ => None,
    }
}

/// Turns a cumulative counter into increments. The first value only sets the
/// base; a counter that goes down was reset (a restarted receiver), which rebases
/// instead of counting a huge wrap-around.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CounterDelta {
    last: Option<u64>,
}

impl CounterDelta {
    /// The increase since the previous call.
    pub fn delta(&mut self, count: u64) -> u64 {
        let d = match self.last {
            Some(last) if count >= last => count - last,
            _ => 0,
        };
        self.last = Some(count);
        d
    }
}

/// Like [`CounterDelta`] for a counter that wraps modulo 256 (the device reports
/// its receive errors that way; it sends its status often enough that fewer than
/// 256 errors fit between two).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct WrappingDelta {
    last: Option<u8>,
}

impl WrappingDelta {
    /// The increase since the previous call, modulo 256.
    pub fn delta(&mut self, count: u8) -> u64 {
        let d = self.last.map_or(0, |last| count.wrapping_sub(last));
        self.last = Some(count);
        u64::from(d)
    }
}

/// A leaky bucket: errors fill it, it drains at `rate_per_s`, and it trips when
/// more than `burst` errors beyond that rate have accumulated. So a steady trickle
/// up to the rate never trips, and a burst of more than `burst` at once does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorRate {
    rate_per_s: f64,
    burst: f64,
    level: f64,
    last_s: Option<f64>,
}

impl ErrorRate {
    /// An empty bucket draining at `rate_per_s`, tripping above `burst`.
    pub fn new(rate_per_s: f64, burst: f64) -> ErrorRate {
        ErrorRate {
            rate_per_s,
            burst,
            level: 0.0,
            last_s: None,
        }
    }

    /// Drains for the time since the last call, then adds `errors`.
    pub fn add(&mut self, now_s: f64, errors: u64) {
        if let Some(last) = self.last_s {
            let elapsed = now_s - last;
            // A clock that stands still, jumps back or is not a number drains nothing.
            if elapsed > 0.0 && elapsed.is_finite() {
                self.level = (self.level - self.rate_per_s * elapsed).max(0.0);
            }
        }
        if now_s.is_finite() {
            self.last_s = Some(now_s);
        }
        self.level += errors as f64;
    }

    /// Errors beyond the tolerated rate.
    pub fn level(&self) -> f64 {
        self.level
    }

    /// The tolerated burst.
    pub fn burst(&self) -> f64 {
        self.burst
    }

    /// True when the level is above the burst.
    pub fn tripped(&self) -> bool {
        self.level > self.burst
    }
}

/// The link watchdogs: CRC errors and alive-counter errors, each counted on both
/// ends of the link (the controller's receiver and the device's, from its
/// status); error frames, sends refused on a full queue and I/O errors of the
/// controller's transport, each against the same tolerated rate; and the bus
/// state (down or bus-off is a cause at once).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkWatchdog {
    crc_local: CounterDelta,
    crc_device: WrappingDelta,
    sequence_local: CounterDelta,
    sequence_device: WrappingDelta,
    error_frames_seen: CounterDelta,
    tx_queue_full_seen: CounterDelta,
    io_errors_seen: CounterDelta,
    crc: ErrorRate,
    sequence: ErrorRate,
    error_frames: ErrorRate,
    tx_queue_full: ErrorRate,
    io_errors: ErrorRate,
    bus: BusState,
}

impl LinkWatchdog {
    /// Watchdogs with the rate and burst of `limits`.
    pub fn new(limits: &Limits) -> LinkWatchdog {
        LinkWatchdog {
            crc_local: CounterDelta::default(),
            crc_device: WrappingDelta::default(),
            sequence_local: CounterDelta::default(),
            sequence_device: WrappingDelta::default(),
            error_frames_seen: CounterDelta::default(),
            tx_queue_full_seen: CounterDelta::default(),
            io_errors_seen: CounterDelta::default(),
            crc: ErrorRate::new(limits.errors_per_s, limits.error_burst),
            sequence: ErrorRate::new(limits.errors_per_s, limits.error_burst),
            error_frames: ErrorRate::new(limits.errors_per_s, limits.error_burst),
            tx_queue_full: ErrorRate::new(limits.errors_per_s, limits.error_burst),
            io_errors: ErrorRate::new(limits.errors_per_s, limits.error_burst),
            bus: BusState::Active,
        }
    }

    /// The bus state of the latest observation.
    pub fn bus(&self) -> BusState {
        self.bus
    }

    /// Takes in the counters of `obs`.
    pub fn update(&mut self, now_s: f64, obs: &Observation) {
        let mut crc = self.crc_local.delta(obs.link.crc_errors);
        let mut seq = self.sequence_local.delta(obs.link.sequence_errors);
        if let Some(d) = &obs.device {
            crc += self.crc_device.delta(d.crc_errors);
            seq += self.sequence_device.delta(d.sequence_errors);
        }
        self.crc.add(now_s, crc);
        self.sequence.add(now_s, seq);
        let l = &obs.link;
        let frames = self.error_frames_seen.delta(l.error_frames);
        self.error_frames.add(now_s, frames);
        let full = self.tx_queue_full_seen.delta(l.tx_queue_full);
        self.tx_queue_full.add(now_s, full);
        let io = self.io_errors_seen.delta(l.io_errors);
        self.io_errors.add(now_s, io);
        self.bus = l.bus;
    }

    /// True when no kind has tripped and the bus is neither down nor bus-off.
    pub fn healthy(&self) -> bool {
        let mut causes = Causes::new();
        self.check(&mut causes);
        causes.is_empty()
    }

    /// Appends a cause for each kind that has tripped.
    pub fn check(&self, out: &mut Causes) {
        if self.crc.tripped() {
            out.push(Cause::CrcErrors {
                excess: self.crc.level(),
                limit: self.crc.burst(),
            });
        }
        if self.sequence.tripped() {
            out.push(Cause::SequenceErrors {
                excess: self.sequence.level(),
                limit: self.sequence.burst(),
            });
        }
        match self.bus {
            BusState::Down => {
                out.push(Cause::BusDown);
            }
            BusState::BusOff => {
                out.push(Cause::BusOff);
            }
            BusState::Active | BusState::Warning | BusState::Passive => {}
        }
        if self.error_frames.tripped() {
            out.push(Cause::BusErrors {
                excess: self.error_frames.level(),
                limit: self.error_frames.burst(),
            });
        }
        if self.tx_queue_full.tripped() {
            out.push(Cause::SendsRefused {
                excess: self.tx_queue_full.level(),
                limit: self.tx_queue_full.burst(),
            });
        }
        if self.io_errors.tripped() {
            out.push(Cause::LinkIoErrors {
                excess: self.io_errors.level(),
                limit: self.io_errors.burst(),
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observation::{ActuatorObservation, LinkCounters};

    fn fresh_at(t: f64) -> Observation {
        let a = ActuatorObservation {
            position_m: Some(0.0),
            force_n: Some(0.0),
            received_s: Some(t),
        };
        Observation {
            actuators: [a, a],
            pressures_pa: [6.5e6; 6],
            pressures_received_s: Some(t),
            pressures_absent: false,
            device: Some(DeviceStatus {
                state: DeviceState::Disabled,
                fault_bits: 0,
                crc_errors: 0,
                sequence_errors: 0,
                received_s: t,
            }),
            link: LinkCounters::default(),
            node_alarms: Default::default(),
        }
    }

    #[test]
    fn absent_pressures_are_not_supervised() {
        let mut o = fresh_at(1.0);
        o.pressures_received_s = None;
        let mut out = Causes::new();
        check_freshness(&Limits::default(), &o, 1.0, &mut out);
        assert!(matches!(out.first(), Some(Cause::PressuresStale { .. })));
        o.pressures_absent = true;
        o.pressures_pa = [f64::NAN; 6];
        let mut out = Causes::new();
        check_freshness(&Limits::default(), &o, 1.0, &mut out);
        crate::envelope::check_measurements(&Limits::default(), &o, &mut out);
        assert!(out.is_empty(), "{out:?}");
    }

    #[test]
    fn feedback_older_than_the_limit_is_stale() {
        let l = Limits::default();
        let mut out = Causes::new();
        check_freshness(&l, &fresh_at(1.0), 1.005, &mut out);
        assert!(
            out.is_empty(),
            "exactly at the limit is still fresh: {out:?}"
        );
        check_freshness(&l, &fresh_at(1.0), 1.0051, &mut out);
        assert_eq!(out.len(), 2);
        assert!(matches!(
            out.first(),
            Some(Cause::FeedbackStale {
                side: Side::Left,
                ..
            })
        ));
        // Status and pressures have their own, longer limit.
        out.clear();
        check_freshness(&l, &fresh_at(1.0), 1.2, &mut out);
        assert_eq!(out.len(), 4);
        // Never received, or a clock that is not a number: stale.
        out.clear();
        check_freshness(&l, &Observation::default(), 1.0, &mut out);
        assert_eq!(out.len(), 4);
        out.clear();
        check_freshness(&l, &fresh_at(1.0), f64::NAN, &mut out);
        assert_eq!(out.len(), 4);
        let mut o = fresh_at(1.0);
        o.actuators[1].received_s = Some(f64::NAN);
        out.clear();
        check_freshness(&l, &o, 1.0, &mut out);
        assert!(matches!(
            out.first(),
            Some(Cause::FeedbackStale {
                side: Side::Right,
                age_s,
                ..
            }) if age_s.is_infinite()
        ));
    }

    #[test]
    fn device_faults_and_estop_are_recognised() {
        let mut s = fresh_at(0.0).device.unwrap();
        assert_eq!(check_device(Some(&s), 0xFF7F), None);
        assert_eq!(check_device(None, 0xFF7F), None);
        s.fault_bits = 1 << 7; // masked out: the specimen's own limit
        assert_eq!(check_device(Some(&s), 0xFF7F), None);
        s.fault_bits = 1 << 0;
        assert_eq!(
            check_device(Some(&s), 0xFF7F),
            Some(Cause::DeviceFault {
                state: DeviceState::Disabled,
                bits: 1
            })
        );
        s.fault_bits = 0;
        s.state = DeviceState::Fault;
        assert!(matches!(
            check_device(Some(&s), 0),
            Some(Cause::DeviceFault { .. })
        ));
        s.state = DeviceState::EStop;
        s.fault_bits = 0xFFFF;
        assert_eq!(check_device(Some(&s), 0xFF7F), Some(Cause::DeviceEStop));
    }

    #[test]
    fn counters_give_increments_and_survive_resets_and_wraps() {
        let mut c = CounterDelta::default();
        assert_eq!(c.delta(100), 0, "the first value is the base");
        assert_eq!(c.delta(103), 3);
        assert_eq!(c.delta(103), 0);
        assert_eq!(c.delta(2), 0, "a reset rebases");
        assert_eq!(c.delta(5), 3);
        let mut w = WrappingDelta::default();
        assert_eq!(w.delta(250), 0);
        assert_eq!(w.delta(4), 10);
        assert_eq!(w.delta(4), 0);
    }

    #[test]
    fn the_bucket_tolerates_the_rate_and_trips_on_a_burst() {
        // 20/s tolerated, 10 beyond that.
        let mut b = ErrorRate::new(20.0, 10.0);
        // One error every 50 ms for 10 s: exactly the rate.
        for k in 0..10_000 {
            b.add(k as f64 * 1e-3, u64::from(k % 50 == 0));
            assert!(!b.tripped(), "{k}");
        }
        // Drained, then a burst of 10 at once: tolerated; one more trips it.
        b.add(11.0, 0);
        assert_eq!(b.level(), 0.0);
        b.add(11.0, 10);
        assert!(!b.tripped(), "10 beyond the rate is still tolerated");
        b.add(11.0, 1);
        assert!(b.tripped());
        // It drains at 20/s: below the burst again after 50 ms, empty after 0.55 s.
        b.add(11.04, 0);
        assert!(b.tripped());
        b.add(11.06, 0);
        assert!(!b.tripped());
        b.add(11.6, 0);
        assert!(!b.tripped());
        assert_eq!(b.level(), 0.0);
        // A clock that jumps back or is not a number drains nothing.
        b.add(11.6, 11);
        b.add(5.0, 0);
        b.add(f64::NAN, 0);
        assert!(b.tripped());
    }

    #[test]
    fn link_watchdog_adds_both_ends_of_each_kind() {
        let l = Limits::default();
        let mut w = LinkWatchdog::new(&l);
        let mut o = fresh_at(0.0);
        o.link.crc_errors = 1_000; // history before we started: the base
        w.update(0.0, &o);
        assert!(w.healthy());
        o.link.crc_errors += 6;
        o.device.as_mut().unwrap().crc_errors = 5;
        w.update(0.001, &o);
        let mut out = Causes::new();
        w.check(&mut out);
        assert!(!w.healthy());
        assert!(matches!(out.first(), Some(Cause::CrcErrors { excess, .. }) if excess > 10.0));
        let mut w = LinkWatchdog::new(&l);
        w.update(0.0, &o);
        o.link.sequence_errors += 11;
        w.update(0.001, &o);
        out.clear();
        w.check(&mut out);
        assert!(matches!(out.first(), Some(Cause::SequenceErrors { .. })));
        assert_eq!(out.len(), 1);
    }

    #[test]
    fn a_bus_down_or_off_is_a_cause_at_once_and_a_degraded_bus_is_not() {
        let l = Limits::default();
        for (bus, want) in [
            (BusState::Down, Some(Cause::BusDown)),
            (BusState::BusOff, Some(Cause::BusOff)),
            (BusState::Passive, None),
            (BusState::Warning, None),
            (BusState::Active, None),
        ] {
            let mut w = LinkWatchdog::new(&l);
            let mut o = fresh_at(0.0);
            o.link.bus = bus;
            w.update(0.0, &o);
            let mut out = Causes::new();
            w.check(&mut out);
            assert_eq!(out.first(), want, "{bus:?}");
            assert_eq!(w.healthy(), want.is_none(), "{bus:?}");
            assert_eq!(w.bus(), bus);
        }
    }

    #[test]
    fn error_frames_refused_sends_and_io_errors_each_have_their_rate() {
        let l = Limits::default();
        type Set = fn(&mut LinkCounters, u64);
        type Is = fn(&Cause) -> bool;
        let kinds: [(Set, Is); 3] = [
            (
                |c, n| c.error_frames = n,
                |c| matches!(c, Cause::BusErrors { .. }),
            ),
            (
                |c, n| c.tx_queue_full = n,
                |c| matches!(c, Cause::SendsRefused { .. }),
            ),
            (
                |c, n| c.io_errors = n,
                |c| matches!(c, Cause::LinkIoErrors { .. }),
            ),
        ];
        for (set, is) in kinds {
            let mut w = LinkWatchdog::new(&l);
            let mut o = fresh_at(0.0);
            set(&mut o.link, 100); // before the start: the base
            w.update(0.0, &o);
            // A trickle at the tolerated rate (20/s) never trips.
            for k in 1..=1000u64 {
                set(&mut o.link, 100 + k / 50);
                w.update(k as f64 * 1e-3, &o);
            }
            assert!(w.healthy());
            // A burst above the tolerated one does, with its own cause.
            set(&mut o.link, 100 + 20 + 11);
            w.update(1.001, &o);
            let mut out = Causes::new();
            w.check(&mut out);
            assert_eq!(out.len(), 1, "{out:?}");
            assert!(out.first().is_some_and(|c| is(&c)), "{out:?}");
        }
    }
}
