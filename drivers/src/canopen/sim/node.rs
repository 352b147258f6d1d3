//! One simulated CANopen node: its object dictionary, SDO server, NMT state,
//! heartbeat producer and consumer, EMCY producer and error history, PDOs and
//! the link-level fault injections (drops, latency, silence, no heartbeat, no
//! TPDOs), around the device application (`App`: a CiA 402 axis or the CiA 404
//! force / pressure node). Driven by the rig at its internal steps; nothing here
//! allocates after construction.

use super::access::{Access, Effects, INJECTION};
use super::axis::AxisApp;
use super::comm::*;
use super::forces::ForceApp;
use super::InjectionKind;
use crate::canopen::emcy::error_register;
use crate::canopen::nmt::{boot_up_frame, NmtCommand, NmtState};
use crate::canopen::od::{Entry, ObjectDictionary};
use crate::canopen::pdo::{PdoComm, PdoDirection, PdoMapping, COB_ID_INVALID};
use crate::canopen::sdo::{AbortCode, ObjectAccess};
use crate::canopen::{cob, NodeId};
use crate::protocol::Frame;
use crate::simdev::Plant;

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
