//! The CANopen rig on the real-time thread: [`CanopenDevice`] implements the
//! device seam over two CiA 402 axes in cyclic synchronous position mode and an
//! optional CiA 404 force / pressure node. Each cycle `read` takes the TPDOs the
//! nodes sent on the previous SYNC (statusword, position actual, force), the
//! heartbeats and the emergencies; `write` sends the RPDOs (controlword, target
//! position, optional velocity offset), then the SYNC at which the drives apply
//! them and sample again, and the master's heartbeat. No SDO, no allocation,
//! no blocking: the start-up (`super::startup`) did everything else.

use std::time::{SystemTime, UNIX_EPOCH};

use crate::canopen::cia402::{self, Goal, Progress, Sequencer, SequencerConfig, State};
use crate::canopen::emcy::Emcy;
use crate::canopen::nmt::{self, HeartbeatConsumer, HeartbeatProducer, NmtState};
use crate::canopen::pdo::as_i64;
use crate::canopen::NodeId;
use crate::device::{
    ActuatorFeedback, Device, DeviceCommand, DeviceError, DeviceFaults, DeviceState, DeviceStatus,
    Measurements, NodeAlarm, NodeCondition, Outputs, Stamped,
};
use crate::protocol::Frame;
use crate::transport::{BusEvent, LinkAccounting, Transport};

use super::config::CanopenConfig;
use super::layout::{AxisLayout, Layout, TxField};
use super::startup::Commissioned;

/// Frames one read takes at most: a babbling bus cannot keep the loop in it.
const MAX_FRAMES_PER_READ: usize = 256;

/// The most TPDOs one node may have enabled.
const MAX_TPDOS: usize = 4;

/// What the master keeps of one node between cycles.
#[derive(Debug, Clone, Copy)]
struct NodeRt {
    id: NodeId,
    role: &'static str,
    /// SYNCs sent when each TPDO last arrived.
    tpdo_sync: [u64; MAX_TPDOS],
    /// Each TPDO is expected every this many SYNCs.
    tpdo_every: [u64; MAX_TPDOS],
    tpdo_count: usize,
    /// The latest emergency not cleared by an error reset.
    emcy: Option<Emcy>,
}

impl NodeRt {
    fn new(id: NodeId, role: &'static str, every: impl Iterator<Item = u8>) -> NodeRt {
        let mut tpdo_every = [1u64; MAX_TPDOS];
        let mut tpdo_count = 0;
        for (slot, e) in tpdo_every.iter_mut().zip(every) {
            *slot = u64::from(e.clamp(1, 240));
            tpdo_count += 1;
        }
        NodeRt {
            id,
            role,
            tpdo_sync: [0; MAX_TPDOS],
            tpdo_every,
            tpdo_count,
            emcy: None,
        }
    }

    /// The stalest TPDO's age in SYNCs beyond its own period, and that period.
    fn staleness(&self, syncs: u64) -> (u64, u64) {
        (0..self.tpdo_count)
            .map(|k| (syncs.saturating_sub(self.tpdo_sync[k]), self.tpdo_every[k]))
            .max_by_key(|(age, every)| age / every)
            .unwrap_or((0, 1))
    }
}

/// One axis's latest state.
#[derive(Debug, Clone, Copy)]
struct AxisRt {
    sequencer: Sequencer,
    statusword: Option<u16>,
    position_inc: Option<i32>,
    force_per_mille: Option<i16>,
    /// The target sent last (increments).
    target_inc: i32,
    /// The latest progress of its state machine.
    progress: Progress,
}

/// The CANopen rig reached over a transport, after start-up.
pub struct CanopenDevice<T: Transport> {
    transport: T,
    layout: Layout,
    period_s: f64,
    pdo_timeout_cycles: u64,
    heartbeat_timeout_s: f64,
    increments_per_m: [f64; 2],
    force_per_mille_n: [f64; 2],
    force_unit_n: f64,
    pressure_unit_pa: f64,
    nodes: [NodeRt; 3],
    node_count: usize,
    axes: [AxisRt; 2],
    forces_raw: [Option<i64>; 2],
    pressures_raw: [Option<i64>; 6],
    heartbeats: HeartbeatConsumer,
    master_heartbeat: HeartbeatProducer,
    /// The newest kernel receive time seen (s since the epoch): heartbeat ages
    /// are measured on the bus's own timestamps, not on this process's clock.
    bus_now_s: f64,
    syncs: u64,
    last_sync_s: Option<f64>,
    estop: bool,
    meas: Measurements,
    raw: [u64; 8],
}

fn epoch_s(t: SystemTime) -> f64 {
    t.duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

impl<T: Transport> CanopenDevice<T> {
    /// The device for a rig `start_up` commissioned, looping at `period_s`.
    pub fn new(
        transport: T,
        cfg: &CanopenConfig,
        commissioned: Commissioned,
        period_s: f64,
    ) -> CanopenDevice<T> {
        let layout = commissioned.layout;
        let roles = ["left axis", "right axis"];
        let axis_node = |i: usize, l: &AxisLayout| {
            NodeRt::new(l.node, roles[i], l.tpdos.iter().map(|p| p.every_syncs))
        };
        let mut nodes = [
            axis_node(0, &layout.axes[0]),
            axis_node(1, &layout.axes[1]),
            axis_node(1, &layout.axes[1]),
        ];
        let mut node_count = 2;
        if let Some(f) = &layout.forces {
            nodes[2] = NodeRt::new(f.node, "forces", f.tpdos.iter().map(|p| p.every_syncs));
            node_count = 3;
        }
        // Nothing expected yet: times are the bus's receive stamps, which start
        // with the first frame; a node never heard is judged in cycles (`supervise`).
        let heartbeats = HeartbeatConsumer::new();
        let master = NodeId::new(cfg.master_node_id).unwrap_or(NodeId::new(127).expect("127"));
        let mut master_heartbeat =
            HeartbeatProducer::new(master, cfg.master_heartbeat_ms as f64 / 1e3);
        master_heartbeat.set_state(NmtState::Operational);
        let axis = |i: usize| AxisRt {
            sequencer: Sequencer::new(SequencerConfig {
                step_timeout_s: cfg.state_timeout_s,
            }),
            statusword: None,
            position_inc: None,
            force_per_mille: None,
            target_inc: commissioned.start_positions[i],
            progress: Progress::Reached,
        };
        let f = cfg.force_node();
        let mut meas = Measurements::default();
        if layout.forces.as_ref().is_none_or(|f| f.pressures.is_none()) {
            meas.pressures_absent = true;
            meas.pressures_pa = [f64::NAN; 6];
        }
        CanopenDevice {
            transport,
            layout,
            period_s,
            pdo_timeout_cycles: u64::from(cfg.pdo_timeout_cycles),
            heartbeat_timeout_s: cfg.node_heartbeat_timeout_ms as f64 / 1e3,
            increments_per_m: [cfg.left.increments_per_m, cfg.right.increments_per_m],
            force_per_mille_n: commissioned.force_per_mille_n,
            force_unit_n: f.map_or(1.0, |f| f.force_unit_n),
            pressure_unit_pa: f.map_or(1.0, |f| f.pressure_unit_pa),
            nodes,
            node_count,
            axes: [axis(0), axis(1)],
            forces_raw: [None; 2],
            pressures_raw: [None; 6],
            heartbeats,
            master_heartbeat,
            bus_now_s: f64::NAN,
            syncs: 0,
            last_sync_s: None,
            estop: false,
            meas,
            raw: [0; 8],
        }
    }

    /// The CiA 402 state of each axis, as its latest statusword says.
    pub fn axis_states(&self) -> [Option<State>; 2] {
        self.axes
            .map(|a| a.statusword.and_then(State::from_statusword))
    }

    /// SYNCs sent so far.
    pub fn syncs_sent(&self) -> u64 {
        self.syncs
    }

    fn node_index(&self, id: NodeId) -> Option<usize> {
        self.nodes[..self.node_count]
            .iter()
            .position(|n| n.id == id)
    }

    /// Takes one received frame.
    fn absorb(&mut self, frame: &Frame, timestamp: SystemTime) {
        let ts = epoch_s(timestamp);
        // NaN until the first frame.
        if self.bus_now_s.is_nan() || ts > self.bus_now_s {
            self.bus_now_s = ts;
        }
        let id = frame.id();
        // Recorded by the consumer, judged in `supervise`.
        if self.heartbeats.on_frame(frame, ts).is_some() {
            self.meas.link.rx_accepted += 1;
            return;
        }
        // EMCY: 0x081..=0x0FF.
        if (0x081..=0x0FF).contains(&id) {
            if let Ok((node, e)) = Emcy::decode(frame) {
                if let Some(i) = self.node_index(node) {
                    self.nodes[i].emcy = (e.code != Emcy::ERROR_RESET).then_some(e);
                    self.meas.link.rx_accepted += 1;
                    return;
                }
            }
        }
        for i in 0..2 {
            let l = &self.layout.axes[i];
            if let Some(k) = l.tpdos.iter().position(|p| p.cob_id == id) {
                if l.tpdos[k]
                    .mapping
                    .unpack(frame.data(), &mut self.raw)
                    .is_err()
                {
                    self.meas.link.rx_refused += 1;
                    return;
                }
                self.nodes[i].tpdo_sync[k] = self.syncs;
                let get = |f: TxField, raw: &[u64; 8], bits: u8| {
                    (f.pdo == k).then(|| as_i64(raw[f.entry], bits))
                };
                if let Some(sw) = get(l.statusword, &self.raw, 16) {
                    self.axes[i].statusword = Some(sw as u16);
                }
                if let Some(p) = get(l.position, &self.raw, 32) {
                    self.axes[i].position_inc = Some(p as i32);
                }
                if let Some(f) = l.force.and_then(|f| get(f, &self.raw, 16)) {
                    self.axes[i].force_per_mille = Some(f as i16);
                }
                self.meas.link.rx_accepted += 1;
                return;
            }
        }
        if let Some(l) = &self.layout.forces {
            if let Some(k) = l.tpdos.iter().position(|p| p.cob_id == id) {
                if l.tpdos[k]
                    .mapping
                    .unpack(frame.data(), &mut self.raw)
                    .is_err()
                {
                    self.meas.link.rx_refused += 1;
                    return;
                }
                self.nodes[2].tpdo_sync[k] = self.syncs;
                for (slot, f) in self.forces_raw.iter_mut().zip(l.forces) {
                    if f.pdo == k {
                        *slot = Some(as_i64(self.raw[f.entry], 32));
                    }
                }
                if let Some(p) = l.pressures {
                    for (slot, f) in self.pressures_raw.iter_mut().zip(p) {
                        if f.pdo == k {
                            *slot = Some(as_i64(self.raw[f.entry], 16));
                        }
                    }
                }
                self.meas.link.rx_accepted += 1;
                return;
            }
        }
        // SDO responses, other nodes' traffic: not the rig's process data.
        self.meas.link.rx_refused += 1;
    }

    /// Builds the measurements and the node alarms from what arrived.
    fn supervise(&mut self, now_s: f64) {
        let m = &mut self.meas;
        m.node_alarms.clear();
        let mut stale = [false; 3];
        for (i, n) in self.nodes[..self.node_count].iter().enumerate() {
            let (age, every) = n.staleness(self.syncs);
            if age > self.pdo_timeout_cycles * every {
                stale[i] = true;
                m.node_alarms.push(NodeAlarm {
                    node: n.id.get(),
                    role: n.role,
                    condition: NodeCondition::PdoStale {
                        age_s: age as f64 * self.period_s,
                        limit_s: (self.pdo_timeout_cycles * every) as f64 * self.period_s,
                    },
                });
            }
            let hb = self.heartbeats.last_seen_s(n.id);
            let age_s = match hb {
                Some(t) if self.bus_now_s.is_finite() => (self.bus_now_s - t).max(0.0),
                _ => f64::INFINITY,
            };
            // Never heard: a node that stayed silent since start-up is lost once
            // the timeout has passed in cycles.
            let never_heard_lost =
                hb.is_none() && self.syncs as f64 * self.period_s > self.heartbeat_timeout_s;
            if (hb.is_some() && age_s > self.heartbeat_timeout_s) || never_heard_lost {
                m.node_alarms.push(NodeAlarm {
                    node: n.id.get(),
                    role: n.role,
                    condition: NodeCondition::HeartbeatLost {
                        age_s,
                        limit_s: self.heartbeat_timeout_s,
                    },
                });
            }
            match self.heartbeats.state(n.id) {
                Some(NmtState::Operational) | None => {}
                Some(s) => m.node_alarms.push(NodeAlarm {
                    node: n.id.get(),
                    role: n.role,
                    condition: NodeCondition::LeftOperational { state: s.name() },
                }),
            }
            if let Some(e) = n.emcy {
                m.node_alarms.push(NodeAlarm {
                    node: n.id.get(),
                    role: n.role,
                    condition: NodeCondition::Emergency {
                        code: e.code,
                        register: e.register,
                        text: e.text(),
                    },
                });
            }
        }

        // The drives' own reports, and the feedback (invalidated when stale:
        // after a lost node the last statusword would still read "enabled").
        let mut states = [None; 2];
        for i in 0..2 {
            let a = &self.axes[i];
            let state = a.statusword.and_then(State::from_statusword);
            states[i] = state;
            if let (Some(sw), Some(State::Fault | State::FaultReactionActive)) =
                (a.statusword, state)
            {
                m.node_alarms.push(NodeAlarm {
                    node: self.nodes[i].id.get(),
                    role: self.nodes[i].role,
                    condition: NodeCondition::DriveFault { statusword: sw },
                });
            }
            if let Some(sw) = a.statusword.filter(|sw| cia402::statusword::warning(*sw)) {
                m.node_alarms.push(NodeAlarm {
                    node: self.nodes[i].id.get(),
                    role: self.nodes[i].role,
                    condition: NodeCondition::Warning { statusword: sw },
                });
            }
            if let (Some(sw), Some(State::OperationEnabled)) = (a.statusword, state) {
                if sw & cia402::statusword::CSP_FOLLOWING_ERROR != 0 {
                    m.node_alarms.push(NodeAlarm {
                        node: self.nodes[i].id.get(),
                        role: self.nodes[i].role,
                        condition: NodeCondition::FollowingError { statusword: sw },
                    });
                }
            }
            let force_n = if self.layout.forces.is_some() {
                if stale[2] {
                    None
                } else {
                    self.forces_raw[i].map(|r| r as f64 * self.force_unit_n)
                }
            } else {
                a.force_per_mille
                    .map(|f| f as f64 * self.force_per_mille_n[i])
            };
            m.feedback[i] = match (stale[i], a.position_inc) {
                (false, Some(p)) => Some(Stamped {
                    value: ActuatorFeedback {
                        position_m: Some(p as f64 / self.increments_per_m[i]),
                        force_n,
                    },
                    received_s: now_s,
                    timestamp: SystemTime::UNIX_EPOCH
                        + std::time::Duration::from_secs_f64(self.bus_now_s.max(0.0)),
                    sampled_s: self.last_sync_s,
                    sequence: None,
                }),
                _ => None,
            };
        }
        if !stale[2]
            && self
                .layout
                .forces
                .as_ref()
                .is_some_and(|f| f.pressures.is_some())
        {
            let mut all = true;
            for (p, r) in m.pressures_pa.iter_mut().zip(self.pressures_raw) {
                match r {
                    Some(r) => *p = r as f64 * self.pressure_unit_pa,
                    None => all = false,
                }
            }
            if all {
                m.pressures_received_s = Some(now_s);
            }
        }

        let any_fault = states
            .iter()
            .any(|s| matches!(s, Some(State::Fault | State::FaultReactionActive)))
            || self
                .axes
                .iter()
                .any(|a| matches!(a.progress, Progress::Faulted | Progress::TimedOut { .. }));
        let state = if self.estop {
            DeviceState::EStop
        } else if any_fault {
            DeviceState::Fault
        } else if states.iter().all(|s| *s == Some(State::OperationEnabled)) {
            DeviceState::Enabled
        } else {
            DeviceState::Disabled
        };
        let mut faults = 0u16;
        if self.estop {
            faults |= DeviceFaults::ESTOP;
        }
        if any_fault {
            faults |= DeviceFaults::INTERNAL;
        }
        if !stale[0] && !stale[1] && states.iter().all(Option::is_some) {
            m.status = Some(Stamped {
                value: DeviceStatus {
                    state,
                    faults: DeviceFaults(faults),
                    peer_crc_errors: 0,
                    peer_sequence_errors: 0,
                },
                received_s: now_s,
                timestamp: SystemTime::UNIX_EPOCH
                    + std::time::Duration::from_secs_f64(self.bus_now_s.max(0.0)),
                sampled_s: self.last_sync_s,
                sequence: None,
            });
        }
    }

    fn command(&mut self, now_s: f64, c: DeviceCommand) {
        let goal = match c {
            DeviceCommand::Enable if self.estop => return,
            DeviceCommand::Enable => Goal::Enabled,
            DeviceCommand::Disable => Goal::Disabled,
            DeviceCommand::EStop => {
                self.estop = true;
                Goal::QuickStopped
            }
            DeviceCommand::ClearFault => {
                self.estop = false;
                for n in &mut self.nodes {
                    n.emcy = None;
                }
                Goal::FaultReset
            }
        };
        for a in &mut self.axes {
            let g = match goal {
                // Only a drive in fault gets the reset edge; the others go to
                // their disabled state.
                Goal::FaultReset
                    if !matches!(
                        a.statusword.and_then(State::from_statusword),
                        Some(State::Fault | State::FaultReactionActive)
                    ) =>
                {
                    Goal::Disabled
                }
                g => g,
            };
            a.sequencer.set_goal(g, now_s);
        }
    }

    fn send(&mut self, frame: &Frame) -> Result<(), DeviceError> {
        let r = self.transport.send(frame);
        self.meas.link.on_send(r)
    }
}

impl<T: Transport> Drop for CanopenDevice<T> {
    /// Puts every node back to PRE-OPERATIONAL when the run lets go of the rig
    /// (off the real-time thread: the session drops the device after the loop):
    /// a node that stops hearing the master while OPERATIONAL faults, one in
    /// PRE-OPERATIONAL waits for the next start-up.
    fn drop(&mut self) {
        for n in &self.nodes[..self.node_count] {
            let frame = nmt::NmtCommand::EnterPreOperational.frame(Some(n.id));
            if let Err(e) = self.transport.send(&frame) {
                tracing::warn!(
                    "{} ({}): NMT enter pre-operational not sent at the end of the run: {e}",
                    n.role,
                    n.id
                );
            }
        }
    }
}

impl<T: Transport> Device for CanopenDevice<T> {
    fn read(&mut self, now_s: f64) -> &Measurements {
        for _ in 0..MAX_FRAMES_PER_READ {
            match self.transport.try_recv() {
                Ok(Some(BusEvent::Frame(r))) => self.absorb(&r.frame, r.timestamp),
                Ok(Some(BusEvent::Error(e))) => self.meas.link.on_bus_error(e),
                Ok(Some(BusEvent::Foreign { .. })) => self.meas.link.foreign_frames += 1,
                Ok(None) => break,
                Err(e) => {
                    self.meas.link.on_recv_error(e);
                    break;
                }
            }
        }
        self.supervise(now_s);
        &self.meas
    }

    fn write(&mut self, now_s: f64, outputs: &Outputs) -> Result<(), DeviceError> {
        if let Some(c) = outputs.command {
            self.command(now_s, c);
        }
        let mut first = Ok(());
        for i in 0..2 {
            let fresh = self.meas.feedback[i].is_some();
            let a = &mut self.axes[i];
            let step = a
                .sequencer
                .update(now_s, if fresh { a.statusword } else { None });
            a.progress = step.progress;
            let enabled =
                a.statusword.and_then(State::from_statusword) == Some(State::OperationEnabled);
            let ipm = self.increments_per_m[i];
            let mut velocity_inc_s = 0i64;
            match (&outputs.setpoints, enabled, fresh) {
                (Some(sp), true, true) => {
                    let z = sp[i].position_m * ipm;
                    if z.is_finite() {
                        a.target_inc = z.round().clamp(i32::MIN as f64, i32::MAX as f64) as i32;
                    }
                    if let Some(v) = sp[i].velocity_m_s {
                        let v = v * ipm;
                        if v.is_finite() {
                            velocity_inc_s =
                                v.round().clamp(i32::MIN as f64, i32::MAX as f64) as i64;
                        }
                    }
                }
                // Not following: the target is the actual position, so enabling
                // never jumps. Stale feedback: hold the last target.
                (_, _, true) => {
                    if let Some(p) = a.position_inc {
                        a.target_inc = p;
                    }
                }
                (_, _, false) => {}
            }
            let controlword = step.controlword;
            let target = a.target_inc;
            let l = &self.layout.axes[i];
            for (k, pdo) in l.rpdos.iter().enumerate() {
                let mut raw = [0u64; 8];
                if l.controlword.pdo == k {
                    raw[l.controlword.entry] = u64::from(controlword);
                }
                if l.target.pdo == k {
                    raw[l.target.entry] = target as u32 as u64;
                }
                if let Some(v) = l.velocity_offset.filter(|v| v.pdo == k) {
                    raw[v.entry] = velocity_inc_s as i32 as u32 as u64;
                }
                let frame = pdo
                    .mapping
                    .pack(&raw[..pdo.mapping.len()])
                    .ok()
                    .and_then(|(data, len)| Frame::new(pdo.cob_id, &data[..len]));
                match frame {
                    Some(f) => {
                        let r = self.transport.send(&f);
                        first = first.and(self.meas.link.on_send(r));
                    }
                    None => first = first.and(Err(DeviceError::OutOfRange)),
                }
            }
        }
        // The SYNC last: the drives apply this cycle's RPDOs at it and sample.
        let r = self.send(&nmt::sync_frame());
        first = first.and(r);
        self.syncs += 1;
        self.last_sync_s = Some(now_s);
        if let Some(hb) = self.master_heartbeat.due(now_s) {
            let r = self.send(&hb);
            first = first.and(r);
        }
        first
    }

    fn measurements(&self) -> &Measurements {
        &self.meas
    }
}
