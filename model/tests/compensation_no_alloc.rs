//! `Compensator::step` never allocates, whichever the kind, including the cycles
//! where the adaptive compensator re-estimates and those with non-finite inputs:
//! a counting global allocator (per thread) watches it.

use hisrig_model::compensation::{CompensationKind, CompensationSettings, Compensator};

mod allocation {
    //! The counting global allocator (per thread), shared by the no-allocation tests.
    hisrig_alloc_count::install!();
    pub use hisrig_alloc_count::count;
}

#[test]
fn step_does_not_allocate() {
    for kind in [
        CompensationKind::None,
        CompensationKind::Poly,
        CompensationKind::Ats,
    ] {
        let settings = CompensationSettings {
            kind,
            ..Default::default()
        };
        let mut comp = Compensator::new(&settings, 1e-3).unwrap();
        let initial = comp.estimate();
        // A crude actuator: the command 8 cycles late at 0.9 gain.
        let mut late = [0.0f64; 8];
        let mut sum = 0.0;
        let before = allocation::count();
        for k in 0..5000usize {
            let t = k as f64 * 1e-3;
            let w = std::f64::consts::TAU * 2.0;
            let (mut xd, vd) = (0.005 * (w * t).sin(), 0.005 * w * (w * t).cos());
            let mut xm = 0.9 * late[k % 8];
            if k == 4500 {
                (xd, xm) = (f64::NAN, f64::INFINITY);
            }
            let u = comp.step(xd, vd, xm);
            late[k % 8] = u;
            sum += u + comp.estimate().delay_s;
        }
        let moved = comp.estimate() != initial;
        comp.reset();
        assert_eq!(allocation::count() - before, 0, "{kind:?}");
        assert!(sum.is_finite());
        // The adaptive compensator did re-estimate in the loop.
        assert_eq!(moved, kind == CompensationKind::Ats, "{kind:?}");
    }
}
