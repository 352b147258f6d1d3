//! The loop's side of the HPU never allocates: reading the poller's seqlock (while
//! the poller thread publishes), handing the state to the supervisor, the HPU
//! checks in every state they act in, and writing an HPU refusal into an event's
//! text. A counting global allocator (per thread) watches.

use std::fmt::Write as _;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use hisrig_drivers::hpu::registers::{
    HpuStatus, PressureMode, PumpState, INTERLOCK_DOOR_CLOSED, INTERLOCK_ESTOP_CHAIN_CLOSED,
};
use hisrig_drivers::hpu::{HpuShared, HpuSnapshot};
use hisrig_runtime::record::FixedText;
use hisrig_safety::*;

mod allocation {
    //! The counting global allocator (per thread), shared by the no-allocation tests.
    hisrig_alloc_count::install!();
    pub use hisrig_alloc_count::count;
}

fn snapshot(i: u32, alarms: u16) -> HpuSnapshot {
    HpuSnapshot {
        status: HpuStatus {
            supply_pressure_pa: 16e6,
            return_pressure_pa: 3e5,
            oil_temperature_c: 40.0,
            alarms,
            pump: PumpState::Running,
            pressure_mode: PressureMode::High,
            interlock: INTERLOCK_DOOR_CLOSED | INTERLOCK_ESTOP_CHAIN_CLOSED,
            alive_counter: i as u16,
        },
        received_mono_s: f64::from(i) * 1e-3,
        polls_ok: i,
        polls_failed: 0,
    }
}

#[test]
fn the_loop_side_of_the_hpu_does_not_allocate() {
    let shared = Arc::new(HpuShared::default());
    shared.publish(&snapshot(0, 0));
    let stop = Arc::new(AtomicBool::new(false));
    let (w, st) = (shared.clone(), stop.clone());
    // The poller's stand-in: publishes as fast as it can, an alarm after a while.
    let writer = std::thread::spawn(move || {
        let mut i = 1u32;
        while !st.load(Ordering::Relaxed) {
            w.publish(&snapshot(i, u16::from(i > 5_000_000)));
            i = i.wrapping_add(1);
        }
    });
    let mut sup = Supervisor::new(Limits::default(), 1e-3)
        .unwrap()
        .with_hpu(HpuLimits::default())
        .unwrap();
    let obs = Observation::default();
    let before = allocation::count();
    let mut last = None;
    let mut text = FixedText::default();
    for cycle in 0..20_000u32 {
        let now = f64::from(cycle) * 1e-3;
        if let Some(s) = shared.read() {
            last = Some(s);
        }
        let h = match last {
            Some(s) => HpuObservation {
                received_s: Some(now),
                supply_pressure_pa: s.status.supply_pressure_pa,
                alarm_bits: s.status.alarms,
                interlock_closed: s.status.interlock_closed(),
                pump_running: s.status.pump == PumpState::Running,
            },
            None => HpuObservation::default(),
        };
        sup.observe_hpu(&h);
        sup.observe(now, &obs);
        if let Err(e) = sup.request(Request::Arm) {
            text = FixedText::default();
            let _ = write!(text, "{e}");
        }
        let _ = sup.preflight();
        let _ = sup.filter([0.0; 2]);
    }
    let allocations = allocation::count() - before;
    stop.store(true, Ordering::Relaxed);
    writer.join().unwrap();
    assert!(last.is_some());
    assert_eq!(allocations, 0);
    assert!(
        text.as_str().contains("pre-run checks failed"),
        "{}",
        text.as_str()
    );
}
