//! Frames produced by the Rust encoder, decoded by Python's `cantools` with the
//! shipped DBC, give back the physical values that were encoded.
//!
//! Needs `python3` with `cantools` (`./run-tests` installs it); without them this
//! test fails with a message saying so, it is never skipped.

use std::io::Write;
use std::process::{Command, Stdio};

use hisrig_drivers::protocol::*;
use serde_json::Value;

fn messages() -> Vec<(Message, Vec<(&'static str, f64)>)> {
    let mut v = vec![
        (
            Message::Command(CommandCode::EStop),
            vec![("command", 3.0), ("argument", 0.0)],
        ),
        (
            Message::Setpoint {
                actuator: Actuator::Left,
                position_m: 0.012345,
                velocity_m_s: Some(-0.31415),
            },
            vec![
                ("position", 0.012345),
                ("velocity", -0.31415),
                ("velocity_valid", 1.0),
            ],
        ),
        (
            Message::Setpoint {
                actuator: Actuator::Right,
                position_m: -0.065536,
                velocity_m_s: None,
            },
            vec![("position", -0.065536), ("velocity_valid", 0.0)],
        ),
        (
            Message::Feedback {
                actuator: Actuator::Right,
                position_m: Some(0.049999),
                force_n: Some(-59_999.0),
            },
            vec![
                ("position", 0.049999),
                ("force", -59_999.0),
                ("position_valid", 1.0),
                ("force_valid", 1.0),
            ],
        ),
        (
            Message::Heartbeat(ControllerState::Stopping),
            vec![("controller_state", 3.0)],
        ),
        (
            Message::Status(Status {
                state: DeviceState::Fault,
                faults: DeviceFaults(DeviceFaults::WATCHDOG | DeviceFaults::HYDRAULIC_LIMIT),
                rx_crc_errors: 17,
                rx_sequence_errors: 255,
                setpoint_age_ms: 20,
            }),
            vec![
                ("state", 2.0),
                ("faults", 129.0),
                ("rx_crc_errors", 17.0),
                ("rx_sequence_errors", 255.0),
                ("setpoint_age", 20.0),
            ],
        ),
        (
            Message::PressuresA([6.5e6, 24.999e6, 2.0e3]),
            vec![("p_ul", 6.5e6), ("p_ll", 24.999e6), ("p_ur", 2.0e3)],
        ),
        (
            Message::PressuresB([1.0e5, 4.0e6, 9.876e6]),
            vec![("p_lr", 1.0e5), ("p_g1", 4.0e6), ("p_g2", 9.876e6)],
        ),
        (
            Message::SimFault {
                kind: SimFaultKind::AddLatency,
                active: true,
                value: -123_456,
            },
            vec![("fault", 2.0), ("active", 1.0), ("value", -123_456.0)],
        ),
    ];
    // A sweep of feedback values across the whole range, both actuators.
    for i in 0..200 {
        let x = i as f64 / 199.0 * 2.0 - 1.0;
        let position_m = (x * 65_000.0).round() * 1e-6;
        let force_n = (x * 65_000.0).round();
        let actuator = if i % 2 == 0 {
            Actuator::Left
        } else {
            Actuator::Right
        };
        v.push((
            Message::Feedback {
                actuator,
                position_m: Some(position_m),
                force_n: Some(force_n),
            },
            vec![("position", position_m), ("force", force_n)],
        ));
    }
    v
}

#[test]
fn cantools_decodes_what_rust_encodes() {
    let cases = messages();
    let frames: Vec<Value> = cases
        .iter()
        .enumerate()
        .map(|(i, (m, _))| {
            let f = m.encode((i % 16) as u8).unwrap();
            let hex: String = f.data().iter().map(|b| format!("{b:02x}")).collect();
            serde_json::json!({"id": f.id(), "data": hex})
        })
        .collect();
    let dir = env!("CARGO_MANIFEST_DIR");
    let mut child = Command::new("python3")
        .arg(format!("{dir}/tests/cantools_decode.py"))
        .arg(format!("{dir}/hisrig.dbc"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python3 is needed for this test (./run-tests installs it with cantools)");
    child
        .stdin
        .take()
        .unwrap()
        .write_all(serde_json::to_string(&frames).unwrap().as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "cantools failed (install it with `pip install cantools`; ./run-tests does): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let decoded: Vec<Value> = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(decoded.len(), cases.len());
    for ((m, expect), d) in cases.iter().zip(&decoded) {
        assert_eq!(d["name"], m.def().name);
        for (signal, value) in expect {
            let got = d["signals"][*signal]
                .as_f64()
                .unwrap_or_else(|| panic!("{signal} missing in {d}"));
            let sig = m.def().signals.iter().find(|s| s.name == *signal).unwrap();
            assert!(
                (got - value).abs() <= 0.5 * sig.factor + 1e-9 * value.abs(),
                "{}.{signal}: cantools {got}, encoded {value}",
                m.def().name
            );
        }
        // The E2E fields decode too, and a CRC written from the document in Python
        // agrees with the Rust encoder's.
        assert!(d["signals"]["crc"].is_number() && d["signals"]["counter"].is_number());
        assert_eq!(
            d["crc_ok"],
            true,
            "{}: CRC differs from the documented algorithm",
            m.def().name
        );
    }
}
