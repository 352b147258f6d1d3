//! NMT (network management, CiA 301 §7.2.8): node control commands, the NMT
//! states, error control frames (boot-up and heartbeat), a heartbeat consumer
//! and producer working on caller-provided times, and the SYNC frame. Nothing
//! here allocates, locks or blocks: all of it may run in the real-time loop.

use super::{cob, NodeId};
use crate::protocol::Frame;

/// An NMT node control command (first byte of a frame on COB-ID 0x000).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum NmtCommand {
    /// Start remote node: to OPERATIONAL.
    Start,
    /// Stop remote node: to STOPPED.
    Stop,
    /// Enter PRE-OPERATIONAL.
    EnterPreOperational,
    /// Reset node (application and communication).
    ResetNode,
    /// Reset communication.
    ResetCommunication,
}

impl NmtCommand {
    /// Every command, for tables and tests.
    pub const ALL: [NmtCommand; 5] = [
        NmtCommand::Start,
        NmtCommand::Stop,
        NmtCommand::EnterPreOperational,
        NmtCommand::ResetNode,
        NmtCommand::ResetCommunication,
    ];

    /// The command specifier byte.
    pub const fn byte(self) -> u8 {
        match self {
            NmtCommand::Start => 0x01,
            NmtCommand::Stop => 0x02,
            NmtCommand::EnterPreOperational => 0x80,
            NmtCommand::ResetNode => 0x81,
            NmtCommand::ResetCommunication => 0x82,
        }
    }

    /// The command with specifier `byte`, if there is one.
    pub const fn from_byte(byte: u8) -> Option<NmtCommand> {
        match byte {
            0x01 => Some(NmtCommand::Start),
            0x02 => Some(NmtCommand::Stop),
            0x80 => Some(NmtCommand::EnterPreOperational),
            0x81 => Some(NmtCommand::ResetNode),
            0x82 => Some(NmtCommand::ResetCommunication),
            _ => None,
        }
    }

    /// A short name ("start", "reset node", ...).
    pub const fn name(self) -> &'static str {
        match self {
            NmtCommand::Start => "start",
            NmtCommand::Stop => "stop",
            NmtCommand::EnterPreOperational => "enter pre-operational",
            NmtCommand::ResetNode => "reset node",
            NmtCommand::ResetCommunication => "reset communication",
        }
    }

    /// The NMT frame (COB-ID 0x000, 2 bytes) sending this command to `target`,
    /// or to all nodes when `target` is `None` (node byte 0).
    pub fn frame(self, target: Option<NodeId>) -> Frame {
        let node = target.map_or(0, NodeId::get);
        Frame::new(cob::NMT, &[self.byte(), node]).expect("a 2-byte frame on 0x000 is valid")
    }

    /// Decodes an NMT frame: the command and its target (`None` = all nodes).
    /// `None` for frames on another COB-ID, of another length than 2, with an
    /// unknown command or a node byte above 127.
    pub fn decode(frame: &Frame) -> Option<(NmtCommand, Option<NodeId>)> {
        match (frame.id(), frame.data()) {
            (cob::NMT, &[cs, node]) => {
                let cmd = NmtCommand::from_byte(cs)?;
                match node {
                    0 => Some((cmd, None)),
                    n => Some((cmd, Some(NodeId::new(n)?))),
                }
            }
            _ => None,
        }
    }

    /// The state a node enters on this command (after boot-up for the resets).
    pub const fn next_state(self) -> NmtState {
        match self {
            NmtCommand::Start => NmtState::Operational,
            NmtCommand::Stop => NmtState::Stopped,
            NmtCommand::EnterPreOperational
            | NmtCommand::ResetNode
            | NmtCommand::ResetCommunication => NmtState::PreOperational,
        }
    }
}

/// An NMT state as reported in error control frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum NmtState {
    /// Boot-up (sent once after initialisation; the node is then PRE-OPERATIONAL).
    BootUp,
    /// STOPPED.
    Stopped,
    /// OPERATIONAL.
    Operational,
    /// PRE-OPERATIONAL.
    PreOperational,
}

impl NmtState {
    /// Every state, for tables and tests.
    pub const ALL: [NmtState; 4] = [
        NmtState::BootUp,
        NmtState::Stopped,
        NmtState::Operational,
        NmtState::PreOperational,
    ];

    /// The state with code `byte` (0x00, 0x04, 0x05, 0x7F), if there is one.
    pub const fn from_byte(byte: u8) -> Option<NmtState> {
        match byte {
            0x00 => Some(NmtState::BootUp),
            0x04 => Some(NmtState::Stopped),
            0x05 => Some(NmtState::Operational),
            0x7F => Some(NmtState::PreOperational),
            _ => None,
        }
    }

    /// The state code.
    pub const fn byte(self) -> u8 {
        match self {
            NmtState::BootUp => 0x00,
            NmtState::Stopped => 0x04,
            NmtState::Operational => 0x05,
            NmtState::PreOperational => 0x7F,
        }
    }

    /// The name as CiA 301 writes it ("OPERATIONAL", ...).
    pub const fn name(self) -> &'static str {
        match self {
            NmtState::BootUp => "BOOT-UP",
            NmtState::Stopped => "STOPPED",
            NmtState::Operational => "OPERATIONAL",
            NmtState::PreOperational => "PRE-OPERATIONAL",
        }
    }
}

impl std::fmt::Display for NmtState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The heartbeat frame of `node` in `state` (COB-ID 0x700 + id, 1 byte).
pub fn heartbeat_frame(node: NodeId, state: NmtState) -> Frame {
    Frame::new(cob::heartbeat(node), &[state.byte()]).expect("a 1-byte frame on 0x7xx is valid")
}

/// The boot-up frame of `node` (COB-ID 0x700 + id, one byte 0x00).
pub fn boot_up_frame(node: NodeId) -> Frame {
    heartbeat_frame(node, NmtState::BootUp)
}

/// Decodes an error control frame (boot-up, heartbeat, or a node guarding
/// response, whose toggle bit 7 is ignored): the sender and its state. `None`
/// for frames on other COB-IDs, of another length than 1 or with an unknown
/// state code.
pub fn decode_error_control(frame: &Frame) -> Option<(NodeId, NmtState)> {
    let id = frame.id();
    if !(0x701..=0x77F).contains(&id) {
        return None;
    }
    let node = NodeId::new((id - 0x700) as u8)?;
    match frame.data() {
        &[b] => Some((node, NmtState::from_byte(b & 0x7F)?)),
        _ => None,
    }
}

/// The SYNC frame (COB-ID 0x080, no data).
pub fn sync_frame() -> Frame {
    Frame::new(cob::SYNC, &[]).expect("an empty frame on 0x080 is valid")
}

/// A SYNC frame carrying the synchronous counter (CiA 301: 1..=240, set by
/// 0x1019; the value is sent as given).
pub fn sync_frame_with_counter(counter: u8) -> Frame {
    Frame::new(cob::SYNC, &[counter]).expect("a 1-byte frame on 0x080 is valid")
}

/// Decodes a SYNC frame on the default COB-ID: `Some(None)` without counter,
/// `Some(Some(counter))` with one, `None` for anything else.
pub fn decode_sync(frame: &Frame) -> Option<Option<u8>> {
    match (frame.id(), frame.data()) {
        (cob::SYNC, &[]) => Some(None),
        (cob::SYNC, &[c]) => Some(Some(c)),
        _ => None,
    }
}

/// What a heartbeat consumer knows about one node.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HeartbeatStatus {
    /// Nothing received and not expected yet (monitoring starts with the first
    /// heartbeat, or with [`HeartbeatConsumer::expect`]).
    NotMonitored,
    /// Monitored since [`HeartbeatConsumer::expect`], no heartbeat yet, still
    /// within the limit.
    Expected {
        /// Seconds since monitoring started.
        age_s: f64,
    },
    /// The last heartbeat is within the limit.
    Alive {
        /// The state it reported.
        state: NmtState,
        /// Seconds since it arrived.
        age_s: f64,
    },
    /// Nothing within the limit.
    TimedOut {
        /// The last state reported, if any heartbeat arrived at all.
        last_state: Option<NmtState>,
        /// Seconds since the last heartbeat (or since monitoring started).
        age_s: f64,
    },
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Slot {
    /// Time of the last heartbeat (or of `expect`); NaN = not monitored.
    last_s: f64,
    state: Option<NmtState>,
    boot_ups: u32,
}

const EMPTY_SLOT: Slot = Slot {
    last_s: f64::NAN,
    state: None,
    boot_ups: 0,
};

/// Heartbeat consumer (CiA 301 object 0x1016): per node the time of the last
/// heartbeat and the state it reported, on times the caller provides (seconds
/// on any monotonic clock, best the kernel receive timestamps). A fixed table
/// of all 127 node ids: no allocation, so it may run in the real-time loop.
#[derive(Debug, Clone)]
pub struct HeartbeatConsumer {
    slots: [Slot; 128],
}

impl Default for HeartbeatConsumer {
    fn default() -> Self {
        Self::new()
    }
}

impl HeartbeatConsumer {
    /// A consumer that monitors nothing yet.
    pub const fn new() -> HeartbeatConsumer {
        HeartbeatConsumer {
            slots: [EMPTY_SLOT; 128],
        }
    }

    /// Feeds one received frame: when it is an error control frame, records it
    /// at `now_s` and returns the sender and state; other frames return `None`.
    pub fn on_frame(&mut self, frame: &Frame, now_s: f64) -> Option<(NodeId, NmtState)> {
        let (node, state) = decode_error_control(frame)?;
        self.record(node, state, now_s);
        Some((node, state))
    }

    /// Records a heartbeat of `node` in `state` at `now_s`.
    pub fn record(&mut self, node: NodeId, state: NmtState, now_s: f64) {
        let slot = &mut self.slots[node.get() as usize];
        slot.last_s = now_s;
        slot.state = Some(state);
        if state == NmtState::BootUp {
            slot.boot_ups = slot.boot_ups.saturating_add(1);
        }
    }

    /// Starts monitoring `node` at `now_s` without a heartbeat yet, so that a
    /// node that never sends one times out too. Keeps a state already known.
    pub fn expect(&mut self, node: NodeId, now_s: f64) {
        self.slots[node.get() as usize].last_s = now_s;
    }

    /// Stops monitoring `node` and forgets what was known about it.
    pub fn forget(&mut self, node: NodeId) {
        self.slots[node.get() as usize] = EMPTY_SLOT;
    }

    /// The last state `node` reported.
    pub fn state(&self, node: NodeId) -> Option<NmtState> {
        self.slots[node.get() as usize].state
    }

    /// When the last heartbeat of `node` arrived (or monitoring started).
    pub fn last_seen_s(&self, node: NodeId) -> Option<f64> {
        let t = self.slots[node.get() as usize].last_s;
        (!t.is_nan()).then_some(t)
    }

    /// How many boot-up frames `node` sent (a node that reboots unasked sends one).
    pub fn boot_ups(&self, node: NodeId) -> u32 {
        self.slots[node.get() as usize].boot_ups
    }

    /// The status of `node` at `now_s` with heartbeat time `limit_s`. A clock
    /// that went backwards counts as age 0; a heartbeat exactly `limit_s` old
    /// is still alive.
    pub fn status(&self, node: NodeId, now_s: f64, limit_s: f64) -> HeartbeatStatus {
        let slot = &self.slots[node.get() as usize];
        if slot.last_s.is_nan() {
            return HeartbeatStatus::NotMonitored;
        }
        let age_s = (now_s - slot.last_s).max(0.0);
        match slot.state {
            Some(state) if age_s <= limit_s => HeartbeatStatus::Alive { state, age_s },
            None if age_s <= limit_s => HeartbeatStatus::Expected { age_s },
            last_state => HeartbeatStatus::TimedOut { last_state, age_s },
        }
    }

    /// True when `node` is monitored and its last heartbeat (or the start of
    /// monitoring) is older than `limit_s` at `now_s`.
    pub fn timed_out(&self, node: NodeId, now_s: f64, limit_s: f64) -> bool {
        matches!(
            self.status(node, now_s, limit_s),
            HeartbeatStatus::TimedOut { .. }
        )
    }
}

/// Heartbeat producer (CiA 301 object 0x1017): a frame every `period_s`
/// seconds on caller-provided times. No allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeartbeatProducer {
    node: NodeId,
    period_s: f64,
    state: NmtState,
    next_s: Option<f64>,
}

impl HeartbeatProducer {
    /// A producer for `node` every `period_s` seconds (0 or less, or NaN:
    /// disabled), reporting PRE-OPERATIONAL until told otherwise.
    pub fn new(node: NodeId, period_s: f64) -> HeartbeatProducer {
        HeartbeatProducer {
            node,
            period_s,
            state: NmtState::PreOperational,
            next_s: None,
        }
    }

    /// The node it speaks for.
    pub fn node(&self) -> NodeId {
        self.node
    }

    /// The period in seconds.
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// Changes the period (0 disables); the next heartbeat is due at once.
    pub fn set_period_s(&mut self, period_s: f64) {
        self.period_s = period_s;
        self.next_s = None;
    }

    /// The state reported from now on.
    pub fn set_state(&mut self, state: NmtState) {
        self.state = state;
    }

    /// The state reported.
    pub fn state(&self) -> NmtState {
        self.state
    }

    /// The boot-up frame of this node.
    pub fn boot_up(&self) -> Frame {
        boot_up_frame(self.node)
    }

    /// The heartbeat to send at `now_s`, if one is due: the first call sends
    /// at once, then one every period without drift; after a stall longer than
    /// a period it sends one and restarts the schedule from `now_s`.
    pub fn due(&mut self, now_s: f64) -> Option<Frame> {
        // NaN periods and times compare false: disabled.
        if self.period_s.is_nan() || self.period_s <= 0.0 || now_s.is_nan() {
            return None;
        }
        match self.next_s {
            Some(next) if now_s < next => None,
            Some(next) => {
                let after = next + self.period_s;
                self.next_s = Some(if after <= now_s {
                    now_s + self.period_s
                } else {
                    after
                });
                Some(heartbeat_frame(self.node, self.state))
            }
            None => {
                self.next_s = Some(now_s + self.period_s);
                Some(heartbeat_frame(self.node, self.state))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn n(id: u8) -> NodeId {
        NodeId::new(id).unwrap()
    }

    #[test]
    fn nmt_commands_encode_and_decode() {
        for cmd in NmtCommand::ALL {
            for target in [None, Some(n(1)), Some(n(127))] {
                let f = cmd.frame(target);
                assert_eq!(f.id(), 0x000);
                assert_eq!(f.data(), &[cmd.byte(), target.map_or(0, |t| t.get())]);
                assert_eq!(NmtCommand::decode(&f), Some((cmd, target)));
            }
            assert_eq!(NmtCommand::from_byte(cmd.byte()), Some(cmd));
        }
        assert_eq!(NmtCommand::Start.frame(Some(n(5))).data(), &[0x01, 5]);
        assert_eq!(
            NmtCommand::ResetCommunication.frame(None).data(),
            &[0x82, 0]
        );
        // Wrong id, length, command or node byte.
        assert_eq!(
            NmtCommand::decode(&Frame::new(0x001, &[1, 0]).unwrap()),
            None
        );
        assert_eq!(NmtCommand::decode(&Frame::new(0x000, &[1]).unwrap()), None);
        assert_eq!(
            NmtCommand::decode(&Frame::new(0x000, &[1, 0, 0]).unwrap()),
            None
        );
        assert_eq!(
            NmtCommand::decode(&Frame::new(0x000, &[3, 0]).unwrap()),
            None
        );
        assert_eq!(
            NmtCommand::decode(&Frame::new(0x000, &[1, 128]).unwrap()),
            None
        );
        assert_eq!(NmtCommand::Stop.next_state(), NmtState::Stopped);
    }

    #[test]
    fn error_control_frames_round_trip() {
        for state in NmtState::ALL {
            assert_eq!(NmtState::from_byte(state.byte()), Some(state));
            for id in [1, 64, 127] {
                let f = heartbeat_frame(n(id), state);
                assert_eq!(f.id(), 0x700 + id as u16);
                assert_eq!(f.data(), &[state.byte()]);
                assert_eq!(decode_error_control(&f), Some((n(id), state)));
            }
        }
        let b = boot_up_frame(n(3));
        assert_eq!((b.id(), b.data()), (0x703, &[0u8][..]));
        assert_eq!(NmtState::PreOperational.name(), "PRE-OPERATIONAL");
        // Node guarding toggle bit is ignored.
        assert_eq!(
            decode_error_control(&Frame::new(0x702, &[0x85]).unwrap()),
            Some((n(2), NmtState::Operational))
        );
        for bad in [
            Frame::new(0x700, &[0x05]).unwrap(),
            Frame::new(0x780, &[0x05]).unwrap(),
            Frame::new(0x6FF, &[0x05]).unwrap(),
            Frame::new(0x701, &[]).unwrap(),
            Frame::new(0x701, &[0x05, 0]).unwrap(),
            Frame::new(0x701, &[0x06]).unwrap(),
        ] {
            assert_eq!(decode_error_control(&bad), None, "{bad:?}");
        }
        for b in 0..=255u8 {
            let _ = NmtState::from_byte(b);
            let _ = decode_error_control(&Frame::new(0x701, &[b]).unwrap());
        }
    }

    #[test]
    fn sync_frames() {
        let s = sync_frame();
        assert_eq!((s.id(), s.data().len()), (0x080, 0));
        assert_eq!(decode_sync(&s), Some(None));
        let c = sync_frame_with_counter(7);
        assert_eq!(c.data(), &[7]);
        assert_eq!(decode_sync(&c), Some(Some(7)));
        assert_eq!(decode_sync(&Frame::new(0x081, &[]).unwrap()), None);
        assert_eq!(decode_sync(&Frame::new(0x080, &[1, 2]).unwrap()), None);
    }

    #[test]
    fn heartbeat_consumer_times_out_on_synthetic_times() {
        let mut c = HeartbeatConsumer::new();
        let (a, b) = (n(1), n(2));
        assert_eq!(c.status(a, 0.0, 0.1), HeartbeatStatus::NotMonitored);
        assert!(!c.timed_out(a, 100.0, 0.1));

        assert_eq!(
            c.on_frame(&heartbeat_frame(a, NmtState::Operational), 10.0),
            Some((a, NmtState::Operational))
        );
        assert_eq!(c.on_frame(&sync_frame(), 10.0), None);
        assert_eq!(c.state(a), Some(NmtState::Operational));
        assert_eq!(c.last_seen_s(a), Some(10.0));
        assert!(!c.timed_out(a, 10.05, 0.1));
        assert!(!c.timed_out(a, 10.1, 0.1), "exactly at the limit is alive");
        assert!(c.timed_out(a, 10.1001, 0.1));
        match c.status(a, 10.3, 0.1) {
            HeartbeatStatus::TimedOut { last_state, age_s } => {
                assert_eq!(last_state, Some(NmtState::Operational));
                assert!((age_s - 0.3).abs() < 1e-9);
            }
            other => panic!("{other:?}"),
        }
        // A clock that went backwards is not a timeout.
        assert!(!c.timed_out(a, 9.0, 0.1));
        // A fresh heartbeat revives it.
        c.record(a, NmtState::PreOperational, 10.5);
        assert!(matches!(
            c.status(a, 10.55, 0.1),
            HeartbeatStatus::Alive {
                state: NmtState::PreOperational,
                ..
            }
        ));
        // The other node is independent; expected but silent it times out.
        assert!(!c.timed_out(b, 10.55, 0.1));
        c.expect(b, 10.0);
        assert!(matches!(
            c.status(b, 10.05, 0.1),
            HeartbeatStatus::Expected { .. }
        ));
        assert_eq!(
            c.status(b, 10.5, 0.1),
            HeartbeatStatus::TimedOut {
                last_state: None,
                age_s: 0.5
            }
        );
        // Boot-ups are counted; forget resets.
        c.on_frame(&boot_up_frame(b), 11.0);
        c.on_frame(&boot_up_frame(b), 12.0);
        assert_eq!(c.boot_ups(b), 2);
        c.forget(b);
        assert_eq!(c.boot_ups(b), 0);
        assert_eq!(c.last_seen_s(b), None);
        assert!(!c.timed_out(b, 100.0, 0.1));
    }

    #[test]
    fn heartbeat_producer_keeps_its_period() {
        // Binary-exact times keep the arithmetic exact.
        let mut p = HeartbeatProducer::new(n(127), 0.25);
        let f = p.due(5.0).unwrap();
        assert_eq!((f.id(), f.data()), (0x77F, &[0x7Fu8][..]));
        assert_eq!(p.due(5.1), None);
        p.set_state(NmtState::Operational);
        assert_eq!(p.due(5.25).unwrap().data(), &[0x05]);
        // Late by a bit: the schedule does not drift.
        assert!(p.due(5.6).is_some());
        assert_eq!(p.due(5.7), None);
        assert!(p.due(5.75).is_some());
        // Stalled for a long time: one frame, then the schedule restarts.
        assert!(p.due(9.0).is_some());
        assert_eq!(p.due(9.1), None);
        assert!(p.due(9.25).is_some());
        assert_eq!(p.boot_up().data(), &[0]);
        let mut off = HeartbeatProducer::new(n(1), 0.0);
        assert_eq!(off.due(1.0), None);
        off.set_period_s(f64::NAN);
        assert_eq!(off.due(1.0), None);
        off.set_period_s(0.5);
        assert!(off.due(1.0).is_some());
        assert_eq!(off.due(f64::NAN), None);
    }

    #[test]
    fn per_cycle_calls_do_not_allocate() {
        let mut c = HeartbeatConsumer::new();
        let mut p = HeartbeatProducer::new(n(127), 0.01);
        let hb = heartbeat_frame(n(1), NmtState::Operational);
        let before = hisrig_alloc_count::count();
        for i in 0..100 {
            let t = i as f64 * 0.001;
            c.on_frame(&hb, t);
            let _ = c.status(n(1), t, 0.1);
            let _ = c.timed_out(n(2), t, 0.1);
            let _ = p.due(t);
            let _ = decode_sync(&sync_frame());
            let _ = NmtCommand::decode(&NmtCommand::Start.frame(None));
        }
        assert_eq!(hisrig_alloc_count::count(), before);
    }
}
