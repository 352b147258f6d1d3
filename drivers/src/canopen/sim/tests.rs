//! Behaviour tests of the simulated CANopen rig on a virtual clock: a test
//! master builds every frame by hand (NMT, SYNC, SDO requests, RPDOs, its
//! heartbeat) and reads what the rig sends back.

use hisrig_model::his::HisParams;

use super::*;
use crate::canopen::cia402::statusword as sw;
use crate::canopen::emcy::Emcy;
use crate::canopen::nmt::{self, NmtCommand, NmtState};
use crate::canopen::pdo::{remap_writes, MappedObject, PdoComm, PdoDirection, PdoMapping};
use crate::canopen::sdo::{SdoRequest, SdoResponse};
use crate::canopen::{cob, NodeId};
use crate::simdev::Motion;

/// The default internal step (2 kHz).
const STEP_S: f64 = 0.0005;

fn n(id: u8) -> NodeId {
    NodeId::new(id).unwrap()
}

fn left() -> NodeId {
    n(1)
}

fn right() -> NodeId {
    n(2)
}

fn forces() -> NodeId {
    n(3)
}

fn quiet() -> SimDeviceConfig {
    SimDeviceConfig {
        load_cell_noise_n: 0.0,
        ..SimDeviceConfig::default()
    }
}

fn rpdo1(node: NodeId, cw: u16, target_inc: i32) -> Frame {
    let mut d = [0u8; 6];
    d[..2].copy_from_slice(&cw.to_le_bytes());
    d[2..].copy_from_slice(&target_inc.to_le_bytes());
    Frame::new(cob::rpdo(1, node), &d).unwrap()
}

/// The statusword, position and force of an axis's default TPDO1.
fn tpdo1(f: &Frame) -> (u16, i32, i16) {
    let d = f.data();
    assert_eq!(d.len(), 8, "{f:?}");
    (
        u16::from_le_bytes([d[0], d[1]]),
        i32::from_le_bytes([d[2], d[3], d[4], d[5]]),
        i16::from_le_bytes([d[6], d[7]]),
    )
}

fn emcys_of(frames: &[Frame], node: NodeId) -> Vec<Emcy> {
    frames
        .iter()
        .filter(|f| f.id() == cob::emcy(node))
        .map(|f| Emcy::from_bytes(f.data()).unwrap())
        .collect()
}

fn codes(e: &[Emcy]) -> Vec<u16> {
    e.iter().map(|e| e.code).collect()
}

/// A test master on a virtual clock, with a log of everything the rig sent.
struct Bus {
    rig: SimCanopenRig,
    t: f64,
    out: Vec<Frame>,
    log: Vec<(f64, Frame)>,
}

impl Bus {
    fn new() -> Bus {
        Bus::with(quiet())
    }

    fn with(cfg: SimDeviceConfig) -> Bus {
        Bus::with_nodes(cfg, &CanopenConfig::default())
    }

    fn with_nodes(cfg: SimDeviceConfig, nodes: &CanopenConfig) -> Bus {
        let mut b = Bus {
            rig: SimCanopenRig::new(cfg, HisParams::default(), nodes).unwrap(),
            t: 0.0,
            out: Vec::with_capacity(256),
            log: Vec::new(),
        };
        b.advance_to(0.0);
        b
    }

    fn advance_to(&mut self, t: f64) {
        self.t = t;
        self.out.clear();
        self.rig.advance(t, &mut self.out);
        for f in &self.out {
            self.log.push((t, *f));
        }
    }

    /// Runs `dt_s` in internal steps.
    fn run(&mut self, dt_s: f64) {
        let steps = (dt_s / STEP_S).round() as u64;
        for _ in 0..steps {
            let t = self.t + STEP_S;
            self.advance_to(t);
        }
    }

    fn send(&mut self, f: Frame) {
        self.rig.receive(self.t, &f);
    }

    fn mark(&self) -> usize {
        self.log.len()
    }

    fn since(&self, mark: usize) -> Vec<Frame> {
        self.log[mark..].iter().map(|(_, f)| *f).collect()
    }

    /// Sends `f` and runs one internal step: what that step sent.
    fn exchange(&mut self, f: Frame) -> Vec<Frame> {
        let k = self.mark();
        self.send(f);
        self.run(STEP_S);
        self.since(k)
    }

    fn nmt(&mut self, cmd: NmtCommand, target: Option<NodeId>) -> Vec<Frame> {
        self.exchange(cmd.frame(target))
    }

    fn sync(&mut self) -> Vec<Frame> {
        self.exchange(nmt::sync_frame())
    }

    /// One SDO request; the response within 20 ms, if any.
    fn sdo(&mut self, node: NodeId, req: SdoRequest) -> Option<SdoResponse> {
        let k = self.mark();
        self.send(req.frame(node));
        for _ in 0..40 {
            self.run(STEP_S);
            if let Some(f) = self.since(k).iter().find(|f| f.id() == cob::sdo_tx(node)) {
                return Some(SdoResponse::from_frame(f).unwrap());
            }
        }
        None
    }

    fn upload(&mut self, node: NodeId, index: u16, sub: u8) -> Result<Vec<u8>, AbortCode> {
        match self.sdo(node, SdoRequest::UploadInitiate { index, sub }) {
            Some(SdoResponse::UploadExpedited { size, data, .. }) => {
                Ok(data[..size.unwrap_or(4) as usize].to_vec())
            }
            Some(SdoResponse::UploadInitiate { .. }) => {
                let mut value = Vec::new();
                let mut toggle = false;
                loop {
                    match self.sdo(node, SdoRequest::UploadSegment { toggle }) {
                        Some(SdoResponse::UploadSegment {
                            last, len, data, ..
                        }) => {
                            value.extend_from_slice(&data[..len as usize]);
                            if last {
                                return Ok(value);
                            }
                        }
                        other => panic!("segment: {other:?}"),
                    }
                    toggle = !toggle;
                }
            }
            Some(SdoResponse::Abort { code, .. }) => Err(code),
            other => panic!("upload 0x{index:04X}:{sub}: {other:?}"),
        }
    }

    fn upload_u32(&mut self, node: NodeId, index: u16, sub: u8) -> u32 {
        let v = self.upload(node, index, sub).unwrap();
        let mut b = [0u8; 4];
        b[..v.len()].copy_from_slice(&v);
        u32::from_le_bytes(b)
    }

    fn download(
        &mut self,
        node: NodeId,
        index: u16,
        sub: u8,
        value: &[u8],
    ) -> Result<(), AbortCode> {
        let mut data = [0u8; 4];
        data[..value.len()].copy_from_slice(value);
        let req = SdoRequest::DownloadExpedited {
            index,
            sub,
            size: Some(value.len() as u8),
            data,
        };
        match self.sdo(node, req) {
            Some(SdoResponse::DownloadInitiate { .. }) => Ok(()),
            Some(SdoResponse::Abort { code, .. }) => Err(code),
            other => panic!("download 0x{index:04X}:{sub}: {other:?}"),
        }
    }

    fn od(&self, node: NodeId) -> &ObjectDictionary {
        self.rig.od(node).unwrap()
    }

    fn actual_inc(&self, a: Actuator) -> i32 {
        (self.rig.plant().sensed_positions_m()[a.index()] * INCREMENTS_PER_M).round() as i32
    }

    /// One 1 ms master cycle: the RPDOs given, the SYNC, then 1 ms of time.
    fn cycle(&mut self, rpdos: &[(NodeId, u16, i32)]) -> Vec<Frame> {
        let k = self.mark();
        for &(node, cw, target) in rpdos {
            self.send(rpdo1(node, cw, target));
        }
        self.send(nmt::sync_frame());
        self.run(0.001);
        self.since(k)
    }

    /// Both axes in CSP, every node OPERATIONAL, both axes walked to
    /// operation enabled with the target at the actual position.
    fn enable_both(&mut self) {
        for a in [left(), right()] {
            self.download(a, 0x6060, 0, &[8]).unwrap();
        }
        self.nmt(NmtCommand::Start, None);
        for cw in [0x06, 0x07, 0x0F] {
            let targets = [
                (left(), cw, self.actual_inc(Actuator::Left)),
                (right(), cw, self.actual_inc(Actuator::Right)),
            ];
            self.cycle(&targets);
        }
        assert_eq!(self.rig.axis_states(), [State::OperationEnabled; 2]);
    }

    /// `cycles` 1 ms cycles holding both axes enabled at these targets.
    fn hold(&mut self, cycles: usize, targets: [i32; 2]) -> Vec<Frame> {
        let k = self.mark();
        for _ in 0..cycles {
            self.cycle(&[(left(), 0x0F, targets[0]), (right(), 0x0F, targets[1])]);
        }
        self.since(k)
    }
}

#[test]
fn every_node_sends_its_boot_up_at_power_on_and_the_axes_reach_switch_on_disabled() {
    let mut b = Bus::new();
    let boot: Vec<Frame> = b.since(0);
    assert_eq!(
        boot,
        vec![
            nmt::boot_up_frame(left()),
            nmt::boot_up_frame(right()),
            nmt::boot_up_frame(forces()),
        ]
    );
    for id in [left(), right(), forces()] {
        assert_eq!(b.rig.nmt_state(id), Some(NmtState::PreOperational));
    }
    assert_eq!(b.rig.axis_states(), [State::NotReadyToSwitchOn; 2]);
    b.run(STEP_S);
    assert_eq!(b.rig.axis_states(), [State::SwitchOnDisabled; 2]);
    let status = b.upload(left(), 0x6041, 0).unwrap();
    assert_eq!(
        u16::from_le_bytes([status[0], status[1]]),
        0x40 | sw::REMOTE
    );
    assert_eq!(b.rig.node_ids(), (left(), right(), Some(forces())));
    assert_eq!(b.rig.nmt_state(n(9)), None);
}

#[test]
fn the_identity_and_device_names_upload_by_sdo() {
    let mut b = Bus::new();
    for (node, product, device_type) in [
        (left(), 0x402, 0x0002_0192),
        (right(), 0x402, 0x0002_0192),
        (forces(), 0x404, 0x0002_0194),
    ] {
        assert_eq!(b.upload_u32(node, 0x1000, 0), device_type);
        assert_eq!(b.upload_u32(node, 0x1018, 1), 0x0048_4953);
        assert_eq!(b.upload_u32(node, 0x1018, 2), product);
        assert_eq!(b.upload_u32(node, 0x1018, 3), 0x0001_0000);
        assert_eq!(
            b.upload_u32(node, 0x1018, 4),
            node.get() as u32,
            "serial = node id"
        );
        assert_eq!(b.upload_u32(node, 0x1014, 0), 0x80 + node.get() as u32);
    }
    // Segmented.
    assert_eq!(
        b.upload(left(), 0x1008, 0).unwrap(),
        b"hisrig simulated axis"
    );
    assert_eq!(
        b.upload(left(), 0x1234, 0),
        Err(AbortCode::OBJECT_DOES_NOT_EXIST)
    );
    assert_eq!(
        b.download(left(), 0x6041, 0, &[0, 0]),
        Err(AbortCode::WRITE_OF_READ_ONLY)
    );
}

#[test]
fn nmt_commands_switch_states_and_resets_restore_their_defaults() {
    let mut b = Bus::new();
    b.nmt(NmtCommand::Start, None);
    for id in [left(), right(), forces()] {
        assert_eq!(b.rig.nmt_state(id), Some(NmtState::Operational));
    }
    b.nmt(NmtCommand::Stop, Some(right()));
    assert_eq!(b.rig.nmt_state(right()), Some(NmtState::Stopped));
    assert_eq!(b.rig.nmt_state(left()), Some(NmtState::Operational));
    // No SDO in STOPPED.
    assert_eq!(
        b.sdo(
            right(),
            SdoRequest::UploadInitiate {
                index: 0x1000,
                sub: 0
            }
        ),
        None
    );
    b.nmt(NmtCommand::EnterPreOperational, None);
    for id in [left(), right(), forces()] {
        assert_eq!(b.rig.nmt_state(id), Some(NmtState::PreOperational));
    }

    // Reset communication: 0x1000..=0x1FFF only.
    b.download(left(), 0x6065, 0, &1234u32.to_le_bytes())
        .unwrap();
    b.download(left(), 0x1017, 0, &50u16.to_le_bytes()).unwrap();
    b.nmt(NmtCommand::Start, Some(left()));
    let k = b.mark();
    b.nmt(NmtCommand::ResetCommunication, Some(left()));
    assert!(b.since(k).contains(&nmt::boot_up_frame(left())));
    assert_eq!(b.rig.nmt_state(left()), Some(NmtState::PreOperational));
    assert_eq!(b.od(left()).u16(0x1017, 0), Ok(0));
    assert_eq!(b.od(left()).u32(0x6065, 0), Ok(1234));
    // Reset node: everything; the drive restarts.
    let k = b.mark();
    b.nmt(NmtCommand::ResetNode, Some(left()));
    assert_eq!(
        b.since(k)
            .iter()
            .filter(|f| f.id() == 0x701)
            .collect::<Vec<_>>(),
        vec![&nmt::boot_up_frame(left())]
    );
    assert_eq!(b.od(left()).u32(0x6065, 0), Ok(50_000));
    assert_eq!(b.od(left()).u32(0x1018, 4), Ok(1), "the serial survives");
    assert_eq!(b.rig.axis_state(Actuator::Left), State::SwitchOnDisabled);
    // Other nodes untouched; a broadcast reset boots all.
    let k = b.mark();
    b.nmt(NmtCommand::ResetCommunication, None);
    let boots = b.since(k).iter().filter(|f| f.data() == [0]).count();
    assert_eq!(boots, 3);
}

#[test]
fn the_heartbeat_producer_follows_1017_and_reports_the_nmt_state() {
    let mut b = Bus::new();
    b.download(forces(), 0x1017, 0, &10u16.to_le_bytes())
        .unwrap();
    let k = b.mark();
    b.run(0.1);
    let beats: Vec<Frame> = b.since(k).into_iter().filter(|f| f.id() == 0x703).collect();
    assert!((10..=11).contains(&beats.len()), "{}", beats.len());
    assert!(beats.iter().all(|f| f.data() == [0x7F]));
    b.nmt(NmtCommand::Start, Some(forces()));
    let k = b.mark();
    b.run(0.05);
    let beats: Vec<Frame> = b.since(k).into_iter().filter(|f| f.id() == 0x703).collect();
    assert!(beats.len() >= 4 && beats.iter().all(|f| f.data() == [0x05]));
    b.download(forces(), 0x1017, 0, &0u16.to_le_bytes())
        .unwrap();
    let k = b.mark();
    b.run(0.1);
    assert!(b.since(k).iter().all(|f| f.id() != 0x703), "0 = off");
}

#[test]
fn sdo_writes_follow_the_remapping_rules_and_the_one_mode_of_operation() {
    let mut b = Bus::new();
    let l = left();
    // A valid PDO: no remapping, no new CAN id.
    assert_eq!(
        b.download(l, 0x1600, 0, &[0]),
        Err(AbortCode::UNSUPPORTED_ACCESS)
    );
    assert_eq!(
        b.download(l, 0x1400, 1, &0x211u32.to_le_bytes()),
        Err(AbortCode::INVALID_VALUE)
    );
    b.download(l, 0x1400, 1, &0x8000_0201u32.to_le_bytes())
        .unwrap();
    assert_eq!(
        b.download(l, 0x1600, 1, &0x60B1_0020u32.to_le_bytes()),
        Err(AbortCode::UNSUPPORTED_ACCESS),
        "entries only while sub 0 is 0"
    );
    b.download(l, 0x1600, 0, &[0]).unwrap();
    assert_eq!(
        b.download(l, 0x1600, 1, &0x6041_0010u32.to_le_bytes()),
        Err(AbortCode::CANNOT_BE_MAPPED),
        "a read-only object in an RPDO"
    );
    assert_eq!(
        b.download(l, 0x1600, 1, &0x6040_0020u32.to_le_bytes()),
        Err(AbortCode::CANNOT_BE_MAPPED),
        "the wrong size"
    );
    assert_eq!(
        b.download(l, 0x1600, 1, &0x5555_0010u32.to_le_bytes()),
        Err(AbortCode::OBJECT_DOES_NOT_EXIST)
    );
    for (s, raw) in [(1u8, 0x6040_0010u32), (2, 0x607A_0020), (3, 0x60B2_0010)] {
        b.download(l, 0x1600, s, &raw.to_le_bytes()).unwrap();
    }
    b.download(l, 0x1600, 4, &0x60B1_0020u32.to_le_bytes())
        .unwrap();
    assert_eq!(
        b.download(l, 0x1600, 0, &[4]),
        Err(AbortCode::PDO_LENGTH_EXCEEDED),
        "96 bits"
    );
    b.download(l, 0x1600, 0, &[3]).unwrap();
    b.download(l, 0x1400, 1, &0x201u32.to_le_bytes()).unwrap();
    assert_eq!(
        PdoMapping::read_from(b.od(l), PdoDirection::Receive, 0)
            .unwrap()
            .frame_len(),
        8
    );
    assert_eq!(
        b.download(l, 0x1800, 2, &[245]),
        Err(AbortCode::INVALID_VALUE)
    );

    // The master's own remapping order is accepted as a whole.
    let mapping = PdoMapping::new(&[
        MappedObject::new(0x6041, 0, 16),
        MappedObject::new(0x6064, 0, 32),
    ])
    .unwrap();
    for (index, sub, data) in
        remap_writes(PdoDirection::Transmit, 1, &PdoComm::sync(0x281), &mapping)
    {
        b.download(l, index, sub, &data).unwrap();
    }
    assert!(PdoComm::read_from(b.od(l), PdoDirection::Transmit, 1)
        .unwrap()
        .is_valid());

    assert_eq!(
        b.download(l, 0x6060, 0, &[1]),
        Err(AbortCode::INVALID_VALUE)
    );
    assert_eq!(b.od(l).i8(0x6061, 0), Ok(0));
    b.download(l, 0x6060, 0, &[8]).unwrap();
    assert_eq!(b.od(l).i8(0x6061, 0), Ok(8));
    assert_eq!(
        b.download(l, 0x1003, 0, &[1]),
        Err(AbortCode::INVALID_VALUE)
    );
}

#[test]
fn a_synchronous_rpdo_is_applied_at_the_next_sync_not_before() {
    let mut b = Bus::new();
    b.run(0.001);
    b.download(left(), 0x6060, 0, &[8]).unwrap();
    b.nmt(NmtCommand::Start, Some(left()));
    b.send(rpdo1(left(), 0x06, 0));
    b.run(0.005);
    assert_eq!(b.rig.axis_state(Actuator::Left), State::SwitchOnDisabled);
    assert_eq!(b.od(left()).u16(0x6040, 0), Ok(0), "buffered, not applied");
    let at_sync = b.sync();
    assert_eq!(b.rig.axis_state(Actuator::Left), State::ReadyToSwitchOn);
    // The TPDO of that SYNC was sampled before the RPDO was applied.
    let t = at_sync.iter().find(|f| f.id() == 0x181).unwrap();
    assert_eq!(
        State::from_statusword(tpdo1(t).0),
        Some(State::SwitchOnDisabled)
    );
    let next = b.sync();
    let t = next.iter().find(|f| f.id() == 0x181).unwrap();
    assert_eq!(
        State::from_statusword(tpdo1(t).0),
        Some(State::ReadyToSwitchOn)
    );

    // Only the last RPDO before a SYNC counts.
    b.send(rpdo1(left(), 0x07, 0));
    b.run(STEP_S);
    b.send(rpdo1(left(), 0x00, 0));
    b.sync();
    assert_eq!(b.rig.axis_state(Actuator::Left), State::SwitchOnDisabled);

    // Transmission type 254: applied on arrival.
    b.nmt(NmtCommand::EnterPreOperational, Some(left()));
    b.download(left(), 0x1400, 2, &[254]).unwrap();
    b.nmt(NmtCommand::Start, Some(left()));
    b.exchange(rpdo1(left(), 0x06, 0));
    assert_eq!(b.rig.axis_state(Actuator::Left), State::ReadyToSwitchOn);
}

#[test]
fn tpdos_go_every_nth_sync_with_the_mapping_the_dictionary_has_then() {
    let mut b = Bus::new();
    b.download(forces(), 0x1801, 2, &[3]).unwrap();
    b.download(forces(), 0x1802, 2, &[0]).unwrap();
    b.nmt(NmtCommand::Start, None);
    let k = b.mark();
    for _ in 0..9 {
        b.sync();
    }
    let sent = b.since(k);
    let count = |id: u16| sent.iter().filter(|f| f.id() == id).count();
    assert_eq!(count(0x183), 9);
    assert_eq!(count(0x283), 3, "type 3: every third SYNC");
    // Type 0: at a SYNC, only when the data changed (the rig is at rest).
    assert!((1..9).contains(&count(0x383)), "{}", count(0x383));
    assert_eq!(count(0x181), 9);
    assert_eq!(count(0x182), 9);
    assert!(count(0x281) == 0 && count(0x282) == 0, "TPDO2 invalid");

    // What an SDO maps is what goes out (remapped in PRE-OPERATIONAL).
    b.nmt(NmtCommand::EnterPreOperational, Some(left()));
    b.download(left(), 0x1800, 1, &0x8000_0181u32.to_le_bytes())
        .unwrap();
    b.download(left(), 0x1A00, 0, &[0]).unwrap();
    b.download(left(), 0x1A00, 1, &0x6064_0020u32.to_le_bytes())
        .unwrap();
    b.download(left(), 0x1A00, 0, &[1]).unwrap();
    b.download(left(), 0x1800, 1, &0x191u32.to_le_bytes())
        .unwrap();
    b.nmt(NmtCommand::Start, Some(left()));
    let at = b.sync();
    assert!(at.iter().all(|f| f.id() != 0x181));
    let f = at.iter().find(|f| f.id() == 0x191).unwrap();
    assert_eq!(f.data().len(), 4);
    let pos = i32::from_le_bytes(f.data().try_into().unwrap());
    assert_eq!(pos, b.actual_inc(Actuator::Left));
}

#[test]
fn nmt_stop_silences_pdos_sdo_and_emcy_but_not_the_heartbeat() {
    let mut b = Bus::new();
    for id in [left(), right(), forces()] {
        b.download(id, 0x1017, 0, &10u16.to_le_bytes()).unwrap();
    }
    b.nmt(NmtCommand::Start, None);
    let pdo = |f: &Frame| (0x181..0x580).contains(&f.id());
    assert_eq!(b.sync().iter().filter(|f| pdo(f)).count(), 5);
    b.nmt(NmtCommand::Stop, None);
    let k = b.mark();
    for _ in 0..20 {
        b.sync();
        b.send(rpdo1(left(), 0x06, 0));
        b.run(0.001);
    }
    b.rig
        .set_injection(left(), InjectionKind::RaiseEmcy, 0xFF10)
        .unwrap();
    b.run(0.01);
    let sent = b.since(k);
    assert!(sent.iter().all(|f| !pdo(f)), "no PDO while STOPPED");
    assert!(emcys_of(&sent, left()).is_empty(), "no EMCY while STOPPED");
    assert_eq!(b.rig.axis_state(Actuator::Left), State::SwitchOnDisabled);
    assert!(sent.iter().any(|f| f.id() == 0x701 && f.data() == [0x04]));
    assert_eq!(
        b.sdo(
            left(),
            SdoRequest::UploadInitiate {
                index: 0x1000,
                sub: 0
            }
        ),
        None
    );
    b.nmt(NmtCommand::Start, None);
    assert_eq!(b.sync().iter().filter(|f| pdo(f)).count(), 5);
}

/// The master's heartbeat (node 127) every 20 ms for `s` seconds.
fn master_heartbeats(b: &mut Bus, s: f64) {
    for _ in 0..(s / 0.02).round() as usize {
        b.send(nmt::heartbeat_frame(n(127), NmtState::Operational));
        b.run(0.02);
    }
}

#[test]
fn losing_the_masters_heartbeat_sends_emcy_8130_and_drops_to_pre_operational() {
    let mut b = Bus::new();
    for id in [left(), right(), forces()] {
        b.download(id, 0x1016, 1, &0x007F_0064u32.to_le_bytes())
            .unwrap();
    }
    // The right axis stays OPERATIONAL on a communication error.
    b.download(right(), 0x1029, 1, &[1]).unwrap();
    b.nmt(NmtCommand::Start, None);
    b.run(0.3);
    assert!(
        b.since(0).iter().all(|f| f.id() != 0x081),
        "not monitored before the first heartbeat"
    );
    master_heartbeats(&mut b, 0.2);
    for id in [left(), right(), forces()] {
        assert_eq!(b.rig.nmt_state(id), Some(NmtState::Operational));
    }
    // The last heartbeat went 20 ms ago.
    let k = b.mark();
    b.run(0.075);
    assert!(b.since(k).is_empty(), "within 100 ms of the last heartbeat");
    b.run(0.01);
    let sent = b.since(k);
    for id in [left(), right(), forces()] {
        let e = emcys_of(&sent, id);
        assert_eq!(codes(&e), vec![emcy_code::HEARTBEAT], "{id}");
        assert_eq!(e[0].register, 0x11, "generic + communication");
        assert_eq!(b.od(id).u8(0x1001, 0), Ok(0x11));
    }
    assert_eq!(b.rig.nmt_state(left()), Some(NmtState::PreOperational));
    assert_eq!(b.rig.nmt_state(right()), Some(NmtState::Operational));
    assert_eq!(b.rig.nmt_state(forces()), Some(NmtState::PreOperational));
    b.run(0.001);
    assert_eq!(
        b.rig.axis_states(),
        [State::Fault; 2],
        "an axis that loses the master faults"
    );
    assert_eq!(b.rig.plant().motion(Actuator::Left), Motion::Locked);
    assert_eq!(b.od(left()).u16(0x603F, 0), Ok(emcy_code::HEARTBEAT));

    // Back: the force node clears its error; the axes wait for a fault reset.
    let k = b.mark();
    master_heartbeats(&mut b, 0.06);
    let sent = b.since(k);
    assert_eq!(codes(&emcys_of(&sent, forces())), vec![0]);
    assert_eq!(b.od(forces()).u8(0x1001, 0), Ok(0));
    assert!(emcys_of(&sent, left()).is_empty());
    // A fault reset by SDO (the axis is PRE-OPERATIONAL): 0, then the edge.
    b.download(left(), 0x6040, 0, &[0, 0]).unwrap();
    let k = b.mark();
    b.download(left(), 0x6040, 0, &[0x80, 0]).unwrap();
    assert_eq!(b.rig.axis_state(Actuator::Left), State::SwitchOnDisabled);
    let e = emcys_of(&b.since(k), left());
    assert_eq!(codes(&e), vec![0]);
    assert_eq!(e[0].register, 0);
    assert_eq!(b.od(left()).u8(0x1001, 0), Ok(0));
    assert_eq!(b.od(left()).u16(0x603F, 0), Ok(0));
    assert_eq!(b.od(left()).u8(0x1003, 0), Ok(1), "the history stays");
    assert_eq!(b.od(left()).u32(0x1003, 1), Ok(0x8130));
}

#[test]
fn an_enabled_axis_follows_its_target_position() {
    let mut b = Bus::new();
    b.enable_both();
    assert_eq!(b.rig.plant().motion(Actuator::Left), Motion::Follow);
    let sent = b.hold(300, [10_000, -10_000]);
    let p = b.rig.plant().positions_m();
    assert!((p[0] - 1e-3).abs() < 1e-4, "{p:?}");
    assert!((p[1] + 1e-3).abs() < 1e-4, "{p:?}");
    let last = sent.iter().rev().find(|f| f.id() == 0x181).unwrap();
    let (status, position, force) = tpdo1(last);
    assert_eq!(
        State::from_statusword(status),
        Some(State::OperationEnabled)
    );
    assert_ne!(status & sw::CSP_FOLLOWS_TARGET, 0);
    assert!((position - 10_000).abs() < 1_000, "{position}");
    let f_n = b.rig.plant().measured_forces_n()[0];
    assert!(
        (force as f64 - f_n * 1e6 / 60e6).abs() <= 2.0,
        "{force} vs {f_n} N"
    );
    assert_eq!(b.od(left()).i32(0x60F4, 0), Ok(10_000 - position));

    // Disable: the actuators hold where they are.
    b.cycle(&[(left(), 0x06, 10_000), (right(), 0x06, -10_000)]);
    assert_eq!(b.rig.axis_states(), [State::ReadyToSwitchOn; 2]);
    let held = b.rig.plant().positions_m();
    b.run(0.1);
    let now = b.rig.plant().positions_m();
    assert!((now[0] - held[0]).abs() < 2e-5, "{held:?} -> {now:?}");
    assert!(emcys_of(&b.since(0), left()).is_empty());
}

#[test]
fn a_following_error_faults_the_axis_after_10_ms_with_emcy_8611() {
    let mut b = Bus::new();
    b.download(left(), 0x6065, 0, &2_000u32.to_le_bytes())
        .unwrap();
    b.enable_both();
    let k = b.mark();
    let t0 = b.t;
    let mut tripped_at = None;
    for _ in 0..60 {
        let sent = b.cycle(&[(left(), 0x0F, 50_000), (right(), 0x0F, 0)]);
        if tripped_at.is_none() && !emcys_of(&sent, left()).is_empty() {
            tripped_at = Some(b.t);
        }
    }
    let e = emcys_of(&b.since(k), left());
    assert_eq!(codes(&e), vec![emcy_code::FOLLOWING_ERROR]);
    assert_eq!(e[0].register, 0x21, "generic + device profile");
    let dt = tripped_at.unwrap() - t0;
    assert!(dt > 0.010, "{dt}");
    assert_eq!(b.rig.axis_state(Actuator::Left), State::Fault);
    assert_eq!(b.rig.axis_state(Actuator::Right), State::OperationEnabled);
    assert_eq!(b.rig.plant().motion(Actuator::Left), Motion::Locked);
    let last = b
        .since(k)
        .into_iter()
        .rev()
        .find(|f| f.id() == 0x181)
        .unwrap();
    assert_ne!(tpdo1(&last).0 & sw::CSP_FOLLOWING_ERROR, 0);
    // Locked: it does not move any more.
    let p = b.rig.plant().positions_m()[0];
    b.hold(20, [50_000, 0]);
    assert_eq!(b.rig.plant().positions_m()[0], p);
}

#[test]
fn a_target_beyond_the_software_limits_faults_with_emcy_ff01_until_reset() {
    let mut b = Bus::new();
    b.enable_both();
    let k = b.mark();
    b.hold(2, [600_000, 0]);
    let e = emcys_of(&b.since(k), left());
    assert_eq!(codes(&e), vec![emcy_code::TRAVEL_LIMIT]);
    assert_eq!(e[0].register, 0x81, "generic + manufacturer");
    assert_eq!(b.rig.axis_state(Actuator::Left), State::Fault);
    assert!(b.rig.plant().target_m(Actuator::Left) <= 0.05 + 1e-12);
    let status = b.od(left()).u16(0x6041, 0).unwrap();
    assert_ne!(status & sw::INTERNAL_LIMIT, 0);

    // A fault reset with the target still beyond: refused.
    let actual = b.actual_inc(Actuator::Left);
    b.cycle(&[(left(), 0x00, 600_000)]);
    b.cycle(&[(left(), 0x80, 600_000)]);
    b.cycle(&[(left(), 0x80, 600_000)]);
    assert_eq!(b.rig.axis_state(Actuator::Left), State::Fault);
    // With the target back at the actual position: reset, EMCY 0x0000.
    let k = b.mark();
    b.cycle(&[(left(), 0x00, actual)]);
    b.cycle(&[(left(), 0x80, actual)]);
    b.cycle(&[(left(), 0x80, actual)]);
    assert_eq!(b.rig.axis_state(Actuator::Left), State::SwitchOnDisabled);
    assert_eq!(codes(&emcys_of(&b.since(k), left())), vec![0]);
    assert_eq!(b.od(left()).u8(0x1001, 0), Ok(0));
}

#[test]
fn a_load_cell_over_range_faults_both_axes_with_emcy_ff02_and_blocks_the_reset() {
    let mut b = Bus::with(SimDeviceConfig {
        load_cell_range_n: 100.0,
        force_bias_n: 500.0,
        ..quiet()
    });
    b.run(0.002);
    let sent = b.since(0);
    for id in [left(), right()] {
        let e = emcys_of(&sent, id);
        assert_eq!(codes(&e), vec![emcy_code::FORCE_OVERLOAD], "{id}: once");
        assert_eq!(e[0].register, 0x81);
    }
    assert_eq!(b.rig.axis_states(), [State::Fault; 2]);
    b.download(left(), 0x6040, 0, &[0x80, 0]).unwrap();
    assert_eq!(
        b.rig.axis_state(Actuator::Left),
        State::Fault,
        "cause present"
    );
    assert!(emcys_of(&b.since(0), left()).len() == 1);
}

#[test]
fn no_rpdo_for_the_watchdog_time_while_enabled_faults_with_emcy_8250() {
    let mut b = Bus::new();
    b.enable_both();
    b.hold(5, [0, 0]);
    let k = b.mark();
    for _ in 0..30 {
        b.send(rpdo1(right(), 0x0F, 0));
        b.send(nmt::sync_frame());
        b.run(0.001);
    }
    let e = emcys_of(&b.since(k), left());
    assert_eq!(codes(&e), vec![emcy_code::RPDO_TIMEOUT]);
    assert_eq!(e[0].register, 0x11);
    assert_eq!(b.rig.axis_state(Actuator::Left), State::Fault);
    assert_eq!(b.rig.axis_state(Actuator::Right), State::OperationEnabled);
    // The RPDOs back: the reset succeeds.
    let a = b.actual_inc(Actuator::Left);
    for cw in [0x00, 0x80, 0x80] {
        b.cycle(&[(left(), cw, a), (right(), 0x0F, 0)]);
    }
    assert_eq!(b.rig.axis_state(Actuator::Left), State::SwitchOnDisabled);
}

#[test]
fn an_rpdo_of_the_wrong_length_is_ignored_with_emcy_8210() {
    let mut b = Bus::new();
    b.nmt(NmtCommand::Start, None);
    let k = b.mark();
    let short = Frame::new(0x201, &[0x06, 0, 0]).unwrap();
    b.exchange(short);
    b.sync();
    b.exchange(short);
    b.sync();
    assert_eq!(b.rig.axis_state(Actuator::Left), State::SwitchOnDisabled);
    let e = emcys_of(&b.since(k), left());
    assert_eq!(codes(&e), vec![emcy_code::RPDO_LENGTH], "once");
    assert_eq!(e[0].register, 0x11);
    let status = b.od(left()).u16(0x6041, 0).unwrap();
    assert_ne!(status & sw::WARNING, 0);
    // A right one clears it.
    let k = b.mark();
    b.exchange(rpdo1(left(), 0x06, 0));
    b.sync();
    assert_eq!(codes(&emcys_of(&b.since(k), left())), vec![0]);
    assert_eq!(b.rig.axis_state(Actuator::Left), State::ReadyToSwitchOn);
}

#[test]
fn injected_emcys_fault_an_axis_except_the_warning_class() {
    let mut b = Bus::new();
    b.nmt(NmtCommand::Start, None);
    b.run(0.001);
    // By SDO: a fault-class code.
    let k = b.mark();
    b.download(left(), 0x2100, 8, &0x5000u16.to_le_bytes())
        .unwrap();
    b.run(0.001);
    let e = emcys_of(&b.since(k), left());
    assert_eq!(codes(&e), vec![0x5000]);
    assert_eq!(e[0].register, 0x01);
    assert_eq!(b.rig.axis_state(Actuator::Left), State::Fault);
    // Its cause is gone at once: the reset succeeds.
    let k = b.mark();
    for cw in [0x00, 0x80] {
        b.exchange(rpdo1(left(), cw, 0));
        b.sync();
    }
    assert_eq!(b.rig.axis_state(Actuator::Left), State::SwitchOnDisabled);
    assert_eq!(codes(&emcys_of(&b.since(k), left())), vec![0]);

    // The warning class: EMCY and warning bit, no fault, until cleared.
    let k = b.mark();
    b.rig
        .set_injection(right(), InjectionKind::RaiseEmcy, 0xFF10)
        .unwrap();
    b.sync();
    assert_eq!(b.rig.axis_state(Actuator::Right), State::SwitchOnDisabled);
    let status = b.od(right()).u16(0x6041, 0).unwrap();
    assert_ne!(status & sw::WARNING, 0);
    b.rig
        .set_injection(right(), InjectionKind::RaiseEmcy, 0)
        .unwrap();
    b.sync();
    let e = emcys_of(&b.since(k), right());
    assert_eq!(codes(&e), vec![0xFF10, 0]);
    assert_eq!(e[0].register, 0x81);
    assert_eq!(b.od(right()).u16(0x6041, 0).unwrap() & sw::WARNING, 0);

    // The force node: any code is a warning; the history keeps the order.
    let k = b.mark();
    b.rig
        .set_injection(forces(), InjectionKind::RaiseEmcy, 0x3100)
        .unwrap();
    b.rig
        .set_injection(forces(), InjectionKind::RaiseEmcy, 0x4200)
        .unwrap();
    b.run(0.001);
    let e = emcys_of(&b.since(k), forces());
    assert_eq!(codes(&e), vec![0x3100, 0x4200]);
    assert_eq!(e[1].register, 0x01 | 0x04 | 0x08);
    assert_eq!(b.od(left()).u8(0x1003, 0), Ok(1));
    assert_eq!(b.od(left()).u32(0x1003, 1), Ok(0x5000));
    // Writing 0 to 0x1003 sub 0 clears the history.
    b.download(left(), 0x1003, 0, &[0]).unwrap();
    assert_eq!(b.od(left()).u32(0x1003, 1), Ok(0));
}

#[test]
fn injection_values_are_checked_as_an_sdo_download() {
    let mut b = Bus::new();
    let e = b
        .rig
        .set_injection(left(), InjectionKind::FreezeSensor, 256)
        .unwrap_err();
    assert!(
        matches!(
            e,
            SimRigError::Injection {
                code: AbortCode::VALUE_TOO_HIGH,
                ..
            }
        ),
        "{e}"
    );
    let e = b
        .rig
        .set_injection(n(9), InjectionKind::Silence, 1)
        .unwrap_err();
    assert!(matches!(e, SimRigError::NoSuchNode(_)), "{e}");
    b.rig
        .set_injection(left(), InjectionKind::ForceBiasN, -5)
        .unwrap();
    assert_eq!(b.od(left()).i32(0x2100, 4), Ok(-5));
    for k in InjectionKind::ALL {
        assert!(
            b.od(forces()).get(0x2100, k.sub()).is_some(),
            "{}",
            k.name()
        );
    }
}

#[test]
fn dropped_frames_are_seeded_and_reproducible() {
    let run = |seed: u64| {
        let mut b = Bus::with(SimDeviceConfig { seed, ..quiet() });
        b.nmt(NmtCommand::Start, None);
        b.rig
            .set_injection(forces(), InjectionKind::DropFramesPpm, 500_000)
            .unwrap();
        let k = b.mark();
        for _ in 0..400 {
            b.sync();
        }
        let sent = b.since(k);
        let stats = b.rig.stats(forces()).unwrap();
        (
            sent.iter().filter(|f| f.id() == 0x183).count(),
            sent.iter().filter(|f| f.id() == 0x181).count(),
            sent,
            stats,
        )
    };
    let (forces_a, left_a, frames_a, stats) = run(7);
    let (forces_b, _, frames_b, _) = run(7);
    let (forces_c, _, _, _) = run(8);
    assert_eq!(left_a, 400, "the other nodes drop nothing");
    // Half the SYNCs and half the TPDOs lost: about a quarter arrives.
    assert!((60..=140).contains(&forces_a), "{forces_a}");
    assert_eq!(frames_a, frames_b, "same seed, same frames");
    assert_eq!(forces_a, forces_b);
    assert_ne!(frames_a.len() + forces_c, 0);
    assert!(stats.rx_dropped > 100 && stats.tx_dropped > 50, "{stats:?}");
}

#[test]
fn added_latency_delays_every_frame_in_order() {
    let mut b = Bus::new();
    b.rig
        .set_injection(left(), InjectionKind::AddedLatencyUs, 3_000)
        .unwrap();
    b.nmt(NmtCommand::Start, None);
    let k = b.mark();
    let t0 = b.t;
    b.send(nmt::sync_frame());
    b.run(0.01);
    let times: Vec<(f64, u16)> = b.log[k..].iter().map(|(t, f)| (*t - t0, f.id())).collect();
    let at = |id: u16| times.iter().find(|(_, i)| *i == id).unwrap().0;
    assert!((at(0x182) - STEP_S).abs() < 1e-9, "{times:?}");
    assert!((at(0x181) - STEP_S - 0.003).abs() < 1e-9, "{times:?}");
}

#[test]
fn a_frozen_sensor_keeps_its_values_while_the_actuator_moves() {
    let mut b = Bus::new();
    b.enable_both();
    let frozen_at = b.actual_inc(Actuator::Left);
    b.rig
        .set_injection(left(), InjectionKind::FreezeSensor, 1)
        .unwrap();
    b.rig
        .set_injection(forces(), InjectionKind::FreezeSensor, 1)
        .unwrap();
    let before = b.hold(1, [frozen_at, 0]);
    let f0 = before
        .iter()
        .find(|f| f.id() == 0x183)
        .unwrap()
        .data()
        .to_vec();
    let sent = b.hold(200, [frozen_at + 10_000, 10_000]);
    assert!(
        b.rig.plant().positions_m()[0] > 0.9e-3,
        "the actuator moved"
    );
    let last = |id: u16| *sent.iter().rev().find(|f| f.id() == id).unwrap();
    assert_eq!(tpdo1(&last(0x181)).1, frozen_at);
    assert_eq!(b.od(left()).i32(0x606C, 0), Ok(0));
    assert!((tpdo1(&last(0x182)).1 - 10_000).abs() < 1_000);
    assert_eq!(last(0x183).data(), &f0[..], "both forces frozen");
    b.rig
        .set_injection(left(), InjectionKind::FreezeSensor, 0)
        .unwrap();
    let sent = b.hold(1, [frozen_at + 10_000, 10_000]);
    let f = sent.iter().find(|f| f.id() == 0x181).unwrap();
    assert!((tpdo1(f).1 - frozen_at - 10_000).abs() < 1_000);
}

#[test]
fn force_bias_shifts_what_each_node_reports() {
    let mut b = Bus::new();
    b.nmt(NmtCommand::Start, None);
    let first = b.sync();
    let force_of = |frames: &[Frame]| {
        let d = frames
            .iter()
            .find(|f| f.id() == 0x183)
            .unwrap()
            .data()
            .to_vec();
        [
            i32::from_le_bytes(d[..4].try_into().unwrap()),
            i32::from_le_bytes(d[4..].try_into().unwrap()),
        ]
    };
    let axis_force = |frames: &[Frame]| tpdo1(frames.iter().find(|f| f.id() == 0x181).unwrap()).2;
    let (f0, a0) = (force_of(&first), axis_force(&first));
    let m = b.rig.plant().measured_forces_n();
    assert_eq!(f0, m.map(|f| (f * 10.0).round() as i32));
    b.rig
        .set_injection(forces(), InjectionKind::ForceBiasN, 100)
        .unwrap();
    b.rig
        .set_injection(left(), InjectionKind::ForceBiasN, 6_000)
        .unwrap();
    let biased = b.sync();
    assert_eq!(force_of(&biased), [f0[0] + 1000, f0[1] + 1000]);
    assert_eq!(
        axis_force(&biased),
        a0 + 100,
        "6 kN = 100 per mille of 60 kN"
    );
}

#[test]
fn the_force_node_reports_forces_and_pressures_in_its_units() {
    let mut b = Bus::new();
    b.nmt(NmtCommand::Start, Some(forces()));
    let sent = b.sync();
    let p = b.rig.plant().his_output().pressures;
    let kpa =
        [p.ul_pa, p.ll_pa, p.ur_pa, p.lr_pa, p.g1_pa, p.g2_pa].map(|v| (v / 1e3).round() as i16);
    let i16s = |f: &Frame| -> Vec<i16> {
        f.data()
            .chunks(2)
            .map(|c| i16::from_le_bytes([c[0], c[1]]))
            .collect()
    };
    let tp2 = sent.iter().find(|f| f.id() == 0x283).unwrap();
    let tp3 = sent.iter().find(|f| f.id() == 0x383).unwrap();
    assert_eq!(i16s(tp2), kpa[..4].to_vec());
    assert_eq!(i16s(tp3), kpa[4..].to_vec());
    assert!(kpa.iter().all(|&v| v > 100), "{kpa:?}");
    let od = b.od(forces());
    for k in 0..6u8 {
        assert_eq!(od.i16(0x7130, k + 3), Ok(kpa[k as usize]));
        assert_eq!(od.i32(0x9130, k + 3), Ok(kpa[k as usize] as i32));
    }
}

#[test]
fn silence_stop_heartbeat_and_stop_tpdos_each_keep_their_frames_back() {
    let mut b = Bus::new();
    for id in [left(), right(), forces()] {
        b.download(id, 0x1017, 0, &10u16.to_le_bytes()).unwrap();
    }
    b.nmt(NmtCommand::Start, None);
    b.rig
        .set_injection(left(), InjectionKind::Silence, 1)
        .unwrap();
    b.rig
        .set_injection(right(), InjectionKind::StopHeartbeat, 1)
        .unwrap();
    b.rig
        .set_injection(forces(), InjectionKind::StopTpdos, 1)
        .unwrap();
    let k = b.mark();
    for _ in 0..30 {
        b.sync();
        b.run(0.001);
    }
    assert_eq!(
        b.sdo(
            left(),
            SdoRequest::UploadInitiate {
                index: 0x1000,
                sub: 0
            }
        ),
        None
    );
    let sent = b.since(k);
    let from = |node: u8| {
        sent.iter()
            .filter(move |f| f.id() & 0x7F == node as u16 && f.id() != 0)
    };
    assert_eq!(from(1).count(), 0, "silent");
    assert!(from(2).all(|f| f.id() != 0x702));
    assert_eq!(from(2).filter(|f| f.id() == 0x182).count(), 30);
    assert!(from(3).all(|f| !(0x183..0x400).contains(&f.id())));
    assert!(from(3).filter(|f| f.id() == 0x703).count() >= 5);
    b.rig
        .set_injection(left(), InjectionKind::Silence, 0)
        .unwrap();
    assert!(b.upload(left(), 0x1000, 0).is_ok());
}

#[test]
fn the_rig_is_built_from_the_node_ids_of_canopen() {
    let mut nodes = CanopenConfig::default();
    nodes.left.node = 10;
    nodes.right.node = 11;
    nodes.forces = None;
    let b = Bus::with_nodes(quiet(), &nodes);
    assert_eq!(b.rig.node_ids(), (n(10), n(11), None));
    assert_eq!(b.since(0).len(), 2);
    assert_eq!(b.od(n(10)).u32(0x1400, 1), Ok(0x20A));
    nodes.right.node = 10;
    let e = SimCanopenRig::new(quiet(), HisParams::default(), &nodes).unwrap_err();
    assert_eq!(
        e.to_string(),
        "canopen.right.node = 10: must differ from the other nodes' ids"
    );
    nodes.right.node = 0;
    let e = SimCanopenRig::new(quiet(), HisParams::default(), &nodes).unwrap_err();
    assert!(e.to_string().starts_with("canopen.right.node = 0"), "{e}");
    let bad = SimDeviceConfig {
        delay_s: 1.0,
        ..quiet()
    };
    let e = SimCanopenRig::new(bad, HisParams::default(), &CanopenConfig::default()).unwrap_err();
    assert!(matches!(e, SimRigError::Config(_)), "{e}");
}

#[test]
fn receive_and_advance_do_not_allocate() {
    let mut rig = SimCanopenRig::new(
        SimDeviceConfig {
            added_latency_s: 0.1,
            ..SimDeviceConfig::default()
        },
        HisParams::default(),
        &CanopenConfig::default(),
    )
    .unwrap();
    let mut out = Vec::with_capacity(4096);
    let sdo_write = |node: NodeId, index: u16, sub: u8, value: u32, size: u8| {
        SdoRequest::DownloadExpedited {
            index,
            sub,
            size: Some(size),
            data: value.to_le_bytes(),
        }
        .frame(node)
    };
    // Frames built before counting.
    let setup = [
        sdo_write(left(), 0x6060, 0, 8, 1),
        sdo_write(right(), 0x6060, 0, 8, 1),
        sdo_write(left(), 0x1017, 0, 10, 2),
        sdo_write(forces(), 0x1016, 1, 0x007F_0064, 4),
        NmtCommand::Start.frame(None),
    ];
    let upload = SdoRequest::UploadInitiate {
        index: 0x1008,
        sub: 0,
    }
    .frame(left());
    let segment = |toggle| SdoRequest::UploadSegment { toggle }.frame(left());
    let (seg0, seg1) = (segment(false), segment(true));
    let sync = nmt::sync_frame();
    let hb = nmt::heartbeat_frame(n(127), NmtState::Operational);
    let raise = sdo_write(right(), 0x2100, 8, 0x5000, 2);
    let short = Frame::new(0x201, &[1]).unwrap();
    let reset_node = NmtCommand::ResetNode.frame(Some(right()));
    let reset_comm = NmtCommand::ResetCommunication.frame(Some(left()));
    let cws = [0x06u16, 0x07, 0x0F];
    let rpdos: Vec<[Frame; 2]> = (0..3000)
        .map(|k: i32| {
            let cw = cws[(k as usize / 5).clamp(1, 3) - 1];
            let target = if k > 20 { (k % 200) * 50 } else { 0 };
            [rpdo1(left(), cw, target), rpdo1(right(), cw, -target)]
        })
        .collect();
    let before = hisrig_alloc_count::count();
    for (k, pair) in rpdos.iter().enumerate() {
        let t = k as f64 * 1e-3;
        out.clear();
        rig.advance(t, &mut out);
        match k {
            0..5 => rig.receive(t, &setup[k]),
            100 => rig.receive(t, &upload),
            101 => rig.receive(t, &seg0),
            102 => rig.receive(t, &seg1),
            500 => rig.receive(t, &raise),
            600 => rig.receive(t, &short),
            1500 => rig.receive(t, &reset_node),
            1600 => rig.receive(t, &reset_comm),
            _ => {}
        }
        if k % 20 == 0 && k < 2000 {
            rig.receive(t, &hb);
        }
        if k == 300 {
            assert_eq!(rig.axis_states(), [State::OperationEnabled; 2]);
            for id in [left(), right(), forces()] {
                let _ = rig.set_injection(id, InjectionKind::DropFramesPpm, 10_000);
            }
        }
        if k == 800 {
            let _ = rig.set_injection(left(), InjectionKind::FreezeSensor, 1);
        }
        rig.receive(t, &pair[0]);
        rig.receive(t, &pair[1]);
        rig.receive(t, &sync);
    }
    assert_eq!(
        hisrig_alloc_count::count() - before,
        0,
        "allocations in the loop"
    );
    // It did all of it: enabled, moved, faulted, timed out the heartbeat.
    assert!(rig.plant().positions_m()[0].abs() > 1e-4);
    assert!(rig.stats(left()).unwrap().tpdos_sent > 1000);
    assert!(rig.stats(forces()).unwrap().emcy_sent >= 1);
    assert_eq!(rig.rx_overruns(), 0);
}
