//! The shipped DBC, parsed by an independent parser (`can-dbc`), agrees with the
//! Rust message catalog in every message and every signal.

use can_dbc::{ByteOrder, Dbc, MessageId, NumericValue, ValueType};
use hisrig_drivers::protocol::catalog::MESSAGES;

fn num(v: &NumericValue) -> f64 {
    match *v {
        NumericValue::Uint(u) => u as f64,
        NumericValue::Int(i) => i as f64,
        NumericValue::Double(d) => d,
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0)
}

#[test]
fn every_message_and_signal_matches_the_catalog() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/hisrig.dbc")).unwrap();
    let dbc =
        Dbc::try_from(text.as_str()).unwrap_or_else(|e| panic!("hisrig.dbc does not parse: {e:?}"));
    assert_eq!(dbc.messages.len(), MESSAGES.len());
    for def in &MESSAGES {
        let m = dbc
            .messages
            .iter()
            .find(|m| m.id == MessageId::Standard(def.id))
            .unwrap_or_else(|| panic!("{} (0x{:03X}) missing from the DBC", def.name, def.id));
        assert_eq!(m.name, def.name);
        assert_eq!(m.size, def.dlc as u64, "{}", def.name);
        assert_eq!(
            m.transmitter.as_deref(),
            Some(def.sender.name()),
            "{}",
            def.name
        );
        assert_eq!(m.signals.len(), def.signals.len(), "{}", def.name);
        for sig in def.signals {
            let s = m
                .signals
                .iter()
                .find(|s| s.name == sig.name)
                .unwrap_or_else(|| panic!("{}.{} missing", def.name, sig.name));
            let what = format!("{}.{}", def.name, sig.name);
            assert_eq!(s.start_bit, sig.start_bit as u64, "{what} start bit");
            assert_eq!(s.size, sig.len as u64, "{what} size");
            assert_eq!(s.byte_order, ByteOrder::LittleEndian, "{what} byte order");
            let signed = s.value_type == ValueType::Signed;
            assert_eq!(signed, sig.signed, "{what} signedness");
            assert!(
                close(s.factor, sig.factor),
                "{what} factor {} vs {}",
                s.factor,
                sig.factor
            );
            assert!(close(s.offset, sig.offset), "{what} offset");
            assert!(
                close(num(&s.min), sig.min),
                "{what} min {:?} vs {}",
                s.min,
                sig.min
            );
            assert!(
                close(num(&s.max), sig.max),
                "{what} max {:?} vs {}",
                s.max,
                sig.max
            );
            assert_eq!(s.unit, sig.unit, "{what} unit");
            assert_eq!(
                s.receivers,
                vec![def.sender.peer().name().to_string()],
                "{what} receivers"
            );
        }
    }
}
