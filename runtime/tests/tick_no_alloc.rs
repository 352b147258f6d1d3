//! The rig task's tick never allocates: a lockstep run (the real `RigTask`, the
//! real simulated device, the in-memory bus) is armed and running, and a counting
//! global allocator (per thread) watches a stretch of cycles with the program
//! moving, a device fault injected and the safe stop that follows.

use hisrig_drivers::device::Measurements;
use hisrig_drivers::protocol::SimFaultKind;
use hisrig_runtime::config::RigConfig;
use hisrig_runtime::lockstep::Lockstep;
use hisrig_runtime::task::{Outcome, ProgramStep, TestProgram};

mod allocation {
    //! The counting global allocator (per thread), shared by the no-allocation tests.
    hisrig_alloc_count::install!();
    pub use hisrig_alloc_count::count;
}

/// A 1 Hz, 1 mm roll for `ticks` cycles.
struct Roll {
    ticks: u64,
}

impl TestProgram for Roll {
    type Topics = ();

    fn step(&mut self, tick: u64, _now_s: f64, _m: &Measurements) -> ProgramStep {
        if tick >= self.ticks {
            return ProgramStep::Finished;
        }
        let t = tick as f64 * 1e-3;
        // A smooth start: the envelope never shapes it.
        let z = 1e-3 * (std::f64::consts::TAU * t).sin() * (t / (1.0 + t));
        ProgramStep::Request([z, -z])
    }
}

#[test]
fn the_tick_and_the_simulated_device_do_not_allocate() {
    let cfg = RigConfig::default();
    let mut ls = Lockstep::new(&cfg, Roll { ticks: 20_000 }, false).unwrap();
    // Arm and run a while: every lazy first use is behind us.
    assert!(ls.run_until(5_000, |l| l
        .shared()
        .program_us
        .load(std::sync::atomic::Ordering::Relaxed)
        > 500_000));
    ls.samples.reserve(20_000);
    ls.events.reserve(1_000);
    let before = allocation::count();
    for _ in 0..3_000 {
        ls.step();
    }
    ls.device_mut()
        .set_fault(SimFaultKind::ForceBias, true, 50_000);
    for _ in 0..1_000 {
        ls.step();
    }
    let allocated = allocation::count() - before;
    assert_eq!(allocated, 0, "allocations in 4000 cycles of the tick");
    assert_eq!(ls.run(2_000), Outcome::Fault);
}
