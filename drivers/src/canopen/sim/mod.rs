//! The simulated CANopen rig (`hisrig simdev --protocol canopen`): the physics
//! of the hisrig simulated device (one [`Plant`]) behind three CANopen nodes on
//! one bus, the left and right CiA 402 axes and the CiA 404 force / pressure
//! node, each with its own object dictionary from the shipped EDS, SDO server,
//! NMT state machine, heartbeat producer and consumer, EMCY producer and PDOs.
//! Transport agnostic and clock driven, like `simdev::SimDevice`: the runner
//! (`simdev::runner`) puts it on a bus. See [`SimCanopenRig`] for the contract.

mod access;
mod axis;
mod comm;
mod forces;
mod node;
mod queue;

#[cfg(test)]
mod tests;

use hisrig_model::his::HisParams;

use self::axis::AxisApp;
use self::comm::TIME_TOL_S;
use self::forces::ForceApp;
use self::node::{App, Node};
use self::queue::FrameRing;
use crate::canopen::cia402::State;
use crate::canopen::eds::{self, EdsError};
use crate::canopen::master::config::builtin_file;
use crate::canopen::master::CanopenConfig;
use crate::canopen::nmt::NmtState;
use crate::canopen::od::ObjectDictionary;
use crate::canopen::sdo::AbortCode;
use crate::canopen::NodeId;
use crate::protocol::{Actuator, Frame};
use crate::simdev::{ConfigError, Plant, SimBusDevice, SimDeviceConfig};

pub use self::axis::FOLLOWING_ERROR_TIME_S;
pub use self::comm::{emcy_code, NodeStats};

/// Position scaling of the simulated axes: increments per metre (0.1 um).
pub const INCREMENTS_PER_M: f64 = 1e7;

/// The shipped EDS of both axes (`master::config::builtin_file`).
pub const AXIS_EDS: &str = "hisrig-sim-axis.eds";

/// The shipped EDS of the force / pressure node.
pub const FORCES_EDS: &str = "hisrig-sim-forces.eds";

/// Frames the rig buffers between internal steps; more are lost (an overrun,
/// counted by [`SimCanopenRig::rx_overruns`]).
pub const RX_CAPACITY: usize = 1024;

/// The objects each kind of node acts on; the EDS must have them.
const AXIS_OBJECTS: [(u16, u8); 22] = [
    (0x1001, 0),
    (0x1014, 0),
    (0x1016, 1),
    (0x1017, 0),
    (0x1400, 1),
    (0x1600, 0),
    (0x1800, 1),
    (0x1A00, 0),
    (0x603F, 0),
    (0x6040, 0),
    (0x6041, 0),
    (0x605A, 0),
    (0x6060, 0),
    (0x6061, 0),
    (0x6064, 0),
    (0x6065, 0),
    (0x606C, 0),
    (0x6076, 0),
    (0x6077, 0),
    (0x607A, 0),
    (0x60F4, 0),
    (0x2100, 8),
];
const FORCE_OBJECTS: [(u16, u8); 9] = [
    (0x1001, 0),
    (0x1014, 0),
    (0x1016, 1),
    (0x1017, 0),
    (0x1800, 1),
    (0x1A00, 0),
    (0x7130, 8),
    (0x9130, 8),
    (0x2100, 8),
];

/// Why the simulated rig cannot be built, or an injection was refused.
#[derive(Debug, thiserror::Error)]
pub enum SimRigError {
    /// The `[simdev]` or `[his]` configuration was refused.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A node id of `[canopen]` cannot be used.
    #[error("canopen.{field} = {value}: {reason}")]
    NodeId {
        /// The field (`left.node`, `right.node`, `forces.node`).
        field: &'static str,
        /// Its value.
        value: u8,
        /// What is allowed.
        reason: &'static str,
    },
    /// A shipped EDS is not among the builtin files.
    #[error("builtin:{0} is not shipped with this build")]
    MissingFile(&'static str),
    /// A shipped EDS does not parse.
    #[error(transparent)]
    Eds(#[from] EdsError),
    /// A shipped EDS lacks an object the simulated node acts on.
    #[error("builtin:{file}: the simulated node needs object 0x{index:04X} sub {sub}")]
    MissingObject {
        /// The EDS.
        file: &'static str,
        /// The object.
        index: u16,
        /// Its sub-index.
        sub: u8,
    },
    /// No node of the rig has this id.
    #[error("{0} is not a node of the simulated rig")]
    NoSuchNode(NodeId),
    /// The injection was refused as an SDO download of 0x2100 would be.
    #[error("{node}: 0x2100 sub {sub} ({name}) = {value} refused: {code}")]
    Injection {
        /// The node.
        node: NodeId,
        /// The sub-index of 0x2100.
        sub: u8,
        /// What it injects.
        name: &'static str,
        /// The value given.
        value: i64,
        /// The abort code an SDO server would send.
        code: AbortCode,
    },
}

/// A fault injection of object 0x2100 (the sub-index, its unit and type).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum InjectionKind {
    /// Sub 1 (u32): drop received and sent frames, in ppm (seeded, reproducible).
    DropFramesPpm,
    /// Sub 2 (u32): latency added to every sent frame (us, at most 100 ms).
    AddedLatencyUs,
    /// Sub 3 (u8): freeze the sensor (1 = frozen): an axis's position and force,
    /// the force node's two forces.
    FreezeSensor,
    /// Sub 4 (i32): bias added to the reported force (N; the force node: both).
    ForceBiasN,
    /// Sub 5 (u8): send nothing (1 = silent).
    Silence,
    /// Sub 6 (u8): stop the heartbeat (1 = stopped).
    StopHeartbeat,
    /// Sub 7 (u8): stop the TPDOs (1 = stopped).
    StopTpdos,
    /// Sub 8 (u16): raise an EMCY with this code now (0: clear an injected warning).
    RaiseEmcy,
}

impl InjectionKind {
    /// Every kind, by sub-index.
    pub const ALL: [InjectionKind; 8] = [
        InjectionKind::DropFramesPpm,
        InjectionKind::AddedLatencyUs,
        InjectionKind::FreezeSensor,
        InjectionKind::ForceBiasN,
        InjectionKind::Silence,
        InjectionKind::StopHeartbeat,
        InjectionKind::StopTpdos,
        InjectionKind::RaiseEmcy,
    ];

    /// The sub-index of 0x2100.
    pub const fn sub(self) -> u8 {
        match self {
            InjectionKind::DropFramesPpm => 1,
            InjectionKind::AddedLatencyUs => 2,
            InjectionKind::FreezeSensor => 3,
            InjectionKind::ForceBiasN => 4,
            InjectionKind::Silence => 5,
            InjectionKind::StopHeartbeat => 6,
            InjectionKind::StopTpdos => 7,
            InjectionKind::RaiseEmcy => 8,
        }
    }

    /// A short name.
    pub const fn name(self) -> &'static str {
        match self {
            InjectionKind::DropFramesPpm => "drop frames (ppm)",
            InjectionKind::AddedLatencyUs => "added latency (us)",
            InjectionKind::FreezeSensor => "freeze sensor",
            InjectionKind::ForceBiasN => "force bias (N)",
            InjectionKind::Silence => "silence",
            InjectionKind::StopHeartbeat => "stop heartbeat",
            InjectionKind::StopTpdos => "stop TPDOs",
            InjectionKind::RaiseEmcy => "raise EMCY",
        }
    }
}

/// The simulated CANopen rig: one [`Plant`] (two servo-hydraulic actuators, the
/// HIS model, two load cells) behind the left and right CiA 402 axes and the CiA
/// 404 force / pressure node, on one bus.
///
/// # Contract
///
/// **Time.** As `SimDevice`: the plant steps at `[simdev] internal_rate_hz`;
/// `advance(now_s)` runs every internal step that ends by `now_s` and pushes
/// every frame due by then. A frame passed to `receive(t, ..)` is handled at the
/// end of the first internal step ending at or after `t` and acts on the plant
/// from the next step; what a node sends in answer leaves at that step's time
/// plus its added latency. Every node handles the frames in the order received.
/// Non-finite times are ignored (`advance`) or replaced by the rig's own time
/// (`receive`). After construction `receive` and `advance` do not allocate
/// (only the caller's `out` may grow) and no input panics. More than
/// [`RX_CAPACITY`] frames between two steps are lost and counted.
///
/// **Nodes.** Node ids from `[canopen]` (`left.node`, `right.node`,
/// `forces.node`; no `[canopen.forces]`: no force node). Each node's
/// dictionary is the shipped EDS ([`AXIS_EDS`], [`FORCES_EDS`]) with `$NODEID`
/// its id, 0x1018 sub 4 (serial) = its id, and 0x2100 sub 1, 2 and 5 defaulting
/// to the `[simdev]` drop probability, latency and silence.
///
/// **NMT.** At power-on every node sends its boot-up and is PRE-OPERATIONAL (the
/// axes go from not ready to switch on to switch on disabled at the first step).
/// Start, stop, enter pre-operational, reset node (the whole dictionary back to
/// its defaults, the drive back to power-on, boot-up) and reset communication
/// (0x1000..=0x1FFF back to the defaults, boot-up), addressed or broadcast. SDO
/// is served in PRE-OPERATIONAL and OPERATIONAL, PDOs only in OPERATIONAL, EMCY
/// in both (not in STOPPED); the heartbeat in every state.
///
/// **SDO.** Expedited and segmented, with CiA 301 remapping rules: a valid PDO's
/// COB-ID keeps its CAN id (set bit 31 first, else abort 0x06090030), a mapping
/// changes only while its PDO is invalid and its entries only while sub 0 is 0
/// (0x06010000), entries must exist (0x06020000), be mappable in that direction
/// with their own size (0x06040041) and fit 64 bits (0x06040042); transmission
/// types 241..=253 are refused (0x06090030). 0x6060 takes only 8 (cyclic
/// synchronous position; 0x06090030), which 0x6061 shows at once. 0x1003 sub 0
/// takes only 0 (clears the history). A write of 0x6040 or 0x607A acts at once.
///
/// **Heartbeat.** Producer per 0x1017 (ms, 0 = off). Consumer per 0x1016 sub 1
/// (producer id << 16 | ms), monitoring from the first heartbeat received: a
/// loss while OPERATIONAL sends EMCY 0x8130 (register: generic, communication),
/// faults an axis, and changes the NMT state per 0x1029 sub 1 (0 or absent:
/// PRE-OPERATIONAL, 1: none, 2: STOPPED). The heartbeat coming back clears the
/// communication error (the force node then sends the EMCY error reset; an axis
/// waits for its fault reset).
///
/// **PDOs.** At each SYNC (COB-ID 0x1005, 0x080 where absent) every node first
/// samples the plant into its dictionary, then sends its synchronous TPDOs
/// (transmission type n: every n-th SYNC since OPERATIONAL; 0: when the data
/// changed), each packed from the COB-ID and mapping its dictionary has at that
/// moment, then applies the RPDOs received since the previous SYNC. RPDOs of
/// type 254/255 apply on arrival, event-driven TPDOs (254/255) go every event
/// timer 0x18xx sub 5 (ms, 0 = never). An RPDO of the wrong length is ignored
/// with EMCY 0x8210 when shorter than its mapping, 0x8220 when longer (once,
/// until one of the right length comes).
///
/// **Axes (CiA 402, CSP).** The applied controlword goes through
/// `DriveStateMachine::on_controlword` (one transition per controlword;
/// 0x605A quick stop option). In operation enabled with 0x6061 = 8 the
/// actuator follows 0x607A (increments, [`INCREMENTS_PER_M`]): at the enable the
/// target starts at the actual position, then takes each applied 0x607A (a
/// target far from the actual position trips the following error, as on a real
/// drive). 0x60B1 / 0x60B2 are accepted and not used. Switch on disabled, ready
/// to switch on, switched on (and operation enabled in another mode): the
/// actuator holds where it actually is. Quick stop active: locked where it is,
/// then switch on disabled (holding) unless 0x605A is 5..=8. A fault: fault
/// reaction active with the actuator locked, fault at the next step, locked
/// until the fault reset (hydraulic drives hold position, they do not ramp).
/// Faults: following error (|demand - actual| beyond 0x6065 for more than
/// [`FOLLOWING_ERROR_TIME_S`] while enabled: statusword bit 13, EMCY 0x8611), a
/// target outside 0x607D (min < max; clamped, statusword bit 11, EMCY 0xFF01),
/// the plant's `force_over_range` (EMCY 0xFF02), no RPDO for `[simdev]
/// watchdog_s` while enabled (EMCY 0x8250), the master's heartbeat lost (EMCY
/// 0x8130), an injected EMCY outside 0xFF00..=0xFFFF. Each cause sends one EMCY
/// until the reset. A fault reset succeeds when every latched cause is gone
/// (target and position within 0x607D; the load cell within range; an RPDO
/// within the watchdog, or not OPERATIONAL; the master's heartbeat back): it
/// sends the EMCY error reset (0x0000) and clears 0x1001 and 0x603F. A fault
/// reset edge outside fault acknowledges the warnings (an injected warning, a
/// wrong-length RPDO). Process values written at each SYNC and before each SDO
/// request: 0x6041 (bit 9 remote always, bit 7 warning, bit 12 in CSP), 0x6064
/// and 0x606C from the plant's sensed position and velocity, 0x6077 = force per
/// mille of 0x6076 (mN), 0x60F4 = demand - actual.
///
/// **Force node (CiA 404).** 0x9130 / 0x7130 sub 1, 2: left and right measured
/// force (0.1 N, INT32 / INT16); sub 3..=8: p_ul, p_ll, p_ur, p_lr, p_g1, p_g2
/// (kPa); all saturating, sampled at each SYNC.
///
/// **Errors.** Every EMCY sets the generic bit and its class in 0x1001 (and
/// 0x603F on the axes) and becomes the newest entry of 0x1003 (axes).
///
/// **Fault injection (0x2100, per node; SDO or [`set_injection`](Self::set_injection)).**
/// Sub 1 drop frames (ppm, each frame the node handles or sends; a stream per
/// node seeded from `[simdev] seed` and the node id); sub 2 added latency of sent
/// frames (us, at most 100 ms, order kept); sub 3 freeze the sensor (an axis's
/// position, velocity and force, the force node's forces, at their last value);
/// sub 4 force bias (N) on what the node reports; sub 5 silence (nothing sent,
/// frames waiting discarded); sub 6 no heartbeat; sub 7 no TPDOs; sub 8 raise an
/// EMCY with this code now. On an axis a code outside 0xFF00..=0xFFFF also
/// faults the drive (its cause is gone at once); 0xFF00..=0xFFFF, and any code
/// on the force node, is a warning (statusword bit 7 on an axis) until 0 is
/// written to sub 8 (or a fault reset edge on an axis), which sends the error
/// reset when nothing else is active. The `[simdev]` start-up freezes and force
/// bias act in the plant's load cells (every node sees them); its CRC
/// corruption does not apply (CANopen frames carry no CRC of their own).
#[derive(Debug, Clone)]
pub struct SimCanopenRig {
    cfg: SimDeviceConfig,
    plant: Plant,
    nodes: Vec<Node>,
    rx: FrameRing,
    rx_overruns: u64,
}

/// Sets an entry's default and value (the same length only).
fn set_default(od: &mut ObjectDictionary, index: u16, sub: u8, bytes: &[u8]) {
    if let Some(e) = od.get_mut(index, sub) {
        if e.value.len() == bytes.len() {
            e.default = bytes.to_vec();
            e.value = bytes.to_vec();
        }
    }
}

fn load_od(
    file: &'static str,
    id: NodeId,
    cfg: &SimDeviceConfig,
    needs: &[(u16, u8)],
) -> Result<ObjectDictionary, SimRigError> {
    let text = builtin_file(file).ok_or(SimRigError::MissingFile(file))?;
    let mut od = eds::parse_named(text, &format!("builtin:{file}"), Some(id))?.od;
    if let Some(&(index, sub)) = needs.iter().find(|&&(i, s)| od.get(i, s).is_none()) {
        return Err(SimRigError::MissingObject { file, index, sub });
    }
    set_default(&mut od, 0x1018, 4, &u32::from(id.get()).to_le_bytes());
    let ppm = (cfg.drop_probability * 1e6).round() as u32;
    let us = (cfg.added_latency_s * 1e6).round() as u32;
    set_default(&mut od, 0x2100, 1, &ppm.to_le_bytes());
    set_default(&mut od, 0x2100, 2, &us.to_le_bytes());
    set_default(&mut od, 0x2100, 5, &[cfg.silence as u8]);
    // The software position limits are the simulated rig's travel limits, as
    // `[simdev] travel_limit_m` sets them for the hisrig protocol's device.
    if od.get(0x607D, 1).is_some() {
        let limit = (cfg.travel_limit_m * INCREMENTS_PER_M).round() as i32;
        set_default(&mut od, 0x607D, 1, &(-limit).to_le_bytes());
        set_default(&mut od, 0x607D, 2, &limit.to_le_bytes());
    }
    Ok(od)
}

fn node_ids(nodes: &CanopenConfig) -> Result<(NodeId, NodeId, Option<NodeId>), SimRigError> {
    let mut fields = vec![
        ("left.node", nodes.left.node),
        ("right.node", nodes.right.node),
    ];
    if let Some(f) = nodes.force_node() {
        fields.push(("forces.node", f.node));
    }
    let mut ids = Vec::with_capacity(fields.len());
    for (i, &(field, value)) in fields.iter().enumerate() {
        let id = NodeId::new(value).ok_or(SimRigError::NodeId {
            field,
            value,
            reason: "must be a node id in [1, 127]",
        })?;
        if fields[..i].iter().any(|&(_, v)| v == value) {
            return Err(SimRigError::NodeId {
                field,
                value,
                reason: "must differ from the other nodes' ids",
            });
        }
        ids.push(id);
    }
    Ok((ids[0], ids[1], ids.get(2).copied()))
}

impl SimCanopenRig {
    /// The rig at power-on: the plant at rest (as `SimDevice`'s), every node's
    /// boot-up queued at time 0. `simdev` and `his` are validated; the node ids
    /// come from `nodes` (nothing else of it is used).
    pub fn new(
        simdev: SimDeviceConfig,
        his: HisParams,
        nodes: &CanopenConfig,
    ) -> Result<SimCanopenRig, SimRigError> {
        let plant = Plant::new(&simdev, his)?;
        let (left, right, forces) = node_ids(nodes)?;
        let mut list = Vec::with_capacity(3);
        for (actuator, id) in [(Actuator::Left, left), (Actuator::Right, right)] {
            let od = load_od(AXIS_EDS, id, &simdev, &AXIS_OBJECTS)?;
            let app = App::Axis(AxisApp::new(actuator, &od, simdev.watchdog_s));
            list.push(Node::new(id, od, app, simdev.seed));
        }
        if let Some(id) = forces {
            let od = load_od(FORCES_EDS, id, &simdev, &FORCE_OBJECTS)?;
            list.push(Node::new(
                id,
                od,
                App::Forces(ForceApp::default()),
                simdev.seed,
            ));
        }
        Ok(SimCanopenRig {
            cfg: simdev,
            plant,
            nodes: list,
            rx: FrameRing::with_capacity(RX_CAPACITY),
            rx_overruns: 0,
        })
    }

    /// The `[simdev]` configuration the plant runs with.
    pub fn config(&self) -> &SimDeviceConfig {
        &self.cfg
    }

    /// The physics (read only: the drives own their motion).
    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The rig's time (s): the end of the last internal step.
    pub fn time_s(&self) -> f64 {
        self.plant.time_s()
    }

    /// The node ids: left axis, right axis, force node.
    pub fn node_ids(&self) -> (NodeId, NodeId, Option<NodeId>) {
        (
            self.nodes[0].id(),
            self.nodes[1].id(),
            self.nodes.get(2).map(Node::id),
        )
    }

    fn node(&self, id: NodeId) -> Option<&Node> {
        self.nodes.iter().find(|n| n.id() == id)
    }

    /// The CiA 402 state of `actuator`'s axis.
    pub fn axis_state(&self, actuator: Actuator) -> State {
        match &self.nodes[actuator.index()].app {
            App::Axis(a) => a.state(),
            App::Forces(_) => unreachable!("nodes 0 and 1 are the axes"),
        }
    }

    /// The CiA 402 states of both axes, left then right.
    pub fn axis_states(&self) -> [State; 2] {
        Actuator::BOTH.map(|a| self.axis_state(a))
    }

    /// The NMT state of `node` (`None`: not a node of the rig).
    pub fn nmt_state(&self, node: NodeId) -> Option<NmtState> {
        self.node(node).map(|n| n.comm.nmt)
    }

    /// The object dictionary of `node` as it stands (process values as of the
    /// last SYNC or SDO request).
    pub fn od(&self, node: NodeId) -> Option<&ObjectDictionary> {
        self.node(node).map(|n| &n.od)
    }

    /// The counters of `node`.
    pub fn stats(&self, node: NodeId) -> Option<NodeStats> {
        self.node(node).map(|n| n.comm.stats)
    }

    /// Frames lost because more than [`RX_CAPACITY`] arrived between two steps.
    pub fn rx_overruns(&self) -> u64 {
        self.rx_overruns
    }

    /// Sets fault injection `which` of `node` to `value`, as an SDO download of
    /// 0x2100 sub `which.sub()` does (same checks, same effect, at once; the
    /// value must fit the sub-index's type).
    pub fn set_injection(
        &mut self,
        node: NodeId,
        which: InjectionKind,
        value: i64,
    ) -> Result<(), SimRigError> {
        let t_s = self.plant.time_s();
        let plant = &mut self.plant;
        let n = self
            .nodes
            .iter_mut()
            .find(|n| n.id() == node)
            .ok_or(SimRigError::NoSuchNode(node))?;
        n.set_injection(which, value, t_s, plant)
            .map_err(|code| SimRigError::Injection {
                node,
                sub: which.sub(),
                name: which.name(),
                value,
                code,
            })
    }

    /// A frame received from the bus at `now_s` (s on the rig's clock). Handled
    /// at the end of the first internal step ending at or after `now_s`.
    pub fn receive(&mut self, now_s: f64, frame: &Frame) {
        let now_s = if now_s.is_finite() {
            now_s
        } else {
            self.plant.time_s()
        };
        if !self.rx.push((now_s, *frame)) {
            self.rx_overruns += 1;
        }
    }

    /// Runs every internal step ending by `now_s` and pushes every frame due by
    /// then into `out` (which the caller clears), earliest first.
    pub fn advance(&mut self, now_s: f64, out: &mut Vec<Frame>) {
        if !now_s.is_finite() {
            return;
        }
        let dt_s = self.plant.step_s();
        let tol = 1e-6 * dt_s;
        while (self.plant.steps() + 1) as f64 * dt_s <= now_s + tol {
            self.step();
        }
        self.release(now_s, out);
    }

    /// One internal step: the plant, the frames received by its end, then each
    /// node's timers and supervision.
    fn step(&mut self) {
        self.plant.step();
        let t_s = self.plant.time_s();
        while let Some(&(t_rx_s, frame)) = self.rx.peek() {
            if t_rx_s > t_s + TIME_TOL_S {
                break;
            }
            let _ = self.rx.pop();
            for n in &mut self.nodes {
                n.on_frame(t_rx_s, t_s, &frame, &mut self.plant);
            }
        }
        for n in &mut self.nodes {
            n.periodic(t_s, &mut self.plant);
        }
    }

    /// Every frame due by `now_s`, across the nodes in order of release time.
    fn release(&mut self, now_s: f64, out: &mut Vec<Frame>) {
        loop {
            let mut first: Option<(usize, f64)> = None;
            for (k, n) in self.nodes.iter().enumerate() {
                if let Some(r) = n.comm.next_release_s() {
                    // A NaN release time counts as due, so it cannot block.
                    let due = r.is_nan() || r <= now_s + TIME_TOL_S;
                    if due && first.is_none_or(|(_, f)| r < f) {
                        first = Some((k, r));
                    }
                }
            }
            let Some((k, _)) = first else {
                break;
            };
            if let Some(Some(f)) = self.nodes[k].comm.pop_due(now_s) {
                out.push(f);
            }
        }
    }
}

impl SimBusDevice for SimCanopenRig {
    fn internal_rate_hz(&self) -> f64 {
        self.cfg.internal_rate_hz
    }

    fn receive(&mut self, now_s: f64, frame: &Frame) {
        SimCanopenRig::receive(self, now_s, frame);
    }

    fn advance(&mut self, now_s: f64, out: &mut Vec<Frame>) {
        SimCanopenRig::advance(self, now_s, out);
    }
}
