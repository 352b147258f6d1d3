//! Proof that the vcan path is real: two SocketCAN sockets on `$HISRIG_VCAN`
//! (default `vcan0`) exchange classic and CAN FD frames, received with kernel
//! timestamps (`SO_TIMESTAMPNS`), and a 1000-frame round trip prints its latency
//! distribution.
//!
//! Needs vcan: run through `tests/vcan-vm/run` (`./run-tests` does), natively on
//! a host whose kernel has vcan, in a QEMU guest otherwise. The guest is 20-35x
//! slower, so nothing here asserts timing: only ids, payloads, order, counts and
//! that each kernel timestamp lies between the send and the receive.
//!
//! Each test filters on its own id range, so they can run in parallel and next
//! to other traffic on the interface.

use std::time::{Duration, Instant, SystemTime};

use socketcan::id::{FdFlags, CAN_EFF_FLAG};
use socketcan::{
    CanAnyFrame, CanFdFrame, CanFdSocket, CanFilter, CanFrame, CanSocket, EmbeddedFrame,
    ExtendedId, Frame, Socket, SocketOptions, StandardId,
};

/// How long a receive may wait before the frame counts as lost (the guest
/// stalls for milliseconds now and then; seconds mean the frame is gone).
const RECV_TIMEOUT: Duration = Duration::from_secs(5);

fn iface() -> String {
    std::env::var("HISRIG_VCAN").unwrap_or_else(|_| "vcan0".into())
}

/// True inside the tests/vcan-vm guest, which always gives the interface the
/// CAN FD MTU.
fn in_guest() -> bool {
    std::env::var_os("HISRIG_VCAN_GUEST").is_some()
}

fn sff(id: u16) -> StandardId {
    StandardId::new(id).expect("standard id")
}

fn eff(id: u32) -> ExtendedId {
    ExtendedId::new(id).expect("extended id")
}

/// A receive filter for standard ids `base..base + 0x100` (`base` a multiple of 0x100).
fn sff_block(base: u32) -> CanFilter {
    CanFilter::new(base, 0x700 | CAN_EFF_FLAG)
}

/// Opens a socket on the test interface, with a clear message when it is missing.
fn open<S: Socket>() -> S {
    let name = iface();
    S::open(&name).unwrap_or_else(|e| {
        panic!("cannot open CAN interface {name}: {e} (run through tests/vcan-vm/run)")
    })
}

/// A receiving socket: kernel timestamps on, `filters` only, bounded waits.
fn receiver<S: Socket + SocketOptions>(filters: &[CanFilter]) -> S {
    let rx: S = open();
    rx.set_filters(filters).expect("set CAN_RAW_FILTER");
    rx.set_recv_timestamp(true).expect("enable SO_TIMESTAMPNS");
    rx.set_read_timeout(RECV_TIMEOUT).expect("set SO_RCVTIMEO");
    rx
}

/// Checks that a kernel receive timestamp lies between the send and the
/// receive as seen by this process (the same realtime clock).
fn assert_stamp_between(ts: SystemTime, before: SystemTime, after: SystemTime, what: &str) {
    assert!(
        before <= ts && ts <= after,
        "{what}: kernel timestamp {ts:?} is not between the send ({before:?}) and the receive ({after:?})"
    );
}

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i]
}

fn micros(d: Duration) -> f64 {
    d.as_secs_f64() * 1e6
}

fn summary(name: &str, mut samples: Vec<Duration>) -> String {
    samples.sort();
    format!(
        "{name}: p50 {:.1} us, p90 {:.1} us, p99 {:.1} us, max {:.1} us",
        micros(percentile(&samples, 0.50)),
        micros(percentile(&samples, 0.90)),
        micros(percentile(&samples, 0.99)),
        micros(*samples.last().expect("samples")),
    )
}

#[test]
#[ignore = "needs vcan0: run through tests/vcan-vm/run (./run-tests does)"]
fn classic_frames_arrive_intact_with_kernel_timestamps() {
    let filters = [
        sff_block(0x100),
        CanFilter::new(0x01AB_CD00 | CAN_EFF_FLAG, 0x1FFF_FF00 | CAN_EFF_FLAG),
    ];
    let rx: CanSocket = receiver(&filters);
    let tx: CanSocket = open();
    tx.set_filters(&filters).expect("set CAN_RAW_FILTER");

    let frames = [
        CanFrame::new(sff(0x100), &[]),
        CanFrame::new(sff(0x101), &[0x01]),
        CanFrame::new(sff(0x1A5), &[0xDE, 0xAD, 0xBE, 0xEF]),
        CanFrame::new(sff(0x1FF), &[0, 1, 2, 3, 4, 5, 6, 7]),
        CanFrame::new(eff(0x01AB_CD00), &[0x55; 8]),
        CanFrame::new(eff(0x01AB_CDFF), &[9, 8, 7]),
        CanFrame::new_remote(sff(0x180), 4),
    ]
    .map(|f| f.expect("valid frame"));

    let mut last_ts = SystemTime::UNIX_EPOCH;
    for sent in &frames {
        let before = SystemTime::now();
        tx.write_frame(sent).expect("write frame");
        let (got, ts) = rx
            .read_frame_with_timestamp()
            .unwrap_or_else(|e| panic!("frame {:#x} not received: {e}", sent.raw_id()));
        let after = SystemTime::now();

        let what = format!("frame {:#x}", sent.raw_id());
        assert_eq!(
            got.id_word(),
            sent.id_word(),
            "{what}: id word (with EFF/RTR flags)"
        );
        assert_eq!(
            got.is_extended(),
            sent.is_extended(),
            "{what}: extended flag"
        );
        assert_eq!(
            got.is_remote_frame(),
            sent.is_remote_frame(),
            "{what}: remote flag"
        );
        assert_eq!(got.dlc(), sent.dlc(), "{what}: DLC");
        assert_eq!(got.data(), sent.data(), "{what}: payload");
        assert_stamp_between(ts, before, after, &what);
        assert!(ts >= last_ts, "{what}: kernel timestamps go backwards");
        last_ts = ts;
    }
    // The sender does not receive its own frames (CAN_RAW_RECV_OWN_MSGS is off),
    // though it listens on the same ids.
    tx.set_nonblocking(true).unwrap();
    if let Ok(f) = tx.read_frame() {
        panic!("the sending socket received {:#x} back", f.raw_id());
    }
}

#[test]
#[ignore = "needs vcan0: run through tests/vcan-vm/run (./run-tests does)"]
fn fd_frames_arrive_intact_when_the_mtu_allows() {
    let name = iface();
    let mtu_path = format!("/sys/class/net/{name}/mtu");
    let mtu: u32 = std::fs::read_to_string(&mtu_path)
        .unwrap_or_else(|e| panic!("cannot read {mtu_path}: {e} (run through tests/vcan-vm/run)"))
        .trim()
        .parse()
        .expect("numeric MTU");
    if mtu != 72 {
        assert!(
            !in_guest(),
            "the vcan-vm guest sets the CAN FD MTU 72, {name} has {mtu}"
        );
        println!("{name} has MTU {mtu}, not 72 (CAN FD): FD frames not tested (ip link set {name} mtu 72)");
        return;
    }
    let rx: CanFdSocket = receiver(&[
        sff_block(0x200),
        CanFilter::new(0x00FD_0000 | CAN_EFF_FLAG, 0x1FFF_0000 | CAN_EFF_FLAG),
    ]);
    let tx: CanFdSocket = open();
    tx.set_filter_drop_all().expect("set CAN_RAW_FILTER");

    let payload: Vec<u8> = (0..64u8).map(|i| i.wrapping_mul(37) ^ 0xA5).collect();
    let mut sent_frames: Vec<CanAnyFrame> = [0usize, 5, 8, 12, 16, 20, 24, 32, 48, 64]
        .iter()
        .enumerate()
        .map(|(i, &len)| {
            let flags = if i % 2 == 0 {
                FdFlags::BRS
            } else {
                FdFlags::empty()
            };
            let id = sff(0x200 + i as u16);
            CanAnyFrame::Fd(CanFdFrame::with_flags(id, &payload[..len], flags).expect("FD frame"))
        })
        .collect();
    sent_frames.push(CanAnyFrame::Fd(
        CanFdFrame::with_flags(eff(0x00FD_1234), &payload, FdFlags::BRS).expect("FD frame"),
    ));
    // A classic frame through the FD socket stays classic.
    sent_frames.push(
        CanFrame::new(sff(0x2FF), &payload[..8])
            .expect("frame")
            .into(),
    );

    for sent in &sent_frames {
        let before = SystemTime::now();
        tx.write_frame(sent).expect("write frame");
        let (got, ts) = rx
            .read_frame_with_timestamp()
            .unwrap_or_else(|e| panic!("frame {:#x} not received: {e}", sent.raw_id()));
        let after = SystemTime::now();

        let what = format!("frame {:#x} ({} bytes)", sent.raw_id(), sent.data().len());
        match (sent, &got) {
            (CanAnyFrame::Fd(s), CanAnyFrame::Fd(g)) => {
                assert_eq!(g.id_word(), s.id_word(), "{what}: id word");
                assert_eq!(g.len(), s.len(), "{what}: length");
                assert_eq!(g.data(), s.data(), "{what}: payload");
                assert_eq!(g.is_brs(), s.is_brs(), "{what}: BRS flag");
            }
            (CanAnyFrame::Normal(s), CanAnyFrame::Normal(g)) => {
                assert_eq!(g.id_word(), s.id_word(), "{what}: id word");
                assert_eq!(g.data(), s.data(), "{what}: payload");
            }
            _ => panic!("{what}: sent {sent:?}, received a different kind of frame: {got:?}"),
        }
        assert_stamp_between(ts, before, after, &what);
    }
}

#[test]
#[ignore = "needs vcan0: run through tests/vcan-vm/run (./run-tests does)"]
fn round_trip_distribution_over_1000_frames() {
    const N: u32 = 1000;
    let rx: CanSocket = receiver(&[sff_block(0x300)]);
    let tx: CanSocket = open();
    tx.set_filter_drop_all().expect("set CAN_RAW_FILTER");

    let mut round_trips = Vec::with_capacity(N as usize);
    let mut to_stamp = Vec::with_capacity(N as usize);
    for i in 0..N {
        let id = sff(0x300 + (i % 0x100) as u16);
        let mut data = [0u8; 8];
        data[..4].copy_from_slice(&i.to_le_bytes());
        data[4..].copy_from_slice(&(!i).to_le_bytes());
        let sent = CanFrame::new(id, &data).expect("frame");

        let before = SystemTime::now();
        let t0 = Instant::now();
        tx.write_frame(&sent).expect("write frame");
        let (got, ts) = rx
            .read_frame_with_timestamp()
            .unwrap_or_else(|e| panic!("frame {i} of {N} not received: {e}"));
        round_trips.push(t0.elapsed());
        let after = SystemTime::now();

        assert_eq!(got.id_word(), sent.id_word(), "frame {i}: id");
        assert_eq!(
            got.data(),
            &data,
            "frame {i}: payload (lost or reordered frames?)"
        );
        assert_stamp_between(ts, before, after, &format!("frame {i}"));
        to_stamp.push(ts.duration_since(before).expect("checked above"));
    }

    let place = if in_guest() {
        "QEMU guest (TCG)"
    } else {
        "native"
    };
    println!(
        "vcan round trip on {} ({place}), {N} frames, write on one socket, read on another:",
        iface()
    );
    println!("  {}", summary("write -> read returns", round_trips));
    println!(
        "  {}",
        summary("write -> kernel receive timestamp", to_stamp)
    );
}
