//! The master's start-up, before anything moves and off the real-time thread:
//! NMT reset communication, boot-ups, identity and capability checks against the
//! EDS, the DCF or the master's own PDO mapping by SDO, the cycle period, the
//! heartbeats, cyclic synchronous position mode and target = actual position,
//! then NMT start. Every failure names the node, the object and the abort code;
//! the caller maps it to the pre-run-check exit status.

use std::time::{Duration, Instant};

use crate::canopen::cia402::State;
use crate::canopen::eds::{self, ParsedFile};
use crate::canopen::nmt::{decode_error_control, NmtCommand, NmtState};
use crate::canopen::pdo::{MappedObject, PdoDirection, PdoMapping};
use crate::canopen::sdo::client::{SdoClient, SdoError};
use crate::canopen::sdo::AbortCode;
use crate::canopen::NodeId;
use crate::transport::{BusEvent, Transport};

use super::config::{CanopenConfig, FileRef};
use super::layout::{AxisLayout, ForceLayout, Layout, Pdo, RxField, TxField};
use super::pdo_set::master_pdos;

/// What the start-up found and set, for the real-time device.
#[derive(Debug, Clone, PartialEq)]
pub struct Commissioned {
    /// Where each value sits in each node's PDOs.
    pub layout: Layout,
    /// Each axis's position actual at start-up (increments), which its target was
    /// set to.
    pub start_positions: [i32; 2],
    /// The force of 1 per mille of each drive's 0x6077 (N).
    pub force_per_mille_n: [f64; 2],
    /// Each node's identity as read (vendor, product, revision, serial), left,
    /// right, forces.
    pub identities: Vec<(NodeId, &'static str, [u32; 4])>,
}

/// Why the start-up stopped. Nothing has moved: no node was enabled.
#[derive(Debug, thiserror::Error)]
pub enum StartupError {
    /// The config is unusable.
    #[error("{0}")]
    Config(String),
    /// An EDS or DCF cannot be read or parsed.
    #[error("{role} ({node}): {file}: {reason}")]
    File {
        /// The node's role.
        role: &'static str,
        /// The node.
        node: NodeId,
        /// The file, as the config names it.
        file: String,
        /// What is wrong.
        reason: String,
    },
    /// An SDO transfer failed (abort, time-out, protocol error, bus).
    #[error("{role}: {error}")]
    Sdo {
        /// The node's role.
        role: &'static str,
        /// The failure, naming the node, the object and the abort code.
        error: SdoError,
    },
    /// A node did not send its boot-up after the NMT reset.
    #[error("{role} ({node}): no boot-up within {waited_s:.1} s of the NMT reset communication (is it powered, on this bus, at this node id and bit rate?)")]
    NoBootUp {
        /// The node's role.
        role: &'static str,
        /// The node.
        node: NodeId,
        /// How long the master waited (s).
        waited_s: f64,
    },
    /// A node is not the device its EDS describes.
    #[error("{role} ({node}): object 0x{index:04X}:{sub:02X} ({what}) is 0x{found:08X}, the EDS says 0x{expected:08X}")]
    Identity {
        /// The node's role.
        role: &'static str,
        /// The node.
        node: NodeId,
        /// The object.
        index: u16,
        /// Its sub-index.
        sub: u8,
        /// What it is.
        what: &'static str,
        /// What the node reports.
        found: u32,
        /// What the EDS says.
        expected: u32,
    },
    /// A drive cannot do what the rig needs.
    #[error("{role} ({node}): object 0x{index:04X}:{sub:02X} = 0x{value:08X}: {why}")]
    Unsupported {
        /// The node's role.
        role: &'static str,
        /// The node.
        node: NodeId,
        /// The object.
        index: u16,
        /// Its sub-index.
        sub: u8,
        /// Its value.
        value: u32,
        /// What the rig needs.
        why: String,
    },
    /// A drive reports a fault before anything started: the rig's reset rules
    /// apply (clear it on the drive, or `hisrig canopen sdo-write` after finding
    /// its cause), the master does not reset it on its own.
    #[error("{role} ({node}): the drive is in {state} (statusword 0x{statusword:04X}, error code 0x603F = 0x{error_code:04X}); find and clear the cause, reset the drive (e.g. `hisrig canopen nmt --can IFACE --node {} reset-node`), then start again", node.get())]
    DriveFault {
        /// The node's role.
        role: &'static str,
        /// The node.
        node: NodeId,
        /// Its CiA 402 state.
        state: &'static str,
        /// Its statusword.
        statusword: u16,
        /// Its error code (0x603F).
        error_code: u16,
    },
    /// A node did not reach OPERATIONAL after the NMT start.
    #[error("{role} ({node}): not OPERATIONAL {waited_s:.1} s after the NMT start (its heartbeat says {state})")]
    NotOperational {
        /// The node's role.
        role: &'static str,
        /// The node.
        node: NodeId,
        /// How long the master waited (s).
        waited_s: f64,
        /// The NMT state it reports.
        state: &'static str,
    },
    /// The bus failed.
    #[error("bus: {0}")]
    Bus(String),
}

/// One node of the rig as the start-up sees it.
struct Node {
    role: &'static str,
    id: NodeId,
    eds: ParsedFile,
    dcf: Option<ParsedFile>,
    is_axis: bool,
}

fn load(
    role: &'static str,
    id: NodeId,
    field: &str,
    text: &str,
) -> Result<ParsedFile, StartupError> {
    let file = FileRef::resolve(field, text).map_err(|e| StartupError::Config(e.to_string()))?;
    let body = file.read().map_err(|e| StartupError::File {
        role,
        node: id,
        file: file.display(),
        reason: format!("cannot read: {e}"),
    })?;
    eds::parse(&body, Some(id)).map_err(|e| StartupError::File {
        role,
        node: id,
        file: file.display(),
        reason: e.to_string(),
    })
}

/// The 0x60C2 interpolation period (value, index) for a period: the exact form
/// with the largest index whose value fits a u8, 1 ms = (1, -3), 0.5 ms =
/// (5, -4); `None` when no exact form exists.
pub fn interpolation_period(period_s: f64) -> Option<(u8, i8)> {
    (-6..=0).rev().find_map(|index: i8| {
        let value = period_s / 10f64.powi(index as i32);
        let rounded = value.round();
        ((1.0..=255.0).contains(&rounded) && (value - rounded).abs() < 1e-6 * value.max(1.0))
            .then_some((rounded as u8, index))
    })
}

/// Runs the start-up on `bus` for a loop of period `period_s`. `progress` is
/// told each step, for the operator.
pub fn start_up<T: Transport>(
    bus: &mut T,
    cfg: &CanopenConfig,
    period_s: f64,
    progress: &mut dyn FnMut(&str),
) -> Result<Commissioned, StartupError> {
    cfg.validate()
        .map_err(|e| StartupError::Config(e.to_string()))?;
    let (left, right, forces) = cfg.node_ids();
    let mut nodes = vec![
        Node {
            role: "left axis",
            id: left,
            eds: load("left axis", left, "left.eds", &cfg.left.eds)?,
            dcf: match &cfg.left.dcf {
                Some(d) => Some(load("left axis", left, "left.dcf", d)?),
                None => None,
            },
            is_axis: true,
        },
        Node {
            role: "right axis",
            id: right,
            eds: load("right axis", right, "right.eds", &cfg.right.eds)?,
            dcf: match &cfg.right.dcf {
                Some(d) => Some(load("right axis", right, "right.dcf", d)?),
                None => None,
            },
            is_axis: true,
        },
    ];
    if let (Some(f), Some(id)) = (cfg.force_node(), forces) {
        nodes.push(Node {
            role: "forces",
            id,
            eds: load("forces", id, "forces.eds", &f.eds)?,
            dcf: match &f.dcf {
                Some(d) => Some(load("forces", id, "forces.dcf", d)?),
                None => None,
            },
            is_axis: false,
        });
    }
    let (interp_value, interp_index) = interpolation_period(period_s).ok_or_else(|| {
        StartupError::Config(format!(
            "the loop period {period_s} s cannot be written as 0x60C2 (value 1..=255 x 10^index s)"
        ))
    })?;
    let period_us = (period_s * 1e6).round() as u32;

    // 1. Reset communication, wait for every boot-up.
    progress("NMT reset communication");
    for n in &nodes {
        send(bus, &NmtCommand::ResetCommunication.frame(Some(n.id)))?;
    }
    wait_boot_ups(bus, &nodes, cfg.boot_timeout_s)?;

    let mut sdo = SdoClient::new(Duration::from_secs_f64(cfg.sdo_timeout_s));
    let mut identities = Vec::new();
    for n in &nodes {
        progress(&format!("{} ({}): identity", n.role, n.id));
        identities.push((n.id, n.role, check_identity(bus, &mut sdo, n)?));
    }

    // 2. Configure, in PRE-OPERATIONAL.
    let mut layouts_axes: Vec<AxisLayout> = Vec::new();
    let mut force_layout = None;
    let mut start_positions = [0i32; 2];
    let mut force_per_mille_n = [0.0f64; 2];
    for (i, n) in nodes.iter().enumerate() {
        progress(&format!("{} ({}): configure", n.role, n.id));
        let sdo_err = |error| StartupError::Sdo {
            role: n.role,
            error,
        };
        // The DCF first (its values), then what the rig needs on top.
        if let Some(dcf) = &n.dcf {
            for (index, sub, data) in dcf.downloads() {
                sdo.download(bus, n.id, index, sub, &data)
                    .map_err(sdo_err)?;
            }
        } else {
            for pdo in master_pdos(cfg).iter().filter(|p| p.node == n.id) {
                for (index, sub, data) in pdo.writes() {
                    sdo.download(bus, n.id, index, sub, &data)
                        .map_err(sdo_err)?;
                }
            }
        }
        sdo.download_u16(bus, n.id, 0x1017, 0, cfg.node_heartbeat_ms)
            .map_err(sdo_err)?;
        let consumer = (cfg.master_node_id as u32) << 16 | cfg.master_heartbeat_timeout_ms as u32;
        sdo.download_u32(bus, n.id, 0x1016, 1, consumer)
            .map_err(sdo_err)?;
        if n.is_axis {
            let axis_cfg = if i == 0 { &cfg.left } else { &cfg.right };
            sdo.download_u32(bus, n.id, 0x1006, 0, period_us)
                .map_err(sdo_err)?;
            sdo.download_u8(bus, n.id, 0x60C2, 1, interp_value)
                .map_err(sdo_err)?;
            sdo.download_i8(bus, n.id, 0x60C2, 2, interp_index)
                .map_err(sdo_err)?;
            if let Some(w) = axis_cfg.following_error_window_m {
                let inc = (w * axis_cfg.increments_per_m.abs()).round() as u32;
                sdo.download_u32(bus, n.id, 0x6065, 0, inc)
                    .map_err(sdo_err)?;
            }
            sdo.download_i8(bus, n.id, 0x6060, 0, 8).map_err(sdo_err)?;
            wait_mode(bus, &mut sdo, n, cfg.state_timeout_s.max(0.2))?;
            force_per_mille_n[i] = match axis_cfg.rated_force_n {
                Some(f) => f / 1000.0,
                None => {
                    sdo.upload_u32(bus, n.id, 0x6076, 0).map_err(sdo_err)? as f64 / 1e3 / 1000.0
                }
            };
            let status = sdo.upload_u16(bus, n.id, 0x6041, 0).map_err(sdo_err)?;
            if let Some(state @ (State::Fault | State::FaultReactionActive)) =
                State::from_statusword(status)
            {
                let error_code = sdo.upload_u16(bus, n.id, 0x603F, 0).unwrap_or(0);
                return Err(StartupError::DriveFault {
                    role: n.role,
                    node: n.id,
                    state: state.name(),
                    statusword: status,
                    error_code,
                });
            }
            let actual = sdo.upload_i32(bus, n.id, 0x6064, 0).map_err(sdo_err)?;
            sdo.download_i32(bus, n.id, 0x607A, 0, actual)
                .map_err(sdo_err)?;
            start_positions[i] = actual;
            layouts_axes.push(read_axis_layout(
                bus,
                &mut sdo,
                n,
                axis_cfg.velocity_offset,
            )?);
        } else if let Some(f) = cfg.force_node() {
            force_layout = Some(read_force_layout(bus, &mut sdo, n, f)?);
        }
    }

    // 3. Start, and see every node OPERATIONAL.
    progress("NMT start");
    for n in &nodes {
        send(bus, &NmtCommand::Start.frame(Some(n.id)))?;
    }
    wait_operational(bus, &nodes, cfg)?;
    let mut axes = layouts_axes.into_iter();
    let (Some(left_layout), Some(right_layout)) = (axes.next(), axes.next()) else {
        return Err(StartupError::Config("two axes are needed".into()));
    };
    Ok(Commissioned {
        layout: Layout {
            axes: [left_layout, right_layout],
            forces: force_layout,
        },
        start_positions,
        force_per_mille_n,
        identities,
    })
}

fn send<T: Transport>(bus: &mut T, frame: &crate::protocol::Frame) -> Result<(), StartupError> {
    bus.send(frame)
        .map_err(|e| StartupError::Bus(e.to_string()))
}

fn wait_boot_ups<T: Transport>(
    bus: &mut T,
    nodes: &[Node],
    timeout_s: f64,
) -> Result<(), StartupError> {
    wait_states(bus, nodes, timeout_s, NmtState::BootUp).map_err(|w| match w {
        Waited::Bus(e) => StartupError::Bus(e),
        Waited::TimedOut { node, waited_s, .. } => StartupError::NoBootUp {
            role: nodes[node].role,
            node: nodes[node].id,
            waited_s,
        },
    })
}

fn wait_operational<T: Transport>(
    bus: &mut T,
    nodes: &[Node],
    cfg: &CanopenConfig,
) -> Result<(), StartupError> {
    // Two heartbeat periods and a margin: each node reports its new state in its
    // next heartbeat.
    let timeout_s = (3.0 * cfg.node_heartbeat_ms as f64 / 1e3 + 0.5).max(cfg.sdo_timeout_s);
    wait_states(bus, nodes, timeout_s, NmtState::Operational).map_err(|w| match w {
        Waited::Bus(e) => StartupError::Bus(e),
        Waited::TimedOut {
            node,
            waited_s,
            last,
        } => StartupError::NotOperational {
            role: nodes[node].role,
            node: nodes[node].id,
            waited_s,
            state: last.map_or("no heartbeat", NmtState::name),
        },
    })
}

/// Why [`wait_states`] gave up.
enum Waited {
    /// The bus failed.
    Bus(String),
    /// `nodes[node]` had not reported the state after `waited_s`; `last` is what
    /// it reported last, if anything.
    TimedOut {
        node: usize,
        waited_s: f64,
        last: Option<NmtState>,
    },
}

/// Reads error-control frames (boot-up, heartbeats) until every node of `nodes`
/// has reported `want`, for at most `timeout_s`.
fn wait_states<T: Transport>(
    bus: &mut T,
    nodes: &[Node],
    timeout_s: f64,
    want: NmtState,
) -> Result<(), Waited> {
    let start = Instant::now();
    let mut state: Vec<Option<NmtState>> = vec![None; nodes.len()];
    while let Some(i) = state.iter().position(|s| *s != Some(want)) {
        let waited_s = start.elapsed().as_secs_f64();
        if waited_s >= timeout_s {
            return Err(Waited::TimedOut {
                node: i,
                waited_s,
                last: state[i],
            });
        }
        let left = Duration::from_secs_f64((timeout_s - waited_s).max(0.001));
        match bus.recv_timeout(left) {
            Ok(Some(BusEvent::Frame(r))) => {
                if let Some((id, s)) = decode_error_control(&r.frame) {
                    // Once reported, it counts: a boot-up is followed by heartbeats
                    // of PRE-OPERATIONAL.
                    if let Some(k) = nodes.iter().position(|n| n.id == id) {
                        if state[k] != Some(want) {
                            state[k] = Some(s);
                        }
                    }
                }
            }
            Ok(_) => {}
            Err(e) => return Err(Waited::Bus(e.to_string())),
        }
    }
    Ok(())
}

/// Checks 0x1000 and 0x1018 against the EDS (and 0x6502 bit 7 on an axis);
/// returns the identity read.
fn check_identity<T: Transport>(
    bus: &mut T,
    sdo: &mut SdoClient,
    n: &Node,
) -> Result<[u32; 4], StartupError> {
    let sdo_err = |error| StartupError::Sdo {
        role: n.role,
        error,
    };
    let device_type = sdo.upload_u32(bus, n.id, 0x1000, 0).map_err(sdo_err)?;
    let expected_type = n.eds.od.u32(0x1000, 0).unwrap_or(device_type);
    if device_type & 0xFFFF != expected_type & 0xFFFF {
        return Err(StartupError::Identity {
            role: n.role,
            node: n.id,
            index: 0x1000,
            sub: 0,
            what: "device type (its low word is the device profile)",
            found: device_type,
            expected: expected_type,
        });
    }
    let profile = if n.is_axis { 402 } else { 404 };
    if device_type & 0xFFFF != profile {
        return Err(StartupError::Unsupported {
            role: n.role,
            node: n.id,
            index: 0x1000,
            sub: 0,
            value: device_type,
            why: format!("the {} must be a CiA {profile} device", n.role),
        });
    }
    let mut identity = [0u32; 4];
    for (k, what) in [(1u8, "vendor id"), (2, "product code")] {
        let found = sdo.upload_u32(bus, n.id, 0x1018, k).map_err(sdo_err)?;
        identity[k as usize - 1] = found;
        let expected = n
            .eds
            .od
            .u32(0x1018, k)
            .ok()
            .filter(|v| *v != 0)
            .or(match k {
                1 => n.eds.device_info.vendor_number.filter(|v| *v != 0),
                _ => n.eds.device_info.product_number.filter(|v| *v != 0),
            });
        if let Some(expected) = expected {
            if found != expected {
                return Err(StartupError::Identity {
                    role: n.role,
                    node: n.id,
                    index: 0x1018,
                    sub: k,
                    what,
                    found,
                    expected,
                });
            }
        }
    }
    for k in [3u8, 4] {
        identity[k as usize - 1] = sdo.upload_u32(bus, n.id, 0x1018, k).unwrap_or(0);
    }
    if n.is_axis {
        let modes = sdo.upload_u32(bus, n.id, 0x6502, 0).map_err(sdo_err)?;
        if modes & 0x80 == 0 {
            return Err(StartupError::Unsupported {
                role: n.role,
                node: n.id,
                index: 0x6502,
                sub: 0,
                value: modes,
                why: "the drive must support cyclic synchronous position mode (bit 7)".into(),
            });
        }
    }
    Ok(identity)
}

fn wait_mode<T: Transport>(
    bus: &mut T,
    sdo: &mut SdoClient,
    n: &Node,
    timeout_s: f64,
) -> Result<(), StartupError> {
    let start = Instant::now();
    loop {
        let mode = sdo
            .upload_i8(bus, n.id, 0x6061, 0)
            .map_err(|error| StartupError::Sdo {
                role: n.role,
                error,
            })?;
        if mode == 8 {
            return Ok(());
        }
        if start.elapsed().as_secs_f64() > timeout_s {
            return Err(StartupError::Unsupported {
                role: n.role,
                node: n.id,
                index: 0x6061,
                sub: 0,
                value: mode as u8 as u32,
                why: format!(
                    "modes of operation display is {mode} {timeout_s:.1} s after writing 8 (cyclic synchronous position) to 0x6060"
                ),
            });
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Reads one PDO's COB-ID and mapping back from the node.
fn read_pdo<T: Transport>(
    bus: &mut T,
    sdo: &mut SdoClient,
    n: &Node,
    direction: PdoDirection,
    k: u8,
) -> Result<Option<Pdo>, StartupError> {
    let sdo_err = |error| StartupError::Sdo {
        role: n.role,
        error,
    };
    let (comm_index, map_index) = (direction.comm_index(k), direction.mapping_index(k));
    // A PDO the node does not have (fewer than four) is not an error.
    let cob_id = match sdo.upload_u32(bus, n.id, comm_index, 1) {
        Err(SdoError::Abort { code, .. }) if code == AbortCode::OBJECT_DOES_NOT_EXIST => {
            return Ok(None)
        }
        r => r.map_err(sdo_err)?,
    };
    if cob_id & 0x8000_0000 != 0 {
        return Ok(None);
    }
    let count = sdo.upload_u8(bus, n.id, map_index, 0).map_err(sdo_err)?;
    let mut objects = Vec::new();
    for s in 1..=count {
        let raw = sdo.upload_u32(bus, n.id, map_index, s).map_err(sdo_err)?;
        objects.push(MappedObject::from_raw(raw));
    }
    let mapping = PdoMapping::new(&objects).map_err(|e| StartupError::Unsupported {
        role: n.role,
        node: n.id,
        index: map_index,
        sub: 0,
        value: count as u32,
        why: format!("its mapping cannot be used: {e}"),
    })?;
    let transmission = sdo.upload_u8(bus, n.id, comm_index, 2).map_err(sdo_err)?;
    Ok(Some(Pdo {
        cob_id: (cob_id & 0x7FF) as u16,
        mapping,
        every_syncs: if (1..=240).contains(&transmission) {
            transmission
        } else {
            1
        },
    }))
}

fn find(mapping: &PdoMapping, index: u16, sub: u8) -> Option<usize> {
    mapping
        .entries()
        .iter()
        .position(|m| m.index == index && m.sub == sub)
}

fn read_axis_layout<T: Transport>(
    bus: &mut T,
    sdo: &mut SdoClient,
    n: &Node,
    velocity: bool,
) -> Result<AxisLayout, StartupError> {
    let missing = |index: u16, what: &str| StartupError::Unsupported {
        role: n.role,
        node: n.id,
        index,
        sub: 0,
        value: 0,
        why: format!("{what} must be mapped into a synchronous PDO (the DCF's mapping lacks it)"),
    };
    let mut rx = Vec::new();
    let mut tx = Vec::new();
    for k in 0..4u8 {
        if let Some(p) = read_pdo(bus, sdo, n, PdoDirection::Receive, k)? {
            rx.push(p);
        }
        if let Some(p) = read_pdo(bus, sdo, n, PdoDirection::Transmit, k)? {
            tx.push(p);
        }
    }
    let locate = |pdos: &[Pdo], index: u16| {
        pdos.iter()
            .enumerate()
            .find_map(|(i, p)| find(&p.mapping, index, 0).map(|e| (i, e)))
    };
    let field = |pdos: &[Pdo], index: u16, what: &str| {
        locate(pdos, index).ok_or_else(|| missing(index, what))
    };
    let controlword = field(&rx, 0x6040, "the controlword 0x6040")?;
    let target = field(&rx, 0x607A, "the target position 0x607A")?;
    let velocity_offset = if velocity {
        Some(field(&rx, 0x60B1, "the velocity offset 0x60B1")?)
    } else {
        None
    };
    let statusword = field(&tx, 0x6041, "the statusword 0x6041")?;
    let position = field(&tx, 0x6064, "the position actual value 0x6064")?;
    let force = locate(&tx, 0x6077);
    let rx_field = |(p, e): (usize, usize)| RxField { pdo: p, entry: e };
    let tx_field = |(p, e): (usize, usize)| TxField { pdo: p, entry: e };
    Ok(AxisLayout {
        node: n.id,
        rpdos: rx,
        tpdos: tx,
        controlword: rx_field(controlword),
        target: rx_field(target),
        velocity_offset: velocity_offset.map(rx_field),
        statusword: tx_field(statusword),
        position: tx_field(position),
        force: force.map(tx_field),
    })
}

fn read_force_layout<T: Transport>(
    bus: &mut T,
    sdo: &mut SdoClient,
    n: &Node,
    f: &super::config::ForceNodeConfig,
) -> Result<ForceLayout, StartupError> {
    let mut tx = Vec::new();
    for k in 0..4u8 {
        if let Some(p) = read_pdo(bus, sdo, n, PdoDirection::Transmit, k)? {
            tx.push(p);
        }
    }
    let locate = |index: u16, sub: u8| {
        tx.iter()
            .enumerate()
            .find_map(|(i, p)| find(&p.mapping, index, sub).map(|e| TxField { pdo: i, entry: e }))
            .ok_or_else(|| StartupError::Unsupported {
                role: n.role,
                node: n.id,
                index,
                sub,
                value: 0,
                why: "this channel must be mapped into a transmit PDO".into(),
            })
    };
    let forces = [
        locate(0x9130, f.force_channels[0])?,
        locate(0x9130, f.force_channels[1])?,
    ];
    let pressures = if f.pressure_channels.len() == 6 {
        let mut p = [TxField { pdo: 0, entry: 0 }; 6];
        for (slot, &c) in p.iter_mut().zip(f.pressure_channels.iter()) {
            *slot = locate(0x7130, c)?;
        }
        Some(p)
    } else {
        None
    };
    Ok(ForceLayout {
        node: n.id,
        tpdos: tx,
        forces,
        pressures,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_periods_are_exact() {
        assert_eq!(interpolation_period(0.001), Some((1, -3)));
        assert_eq!(interpolation_period(0.002), Some((2, -3)));
        assert_eq!(interpolation_period(0.0005), Some((5, -4)));
        assert_eq!(interpolation_period(0.02), Some((2, -2)));
        assert_eq!(interpolation_period(1.0 / 3000.0), None);
    }
}
