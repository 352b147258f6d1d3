//! The HPU in the supervisor: arming needs it at pressure with the interlock chain
//! closed; in use, a lost link, an open interlock, an alarm or lost pressure is a
//! fault that ends in a safe stop within a bounded number of cycles. Without an HPU
//! configured none of this applies.

mod common;

use common::*;
use hisrig_safety::*;
use proptest::prelude::*;

/// What the HPU does this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
enum HpuFault {
    None,
    /// The poller delivers nothing new (the serial link is cut).
    LinkSilent,
    InterlockOpen,
    Alarm,
    PressureLoss,
}

struct HpuRig {
    rig: Rig,
    hpu: HpuObservation,
    limits: HpuLimits,
}

impl HpuRig {
    fn new() -> HpuRig {
        let limits = HpuLimits::default();
        let mut rig = Rig::new();
        rig.sup = Supervisor::new(Limits::default(), DT)
            .unwrap()
            .with_hpu(limits)
            .unwrap();
        HpuRig {
            rig,
            hpu: HpuObservation {
                received_s: None,
                supply_pressure_pa: 16e6,
                alarm_bits: 0,
                interlock_closed: true,
                pump_running: true,
            },
            limits,
        }
    }

    fn cycle(
        &mut self,
        fault: HpuFault,
        request: Option<Request>,
    ) -> (Decision, Option<Result<(), Refusal>>) {
        let obs = self.rig.dev.advance(&Injection::default());
        let now = self.rig.dev.now_s();
        // The poller delivers a new status every cycle unless the link is cut.
        if fault != HpuFault::LinkSilent {
            self.hpu.received_s = Some(now);
        }
        match fault {
            HpuFault::InterlockOpen => self.hpu.interlock_closed = false,
            HpuFault::Alarm => self.hpu.alarm_bits = 1,
            HpuFault::PressureLoss => self.hpu.supply_pressure_pa = 0.4e6,
            _ => {}
        }
        self.rig.sup.observe_hpu(&self.hpu);
        self.rig.sup.observe(now, &obs);
        let outcome = request.map(|r| self.rig.sup.request(r));
        let d = self.rig.sup.filter([0.002, -0.002]);
        self.rig.dev.receive(&d, &Injection::default());
        (d, outcome)
    }

    fn idle(&mut self, n: usize) {
        for _ in 0..n {
            self.cycle(HpuFault::None, None);
        }
    }

    fn arm_and_start(&mut self) {
        self.idle(250);
        self.cycle(HpuFault::None, Some(Request::Arm))
            .1
            .unwrap()
            .unwrap();
        self.idle(2 * STATUS_EVERY as usize);
        self.cycle(HpuFault::None, Some(Request::Start))
            .1
            .unwrap()
            .unwrap();
        assert_eq!(self.rig.sup.state(), RunState::Running);
        // Some motion, so the safe stop has something to bring back.
        self.idle(200);
    }
}

fn refusal_of_arm(h: &mut HpuRig) -> Refusal {
    h.idle(250);
    h.cycle(HpuFault::None, Some(Request::Arm))
        .1
        .unwrap()
        .unwrap_err()
}

#[test]
fn arming_needs_the_hpu_at_pressure() {
    let mut h = HpuRig::new();
    h.hpu.pump_running = false;
    h.hpu.supply_pressure_pa = 0.0;
    let e = refusal_of_arm(&mut h);
    match e {
        Refusal::Preflight { failed, first } => {
            assert_eq!(failed.iter().collect::<Vec<_>>(), vec![Check::HpuReady]);
            assert!(matches!(first, Cause::HpuPressureLow { .. }));
        }
        other => panic!("{other:?}"),
    }
    assert!(
        e.to_string()
            .contains("HPU at pressure, interlock closed (first: HPU supply pressure 0.00 MPa below 12.00 MPa)"),
        "{e}"
    );
    assert_eq!(h.rig.sup.state(), RunState::Idle);
    // Pump on, at pressure: arming goes through.
    h.hpu.pump_running = true;
    h.hpu.supply_pressure_pa = 16e6;
    h.cycle(HpuFault::None, Some(Request::Arm))
        .1
        .unwrap()
        .unwrap();
    assert_eq!(h.rig.sup.state(), RunState::Armed);
}

#[test]
fn arming_needs_the_interlock_closed_and_a_live_link() {
    let mut h = HpuRig::new();
    h.hpu.interlock_closed = false;
    let e = refusal_of_arm(&mut h);
    assert!(e.to_string().contains("HPU interlock chain open"), "{e}");

    let mut h = HpuRig::new();
    h.hpu.alarm_bits = 0b100;
    let e = refusal_of_arm(&mut h);
    assert!(e.to_string().contains("HPU alarm (bits 0x0004)"), "{e}");

    // Never a status: refused, and the report says so.
    let mut h = HpuRig::new();
    h.idle(250);
    for _ in 0..2 {
        h.cycle(HpuFault::LinkSilent, None);
    }
    h.hpu.received_s = None;
    h.rig.sup.observe_hpu(&h.hpu);
    let r = h.rig.sup.preflight();
    assert_eq!(
        r.finding(Check::HpuReady).map(|c| c.to_string()),
        Some("no HPU status".to_string())
    );
}

#[test]
fn without_an_hpu_nothing_changes() {
    let mut rig = Rig::new();
    assert!(!rig.sup.has_hpu());
    // An observation saying everything is wrong is ignored.
    rig.sup.observe_hpu(&HpuObservation::default());
    rig.arm_and_start();
    assert!(rig.sup.preflight().finding(Check::HpuReady).is_none());
}

/// Cycles from the fault's onset until the supervisor reports Fault.
fn cycles_to_fault(fault: HpuFault, onset_after: usize) -> (u32, Vec<Cause>, HpuRig) {
    let mut h = HpuRig::new();
    h.arm_and_start();
    h.idle(onset_after);
    for n in 1..=2000u32 {
        let (d, _) = h.cycle(fault, None);
        if d.state == RunState::Fault {
            let causes = d
                .events
                .iter()
                .filter_map(|e| match e {
                    Event::Raised(c) => Some(c),
                    _ => None,
                })
                .collect();
            return (n, causes, h);
        }
    }
    panic!("{fault:?}: no fault in 2000 cycles");
}

/// Cycles from Fault until a decision disables with the setpoints at zero.
fn cycles_to_safe_stop(h: &mut HpuRig, fault: HpuFault) -> u32 {
    for n in 1..=1000u32 {
        let (d, _) = h.cycle(fault, None);
        if d.device_command == Some(DeviceCommand::Disable) {
            assert_eq!(d.setpoints, [Setpoint::ZERO; 2]);
            return n;
        }
    }
    panic!("no safe stop");
}

#[test]
fn each_hpu_fault_stops_the_run_within_its_bound() {
    for (fault, kind) in [
        (HpuFault::InterlockOpen, "interlock"),
        (HpuFault::Alarm, "alarm"),
        (HpuFault::PressureLoss, "pressure"),
        (HpuFault::LinkSilent, "link"),
    ] {
        let (n, causes, mut h) = cycles_to_fault(fault, 10);
        let bound = match fault {
            // The status delivered in the last cycle before the cut ages past the
            // timeout: the first cycle beyond it.
            HpuFault::LinkSilent => (h.limits.link_timeout_s / DT).round() as u32 + 1,
            _ => 1,
        };
        assert!(n <= bound, "{kind}: fault after {n} cycles (bound {bound})");
        assert!(n + 1 >= bound, "{kind}: fault too early ({n} cycles)");
        assert!(
            causes.iter().any(|c| c.to_string().contains("HPU")),
            "{kind}: {causes:?}"
        );
        let m = cycles_to_safe_stop(&mut h, fault);
        assert!(m <= h.rig.sup.safe_stop_bound_cycles(), "{kind}: {m}");
        // A reset is refused while the cause is present.
        let (_, r) = h.cycle(fault, Some(Request::Reset));
        assert!(
            matches!(r, Some(Err(Refusal::CausePresent(c))) if c.to_string().contains("HPU")),
            "{kind}: {r:?}"
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// Whatever HPU fault arrives whenever in the run, the run faults within the
    /// bound (link: its timeout) and the safe stop completes within its bound.
    #[test]
    fn any_hpu_fault_reaches_a_safe_stop_within_the_bound(
        kind in 0usize..4,
        onset in 0usize..400,
    ) {
        let fault = [HpuFault::InterlockOpen, HpuFault::Alarm, HpuFault::PressureLoss, HpuFault::LinkSilent][kind];
        let (n, _, mut h) = cycles_to_fault(fault, onset);
        let bound = if fault == HpuFault::LinkSilent {
            (h.limits.link_timeout_s / DT).round() as u32 + 1
        } else {
            1
        };
        prop_assert!(n <= bound, "{:?}: {} > {}", fault, n, bound);
        let m = cycles_to_safe_stop(&mut h, fault);
        prop_assert!(m <= h.rig.sup.safe_stop_bound_cycles());
    }
}
