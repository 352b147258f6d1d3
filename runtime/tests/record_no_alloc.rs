//! The real-time loop's end of the recorder never allocates: a counting global allocator
//! (per thread) watches `push`, `event` (with `write!` into its text) and `dropped`, both
//! when the queue takes the sample and when it is full and the sample is dropped.

use std::fmt::Write as _;

use hisrig_runtime::record::topics::{Measured, Setpoint};
use hisrig_runtime::record::{self, Event, EventKind, RecorderConfig, Sample};

mod allocation {
    //! The counting global allocator (per thread), shared by the no-allocation tests.
    hisrig_alloc_count::install!();
    pub use hisrig_alloc_count::count;
}

#[test]
fn push_event_and_dropped_do_not_allocate() {
    let dir = tempfile::tempdir().unwrap();
    let mut cfg = RecorderConfig::new(dir.path().join("no_alloc.mcap"));
    // Small queues, pushed far faster than real time: both paths (taken, full) run.
    cfg.queue_capacity = 64;
    cfg.event_queue_capacity = 8;
    let (mut tx, rec) = record::start::<()>(cfg).unwrap();
    let (mut taken, mut refused, mut events) = (0u64, 0u64, 0u64);
    let before = allocation::count();
    for cycle in 0..200_000u64 {
        let t_s = cycle as f64 * 1e-3;
        let mut s = Sample::<()>::at(cycle, t_s);
        s.setpoint = Setpoint::new(cycle, t_s, [1e-3, -1e-3], [1e-3, -1e-3], [0.0; 2]);
        s.measured = Measured::new(
            cycle,
            t_s,
            [f64::NAN; 2],
            [f64::NAN; 2],
            [f64::NAN; 2],
            [1e-3, -1e-3],
        );
        s.timing.queue_full_drops = tx.dropped();
        if tx.push(&s) {
            taken += 1;
        } else {
            refused += 1;
        }
        if cycle.is_multiple_of(100) {
            let mut e = Event::new(t_s, cycle, EventKind::LimitApplied, "");
            write!(e.text, "left clipped to {:.4} m at cycle {cycle}", 0.01).unwrap();
            if tx.event(&e) {
                events += 1;
            }
        }
    }
    let allocated = allocation::count() - before;
    assert_eq!(allocated, 0, "allocations on the producer side");
    assert!(taken > 0 && refused > 0, "taken {taken}, refused {refused}");
    assert_eq!(tx.dropped(), refused);
    drop(tx);
    let sum = rec.finish().unwrap();
    assert_eq!(sum.samples_written, taken);
    assert_eq!(sum.dropped, refused);
    assert_eq!(sum.events_written, events);
}
