//! The communication side every simulated node shares: its NMT-level state,
//! heartbeat producer and consumer, EMCY producer and error history, PDO
//! buffers and the link-level fault injections (drops, latency, silence, no
//! heartbeat, no TPDOs). The device applications (`axis`, `forces`) raise their
//! errors through it; `node` ties it to the application.

use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};

use super::access::INJECTION;
use super::queue::FrameRing;
use crate::canopen::emcy::{error_register, Emcy};
use crate::canopen::nmt::{HeartbeatProducer, NmtState};
use crate::canopen::od::ObjectDictionary;
use crate::canopen::pdo::COB_ID_INVALID;
use crate::canopen::sdo::SdoServer;
use crate::canopen::{cob, NodeId};
use crate::protocol::Frame;
use crate::simdev::MAX_ADDED_LATENCY_S;

/// PDOs per direction the nodes may have (the EDS decides how many exist).
pub(super) const MAX_PDOS: usize = 4;

/// Frames one node may hold back for their latency: more than a 1 Mbit/s bus
/// carries in the longest latency (about 2 100 frames in 100 ms).
pub(super) const TX_CAPACITY: usize = 4096;

/// Seed of each node's drop stream, combined with the `[simdev]` seed and the
/// node id; the plant's noise stream is separate, so drops never change it.
pub(super) const STREAM_DROP: u64 = 0x636F_6472_6F70_0000;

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
    pub(super) fn from_od(od: &ObjectDictionary) -> LinkInjection {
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
    pub(super) cfg: u32,
    /// The producer's last heartbeat (monitoring starts with the first one).
    pub(super) last_s: Option<f64>,
    /// The heartbeat timed out and has not come back.
    pub lost: bool,
}

impl Consumer {
    pub(super) const fn new(cfg: u32) -> Consumer {
        Consumer {
            cfg,
            last_s: None,
            lost: false,
        }
    }

    /// The producer's COB-ID, when the consumer is configured.
    pub(super) fn producer_cob(&self) -> Option<u16> {
        let node = ((self.cfg >> 16) & 0xFF) as u8;
        let node = NodeId::new(node)?;
        (self.time_s() > 0.0).then(|| cob::heartbeat(node))
    }

    pub(super) fn time_s(&self) -> f64 {
        (self.cfg & 0xFFFF) as f64 / 1e3
    }

    /// The heartbeat has just timed out at `t_s`.
    pub(super) fn times_out(&self, t_s: f64) -> bool {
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
pub(super) struct Tpdo {
    pub(super) syncs: u8,
    pub(super) last: Option<([u8; 8], usize)>,
    pub(super) next_event_s: f64,
}

pub(super) const TPDO_IDLE: Tpdo = Tpdo {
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
    pub(super) sdo: SdoServer,
    pub(super) hb: HeartbeatProducer,
    pub(super) hb_ms: u16,
    /// The master's heartbeat as consumed.
    pub consumer: Consumer,
    pub(super) tpdo: [Tpdo; MAX_PDOS],
    pub(super) rpdo_pending: [Option<([u8; 8], usize)>; MAX_PDOS],
    /// When the last RPDO of the right length arrived (s).
    pub last_rpdo_s: Option<f64>,
    /// The link injections in force.
    pub inj: LinkInjection,
    pub(super) rng: Xoshiro256PlusPlus,
    pub(super) tx: FrameRing,
    /// Active error conditions (`errors::*`).
    pub errors: u8,
    pub(super) register: u8,
    /// Counters.
    pub stats: NodeStats,
}

impl Comm {
    pub(super) fn new(id: NodeId, od: &ObjectDictionary, seed: u64) -> Comm {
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

    pub(super) fn chance_drop(&mut self) -> bool {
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

    pub(super) fn send_emcy(&mut self, od: &ObjectDictionary, t_s: f64, e: Emcy) {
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
    pub(super) fn reset(&mut self, od: &ObjectDictionary) {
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
pub(super) fn push_history(od: &mut ObjectDictionary, code: u16) {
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
