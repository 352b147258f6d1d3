//! Markdown tables of the message set for the protocol document, written from the
//! catalog so the document cannot drift from the code (a test checks it).

use std::fmt::Write;

use super::catalog::{Timing, MESSAGES};
use super::messages::*;

/// The message overview and one signal table per message, in Markdown.
pub fn message_tables_markdown() -> String {
    let mut s = String::new();
    let _ = writeln!(s, "| id | name | bytes | sender | timing | purpose |");
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for m in &MESSAGES {
        let timing = match m.timing {
            Timing::EveryCycle => "every control cycle (1 ms at 1 kHz)".to_string(),
            Timing::Period(ms) => format!("every {ms} ms"),
            Timing::Event { budget_ms } => format!("on event, at most every {budget_ms} ms"),
        };
        let _ = writeln!(
            s,
            "| 0x{:03X} | {} | {} | {} | {} | {} |",
            m.id,
            m.name,
            m.dlc,
            m.sender.name(),
            timing,
            m.comment
        );
    }
    for m in &MESSAGES {
        let _ = writeln!(s, "\n#### 0x{:03X} {}\n", m.id, m.name);
        let _ = writeln!(
            s,
            "| signal | start bit | bits | signed | factor | offset | min | max | unit | meaning |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|");
        for g in m.signals {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                g.name,
                g.start_bit,
                g.len,
                if g.signed { "yes" } else { "no" },
                g.factor,
                g.offset,
                g.min,
                g.max,
                g.unit,
                g.comment
            );
        }
    }
    s
}

/// Example frames with their bytes, as a Markdown table.
pub fn test_vectors_markdown() -> String {
    let examples = [
        (
            "COMMAND e-stop, counter 0",
            Message::Command(CommandCode::EStop),
            0u8,
        ),
        (
            "SETPOINT_L position 0.012345 m, velocity -0.31415 m/s (valid), counter 5",
            Message::Setpoint {
                actuator: Actuator::Left,
                position_m: 0.012345,
                velocity_m_s: Some(-0.31415),
            },
            5,
        ),
        (
            "SETPOINT_R position -0.05 m, no feed-forward, counter 15",
            Message::Setpoint {
                actuator: Actuator::Right,
                position_m: -0.05,
                velocity_m_s: None,
            },
            15,
        ),
        (
            "FEEDBACK_L position 0.002 m, force -3826 N, both valid, counter 1",
            Message::Feedback {
                actuator: Actuator::Left,
                position_m: Some(0.002),
                force_n: Some(-3826.0),
            },
            1,
        ),
        (
            "STATUS enabled, no faults, errors 0/0, setpoint age 1 ms, counter 2",
            Message::Status(Status {
                state: DeviceState::Enabled,
                faults: DeviceFaults(0),
                rx_crc_errors: 0,
                rx_sequence_errors: 0,
                setpoint_age_ms: 1,
            }),
            2,
        ),
        (
            "PRESSURES_A 6.5 / 6.5 / 6.5 MPa, counter 3",
            Message::PressuresA([6.5e6; 3]),
            3,
        ),
        (
            "HEARTBEAT running, counter 7",
            Message::Heartbeat(ControllerState::Running),
            7,
        ),
    ];
    let mut s = String::from("| frame | id | bytes |\n|---|---|---|\n");
    for (what, m, c) in examples {
        // The examples are in range by construction.
        if let Ok(f) = m.encode(c) {
            let hex: Vec<String> = f.data().iter().map(|b| format!("{b:02X}")).collect();
            let _ = writeln!(s, "| {what} | 0x{:03X} | `{}` |", f.id(), hex.join(" "));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    /// `drivers/can-protocol.md` carries the tables verbatim; regenerate with
    /// `cargo test -p hisrig-drivers -- --ignored print_tables --nocapture`.
    #[test]
    fn the_protocol_document_has_current_tables() {
        let doc = include_str!("../../can-protocol.md");
        assert!(
            doc.contains(&super::message_tables_markdown()),
            "drivers/can-protocol.md message tables are stale: regenerate them"
        );
        assert!(
            doc.contains(&super::test_vectors_markdown()),
            "drivers/can-protocol.md test vectors are stale: regenerate them"
        );
    }

    #[test]
    #[ignore = "prints the tables for the document"]
    fn print_tables() {
        println!("{}", super::message_tables_markdown());
        println!("{}", super::test_vectors_markdown());
    }
}
