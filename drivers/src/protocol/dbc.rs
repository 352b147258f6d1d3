//! The message set as a DBC file, written from the catalog. The repository ships
//! the result as `drivers/hisrig.dbc`; a test keeps the two identical.

use std::fmt::Write;

use super::catalog::{Node, Timing, MESSAGES};

/// Named raw values of one enumerated signal.
type ValueNames = &'static [(u32, &'static str)];

/// Value tables of the enumerated signals: (message id, signal, names).
const VALUE_TABLES: &[(u16, &str, ValueNames)] = &[
    (
        0x010,
        "command",
        &[
            (1, "enable"),
            (2, "disable"),
            (3, "estop"),
            (4, "clear_fault"),
            (5, "zero_load_cells"),
        ],
    ),
    (
        0x300,
        "controller_state",
        &[
            (0, "idle"),
            (1, "armed"),
            (2, "running"),
            (3, "stopping"),
            (4, "fault"),
            (5, "estop"),
        ],
    ),
    (
        0x310,
        "state",
        &[(0, "disabled"), (1, "enabled"), (2, "fault"), (3, "estop")],
    ),
    (
        0x7F0,
        "fault",
        &[
            (1, "drop_frames"),
            (2, "add_latency"),
            (3, "freeze_sensor"),
            (4, "force_bias"),
            (5, "silence"),
            (6, "corrupt_crc"),
        ],
    ),
];

fn quote(s: &str) -> String {
    s.replace('"', "'")
}

/// The DBC text. Every-cycle messages are given a cycle time of `cycle_ms`
/// (1 ms at the default 1 kHz loop).
pub fn dbc_text(cycle_ms: u32) -> String {
    let mut s = String::new();
    // Writing into a String cannot fail.
    let _ = writeln!(s, "VERSION \"hisrig {}\"\n", env!("CARGO_PKG_VERSION"));
    let _ = writeln!(s, "NS_ :\n\tCM_\n\tBA_DEF_\n\tBA_\n\tVAL_\n\tBA_DEF_DEF_\n");
    let _ = writeln!(s, "BS_:\n");
    let _ = writeln!(
        s,
        "BU_: {} {}\n",
        Node::Controller.name(),
        Node::Device.name()
    );
    for m in &MESSAGES {
        let _ = writeln!(s, "BO_ {} {}: {} {}", m.id, m.name, m.dlc, m.sender.name());
        for sig in m.signals {
            let _ = writeln!(
                s,
                " SG_ {} : {}|{}@1{} ({},{}) [{}|{}] \"{}\" {}",
                sig.name,
                sig.start_bit,
                sig.len,
                if sig.signed { '-' } else { '+' },
                sig.factor,
                sig.offset,
                sig.min,
                sig.max,
                sig.unit,
                m.sender.peer().name()
            );
        }
        let _ = writeln!(s);
    }
    for m in &MESSAGES {
        let _ = writeln!(s, "CM_ BO_ {} \"{}\";", m.id, quote(m.comment));
        for sig in m.signals {
            let _ = writeln!(
                s,
                "CM_ SG_ {} {} \"{}\";",
                m.id,
                sig.name,
                quote(sig.comment)
            );
        }
    }
    let _ = writeln!(s, "BA_DEF_ BO_ \"GenMsgCycleTime\" INT 0 65535;");
    let _ = writeln!(s, "BA_DEF_DEF_ \"GenMsgCycleTime\" 0;");
    for m in &MESSAGES {
        let ms = match m.timing {
            Timing::EveryCycle => cycle_ms,
            Timing::Period(ms) => ms as u32,
            Timing::Event { .. } => continue,
        };
        let _ = writeln!(s, "BA_ \"GenMsgCycleTime\" BO_ {} {};", m.id, ms);
    }
    for (id, signal, values) in VALUE_TABLES {
        let _ = write!(s, "VAL_ {id} {signal}");
        for (raw, name) in *values {
            let _ = write!(s, " {raw} \"{name}\"");
        }
        let _ = writeln!(s, " ;");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_tables_name_existing_signals() {
        for (id, signal, _) in VALUE_TABLES {
            let m = super::super::catalog::message(*id).unwrap();
            assert!(m.signals.iter().any(|s| s.name == *signal), "{signal}");
        }
    }

    /// The shipped DBC is exactly what the catalog produces: regenerate it with
    /// `cargo run -- can dbc > drivers/hisrig.dbc` after changing the catalog.
    #[test]
    fn the_shipped_dbc_is_current() {
        let shipped = include_str!("../../hisrig.dbc");
        assert_eq!(
            shipped,
            dbc_text(1),
            "drivers/hisrig.dbc is stale: regenerate it"
        );
    }
}
