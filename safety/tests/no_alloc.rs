//! The per-cycle functions (`observe`, `request`, `filter`) never allocate: a
//! counting global allocator watches a session through every state.

mod common;

use common::*;
use hisrig_safety::*;

mod allocation {
    //! The counting global allocator (per thread), shared by the no-allocation tests.
    hisrig_alloc_count::install!();
    pub use hisrig_alloc_count::count;
}

#[test]
fn a_whole_session_does_not_allocate() {
    let mut rig = Rig::new();
    let mut states = [false; 6];
    let before = allocation::count();
    let mut seen = |s: RunState| {
        states[match s {
            RunState::Idle => 0,
            RunState::Armed => 1,
            RunState::Running => 2,
            RunState::Stopping => 3,
            RunState::Fault => 4,
            RunState::EStop => 5,
        }] = true
    };
    let silent = Injection {
        silent_feedback: [true, true],
        silent_status: true,
        crc_errors: 3,
        ..Default::default()
    };
    let button = Injection {
        estop_button: true,
        ..Default::default()
    };
    for k in 0..6000u32 {
        let (inj, req) = match k {
            300 => (Injection::default(), Some(Request::Arm)),
            350 => (Injection::default(), Some(Request::Start)),
            // Refusals too: their reasons are plain values.
            351 => (Injection::default(), Some(Request::Arm)),
            800 => (Injection::default(), Some(Request::Stop)),
            1100 => (Injection::default(), Some(Request::Arm)),
            1150 => (Injection::default(), Some(Request::Start)),
            1500 => (Injection::default(), Some(Request::Reset)),
            1600 => (Injection::default(), Some(Request::Arm)),
            1650 => (Injection::default(), Some(Request::Start)),
            2000..=2010 => (silent, None),
            2100 => (Injection::default(), Some(Request::Reset)),
            2500 | 3000 => (Injection::default(), Some(Request::Reset)),
            3500..=3600 => (button, None),
            3700 | 4400 => (Injection::default(), Some(Request::Reset)),
            4800 => (Injection::default(), Some(Request::EStop)),
            _ => (Injection::default(), None),
        };
        let r = 0.02 * (k as f64 * 0.01).sin();
        let program = if k == 1200 { [f64::NAN, r] } else { [r, -r] };
        let (d, _) = rig.cycle_with(&inj, req, program);
        seen(d.state);
    }
    let allocated = allocation::count() - before;
    assert_eq!(allocated, 0, "allocations in the cycle functions");
    assert_eq!(states, [true; 6], "every state visited");
}
