//! The fixed-size, `Copy` record the real-time loop hands to the recorder every
//! cycle: a [`Sample`], the topics every run records and the program's own.

use super::topics::{HisPressures, HpuStatus, LoopTiming, Measured, RigState, Setpoint, TopicInfo};

/// The topics a test program records besides the ones every run does: none
/// (`()`), or its own types (the hardware-in-the-loop's `/hil/state`). Written
/// once per cycle after the rig's topics.
pub trait ProgramTopics: Copy + Default + Send + 'static {
    /// The program's topics, in channel order.
    fn topics() -> Vec<TopicInfo>;

    /// Writes the JSON message of topic `index` into `out` (cleared first);
    /// false when there is none this cycle.
    fn write_json(&self, index: usize, out: &mut Vec<u8>) -> bool;
}

impl ProgramTopics for () {
    fn topics() -> Vec<TopicInfo> {
        Vec::new()
    }

    fn write_json(&self, _: usize, _: &mut Vec<u8>) -> bool {
        false
    }
}

/// One control cycle, fixed size and `Copy`: every topic's message of the cycle.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample<X = ()> {
    /// `/rig/setpoint`.
    pub setpoint: Setpoint,
    /// `/rig/measured`.
    pub measured: Measured,
    /// `/his/pressures`.
    pub pressures: HisPressures,
    /// `/rig/state`.
    pub state: RigState,
    /// `/loop/timing`.
    pub timing: LoopTiming,
    /// `/hpu/status`, from the HPU's first status (runs that watch an HPU).
    pub hpu: Option<HpuStatus>,
    /// The program's own topics.
    pub program: X,
}

impl<X: ProgramTopics> Sample<X> {
    /// A sample of `cycle` at loop time `t_s` with every value zero (tests, and
    /// the start of what the loop fills in).
    pub fn at(cycle: u64, t_s: f64) -> Self {
        let mut s = Sample::default();
        s.stamp(cycle, t_s);
        s
    }

    /// Stamps every core topic's message with `cycle` and `t_s`.
    pub fn stamp(&mut self, cycle: u64, t_s: f64) {
        (self.setpoint.cycle, self.setpoint.t_s) = (cycle, t_s);
        (self.measured.cycle, self.measured.t_s) = (cycle, t_s);
        (self.pressures.cycle, self.pressures.t_s) = (cycle, t_s);
        (self.state.cycle, self.state.t_s) = (cycle, t_s);
        (self.timing.cycle, self.timing.t_s) = (cycle, t_s);
        if let Some(h) = &mut self.hpu {
            (h.cycle, h.t_s) = (cycle, t_s);
        }
    }

    /// The cycle number.
    pub fn cycle(&self) -> u64 {
        self.setpoint.cycle
    }

    /// The loop time (s).
    pub fn t_s(&self) -> f64 {
        self.setpoint.t_s
    }
}
