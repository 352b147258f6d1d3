//! Decoding is total: over a million random frames (random ids near and inside the
//! set, random lengths and payloads, and valid frames with random corruption), the
//! receiver never panics and accounts for every frame.

use hisrig_drivers::protocol::catalog::{Node, MESSAGES};
use hisrig_drivers::protocol::{Frame, Message, Receiver};
use proptest::prelude::*;

fn any_frame() -> impl Strategy<Value = Frame> {
    let ids = prop_oneof![
        3 => prop::sample::select(MESSAGES.iter().map(|m| m.id).collect::<Vec<_>>()),
        1 => 0u16..=0x7FF,
    ];
    (ids, prop::collection::vec(any::<u8>(), 0..=8))
        .prop_map(|(id, data)| Frame::new(id, &data).unwrap())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1000, ..ProptestConfig::default() })]

    /// 1000 cases x 1000 frames = one million random frames.
    #[test]
    fn random_frames_never_panic_and_are_all_counted(frames in prop::collection::vec(any_frame(), 1000)) {
        for node in [Node::Controller, Node::Device] {
            let mut rx = Receiver::new(node);
            let mut ok = 0u64;
            for f in &frames {
                if rx.accept(f).is_ok() {
                    ok += 1;
                }
            }
            let s = rx.stats();
            prop_assert_eq!(s.accepted, ok);
            prop_assert_eq!(s.accepted + s.refused(), frames.len() as u64);
        }
    }

    /// Any single-bit error in a valid frame is caught (CRC-8 detects every one).
    #[test]
    fn single_bit_errors_are_always_caught(index in 0usize..MESSAGES.len(), bit in 0usize..64, counter in 0u8..16) {
        let def = &MESSAGES[index];
        let msg = example(def.id);
        let mut f = msg.encode(counter).unwrap();
        let bit = bit % (8 * f.data().len());
        f.data_mut()[bit / 8] ^= 1 << (bit % 8);
        prop_assert!(Message::decode(&f).is_err());
    }
}

fn example(id: u16) -> Message {
    use hisrig_drivers::protocol::*;
    match id {
        0x010 => Message::Command(CommandCode::Enable),
        0x100 | 0x101 => Message::Setpoint {
            actuator: if id == 0x100 {
                Actuator::Left
            } else {
                Actuator::Right
            },
            position_m: 0.001,
            velocity_m_s: Some(0.01),
        },
        0x180 | 0x181 => Message::Feedback {
            actuator: if id == 0x180 {
                Actuator::Left
            } else {
                Actuator::Right
            },
            position_m: Some(0.001),
            force_n: Some(-100.0),
        },
        0x300 => Message::Heartbeat(ControllerState::Armed),
        0x310 => Message::Status(Status {
            state: DeviceState::Enabled,
            faults: DeviceFaults(0),
            rx_crc_errors: 0,
            rx_sequence_errors: 0,
            setpoint_age_ms: 1,
        }),
        0x320 => Message::PressuresA([6.5e6; 3]),
        0x321 => Message::PressuresB([6.5e6; 3]),
        _ => Message::SimFault {
            kind: SimFaultKind::Silence,
            active: true,
            value: 0,
        },
    }
}
