//! The characterisation sweep as a test program: the stepped sines or chirp of
//! the [`excitation`], sampled at program time, roll then heave.

pub mod excitation;

use std::sync::atomic::{AtomicU64, AtomicU8, Ordering};
use std::sync::Arc;

use hisrig_drivers::device::Measurements;
use hisrig_model::signals::Motion;
use hisrig_runtime::record::topics::ProgramPosition;
use hisrig_runtime::task::{ProgramStep, TestProgram};

pub use excitation::Program;

/// What the sweep shares with the display thread (atomics only).
#[derive(Debug, Default)]
pub struct Display {
    /// 1 roll, 2 heave, 0 none.
    pub motion: AtomicU8,
    /// Frequency of the present segment, as f64 bits.
    pub freq_bits: AtomicU64,
}

/// The recorded code of a motion (`/rig/state.motion`).
pub fn motion_code(m: Motion) -> u8 {
    match m {
        Motion::Roll => 1,
        Motion::Heave => 2,
    }
}

/// The sweep as a test program: the stepped sines or chirp of [`Program`],
/// sampled at program time.
pub struct SweepProgram {
    program: Program,
    rate_hz: f64,
    display: Arc<Display>,
    /// The present motion code, segment, frequency and time into the segment.
    current: (u8, u32, f64, f64),
}

impl SweepProgram {
    /// The sweep `program` at loop rate `rate_hz`.
    pub fn new(program: Program, rate_hz: f64) -> Self {
        SweepProgram {
            program,
            rate_hz,
            display: Arc::new(Display::default()),
            current: (0, 0, 0.0, f64::NAN),
        }
    }
}

impl SweepProgram {
    /// What the display thread reads while the program runs.
    pub fn display(&self) -> Arc<Display> {
        self.display.clone()
    }
}

impl TestProgram for SweepProgram {
    type Topics = ();

    fn step(&mut self, tick: u64, _now_s: f64, _m: &Measurements) -> ProgramStep {
        let tp = tick as f64 / self.rate_hz;
        let Some(s) = self.program.sample(tp) else {
            return ProgramStep::Finished;
        };
        let st = s.signal.strokes;
        // Segments numbered across the parts, so each (motion, frequency) is one.
        let segment = (s.part * 1000 + s.signal.segment) as u32;
        // At rest (a plan's pause) no motion: its rows are in no analysed window.
        let code = s.motion.map_or(0, motion_code);
        self.current = (code, segment, s.signal.freq_hz, s.signal.segment_t_s);
        self.display.motion.store(code, Ordering::Relaxed);
        self.display
            .freq_bits
            .store(s.signal.freq_hz.to_bits(), Ordering::Relaxed);
        ProgramStep::Request([st.z_l_m, st.z_r_m])
    }

    fn position(&self, running: bool) -> ProgramPosition {
        if !running {
            return ProgramPosition::NONE;
        }
        let (motion, segment, freq_hz, segment_t_s) = self.current;
        ProgramPosition {
            motion,
            segment,
            freq_hz,
            segment_t_s,
        }
    }
}
