//! One simulated CANopen node: its object dictionary, SDO server, NMT state,
//! heartbeat producer and consumer, EMCY producer and error history, PDOs and
//! the link-level fault injections (drops, latency, silence, no heartbeat, no
//! TPDOs), around the device application (`App`: a CiA 402 axis or the CiA 404
//! force / pressure node). Driven by the rig at its internal steps; nothing here
//! allocates after construction.

use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

use super::access::{Access, Effects, INJECTION};
use super::axis::AxisApp;
use super::forces::ForceApp;
use super::queue::FrameRing;
use super::InjectionKind;
use crate::canopen::emcy::{error_register, Emcy};
use crate::canopen::nmt::{boot_up_frame, HeartbeatProducer, NmtCommand, NmtState};
use crate::canopen::od::{Entry, ObjectDictionary};
use crate::canopen::pdo::{PdoComm, PdoDirection, PdoMapping, COB_ID_INVALID};
use crate::canopen::sdo::{AbortCode, ObjectAccess, SdoServer};
use crate::canopen::{cob, NodeId};
use crate::protocol::Frame;
use crate::simdev::{Plant, MAX_ADDED_LATENCY_S};

/// PDOs per direction the nodes may have (the EDS decides how many exist).
pub(super) const MAX_PDOS: usize = 4;

/// Frames one node may hold back for their latency: more than a 1 Mbit/s bus
/// carries in the longest latency (about 2 100 frames in 100 ms).
const TX_CAPACITY: usize = 4096;

/// Seed of each node's drop stream, combined with the `[simdev]` seed and the
/// node id; the plant's noise stream is separate, so drops never change it.
const STREAM_DROP: u64 = 0x636F_6472_6F70_0000;

/// Tolerance on times computed as n * period by a caller.
pub(super) const TIME_TOL_S: f64 = 1e-9;

/// The EMCY error codes the simulated nodes send.
pub mod emcy_code {
    /// Heartbeat of the master lost (CiA 301).
    pub const HEARTBEAT: u16 = 0x8130;
    /// RPDO shorter than its mapping, not processed (CiA 301).
    pub const RPDO_LENGTH: u16 = 0x8210;
    /// RPDO longer than its mapping, not processed (CiA 301: PDO length exceeded).
    pub const RPDO_LENGTH_EXCEEDED: u16 = 0x8220;
    /// No RPDO within the `[simdev]` watchdog while operation enabled (CiA 301).
    pub const RPDO_TIMEOUT: u16 = 0x8250;
    /// Following error (CiA 402).
    pub const FOLLOWING_ERROR: u16 = 0x8611;
    /// Manufacturer: a target beyond the software position limits 0x607D.
    pub const TRAVEL_LIMIT: u16 = 0xFF01;
    /// Manufacturer: the load cell's raw reading beyond its range.
    pub const FORCE_OVERLOAD: u16 = 0xFF02;
}

/// Active error conditions of a node (what keeps 0x1001 set).
pub(super) mod errors {
    /// The drive is in fault (axes; cleared by a successful fault reset).
    pub const FAULT: u8 = 1 << 0;
    /// The master's heartbeat is lost (cleared when it comes back).
    pub const HEARTBEAT: u8 = 1 << 1;
    /// An RPDO of the wrong length came (cleared by the next right one).
    pub const PDO_LENGTH: u8 = 1 << 2;
    /// An injected warning (cleared by writing 0 to 0x2100 sub 8).
    pub const INJECTED: u8 = 1 << 3;
    /// The conditions shown as the statusword's warning bit.
    pub const WARNINGS: u8 = PDO_LENGTH | INJECTED;
}

/// The error register bits (besides generic) an error code sets.
pub(super) const fn register_class(code: u16) -> u8 {
    match code {
        0x8611 => error_register::DEVICE_PROFILE,
        0x8100..=0x82FF => error_register::COMMUNICATION,
        0x2000..=0x2FFF => error_register::CURRENT,
        0x3000..=0x3FFF => error_register::VOLTAGE,
        0x4000..=0x4FFF => error_register::TEMPERATURE,
        0xFF00..=0xFFFF => error_register::MANUFACTURER,
        _ => 0,
    }
}

/// Counters of one node.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NodeStats {
    /// Frames addressed to the node (NMT, SYNC, its SDO requests and RPDOs, the
    /// consumed heartbeat) that it handled.
    pub frames_handled: u64,
    /// Of those, dropped by the drop injection before the node saw them.
    pub rx_dropped: u64,
    /// Frames the node produced and the drop injection or silence discarded.
    pub tx_dropped: u64,
    /// Frames lost on a full transmit buffer (never expected).
    pub tx_overflow: u64,
    /// EMCY frames sent (error resets included).
    pub emcy_sent: u64,
    /// TPDOs sent.
    pub tpdos_sent: u64,
    /// RPDOs applied to the dictionary.
    pub rpdos_applied: u64,
}

/// The link-level injections of 0x2100 (sub 1, 2, 5, 6, 7).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(super) struct LinkInjection {
    /// Probability of dropping each frame, both directions.
    pub drop_p: f64,
    /// Latency added to every sent frame (s).
    pub latency_s: f64,
    /// Nothing is sent.
    pub silence: bool,
    /// No heartbeat.
    pub no_heartbeat: bool,
    /// No TPDO.
    pub no_tpdos: bool,
}

impl LinkInjection {
    fn from_od(od: &ObjectDictionary) -> LinkInjection {
        let u8_at = |sub| od.u8(INJECTION, sub).unwrap_or(0) != 0;
        let ppm = od.u32(INJECTION, 1).unwrap_or(0);
        let us = od.u32(INJECTION, 2).unwrap_or(0);
        LinkInjection {
            drop_p: (ppm as f64 / 1e6).clamp(0.0, 1.0),
            latency_s: (us as f64 * 1e-6).clamp(0.0, MAX_ADDED_LATENCY_S),
            silence: u8_at(5),
            no_heartbeat: u8_at(6),
            no_tpdos: u8_at(7),
        }
    }
}

/// The heartbeat consumer of 0x1016 sub 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Consumer {
    /// 0x1016 sub 1 as configured: producer node << 16 | time (ms).
    cfg: u32,
    /// The producer's last heartbeat (monitoring starts with the first one).
    last_s: Option<f64>,
    /// The heartbeat timed out and has not come back.
    pub lost: bool,
}

impl Consumer {
    const fn new(cfg: u32) -> Consumer {
        Consumer {
            cfg,
            last_s: None,
            lost: false,
        }
    }

    /// The producer's COB-ID, when the consumer is configured.
    fn producer_cob(&self) -> Option<u16> {
        let node = ((self.cfg >> 16) & 0xFF) as u8;
        let node = NodeId::new(node)?;
        (self.time_s() > 0.0).then(|| cob::heartbeat(node))
    }

    fn time_s(&self) -> f64 {
        (self.cfg & 0xFFFF) as f64 / 1e3
    }

    /// The heartbeat has just timed out at `t_s`.
    fn times_out(&self, t_s: f64) -> bool {
        self.producer_cob().is_some()
            && !self.lost
            && self
                .last_s
                .is_some_and(|last| t_s - last > self.time_s() + TIME_TOL_S)
    }
}

/// Per TPDO: SYNCs counted, the last data sent (transmission type 0) and the
/// next event-timer time (types 254/255; NaN: not scheduled).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Tpdo {
    syncs: u8,
    last: Option<([u8; 8], usize)>,
    next_event_s: f64,
}

const TPDO_IDLE: Tpdo = Tpdo {
    syncs: 0,
    last: None,
    next_event_s: f64::NAN,
};

/// The communication side of a node: everything but the dictionary and the
/// application, so that the application can be handed both.
#[derive(Debug, Clone)]
pub(super) struct Comm {
    /// The node id.
    pub id: NodeId,
    /// The NMT state.
    pub nmt: NmtState,
    sdo: SdoServer,
    hb: HeartbeatProducer,
    hb_ms: u16,
    /// The master's heartbeat as consumed.
    pub consumer: Consumer,
    tpdo: [Tpdo; MAX_PDOS],
    rpdo_pending: [Option<([u8; 8], usize)>; MAX_PDOS],
    /// When the last RPDO of the right length arrived (s).
    pub last_rpdo_s: Option<f64>,
    /// The link injections in force.
    pub inj: LinkInjection,
    rng: Xoshiro256PlusPlus,
    tx: FrameRing,
    /// Active error conditions (`errors::*`).
    pub errors: u8,
    register: u8,
    /// Counters.
    pub stats: NodeStats,
}

impl Comm {
    fn new(id: NodeId, od: &ObjectDictionary, seed: u64) -> Comm {
        Comm {
            id,
            nmt: NmtState::PreOperational,
            sdo: SdoServer::new(id),
            hb: HeartbeatProducer::new(id, 0.0),
            hb_ms: 0,
            consumer: Consumer::new(0),
            tpdo: [TPDO_IDLE; MAX_PDOS],
            rpdo_pending: [None; MAX_PDOS],
            last_rpdo_s: None,
            inj: LinkInjection::from_od(od),
            rng: Xoshiro256PlusPlus::seed_from_u64(
                seed ^ STREAM_DROP ^ (u64::from(id.get()) << 40),
            ),
            tx: FrameRing::with_capacity(TX_CAPACITY),
            errors: 0,
            register: 0,
            stats: NodeStats::default(),
        }
    }

    fn chance_drop(&mut self) -> bool {
        let p = self.inj.drop_p;
        p > 0.0 && self.rng.random::<f64>() < p
    }

    /// Queues `frame`, produced at `t_s`, through the injections.
    pub fn send(&mut self, t_s: f64, frame: Frame) {
        if self.inj.silence || self.chance_drop() {
            self.stats.tx_dropped += 1;
            return;
        }
        if !self.tx.push((t_s + self.inj.latency_s, frame)) {
            self.stats.tx_overflow += 1;
        }
    }

    /// The release time of the oldest frame waiting.
    pub fn next_release_s(&self) -> Option<f64> {
        self.tx.peek().map(|(t, _)| *t)
    }

    /// The oldest frame waiting, if it may leave by `now_s`; a frame released
    /// while the node is silent is discarded (`None` with `true`).
    pub fn pop_due(&mut self, now_s: f64) -> Option<Option<Frame>> {
        let &(release_s, _) = self.tx.peek()?;
        // A NaN release time is released, so it cannot block the queue.
        if release_s > now_s + TIME_TOL_S {
            return None;
        }
        let (_, frame) = self.tx.pop()?;
        if self.inj.silence {
            self.stats.tx_dropped += 1;
            return Some(None);
        }
        Some(Some(frame))
    }

    /// Raises EMCY `code` at `t_s`: the error register (0x1001) gets the generic
    /// bit and `class`, 0x603F (where it exists) the code, 0x1003 a new newest
    /// entry, and the EMCY goes out (not in STOPPED, not with 0x1014 invalid).
    pub fn emcy(&mut self, od: &mut ObjectDictionary, t_s: f64, code: u16, class: u8) {
        self.register |= error_register::GENERIC | class;
        let _ = od.set_value_unchecked(0x1001, 0, &[self.register]);
        let _ = od.set_value_unchecked(0x603F, 0, &code.to_le_bytes());
        push_history(od, code);
        self.send_emcy(od, t_s, Emcy::new(code, self.register));
    }

    fn send_emcy(&mut self, od: &ObjectDictionary, t_s: f64, e: Emcy) {
        if self.nmt == NmtState::Stopped {
            return;
        }
        let cob_id = od.u32(0x1014, 0).unwrap_or(u32::from(cob::emcy(self.id)));
        if cob_id & COB_ID_INVALID != 0 {
            return;
        }
        if let Some(f) = Frame::new((cob_id & 0x7FF) as u16, &e.to_bytes()) {
            self.stats.emcy_sent += 1;
            self.send(t_s, f);
        }
    }

    /// Every error gone: 0x1001 and 0x603F cleared, EMCY error reset sent.
    pub fn error_reset(&mut self, od: &mut ObjectDictionary, t_s: f64) {
        self.errors = 0;
        self.register = 0;
        let _ = od.set_value_unchecked(0x1001, 0, &[0]);
        let _ = od.set_value_unchecked(0x603F, 0, &[0, 0]);
        self.send_emcy(od, t_s, Emcy::error_reset(0));
    }

    /// Sends the error reset once the last active error is gone.
    pub fn clear_error(&mut self, od: &mut ObjectDictionary, t_s: f64, error: u8) {
        if self.errors & error == 0 {
            return;
        }
        self.errors &= !error;
        if self.errors == 0 && self.register != 0 {
            self.error_reset(od, t_s);
        }
    }

    /// Forgets everything of the communication state (a reset).
    fn reset(&mut self, od: &ObjectDictionary) {
        self.sdo.reset();
        self.hb = HeartbeatProducer::new(self.id, 0.0);
        self.hb_ms = 0;
        self.consumer = Consumer::new(0);
        self.tpdo = [TPDO_IDLE; MAX_PDOS];
        self.rpdo_pending = [None; MAX_PDOS];
        self.last_rpdo_s = None;
        self.inj = LinkInjection::from_od(od);
        self.tx.clear();
    }
}

/// Adds `code` as the newest entry of the pre-defined error field 0x1003
/// (where the node has it): sub 1 newest, older ones moved down, sub 0 the
/// count up to the number of entries.
fn push_history(od: &mut ObjectDictionary, code: u16) {
    let Ok(count) = od.u8(0x1003, 0) else {
        return;
    };
    let mut depth = 0u8;
    while depth < u8::MAX && od.get(0x1003, depth + 1).is_some() {
        depth += 1;
    }
    if depth == 0 {
        return;
    }
    for s in (2..=depth).rev() {
        if let Ok(v) = od.u32(0x1003, s - 1) {
            let _ = od.set_value_unchecked(0x1003, s, &v.to_le_bytes());
        }
    }
    let _ = od.set_value_unchecked(0x1003, 1, &u32::from(code).to_le_bytes());
    let _ = od.set_value_unchecked(0x1003, 0, &[count.saturating_add(1).min(depth)]);
}

/// The device application behind a node.
#[derive(Debug, Clone)]
pub(super) enum App {
    /// A CiA 402 axis.
    Axis(AxisApp),
    /// The CiA 404 force / pressure node.
    Forces(ForceApp),
}

/// What a received frame is to a node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Nmt(NmtCommand),
    Sync,
    Sdo,
    Heartbeat,
    Rpdo(u8),
}

/// One simulated node.
#[derive(Debug, Clone)]
pub(super) struct Node {
    /// The node's dictionary.
    pub od: ObjectDictionary,
    /// Its communication state.
    pub comm: Comm,
    /// Its application.
    pub app: App,
    /// The communication entries (0x1000..=0x1FFF) a reset communication restores.
    comm_entries: Vec<(u16, u8)>,
}

/// Restores one entry's default without allocating for a fixed-size value.
fn restore(e: &mut Entry) {
    let Entry { default, value, .. } = e;
    if value.len() == default.len() {
        value.copy_from_slice(default);
    } else {
        value.clone_from(default);
    }
}

impl Node {
    /// A node at power-on: PRE-OPERATIONAL, its boot-up queued at time 0.
    pub fn new(id: NodeId, od: ObjectDictionary, app: App, seed: u64) -> Node {
        let comm_entries = od
            .entries()
            .iter()
            .filter(|e| (0x1000..=0x1FFF).contains(&e.index))
            .map(|e| (e.index, e.sub))
            .collect();
        let mut node = Node {
            comm: Comm::new(id, &od, seed),
            od,
            app,
            comm_entries,
        };
        node.comm.send(0.0, boot_up_frame(id));
        node
    }

    /// The node id.
    pub fn id(&self) -> NodeId {
        self.comm.id
    }

    fn sync_cob(&self) -> u16 {
        (self.od.u32(0x1005, 0).unwrap_or(u32::from(cob::SYNC)) & 0x7FF) as u16
    }

    fn classify(&self, frame: &Frame) -> Option<Kind> {
        let id = frame.id();
        if id == cob::NMT {
            let (cmd, target) = NmtCommand::decode(frame)?;
            return (target.is_none() || target == Some(self.comm.id)).then_some(Kind::Nmt(cmd));
        }
        let nmt = self.comm.nmt;
        if self.comm.consumer.producer_cob() == Some(id) && frame.data().len() == 1 {
            return Some(Kind::Heartbeat);
        }
        if nmt == NmtState::Stopped {
            return None;
        }
        if id == cob::sdo_rx(self.comm.id) {
            return Some(Kind::Sdo);
        }
        if id == self.sync_cob() && frame.data().len() <= 1 {
            return Some(Kind::Sync);
        }
        if nmt == NmtState::Operational {
            for n in 0..MAX_PDOS as u8 {
                let Ok(c) = self.od.u32(PdoDirection::Receive.comm_index(n), 1) else {
                    break;
                };
                if c & COB_ID_INVALID == 0 && (c & 0x7FF) as u16 == id {
                    return Some(Kind::Rpdo(n));
                }
            }
        }
        None
    }

    /// A frame received at `t_rx_s`, handled at the step boundary `t_s`.
    pub fn on_frame(&mut self, t_rx_s: f64, t_s: f64, frame: &Frame, plant: &mut Plant) {
        let Some(kind) = self.classify(frame) else {
            return;
        };
        self.comm.stats.frames_handled += 1;
        if self.comm.chance_drop() {
            self.comm.stats.rx_dropped += 1;
            return;
        }
        match kind {
            Kind::Nmt(cmd) => self.on_nmt(cmd, t_s, plant),
            Kind::Sync => self.on_sync(t_s, plant),
            Kind::Sdo => self.on_sdo(frame, t_s, plant),
            Kind::Heartbeat => {
                self.comm.consumer.last_s = Some(t_rx_s);
                if self.comm.consumer.lost {
                    self.comm.consumer.lost = false;
                    self.comm.clear_error(&mut self.od, t_s, errors::HEARTBEAT);
                }
            }
            Kind::Rpdo(n) => self.on_rpdo(n, frame, t_rx_s, t_s, plant),
        }
    }

    fn on_nmt(&mut self, cmd: NmtCommand, t_s: f64, plant: &mut Plant) {
        match cmd {
            NmtCommand::Start => self.enter(NmtState::Operational),
            NmtCommand::Stop => self.enter(NmtState::Stopped),
            NmtCommand::EnterPreOperational => self.enter(NmtState::PreOperational),
            NmtCommand::ResetNode => self.reset(true, t_s, plant),
            NmtCommand::ResetCommunication => self.reset(false, t_s, plant),
        }
    }

    fn enter(&mut self, state: NmtState) {
        if state == self.comm.nmt {
            return;
        }
        if state == NmtState::Operational {
            self.comm.tpdo = [TPDO_IDLE; MAX_PDOS];
        } else {
            self.comm.rpdo_pending = [None; MAX_PDOS];
        }
        if state == NmtState::Stopped {
            self.comm.sdo.reset();
        }
        self.comm.nmt = state;
    }

    /// Reset node (`node`: the whole dictionary and the application) or reset
    /// communication (0x1000..=0x1FFF only), then the boot-up and PRE-OPERATIONAL.
    fn reset(&mut self, node: bool, t_s: f64, plant: &mut Plant) {
        if node {
            self.od.reset_to_defaults();
            self.comm.errors = 0;
            self.comm.register = 0;
        } else {
            for &(index, sub) in &self.comm_entries {
                if let Some(e) = self.od.get_mut(index, sub) {
                    restore(e);
                }
            }
            // The application's errors stay, and with them the register.
            self.comm.errors &= !(errors::HEARTBEAT | errors::PDO_LENGTH);
            if self.comm.errors == 0 {
                self.comm.register = 0;
            }
            let _ = self
                .od
                .set_value_unchecked(0x1001, 0, &[self.comm.register]);
        }
        self.comm.reset(&self.od);
        if node {
            match &mut self.app {
                App::Axis(a) => a.reset(&self.od, plant),
                App::Forces(f) => f.reset(&self.od),
            }
        }
        self.comm.nmt = NmtState::PreOperational;
        self.comm.send(t_s, boot_up_frame(self.comm.id));
    }

    /// Writes the process values (statusword, actual values, measurements) into
    /// the dictionary from the plant.
    fn sample(&mut self, plant: &Plant) {
        match &mut self.app {
            App::Axis(a) => a.sample(&mut self.od, plant, self.comm.errors),
            App::Forces(f) => f.sample(&mut self.od, plant),
        }
    }

    fn apply_outputs(&mut self, t_s: f64, plant: &mut Plant) {
        if let App::Axis(a) = &mut self.app {
            a.apply_outputs(&mut self.od, &mut self.comm, plant, t_s);
        }
    }

    /// SYNC: sample, send the synchronous TPDOs due, then apply the RPDOs
    /// received since the previous SYNC (PDOs only in OPERATIONAL).
    fn on_sync(&mut self, t_s: f64, plant: &mut Plant) {
        self.sample(plant);
        if self.comm.nmt != NmtState::Operational {
            return;
        }
        for n in 0..MAX_PDOS {
            let Ok(c) = PdoComm::read_from(&self.od, PdoDirection::Transmit, n as u8) else {
                break;
            };
            if !c.is_valid() {
                continue;
            }
            let tp = &mut self.comm.tpdo[n];
            let due = match c.transmission_type {
                0 => Some(true),
                every @ 1..=240 => {
                    tp.syncs = tp.syncs.saturating_add(1);
                    (tp.syncs >= every).then(|| {
                        tp.syncs = 0;
                        false
                    })
                }
                _ => None,
            };
            if let Some(only_changed) = due {
                self.send_tpdo(n, c.can_id(), only_changed, t_s);
            }
        }
        let mut applied = false;
        for n in 0..MAX_PDOS {
            if let Some((data, len)) = self.comm.rpdo_pending[n].take() {
                applied |= self.unpack_rpdo(n as u8, &data[..len]);
            }
        }
        if applied {
            self.apply_outputs(t_s, plant);
        }
    }

    /// Packs TPDO `n` from the dictionary as it is and sends it (`only_changed`:
    /// transmission type 0, only when the data differ from the last sent).
    fn send_tpdo(&mut self, n: usize, can_id: u16, only_changed: bool, t_s: f64) {
        let Ok(m) = PdoMapping::read_from(&self.od, PdoDirection::Transmit, n as u8) else {
            return;
        };
        let Ok(packed) = m.pack_from(&self.od) else {
            return;
        };
        let tp = &mut self.comm.tpdo[n];
        if only_changed && tp.last == Some(packed) {
            return;
        }
        tp.last = Some(packed);
        if self.comm.inj.no_tpdos {
            return;
        }
        if let Some(f) = Frame::new(can_id, &packed.0[..packed.1]) {
            self.comm.stats.tpdos_sent += 1;
            self.comm.send(t_s, f);
        }
    }

    fn unpack_rpdo(&mut self, n: u8, data: &[u8]) -> bool {
        let ok = PdoMapping::read_from(&self.od, PdoDirection::Receive, n)
            .is_ok_and(|m| m.unpack_into(data, &mut self.od).is_ok());
        if ok {
            self.comm.stats.rpdos_applied += 1;
        }
        ok
    }

    fn on_rpdo(&mut self, n: u8, frame: &Frame, t_rx_s: f64, t_s: f64, plant: &mut Plant) {
        let Ok(m) = PdoMapping::read_from(&self.od, PdoDirection::Receive, n) else {
            return;
        };
        let data = frame.data();
        if data.len() != m.frame_len() {
            if self.comm.errors & errors::PDO_LENGTH == 0 {
                self.comm.errors |= errors::PDO_LENGTH;
                let code = if data.len() < m.frame_len() {
                    emcy_code::RPDO_LENGTH
                } else {
                    emcy_code::RPDO_LENGTH_EXCEEDED
                };
                self.comm
                    .emcy(&mut self.od, t_s, code, error_register::COMMUNICATION);
            }
            return;
        }
        self.comm.last_rpdo_s = Some(t_rx_s);
        self.comm.clear_error(&mut self.od, t_s, errors::PDO_LENGTH);
        let transmission = self
            .od
            .u8(PdoDirection::Receive.comm_index(n), 2)
            .unwrap_or(1);
        if transmission <= 240 {
            let mut buf = [0u8; 8];
            buf[..data.len()].copy_from_slice(data);
            self.comm.rpdo_pending[n as usize] = Some((buf, data.len()));
        } else if self.unpack_rpdo(n, data) {
            self.apply_outputs(t_s, plant);
        }
    }

    fn on_sdo(&mut self, frame: &Frame, t_s: f64, plant: &mut Plant) {
        self.sample(plant);
        let mut effects = Effects::default();
        let response = {
            let mut access = Access {
                od: &mut self.od,
                effects: &mut effects,
            };
            self.comm.sdo.handle(&mut access, frame)
        };
        if let Some(r) = response {
            self.comm.send(t_s, r);
        }
        self.apply_effects(effects, t_s, plant);
    }

    fn apply_effects(&mut self, effects: Effects, t_s: f64, plant: &mut Plant) {
        if effects.injection {
            self.comm.inj = LinkInjection::from_od(&self.od);
            match &mut self.app {
                App::Axis(a) => a.on_injection(&self.od, plant),
                App::Forces(f) => f.on_injection(&self.od, plant),
            }
        }
        if let Some(code) = effects.raise_emcy {
            self.raise(code, t_s, plant);
        }
        if effects.outputs {
            self.apply_outputs(t_s, plant);
        }
    }

    /// 0x2100 sub 8: raise EMCY `code` (0: clear an injected warning). On an axis
    /// any code outside 0xFF00..=0xFFFF also faults the drive.
    fn raise(&mut self, code: u16, t_s: f64, plant: &mut Plant) {
        if code == 0 {
            self.comm.clear_error(&mut self.od, t_s, errors::INJECTED);
            return;
        }
        match &mut self.app {
            App::Axis(a) if !(0xFF00..=0xFFFF).contains(&code) => {
                self.comm
                    .emcy(&mut self.od, t_s, code, register_class(code));
                a.trip_injected(&mut self.od, &mut self.comm, plant, t_s);
            }
            _ => {
                self.comm.errors |= errors::INJECTED;
                self.comm
                    .emcy(&mut self.od, t_s, code, register_class(code));
            }
        }
    }

    /// Writes 0x2100 sub `which` = `value` as an SDO download would, and acts on it.
    pub fn set_injection(
        &mut self,
        which: InjectionKind,
        value: i64,
        t_s: f64,
        plant: &mut Plant,
    ) -> Result<(), AbortCode> {
        let sub = which.sub();
        let e = self
            .od
            .get(INJECTION, sub)
            .ok_or(AbortCode::SUB_INDEX_DOES_NOT_EXIST)?;
        let size = e.data_type.size_bytes().unwrap_or(0);
        if !(1..=4).contains(&size) {
            return Err(AbortCode::GENERAL_INTERNAL_INCOMPATIBILITY);
        }
        let bits = 8 * size as u32;
        let (lo, hi) = if e.data_type.is_signed_integer() {
            (-(1i64 << (bits - 1)), (1i64 << (bits - 1)) - 1)
        } else {
            (0, (1i64 << bits) - 1)
        };
        if value < lo {
            return Err(AbortCode::VALUE_TOO_LOW);
        }
        if value > hi {
            return Err(AbortCode::VALUE_TOO_HIGH);
        }
        let bytes = value.to_le_bytes();
        let mut effects = Effects::default();
        Access {
            od: &mut self.od,
            effects: &mut effects,
        }
        .write(INJECTION, sub, &bytes[..size])?;
        self.apply_effects(effects, t_s, plant);
        Ok(())
    }

    /// After each internal step at `t_s`: heartbeat producer and consumer,
    /// event-driven TPDOs, and the application's supervision.
    pub fn periodic(&mut self, t_s: f64, plant: &mut Plant) {
        let ms = self.od.u16(0x1017, 0).unwrap_or(0);
        if ms != self.comm.hb_ms {
            self.comm.hb_ms = ms;
            self.comm.hb.set_period_s(f64::from(ms) / 1e3);
        }
        self.comm.hb.set_state(self.comm.nmt);
        if let Some(f) = self.comm.hb.due(t_s) {
            if self.comm.inj.no_heartbeat {
                self.comm.stats.tx_dropped += 1;
            } else {
                self.comm.send(t_s, f);
            }
        }

        let cfg = self.od.u32(0x1016, 1).unwrap_or(0);
        if cfg != self.comm.consumer.cfg {
            self.comm.consumer = Consumer::new(cfg);
        }
        if self.comm.consumer.times_out(t_s) {
            self.comm.consumer.lost = true;
            if self.comm.nmt == NmtState::Operational {
                self.on_master_lost(t_s, plant);
            }
        }

        if self.comm.nmt == NmtState::Operational {
            self.event_tpdos(t_s, plant);
        }
        match &mut self.app {
            App::Axis(a) => a.after_step(&mut self.od, &mut self.comm, plant, t_s),
            App::Forces(_) => {}
        }
    }

    fn event_tpdos(&mut self, t_s: f64, plant: &Plant) {
        let mut sampled = false;
        for n in 0..MAX_PDOS {
            let Ok(c) = PdoComm::read_from(&self.od, PdoDirection::Transmit, n as u8) else {
                break;
            };
            let tp = &mut self.comm.tpdo[n];
            if !c.is_valid() || c.transmission_type < 254 || c.event_timer_ms == 0 {
                tp.next_event_s = f64::NAN;
                continue;
            }
            let period_s = f64::from(c.event_timer_ms) / 1e3;
            if tp.next_event_s.is_nan() {
                tp.next_event_s = t_s + period_s;
                continue;
            }
            if t_s + TIME_TOL_S < tp.next_event_s {
                continue;
            }
            let next = tp.next_event_s + period_s;
            tp.next_event_s = if next <= t_s { t_s + period_s } else { next };
            if !sampled {
                self.sample(plant);
                sampled = true;
            }
            self.send_tpdo(n, c.can_id(), false, t_s);
        }
    }

    /// The master's heartbeat timed out while OPERATIONAL: EMCY 0x8130, the
    /// application's reaction, then the NMT state 0x1029 sub 1 asks for.
    fn on_master_lost(&mut self, t_s: f64, plant: &mut Plant) {
        self.comm.errors |= errors::HEARTBEAT;
        self.comm.emcy(
            &mut self.od,
            t_s,
            emcy_code::HEARTBEAT,
            error_register::COMMUNICATION,
        );
        if let App::Axis(a) = &mut self.app {
            a.on_master_lost(&mut self.od, &mut self.comm, plant, t_s);
        }
        match self.od.u8(0x1029, 1).unwrap_or(0) {
            1 => {}
            2 => self.enter(NmtState::Stopped),
            _ => self.enter(NmtState::PreOperational),
        }
    }
}
