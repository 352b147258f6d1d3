//! `[canopen]`: the rig's CANopen nodes (two CiA 402 axes and an optional CiA
//! 404 force / pressure node), their EDS or DCF files, unit scaling and the
//! master's timing. Every field has a default that fits the simulated CANopen
//! rig; `validate` names the field, the value and the allowed range.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::canopen::NodeId;

/// The shipped EDS files, by the name a config uses for them (`builtin:NAME`).
pub const BUILTIN_FILES: [(&str, &str); 5] = [
    (
        "hisrig-sim-axis.eds",
        include_str!("../../../eds/hisrig-sim-axis.eds"),
    ),
    (
        "hisrig-sim-forces.eds",
        include_str!("../../../eds/hisrig-sim-forces.eds"),
    ),
    (
        "hisrig-sim-left.dcf",
        include_str!("../../../eds/hisrig-sim-left.dcf"),
    ),
    (
        "hisrig-sim-right.dcf",
        include_str!("../../../eds/hisrig-sim-right.dcf"),
    ),
    (
        "hisrig-sim-forces.dcf",
        include_str!("../../../eds/hisrig-sim-forces.dcf"),
    ),
];

/// The text of a shipped file named `builtin:NAME`.
pub fn builtin_file(name: &str) -> Option<&'static str> {
    BUILTIN_FILES
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, text)| *text)
}

/// A config that cannot be used: the field, the value and what is allowed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("canopen.{field} = {value}: {allowed}")]
pub struct CanopenConfigError {
    /// The field, relative to `[canopen]` (e.g. `left.node`).
    pub field: String,
    /// The value given.
    pub value: String,
    /// What is allowed.
    pub allowed: String,
}

fn bad(field: &str, value: impl std::fmt::Display, allowed: &str) -> CanopenConfigError {
    CanopenConfigError {
        field: field.to_string(),
        value: value.to_string(),
        allowed: allowed.to_string(),
    }
}

/// `[canopen]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CanopenConfig {
    /// The bus bit rate (bit/s), for the bus-load check: 10 000..=1 000 000.
    pub bitrate_bps: u32,
    /// Node id of the master's own heartbeat (the drives consume it), 1..=127,
    /// distinct from every node's.
    pub master_node_id: u8,
    /// Period of the master's heartbeat (ms), 5..=1000.
    pub master_heartbeat_ms: u16,
    /// Heartbeat consumer time the drives get for the master (0x1016, ms),
    /// above `master_heartbeat_ms`, at most 10 000: a drive that does not hear the
    /// master for this long stops on its own.
    pub master_heartbeat_timeout_ms: u16,
    /// Producer heartbeat period every node gets (0x1017, ms), 5..=1000.
    pub node_heartbeat_ms: u16,
    /// How long the master waits for a node's heartbeat before it calls it lost
    /// (ms), above `node_heartbeat_ms`, at most 10 000.
    pub node_heartbeat_timeout_ms: u16,
    /// Cycles without a node's cyclic PDO before its data is stale (its cached
    /// feedback is invalidated and the run faults), 2..=100.
    pub pdo_timeout_cycles: u32,
    /// Longest wait for one SDO response at start-up (s), [0.05, 10].
    pub sdo_timeout_s: f64,
    /// Longest wait for every node's boot-up after the NMT reset (s), [0.1, 60].
    pub boot_timeout_s: f64,
    /// Longest wait for each CiA 402 state transition (s), [0.01, 5].
    pub state_timeout_s: f64,
    /// Highest bus load the configured PDO set may take at the loop rate,
    /// (0, 1]: 0.7 by default, leaving room for SDO, EMCY, heartbeats and the
    /// retransmissions after error frames.
    pub busload_budget: f64,
    /// The left axis.
    pub left: AxisConfig,
    /// The right axis.
    pub right: AxisConfig,
    /// Forces (and pressures) from the `[canopen.forces]` node; `false`: from
    /// the drives' own force actual value 0x6077, and no pressures.
    pub force_node: bool,
    /// The force / pressure measuring node (CiA 404), used when `force_node`.
    pub forces: Option<ForceNodeConfig>,
}

/// One CiA 402 axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AxisConfig {
    /// Node id, 1..=127.
    pub node: u8,
    /// The drive's EDS file (a path, or `builtin:hisrig-sim-axis.eds`): the
    /// identity and objects it must have.
    pub eds: String,
    /// A DCF to download at start-up instead of the master's own PDO mapping
    /// (a path or `builtin:NAME`); its PDO mapping must hold the objects the
    /// master needs.
    pub dcf: Option<String>,
    /// Position scaling: drive increments per metre of stroke (> 0); negative
    /// for a drive whose positive direction is down.
    pub increments_per_m: f64,
    /// Force scaling of the drive's 0x6077 (per mille of this force, N), used
    /// when there is no force node; `None` reads the rated force 0x6076 (mN).
    pub rated_force_n: Option<f64>,
    /// Following error window written to 0x6065 (m), `None` keeps the drive's.
    pub following_error_window_m: Option<f64>,
    /// Send the setpoint velocity as a velocity offset (0x60B1, in increments
    /// per second) in a second RPDO.
    pub velocity_offset: bool,
}

/// The CiA 404 force / pressure node.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ForceNodeConfig {
    /// Node id, 1..=127.
    pub node: u8,
    /// Its EDS file (path or `builtin:hisrig-sim-forces.eds`).
    pub eds: String,
    /// A DCF to download at start-up (path or `builtin:NAME`).
    pub dcf: Option<String>,
    /// Channels (sub-indices of the INT32 process value 0x9130) of the left and
    /// right load cells, 1..=8.
    pub force_channels: [u8; 2],
    /// Newtons per count of the force channels (> 0; negative flips the sign).
    pub force_unit_n: f64,
    /// Channels (sub-indices of the INT16 process value 0x7130) of the six HIS
    /// pressures p_ul, p_ll, p_ur, p_lr, p_g1, p_g2; empty when the rig has no
    /// pressure transducers on this node.
    pub pressure_channels: Vec<u8>,
    /// Pascals per count of the pressure channels (> 0).
    pub pressure_unit_pa: f64,
    /// The pressures' PDOs go out every this many SYNCs (1..=240): pressures
    /// are supervised at the device-status timeout, not every cycle.
    pub pressure_every_syncs: u8,
}

impl Default for CanopenConfig {
    fn default() -> Self {
        CanopenConfig {
            bitrate_bps: 1_000_000,
            master_node_id: 127,
            master_heartbeat_ms: 20,
            master_heartbeat_timeout_ms: 100,
            node_heartbeat_ms: 20,
            node_heartbeat_timeout_ms: 100,
            pdo_timeout_cycles: 5,
            sdo_timeout_s: 1.0,
            boot_timeout_s: 5.0,
            state_timeout_s: 0.5,
            busload_budget: 0.7,
            left: AxisConfig {
                node: 1,
                ..AxisConfig::default()
            },
            right: AxisConfig {
                node: 2,
                ..AxisConfig::default()
            },
            force_node: true,
            forces: Some(ForceNodeConfig::default()),
        }
    }
}

impl Default for AxisConfig {
    fn default() -> Self {
        AxisConfig {
            node: 1,
            eds: "builtin:hisrig-sim-axis.eds".into(),
            dcf: None,
            increments_per_m: 1e7,
            rated_force_n: None,
            following_error_window_m: None,
            velocity_offset: false,
        }
    }
}

impl Default for ForceNodeConfig {
    fn default() -> Self {
        ForceNodeConfig {
            node: 3,
            eds: "builtin:hisrig-sim-forces.eds".into(),
            dcf: None,
            force_channels: [1, 2],
            force_unit_n: 0.1,
            pressure_channels: vec![3, 4, 5, 6, 7, 8],
            pressure_unit_pa: 1000.0,
            pressure_every_syncs: 10,
        }
    }
}

fn node_id(field: &str, id: u8) -> Result<NodeId, CanopenConfigError> {
    NodeId::new(id).ok_or_else(|| bad(field, id, "must be a node id in [1, 127]"))
}

fn in_range(field: &str, v: f64, lo: f64, hi: f64, unit: &str) -> Result<(), CanopenConfigError> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(bad(field, v, &format!("must be in [{lo}, {hi}] {unit}")))
    }
}

impl AxisConfig {
    fn validate(&self, name: &str) -> Result<NodeId, CanopenConfigError> {
        let id = node_id(&format!("{name}.node"), self.node)?;
        let ipm = self.increments_per_m;
        if !(ipm.is_finite() && ipm.abs() >= 1.0 && ipm.abs() <= 1e12) {
            return Err(bad(
                &format!("{name}.increments_per_m"),
                ipm,
                "must be a finite number of increments per metre, 1 <= |value| <= 1e12",
            ));
        }
        // The stroke of any rig (well under 1 m) must fit an i32 position.
        if ipm.abs() * 1.0 > i32::MAX as f64 {
            return Err(bad(
                &format!("{name}.increments_per_m"),
                ipm,
                "one metre of stroke must fit the drive's 32-bit position (|value| <= 2147483647)",
            ));
        }
        if let Some(f) = self.rated_force_n {
            in_range(&format!("{name}.rated_force_n"), f, 1.0, 1e7, "N")?;
        }
        if let Some(w) = self.following_error_window_m {
            in_range(
                &format!("{name}.following_error_window_m"),
                w,
                1e-6,
                0.1,
                "m",
            )?;
        }
        if self.eds.is_empty() {
            return Err(bad(
                &format!("{name}.eds"),
                "\"\"",
                "must name the drive's EDS file",
            ));
        }
        Ok(id)
    }
}

impl ForceNodeConfig {
    fn validate(&self) -> Result<NodeId, CanopenConfigError> {
        let id = node_id("forces.node", self.node)?;
        for (i, c) in self.force_channels.iter().enumerate() {
            if !(1..=8).contains(c) {
                return Err(bad(
                    &format!("forces.force_channels[{i}]"),
                    c,
                    "must be a channel in [1, 8]",
                ));
            }
        }
        if !matches!(self.pressure_channels.len(), 0 | 6) {
            return Err(bad(
                "forces.pressure_channels",
                format!("{:?}", self.pressure_channels),
                "must list six channels (p_ul, p_ll, p_ur, p_lr, p_g1, p_g2) or none",
            ));
        }
        for (i, c) in self.pressure_channels.iter().enumerate() {
            if !(1..=8).contains(c) {
                return Err(bad(
                    &format!("forces.pressure_channels[{i}]"),
                    c,
                    "must be a channel in [1, 8]",
                ));
            }
        }
        let f = self.force_unit_n;
        if !(f.is_finite() && f != 0.0 && f.abs() <= 1e4) {
            return Err(bad(
                "forces.force_unit_n",
                f,
                "must be a non-zero number of newtons per count, |value| <= 1e4",
            ));
        }
        in_range(
            "forces.pressure_unit_pa",
            self.pressure_unit_pa,
            1e-3,
            1e7,
            "Pa",
        )?;
        if !(1..=240).contains(&self.pressure_every_syncs) {
            return Err(bad(
                "forces.pressure_every_syncs",
                self.pressure_every_syncs,
                "must be in [1, 240] SYNCs",
            ));
        }
        Ok(id)
    }
}

impl CanopenConfig {
    /// Checks every field and that no two nodes share an id.
    pub fn validate(&self) -> Result<(), CanopenConfigError> {
        if !(10_000..=1_000_000).contains(&self.bitrate_bps) {
            return Err(bad(
                "bitrate_bps",
                self.bitrate_bps,
                "must be in [10000, 1000000] bit/s",
            ));
        }
        let master = node_id("master_node_id", self.master_node_id)?;
        let check_ms = |field: &str, v: u16, lo: u16, hi: u16| {
            if (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(bad(field, v, &format!("must be in [{lo}, {hi}] ms")))
            }
        };
        check_ms("master_heartbeat_ms", self.master_heartbeat_ms, 5, 1000)?;
        check_ms(
            "master_heartbeat_timeout_ms",
            self.master_heartbeat_timeout_ms,
            self.master_heartbeat_ms.saturating_add(1),
            10_000,
        )?;
        check_ms("node_heartbeat_ms", self.node_heartbeat_ms, 5, 1000)?;
        check_ms(
            "node_heartbeat_timeout_ms",
            self.node_heartbeat_timeout_ms,
            self.node_heartbeat_ms.saturating_add(1),
            10_000,
        )?;
        if !(2..=100).contains(&self.pdo_timeout_cycles) {
            return Err(bad(
                "pdo_timeout_cycles",
                self.pdo_timeout_cycles,
                "must be in [2, 100] cycles",
            ));
        }
        in_range("sdo_timeout_s", self.sdo_timeout_s, 0.05, 10.0, "s")?;
        in_range("boot_timeout_s", self.boot_timeout_s, 0.1, 60.0, "s")?;
        in_range("state_timeout_s", self.state_timeout_s, 0.01, 5.0, "s")?;
        if !(self.busload_budget.is_finite()
            && self.busload_budget > 0.0
            && self.busload_budget <= 1.0)
        {
            return Err(bad(
                "busload_budget",
                self.busload_budget,
                "must be in (0, 1] (a fraction of the bus)",
            ));
        }
        let mut ids = vec![
            ("master_node_id", master),
            ("left.node", self.left.validate("left")?),
            ("right.node", self.right.validate("right")?),
        ];
        if self.force_node && self.forces.is_none() {
            return Err(bad(
                "force_node",
                true,
                "needs a [canopen.forces] table (or force_node = false: forces from the drives)",
            ));
        }
        if let Some(f) = self.force_node() {
            ids.push(("forces.node", f.validate()?));
        }
        for (i, (field, id)) in ids.iter().enumerate() {
            if let Some((other, _)) = ids[..i].iter().find(|(_, o)| o == id) {
                return Err(bad(
                    field,
                    id.get(),
                    &format!("must differ from {other} (every node needs its own id)"),
                ));
            }
        }
        Ok(())
    }

    /// The node ids: left, right, forces.
    pub fn node_ids(&self) -> (NodeId, NodeId, Option<NodeId>) {
        let id = |n: u8| NodeId::new(n).unwrap_or(NodeId::new(1).expect("1 is a node id"));
        (
            id(self.left.node),
            id(self.right.node),
            self.force_node().map(|f| id(f.node)),
        )
    }

    /// The force node, when the rig uses one.
    pub fn force_node(&self) -> Option<&ForceNodeConfig> {
        self.forces.as_ref().filter(|_| self.force_node)
    }
}

/// Where a file named in the config comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FileRef {
    /// A file shipped inside hisrig.
    Builtin(&'static str, &'static str),
    /// A path.
    Path(PathBuf),
}

impl FileRef {
    /// Resolves `text` (`builtin:NAME` or a path); an unknown builtin name is
    /// refused with the names there are.
    pub fn resolve(field: &str, text: &str) -> Result<FileRef, CanopenConfigError> {
        match text.strip_prefix("builtin:") {
            Some(name) => BUILTIN_FILES
                .iter()
                .find(|(n, _)| *n == name)
                .map(|(n, t)| FileRef::Builtin(n, t))
                .ok_or_else(|| {
                    let names: Vec<_> = BUILTIN_FILES.iter().map(|(n, _)| *n).collect();
                    bad(
                        field,
                        text,
                        &format!("must be a path or builtin: one of {}", names.join(", ")),
                    )
                }),
            None => Ok(FileRef::Path(PathBuf::from(text))),
        }
    }

    /// The file's text.
    pub fn read(&self) -> std::io::Result<String> {
        match self {
            FileRef::Builtin(_, text) => Ok((*text).to_string()),
            FileRef::Path(p) => std::fs::read_to_string(p),
        }
    }

    /// How messages name it.
    pub fn display(&self) -> String {
        match self {
            FileRef::Builtin(name, _) => format!("builtin:{name}"),
            FileRef::Path(p) => p.display().to_string(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_is_valid_and_round_trips_through_toml() {
        let c = CanopenConfig::default();
        c.validate().unwrap();
        let text = toml::to_string(&c).unwrap();
        let back: CanopenConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, c);
        for (name, text) in BUILTIN_FILES {
            assert!(!text.is_empty(), "{name}");
        }
    }

    #[test]
    fn bad_values_name_the_field_the_value_and_the_range() {
        type Change = Box<dyn Fn(&mut CanopenConfig)>;
        let cases: Vec<(Change, &str)> = vec![
            (
                Box::new(|c| c.left.node = 0),
                "canopen.left.node = 0: must be a node id in [1, 127]",
            ),
            (
                Box::new(|c| c.right.node = 1),
                "canopen.right.node = 1: must differ from left.node",
            ),
            (
                Box::new(|c| c.master_node_id = 3),
                "canopen.forces.node = 3: must differ from master_node_id",
            ),
            (
                Box::new(|c| c.left.increments_per_m = 0.0),
                "canopen.left.increments_per_m = 0:",
            ),
            (
                Box::new(|c| c.node_heartbeat_timeout_ms = 10),
                "canopen.node_heartbeat_timeout_ms = 10: must be in [21, 10000] ms",
            ),
            (
                Box::new(|c| c.busload_budget = 1.5),
                "canopen.busload_budget = 1.5: must be in (0, 1]",
            ),
            (
                Box::new(|c| c.forces.as_mut().unwrap().pressure_channels = vec![3]),
                "canopen.forces.pressure_channels = [3]: must list six channels",
            ),
            (
                Box::new(|c| c.forces.as_mut().unwrap().force_channels = [1, 9]),
                "canopen.forces.force_channels[1] = 9: must be a channel in [1, 8]",
            ),
        ];
        for (change, want) in cases {
            let mut c = CanopenConfig::default();
            change(&mut c);
            let e = c.validate().unwrap_err().to_string();
            assert!(e.starts_with(want), "{e}\n  wanted {want}");
        }
    }

    #[test]
    fn files_resolve_to_builtins_or_paths() {
        assert!(matches!(
            FileRef::resolve("left.eds", "builtin:hisrig-sim-axis.eds"),
            Ok(FileRef::Builtin("hisrig-sim-axis.eds", _))
        ));
        assert_eq!(
            FileRef::resolve("left.eds", "my.eds"),
            Ok(FileRef::Path("my.eds".into()))
        );
        let e = FileRef::resolve("left.eds", "builtin:x.eds")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("must be a path or builtin: one of hisrig-sim-axis.eds"),
            "{e}"
        );
    }
}
