//! The simulated CANopen rig on its own real-time thread (`RunningDevice`), on
//! the in-memory bus: an SDO client reads every node's identity, and the rig's
//! own master starts it up (`master::start_up`) and drives both axes through
//! `master::CanopenDevice` in real time, without allocating on the real-time
//! path. The same code as over vcan, only the transport differs.

use std::time::Duration;

use hisrig_drivers::canopen::cia402::State;
use hisrig_drivers::canopen::master::{start_up, CanopenConfig, CanopenDevice};
use hisrig_drivers::canopen::nmt::NmtState;
use hisrig_drivers::canopen::sdo::SdoClient;
use hisrig_drivers::canopen::sim::SimCanopenRig;
use hisrig_drivers::canopen::NodeId;
use hisrig_drivers::clock;
use hisrig_drivers::device::{
    ActuatorSetpoint, ControllerState, Device, DeviceCommand, DeviceState, Outputs,
};
use hisrig_drivers::simdev::runner::RunningDevice;
use hisrig_drivers::simdev::SimDeviceConfig;
use hisrig_drivers::transport::memory;
use hisrig_model::his::HisParams;

// Counts allocations per thread: the master's read and write must make none.
hisrig_alloc_count::install!();

/// The rig with an RPDO watchdog wide enough for the multi-millisecond stalls
/// of a shared virtual machine: these tests are about the protocol path.
fn rig() -> SimCanopenRig {
    let cfg = SimDeviceConfig {
        watchdog_s: 0.5,
        ..SimDeviceConfig::default()
    };
    SimCanopenRig::new(cfg, HisParams::default(), &CanopenConfig::default()).unwrap()
}

#[test]
fn an_sdo_client_reads_every_nodes_identity() {
    let (mut bus, port) = memory::pair(1024);
    let running = RunningDevice::spawn(rig(), port).unwrap();
    let mut sdo = SdoClient::new(Duration::from_secs(2));
    for (id, product, name) in [
        (1, 0x402, "hisrig simulated axis"),
        (2, 0x402, "hisrig simulated axis"),
        (3, 0x404, "hisrig simulated load cells"),
    ] {
        let node = NodeId::new(id).unwrap();
        let identity: Vec<u32> = (1..=4)
            .map(|sub| sdo.upload_u32(&mut bus, node, 0x1018, sub).unwrap())
            .collect();
        assert_eq!(
            identity,
            vec![0x0048_4953, product, 0x0001_0000, id as u32],
            "{node}"
        );
        let text = sdo.upload_string(&mut bus, node, 0x1008, 0).unwrap();
        assert_eq!(text, name);
        // The fault injection object answers as any other (here: switched on
        // and off again).
        for sub in [6u8, 7] {
            sdo.download_u8(&mut bus, node, 0x2100, sub, 1).unwrap();
            sdo.download_u8(&mut bus, node, 0x2100, sub, 0).unwrap();
        }
    }
    let (rig, report) = running.stop();
    let report = report.unwrap();
    assert!(report.frames_received >= 15, "{report:?}");
    let rig = rig.unwrap();
    assert_eq!(
        rig.nmt_state(NodeId::new(1).unwrap()),
        Some(NmtState::PreOperational)
    );
}

#[test]
fn the_masters_start_up_and_device_enable_the_rig_and_follow_a_setpoint() {
    let (mut bus, port) = memory::pair(4096);
    let running = RunningDevice::spawn(rig(), port).unwrap();
    let cfg = CanopenConfig::default();
    let commissioned = start_up(&mut bus, &cfg, 0.001, &mut |_| {}).expect("start-up");
    assert_eq!(commissioned.identities.len(), 3);
    let mut dev = CanopenDevice::new(bus, &cfg, commissioned, 0.001);

    let setpoint = ActuatorSetpoint {
        position_m: 0.001,
        velocity_m_s: None,
    };
    let start = clock::now_s();
    let mut t = start;
    let mut enabled_at = None;
    let mut last = None;
    let mut allocations_at_400 = 0;
    for cycle in 0..700 {
        if cycle == 400 {
            allocations_at_400 = hisrig_alloc_count::count();
        }
        t += 0.001;
        clock::sleep_until(t);
        let now = clock::now_s();
        let m = *dev.read(now);
        if enabled_at.is_none() && m.status.map(|s| s.value.state) == Some(DeviceState::Enabled) {
            enabled_at = Some(cycle);
        }
        last = Some(m);
        let outputs = Outputs {
            command: (cycle == 5).then_some(DeviceCommand::Enable),
            setpoints: Some([setpoint; 2]),
            state: ControllerState::Running,
        };
        // A full queue on a stalled machine is not this test's business.
        let _ = dev.write(now, &outputs);
    }
    // Enabled and following from cycle 400 on: the real-time path allocates
    // nothing (the test's own loop neither).
    assert_eq!(hisrig_alloc_count::count() - allocations_at_400, 0);
    let m = last.unwrap();
    let (rig, report) = running.stop();
    let rig = rig.expect("the rig thread ran");
    report.unwrap();

    let enabled_at = enabled_at.expect("the device reached Enabled");
    assert!(enabled_at < 400, "enabled at cycle {enabled_at}");
    assert_eq!(
        m.status.map(|s| s.value.state),
        Some(DeviceState::Enabled),
        "{:?}",
        m.node_alarms
    );
    assert_eq!(rig.axis_states(), [State::OperationEnabled; 2]);
    for (i, fb) in m.feedback.iter().enumerate() {
        let p = fb.expect("feedback").value.position_m.unwrap();
        assert!((p - 0.001).abs() < 1e-4, "axis {i}: {p} m");
    }
    for p in rig.plant().positions_m() {
        assert!((p - 0.001).abs() < 1e-4, "actuator at {p} m");
    }
}

/// A node's first heartbeat after start-up may come a whole period later than
/// the master's first cycle: until the heartbeat time-out has passed, no
/// heartbeat yet is not a lost node (it was, for any period longer than the
/// first cycles, once: `node_heartbeat_ms = 50`).
#[test]
fn a_slow_heartbeat_is_not_lost_before_its_first_period() {
    let (mut bus, port) = memory::pair(4096);
    let running = RunningDevice::spawn(rig(), port).unwrap();
    let cfg = CanopenConfig {
        node_heartbeat_ms: 500,
        node_heartbeat_timeout_ms: 2000,
        ..CanopenConfig::default()
    };
    let commissioned = start_up(&mut bus, &cfg, 0.001, &mut |_| {}).expect("start-up");
    let mut dev = CanopenDevice::new(bus, &cfg, commissioned, 0.001);
    let mut t = clock::now_s();
    for _ in 0..5 {
        t += 0.001;
        clock::sleep_until(t);
        let m = dev.read(clock::now_s());
        assert!(m.node_alarms.is_empty(), "{:?}", m.node_alarms);
    }
    let (_, report) = running.stop();
    report.unwrap();
}
