//! The shipped EDS and DCF files read the same with Python's `canopen` package
//! (2.4.x, `objectdictionary.import_od`) as with the Rust parser: every object
//! and entry with its name, data type, access, PDO mapping, default,
//! configured value and limits, the device information, and a DCF's node id
//! and bit rate.
//!
//! Needs `python3` with `canopen` (`python3 -m pip install canopen==2.4.1`);
//! without them this test fails with a message saying so, it is never skipped.

use std::io::Write;
use std::process::{Command, Stdio};

use hisrig_drivers::canopen::eds::{load, ParsedFile};
use hisrig_drivers::canopen::od::{DataType, Entry, ObjectType};
use hisrig_drivers::canopen::pdo::as_i64;
use hisrig_drivers::canopen::NodeId;
use serde_json::{json, Value};

const FILES: [(&str, Option<u8>); 6] = [
    ("hisrig-sim-axis.eds", Some(1)),
    ("hisrig-sim-axis.eds", Some(2)),
    ("hisrig-sim-forces.eds", Some(3)),
    ("hisrig-sim-left.dcf", None),
    ("hisrig-sim-right.dcf", None),
    ("hisrig-sim-forces.dcf", None),
];

/// A value as Python's `canopen` holds it: int, float, str or {"hex": ...}.
fn py_value(data_type: DataType, bytes: &[u8]) -> Value {
    let mut raw = [0u8; 8];
    let n = bytes.len().min(8);
    raw[..n].copy_from_slice(&bytes[..n]);
    let raw = u64::from_le_bytes(raw);
    match data_type {
        DataType::VisibleString => json!(String::from_utf8_lossy(bytes)),
        DataType::OctetString | DataType::Domain => {
            let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
            json!({ "hex": hex })
        }
        DataType::Real32 => json!(f32::from_bits(raw as u32) as f64),
        DataType::Real64 => json!(f64::from_bits(raw)),
        t if t.is_signed_integer() => json!(as_i64(raw, bytes.len() as u8 * 8)),
        _ => json!(raw),
    }
}

fn py_entry(file: &ParsedFile, e: &Entry) -> Value {
    let configured = file.configured().contains(&(e.index, e.sub));
    let limit = |l: &Option<Vec<u8>>| match l {
        Some(b) => py_value(e.data_type, b),
        None => Value::Null,
    };
    json!({
        "index": e.index,
        "sub": e.sub,
        "name": e.name,
        "data_type": e.data_type.code(),
        "access": e.access.as_eds(),
        "pdo_mappable": e.pdo_mappable,
        "default": py_value(e.data_type, &e.default),
        "value": if configured { py_value(e.data_type, &e.value) } else { Value::Null },
        "min": limit(&e.low_limit),
        "max": limit(&e.high_limit),
    })
}

/// The Rust parser's view in the shape `eds_dump.py` prints.
fn rust_view(path: &str, file: &ParsedFile) -> Value {
    let objects: Vec<Value> = file
        .od
        .objects()
        .iter()
        .map(|o| {
            let kind = match o.object_type {
                ObjectType::Var => "var",
                ObjectType::Array => "array",
                ObjectType::Record => "record",
            };
            let entries: Vec<Value> = file
                .od
                .subs(o.index)
                .iter()
                .map(|e| py_entry(file, e))
                .collect();
            json!({ "index": o.index, "name": o.name, "type": kind, "entries": entries })
        })
        .collect();
    let d = &file.device_info;
    let dcf = file.commissioning.as_ref();
    json!({
        "path": path,
        "node_id": dcf.and_then(|c| c.node_id).map(|n| n.get()),
        "bitrate": dcf.and_then(|c| c.baud_rate_kbit_s).map(|b| b as u32 * 1000),
        "device": {
            "vendor_name": d.vendor_name,
            "vendor_number": d.vendor_number,
            "product_name": d.product_name,
            "product_number": d.product_number,
            "revision_number": d.revision_number,
            "order_code": d.order_code,
            "baud_rates": d.baud_rates_kbit_s.iter().map(|&b| b as u32 * 1000).collect::<Vec<_>>(),
            "granularity": d.granularity != 0,
            "nr_of_rx_pdo": d.nr_of_rx_pdo,
            "nr_of_tx_pdo": d.nr_of_tx_pdo,
            "simple_boot_up_slave": d.simple_boot_up_slave,
        },
        "objects": objects,
    })
}

#[test]
fn python_canopen_reads_the_shipped_files_as_we_do() {
    let dir = env!("CARGO_MANIFEST_DIR");
    let request: Vec<Value> = FILES
        .iter()
        .map(|(name, node)| json!({ "path": format!("{dir}/eds/{name}"), "node": node }))
        .collect();
    let mut child = Command::new("python3")
        .arg(format!("{dir}/tests/eds_dump.py"))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python3 is needed for this test (with `python3 -m pip install canopen==2.4.1`)");
    child
        .stdin
        .take()
        .unwrap()
        .write_all(serde_json::to_string(&request).unwrap().as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "python canopen failed (install it with `python3 -m pip install canopen==2.4.1`): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let python: Vec<Value> = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(python.len(), FILES.len());

    for ((name, node), py) in FILES.iter().zip(&python) {
        let path = format!("{dir}/eds/{name}");
        let file = load(&path, node.and_then(NodeId::new)).unwrap_or_else(|e| panic!("{e}"));
        let ours = rust_view(&path, &file);
        let what = format!("{name} (node {node:?})");
        assert_eq!(ours["node_id"], py["node_id"], "{what}: node id");
        assert_eq!(ours["bitrate"], py["bitrate"], "{what}: bit rate");
        assert_eq!(ours["device"], py["device"], "{what}: device info");
        let (ours, py) = (
            ours["objects"].as_array().unwrap(),
            py["objects"].as_array().unwrap(),
        );
        let indices = |v: &[Value]| {
            v.iter()
                .map(|o| o["index"].as_u64().unwrap())
                .collect::<Vec<_>>()
        };
        assert_eq!(indices(ours), indices(py), "{what}: objects");
        let mut entries = 0;
        for (o, p) in ours.iter().zip(py) {
            let index = o["index"].as_u64().unwrap();
            assert_eq!(o["name"], p["name"], "{what} 0x{index:04X}: name");
            assert_eq!(o["type"], p["type"], "{what} 0x{index:04X}: object type");
            let (oe, pe) = (
                o["entries"].as_array().unwrap(),
                p["entries"].as_array().unwrap(),
            );
            assert_eq!(oe.len(), pe.len(), "{what} 0x{index:04X}: sub-indices");
            for (a, b) in oe.iter().zip(pe) {
                assert_eq!(a, b, "{what} 0x{index:04X} sub {}", a["sub"]);
                entries += 1;
            }
        }
        assert_eq!(entries, file.od.len(), "{what}: entries compared");
        if name.ends_with(".dcf") {
            let configured = oe_count(py, "value");
            assert_eq!(
                configured,
                file.configured().len(),
                "{what}: configured values"
            );
        }
    }
}

/// Entries with a non-null `key`.
fn oe_count(objects: &[Value], key: &str) -> usize {
    objects
        .iter()
        .flat_map(|o| o["entries"].as_array().unwrap())
        .filter(|e| !e[key].is_null())
        .count()
}
