//! The in-process default: controller (`HisrigCanDevice`) and simulated device on the
//! in-memory bus, the device on its own real-time thread. The same code as over
//! vcan, only the transport differs.

use hisrig_drivers::clock;
use hisrig_drivers::device::{ActuatorSetpoint, Device};
use hisrig_drivers::hisrig_can::HisrigCanDevice;
use hisrig_drivers::protocol::{CommandCode, ControllerState, DeviceState};
use hisrig_drivers::simdev::runner::RunningDevice;
use hisrig_drivers::simdev::{SimDevice, SimDeviceConfig};
use hisrig_drivers::transport::memory;
use hisrig_model::his::HisParams;

#[test]
fn enable_stream_and_read_forces_over_the_memory_bus() {
    let (ctrl, dev_port) = memory::pair(1024);
    // Watchdogs wide enough for the multi-millisecond stalls of a shared virtual
    // machine: this test is about the in-memory path, not the machine's timing.
    let cfg = SimDeviceConfig {
        watchdog_s: 0.5,
        heartbeat_timeout_s: 2.0,
        ..SimDeviceConfig::default()
    };
    let sim = SimDevice::new(cfg, HisParams::default()).unwrap();
    let running = RunningDevice::spawn(sim, dev_port).unwrap();
    let mut dev = HisrigCanDevice::new(ctrl);

    let start = clock::now_s();
    let mut t = start;
    let mut enabled_at = None;
    let mut peak_force: f64 = 0.0;
    let mut worst_tracking: f64 = 0.0;
    let mut cycles_with_feedback = 0;
    let mut quiet_after = 0.0;
    // 0.3 s to enable, then 2 s of a 1 Hz roll sine (2 mm), then disable.
    while t - start < 3.0 {
        t += 0.001;
        clock::sleep_until(t);
        let now = clock::now_s();
        // After a late wake-up the setpoint jumps ahead of the actuator; leave the
        // next 50 ms out of the tracking check.
        if now - t > 0.002 {
            quiet_after = now + 0.05;
        }
        let m = *dev.poll(now);
        if (((now - start) * 1000.0) as u64).is_multiple_of(20) {
            dev.heartbeat(ControllerState::Running).unwrap();
        }
        let state = m.status.map(|s| s.value.state);
        match enabled_at {
            None if state == Some(DeviceState::Disabled) && now - start > 0.1 => {
                dev.command(CommandCode::Enable).unwrap();
                enabled_at = Some(now);
            }
            _ => {}
        }
        let tau = enabled_at.map_or(0.0, |e| (now - e - 0.2).max(0.0));
        let z = if tau > 0.0 && tau < 2.0 {
            0.002
                * (std::f64::consts::TAU * tau).sin()
                * (std::f64::consts::PI * tau / 2.0).sin().powi(2)
        } else {
            0.0
        };
        dev.send_setpoints(&[
            ActuatorSetpoint {
                position_m: z,
                velocity_m_s: None,
            },
            ActuatorSetpoint {
                position_m: -z,
                velocity_m_s: None,
            },
        ])
        .unwrap();
        if let Some(fb) = m.feedback[0] {
            cycles_with_feedback += 1;
            if let (Some(p), Some(f)) = (fb.value.position_m, fb.value.force_n) {
                peak_force = peak_force.max(f.abs());
                if tau > 0.1 && now > quiet_after {
                    worst_tracking = worst_tracking.max((p - z).abs());
                }
            }
        }
    }
    let (device, report) = running.stop();
    let report = report.unwrap();
    let device = device.unwrap();
    assert!(enabled_at.is_some(), "the device never reported Disabled");
    assert_eq!(
        device.state(),
        DeviceState::Enabled,
        "faults: {:?}",
        device.faults()
    );
    assert!(cycles_with_feedback > 2500);
    // Roll at up to 2 mm on the default unit: about 1.9 kN/mm per side.
    assert!(
        peak_force > 1500.0 && peak_force < 6000.0,
        "peak force {peak_force} N"
    );
    // 5 ms delay at 1 Hz, 2 mm: about 0.06 mm of lag, plus scheduling jitter.
    assert!(worst_tracking < 0.5e-3, "tracking error {worst_tracking} m");
    assert!(
        report.frames_sent > 5000 && report.frames_received > 5000,
        "{report:?}"
    );
    assert_eq!(dev.measurements().link.rx_bad_crc, 0);
}
