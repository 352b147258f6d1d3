//! Whole sessions against the simulated test device: the normal cycle, each
//! watchdog, the safe stop, e-stop and the reset rules, end to end.

mod common;

use common::*;
use hisrig_safety::*;

fn causes(d: &Decision) -> Vec<Cause> {
    d.events
        .iter()
        .filter_map(|e| match e {
            Event::Raised(c) => Some(c),
            _ => None,
        })
        .collect()
}

/// Runs healthy cycles until the decision commands Disable; returns how many.
fn until_disabled(rig: &mut Rig, cap: u32) -> u32 {
    for n in 1..=cap {
        let d = rig.cycle([0.0; 2]);
        if d.device_command == Some(DeviceCommand::Disable) {
            assert_eq!(d.setpoints, [Setpoint::ZERO; 2]);
            assert!(!d.send);
            return n;
        }
    }
    panic!("no disable within {cap} cycles");
}

/// Drives Running at full speed towards +stroke so a fault arrives mid-motion.
fn at_speed(rig: &mut Rig) {
    rig.arm_and_start();
    for _ in 0..25 {
        rig.cycle([0.05, -0.05]);
    }
    let v = rig.sup.setpoints()[0].velocity_m_s;
    assert!(v > 0.4, "moving fast: {v}");
}

/// Retries a reset every 10 ms until accepted; returns the cycles waited. The
/// accepting cycle's decision sends ClearFault.
fn reset_when_allowed(rig: &mut Rig, cap: usize) -> usize {
    for n in 0..cap {
        let r = if n % 10 == 0 {
            Some(Request::Reset)
        } else {
            None
        };
        let (d, out) = rig.cycle_with(&Injection::default(), r, [0.0; 2]);
        if out == Some(Ok(())) {
            assert_eq!(d.device_command, Some(DeviceCommand::ClearFault));
            return n;
        }
    }
    panic!(
        "reset never accepted: {:?}",
        rig.sup.request(Request::Reset)
    );
}

#[test]
fn a_normal_session() {
    let mut rig = Rig::new();
    let first = rig.cycle([0.0; 2]);
    assert_eq!(first.device_command, Some(DeviceCommand::Disable));
    // Not yet at rest: arming refused.
    assert!(matches!(
        rig.request(Request::Arm),
        Err(Refusal::Preflight { failed, .. }) if failed.contains(Check::AtRest)
    ));
    rig.arm_and_start();
    assert_eq!(rig.dev.state, DeviceState::Enabled);
    let w = 2.0 * std::f64::consts::PI * 3.0;
    for k in 1..=1000 {
        let r = 0.006 * (1.0 - (w * k as f64 * DT).cos());
        let d = rig.cycle([r, 0.5 * r]);
        assert_eq!(d.setpoints[0].position_m, r);
        assert!(d.events.iter().all(|e| !matches!(e, Event::Limited { .. })));
    }
    rig.request(Request::Stop).unwrap();
    let n = until_disabled(&mut rig, 200);
    assert!(n < rig.sup.safe_stop_bound_cycles());
    assert_eq!(rig.sup.state(), RunState::Idle);
    rig.idle(5);
    assert_eq!(rig.dev.state, DeviceState::Disabled);
    // And again.
    rig.arm_and_start();
}

#[test]
fn a_program_outside_the_envelope_is_limited_and_flagged() {
    let mut rig = Rig::new();
    rig.arm_and_start();
    let mut flagged = 0;
    for k in 0..500 {
        // 30 mm square wave at 10 Hz: beyond stroke, velocity and acceleration.
        let r = if (k / 50) % 2 == 0 { 0.03 } else { -0.03 };
        let d = rig.cycle([r, r]);
        assert!(d.setpoints.iter().all(|s| s.position_m.abs() <= 0.015));
        flagged += d
            .events
            .iter()
            .filter(
                |e| matches!(e, Event::Limited { flags, .. } if flags.contains(LimitFlags::STROKE)),
            )
            .count();
    }
    assert_eq!(flagged, 1000, "every cycle, both actuators, never silently");
    assert_eq!(
        rig.sup.state(),
        RunState::Running,
        "limiting is not a fault"
    );
}

#[test]
fn stale_feedback_stops_safely_and_resets_once_back_and_still() {
    let mut rig = Rig::new();
    at_speed(&mut rig);
    let silent = Injection {
        silent_feedback: [false, true],
        ..Default::default()
    };
    // 5 ms is the limit: the fault comes with the fifth or sixth silent cycle
    // (5 ms on the loop's clock, to within its rounding).
    let mut n = 0;
    let d = loop {
        let (d, _) = rig.cycle_with(&silent, None, [0.05, -0.05]);
        n += 1;
        if d.state != RunState::Running {
            break d;
        }
    };
    assert!((5..=6).contains(&n), "{n}");
    assert_eq!(d.state, RunState::Fault);
    assert!(matches!(
        causes(&d)[..],
        [Cause::FeedbackStale {
            side: Side::Right,
            ..
        }]
    ));
    assert!(d.send, "the safe stop is sent");
    // Reset refused while the stop runs.
    assert_eq!(
        rig.cycle_with(&silent, Some(Request::Reset), [0.0; 2]).1,
        Some(Err(Refusal::SafeStopInProgress))
    );
    let mut n = 2;
    loop {
        let (d, _) = rig.cycle_with(&silent, None, [0.0; 2]);
        n += 1;
        if d.device_command == Some(DeviceCommand::Disable) {
            break;
        }
        assert!(d.send);
    }
    assert!(n <= rig.sup.safe_stop_bound_cycles(), "{n}");
    // Still silent: the cause is present.
    let (_, out) = rig.cycle_with(&silent, Some(Request::Reset), [0.0; 2]);
    assert!(matches!(
        out,
        Some(Err(Refusal::CausePresent(Cause::FeedbackStale {
            side: Side::Right,
            ..
        })))
    ));
    // Back: once still for 0.2 s the reset goes through, ClearFault, then Idle on
    // the next status.
    let waited = reset_when_allowed(&mut rig, 1000);
    assert!(waited >= 150, "{waited}");
    assert_eq!(
        rig.sup.state(),
        RunState::Fault,
        "until the device confirms"
    );
    let mut n = 0;
    while rig.sup.state() == RunState::Fault {
        rig.cycle([0.0; 2]);
        n += 1;
    }
    assert!(n <= STATUS_EVERY as usize + 1);
    assert_eq!(rig.sup.state(), RunState::Idle);
    assert!(rig.sup.latched().is_empty());
}

#[test]
fn a_device_fault_latches_until_the_device_is_back_at_rest_and_cleared() {
    let mut rig = Rig::new();
    at_speed(&mut rig);
    let fault = Injection {
        fault_bits: INTERNAL_FAULT,
        ..Default::default()
    };
    rig.cycle_with(&fault, None, [0.05, -0.05]);
    // The status comes every 20 ms.
    let mut n = 1;
    while rig.sup.state() == RunState::Running {
        rig.cycle([0.05, -0.05]);
        n += 1;
    }
    assert!(n <= STATUS_EVERY as usize);
    assert!(matches!(
        rig.sup.latched().first(),
        Some(Cause::DeviceFault { bits, .. }) if bits & INTERNAL_FAULT != 0
    ));
    until_disabled(&mut rig, 100);
    // The device ramps to zero itself, slowly: not at rest for a while.
    assert!(matches!(
        rig.request(Request::Reset),
        Err(Refusal::NotAtRest(_))
    ));
    let waited = reset_when_allowed(&mut rig, 5000);
    assert!(waited > 500, "the ramp takes about a second: {waited}");
    assert_eq!(rig.dev.position_m, [0.0; 2]);
    for _ in 0..=STATUS_EVERY + 1 {
        rig.cycle([0.0; 2]);
    }
    assert_eq!(rig.sup.state(), RunState::Idle);
    assert_eq!(rig.dev.state, DeviceState::Disabled);
}

#[test]
fn the_hydraulic_limit_bit_is_not_a_fault() {
    let mut rig = Rig::new();
    rig.arm_and_start();
    let hyd = Injection {
        hydraulic_limit: true,
        ..Default::default()
    };
    for _ in 0..100 {
        rig.cycle_with(&hyd, None, [0.0; 2]);
    }
    assert_eq!(rig.sup.state(), RunState::Running);
}

#[test]
fn an_error_burst_faults_and_the_reset_waits_for_the_rate_to_drop() {
    let mut rig = Rig::new();
    rig.arm_and_start();
    // 5 CRC errors a cycle: tolerated 20/s plus 10.
    let burst = Injection {
        crc_errors: 5,
        ..Default::default()
    };
    rig.cycle_with(&burst, None, [0.0; 2]);
    rig.cycle_with(&burst, None, [0.0; 2]);
    assert_eq!(rig.sup.state(), RunState::Running, "10 is tolerated");
    let (d, _) = rig.cycle_with(&burst, None, [0.0; 2]);
    assert_eq!(d.state, RunState::Fault);
    assert!(matches!(causes(&d)[..], [Cause::CrcErrors { .. }]));
    // At rest at zero already: nothing to move, disabled in the same cycle.
    assert_eq!(d.device_command, Some(DeviceCommand::Disable));
    assert!(matches!(
        rig.request(Request::Reset),
        Err(Refusal::CausePresent(Cause::CrcErrors { .. }))
    ));
    // 15 errors drain at 20/s: below the burst within a quarter of a second.
    let waited = reset_when_allowed(&mut rig, 1000);
    assert!(waited < 300, "{waited}");
}

#[test]
fn sequence_errors_force_and_pressure_are_watched_too() {
    let cases = [
        Injection {
            sequence_errors: 11,
            ..Default::default()
        },
        Injection {
            force_offset_n: 45_000.0,
            ..Default::default()
        },
        Injection {
            pressure_pa: Some(25e6),
            ..Default::default()
        },
        Injection {
            position_offset_m: 0.02,
            ..Default::default()
        },
        Injection {
            invalid_position: true,
            ..Default::default()
        },
    ];
    for inj in cases {
        let mut rig = Rig::new();
        rig.arm_and_start();
        let (d, _) = rig.cycle_with(&inj, None, [0.0; 2]);
        assert_eq!(d.state, RunState::Fault, "{inj:?}");
        let c = causes(&d);
        let expected = match c[0] {
            Cause::SequenceErrors { .. } => inj.sequence_errors > 0,
            Cause::ForceExceeded { .. } => inj.force_offset_n > 0.0,
            Cause::PressureOutOfRange { .. } => inj.pressure_pa.is_some(),
            Cause::StrokeExceeded { .. } => inj.position_offset_m > 0.0,
            Cause::SensorInvalid { .. } => inj.invalid_position,
            _ => false,
        };
        assert!(expected, "{inj:?} -> {c:?}");
    }
}

#[test]
fn a_device_that_will_not_enable_is_a_fault_after_the_timeout() {
    let mut rig = Rig::new();
    rig.idle(250);
    let refuse = Injection {
        refuse_enable: true,
        ..Default::default()
    };
    rig.cycle_with(&refuse, Some(Request::Arm), [0.0; 2])
        .1
        .unwrap()
        .unwrap();
    let mut n = 1;
    while rig.sup.state() == RunState::Armed {
        rig.cycle_with(&refuse, None, [0.0; 2]);
        n += 1;
    }
    assert!((200..=202).contains(&n), "{n}");
    assert!(matches!(
        rig.sup.latched().first(),
        Some(Cause::DeviceNotEnabled {
            state: Some(DeviceState::Disabled)
        })
    ));
}

#[test]
fn device_estop_wins_in_the_same_cycle_and_needs_the_button_released() {
    let mut rig = Rig::new();
    at_speed(&mut rig);
    let button = Injection {
        estop_button: true,
        ..Default::default()
    };
    // Seen with the next status; EStop in that very cycle.
    let mut d;
    loop {
        d = rig.cycle_with(&button, None, [0.05, -0.05]).0;
        if rig.dev.obs.device.unwrap().state == DeviceState::EStop {
            break;
        }
        assert_eq!(d.state, RunState::Running);
    }
    assert_eq!(d.state, RunState::EStop);
    assert_eq!(d.device_command, Some(DeviceCommand::EStop));
    assert!(!d.send);
    assert_eq!(causes(&d), vec![Cause::DeviceEStop]);
    // Setpoints report the held (locked) position, inside the stroke, at rest.
    let held = rig.dev.position_m;
    assert_eq!(d.setpoints[0].position_m, held[0]);
    assert_eq!(d.setpoints[0].velocity_m_s, 0.0);
    // Nothing but a reset gets out: not a stop, not arming, not a healthy device.
    for r in [Request::Stop, Request::Arm, Request::Start] {
        assert!(rig
            .cycle_with(&button, Some(r), [0.0; 2])
            .1
            .unwrap()
            .is_err());
    }
    for _ in 0..300 {
        let (d, _) = rig.cycle_with(&button, None, [0.0; 2]);
        assert_eq!(d.state, RunState::EStop);
        assert_eq!(d.device_command, Some(DeviceCommand::EStop), "every cycle");
    }
    // The reset is accepted (the device latches its e-stop itself), ClearFault
    // goes out once, the device refuses while the button is pressed, and the
    // reset is abandoned after reset_timeout_s.
    let (d, out) = rig.cycle_with(&button, Some(Request::Reset), [0.0; 2]);
    assert_eq!(out, Some(Ok(())));
    assert_eq!(d.device_command, Some(DeviceCommand::ClearFault));
    let mut abandoned = 0;
    for n in 0..600 {
        let (d, _) = rig.cycle_with(&button, None, [0.0; 2]);
        assert_eq!(d.state, RunState::EStop);
        if d.events.iter().any(|e| e == Event::ResetAbandoned) {
            abandoned = n;
            break;
        }
        assert_eq!(d.device_command, None, "no e-stop over a pending reset");
    }
    assert!((490..=500).contains(&abandoned), "{abandoned}");
    let d = rig.cycle_with(&button, None, [0.0; 2]).0;
    assert_eq!(
        d.device_command,
        Some(DeviceCommand::EStop),
        "back to e-stopping"
    );
    // Released: reset, clear, Idle.
    rig.request(Request::Reset).unwrap();
    for _ in 0..=STATUS_EVERY + 1 {
        rig.cycle([0.0; 2]);
    }
    assert_eq!(rig.sup.state(), RunState::Idle);
    assert_eq!(rig.dev.state, DeviceState::Disabled);
}

#[test]
fn an_estop_request_wins_over_a_running_safe_stop() {
    let mut rig = Rig::new();
    at_speed(&mut rig);
    rig.request(Request::Stop).unwrap();
    rig.cycle([0.0; 2]);
    assert_eq!(rig.sup.state(), RunState::Stopping);
    let (d, _) = rig.cycle_with(&Injection::default(), Some(Request::EStop), [0.0; 2]);
    assert_eq!(d.state, RunState::EStop);
    assert_eq!(d.device_command, Some(DeviceCommand::EStop));
    assert_eq!(causes(&d), vec![Cause::EStopRequested]);
    // A requested e-stop resets as soon as the rig is still (the device confirms).
    rig.idle(250);
    rig.request(Request::Reset).unwrap();
    rig.idle(STATUS_EVERY as usize + 2);
    assert_eq!(rig.sup.state(), RunState::Idle);
}

#[test]
fn a_fault_during_a_stop_continues_the_same_trajectory() {
    let mut rig = Rig::new();
    at_speed(&mut rig);
    rig.request(Request::Stop).unwrap();
    let mut prev = rig.cycle([0.0; 2]);
    let burst = Injection {
        crc_errors: 50,
        ..Default::default()
    };
    let (d, _) = rig.cycle_with(&burst, None, [0.0; 2]);
    assert_eq!(d.state, RunState::Fault);
    assert!(
        d.send
            && (d.setpoints[0].velocity_m_s - prev.setpoints[0].velocity_m_s).abs() <= 0.03 + 1e-12
    );
    prev = d;
    for _ in 0..200 {
        let d = rig.cycle([0.0; 2]);
        if d.send && prev.send {
            let dv = (d.setpoints[0].velocity_m_s - prev.setpoints[0].velocity_m_s).abs();
            assert!(dv <= 0.03 + 1e-12);
        }
        prev = d;
    }
    assert_eq!(prev.setpoints, [Setpoint::ZERO; 2]);
    assert!(!prev.send);
}

#[test]
fn a_device_fault_while_idle_latches_and_resets() {
    let mut rig = Rig::new();
    rig.idle(50);
    let fault = Injection {
        fault_bits: INTERNAL_FAULT,
        ..Default::default()
    };
    for _ in 0..STATUS_EVERY {
        rig.cycle_with(&fault, None, [0.0; 2]);
    }
    assert_eq!(rig.sup.state(), RunState::Fault);
    let d = rig.cycle([0.0; 2]);
    assert!(!d.send);
    reset_when_allowed(&mut rig, 500);
    rig.idle(STATUS_EVERY as usize + 2);
    assert_eq!(rig.sup.state(), RunState::Idle);
}

#[test]
fn refusals_say_why() {
    let mut rig = Rig::new();
    rig.idle(10);
    let e = rig.request(Request::Reset).unwrap_err();
    assert_eq!(e.to_string(), "reset refused in state idle");
    let e = rig.request(Request::Arm).unwrap_err();
    assert!(e.to_string().contains("actuators at rest"), "{e}");
    rig.idle(250);
    rig.request(Request::Arm).unwrap();
    let e = rig.request(Request::Arm).unwrap_err();
    assert_eq!(e.to_string(), "arm refused in state armed");
    // Disarm: a stop from Armed goes back to Idle through a (trivial) safe stop.
    rig.request(Request::Stop).unwrap();
    rig.idle(3);
    assert_eq!(rig.sup.state(), RunState::Idle);
}
