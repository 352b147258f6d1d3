//! Worst-case bus load of the rig's CANopen traffic at a loop rate: SYNC, each
//! axis's RPDOs and TPDOs, the force node's TPDOs at their transmission types,
//! and every heartbeat, with the same worst-case frame length as the hisrig
//! protocol's figure (`crate::protocol::busload::worst_case_frame_bits`).

use crate::protocol::busload::worst_case_frame_bits;

use super::config::CanopenConfig;
use super::pdo_set::master_pdos;

/// One kind of frame's share of the bus.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameLoad {
    /// What it is ("SYNC", "left axis RPDO1", ...).
    pub name: String,
    /// Its COB-ID.
    pub cob_id: u16,
    /// Data bytes.
    pub dlc: u8,
    /// Interval between frames (s).
    pub period_s: f64,
    /// Worst-case bits per frame.
    pub frame_bits: u32,
    /// Fraction of the bus.
    pub load: f64,
}

/// The load of the configured PDO set.
#[derive(Debug, Clone, PartialEq)]
pub struct CanopenBusLoad {
    /// Loop (SYNC) rate (Hz).
    pub rate_hz: f64,
    /// Bit rate (bit/s).
    pub bitrate_bps: f64,
    /// Per frame kind.
    pub frames: Vec<FrameLoad>,
    /// Sum (fraction of the bus).
    pub total: f64,
    /// The configured budget (fraction).
    pub budget: f64,
}

impl CanopenBusLoad {
    /// True when the total is within the budget.
    pub fn within_budget(&self) -> bool {
        self.total <= self.budget
    }
}

/// The worst-case load of the master's own PDO set for `cfg` at `rate_hz`
/// (the set `start_up` writes when no DCF is given; a DCF's set is the same
/// objects in as many PDOs or more).
pub fn canopen_busload(cfg: &CanopenConfig, rate_hz: f64) -> CanopenBusLoad {
    let bitrate = cfg.bitrate_bps as f64;
    let cycle = 1.0 / rate_hz;
    let mut frames = Vec::new();
    let mut add = |name: String, cob_id: u16, dlc: u8, period_s: f64| {
        let frame_bits = worst_case_frame_bits(dlc);
        frames.push(FrameLoad {
            name,
            cob_id,
            dlc,
            period_s,
            frame_bits,
            load: frame_bits as f64 / period_s / bitrate,
        });
    };
    add("SYNC".into(), 0x080, 0, cycle);
    for p in master_pdos(cfg).iter().filter(|p| p.used) {
        add(p.name(), p.cob_id(), p.dlc(), cycle * p.every_syncs as f64);
    }
    let mut nodes = vec![("left axis", cfg.left.node), ("right axis", cfg.right.node)];
    if let Some(f) = cfg.force_node() {
        nodes.push(("forces", f.node));
    }
    for (role, node) in nodes {
        add(
            format!("{role} heartbeat"),
            0x700 + node as u16,
            1,
            cfg.node_heartbeat_ms as f64 / 1e3,
        );
    }
    add(
        "master heartbeat".into(),
        0x700 + cfg.master_node_id as u16,
        1,
        cfg.master_heartbeat_ms as f64 / 1e3,
    );
    let total = frames.iter().map(|f| f.load).sum();
    CanopenBusLoad {
        rate_hz,
        bitrate_bps: bitrate,
        frames,
        total,
        budget: cfg.busload_budget,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_reference_two_axis_set_is_about_55_percent_at_1_khz() {
        // Two axes, 6-byte RPDO and 8-byte TPDO each, and the SYNC: the figure of
        // the usual worst-case estimate (about 555 bits per cycle).
        let mut cfg = CanopenConfig {
            forces: None,
            ..CanopenConfig::default()
        };
        cfg.node_heartbeat_ms = 1000;
        cfg.master_heartbeat_ms = 1000;
        let load = canopen_busload(&cfg, 1000.0);
        let per_cycle_bits = 55 + 2 * (115 + 135);
        assert_eq!(per_cycle_bits, 555);
        assert!((load.total - 0.555).abs() < 0.001, "{}", load.total);
    }

    #[test]
    fn the_default_set_with_the_force_node_fits_its_budget_at_1_khz_not_at_2() {
        let cfg = CanopenConfig::default();
        let at_1k = canopen_busload(&cfg, 1000.0);
        assert!(at_1k.within_budget(), "{:.3}", at_1k.total);
        let at_2k = canopen_busload(&cfg, 2000.0);
        assert!(!at_2k.within_budget(), "{:.3}", at_2k.total);
    }
}
