//! What the report says about the sensor correction and the measurement times:
//! the channels' transfer functions it undid (`[sensors]`), whether they match
//! the simulated device's sensors when the run used it, and how the instants of
//! measurement were found.

use hisrig_drivers::device::DeviceSpec;
use hisrig_model::sensors::{LowPass, SensorResponse};
use hisrig_runtime::config::{RigConfig, SensorResponses};
use hisrig_runtime::record::log::TimeSource;

/// A channel in words: `gain 1, first-order 100 Hz, delay 0 ms, offset 0`.
pub fn describe(s: &SensorResponse, unit: &str) -> String {
    let lp = match s.low_pass {
        LowPass::None => "no low-pass".to_string(),
        LowPass::FirstOrder { cutoff_hz } => format!("first-order low-pass at {cutoff_hz} Hz"),
        LowPass::SecondOrder {
            natural_freq_hz,
            damping_ratio,
        } => {
            format!("second-order low-pass at {natural_freq_hz} Hz, damping ratio {damping_ratio}")
        }
    };
    format!(
        "{lp}, delay {} ms, gain {}, offset {} {unit}",
        s.delay_s * 1e3,
        s.gain,
        s.offset
    )
}

/// The simulated device's sensors as `[simdev]` configures them.
fn simulated(cfg: &RigConfig) -> SensorResponses {
    let sim = &cfg.simdev;
    let position = SensorResponse {
        delay_s: sim.position_delay_s,
        ..SensorResponse::IDENTITY
    };
    let force = SensorResponse {
        low_pass: LowPass::FirstOrder {
            cutoff_hz: sim.load_cell_bandwidth_hz,
        },
        delay_s: sim.force_delay_s,
        ..SensorResponse::IDENTITY
    };
    SensorResponses {
        position: [position; 2],
        force: [force; 2],
    }
}

/// A note when the run used the built-in simulated device and `[sensors]` does not
/// describe its sensors (`[simdev]` changed alone): the corrected figures undo
/// `[sensors]` as given, so they carry the difference.
pub fn mismatch_note(cfg: &RigConfig, sensors: &SensorResponses) -> Option<String> {
    if cfg.rig.device != DeviceSpec::Sim || simulated(cfg) == *sensors {
        return None;
    }
    let sim = simulated(cfg);
    Some(format!(
        "[sensors] does not describe the simulated device's sensors ([simdev]: position {}; \
         force {}): the corrected figures undo [sensors] as configured, not the device's",
        describe(&sim.position[0], "m"),
        describe(&sim.force[0], "N")
    ))
}

/// The report's paragraph on the correction and the measurement times.
pub fn markdown(sensors: Option<&SensorResponses>, times: &[TimeSource; 2]) -> String {
    let mut s = String::from("\n### Sensor correction and measurement times\n\n");
    match sensors {
        Some(x) => {
            s.push_str(
                "The corrected figures undo each channel's known transfer function \
                 (`[sensors]` of the rig config): readings corrected for gain and offset, \
                 then each cycle's first harmonic for the low-passes and delays, \
                 K* corrected = K* raw x H_position(f) / H_force(f); amplitude / |H_position|; \
                 peak force as read. `summary.csv` has both (`k_storage_n_per_m` raw, \
                 `corrected_k_storage_n_per_m` corrected, and so on).\n\n",
            );
            for (name, side) in [("left", 0), ("right", 1)] {
                s.push_str(&format!(
                    "- position {name}: {}\n- force {name}: {}\n",
                    describe(&x.position[side], "m"),
                    describe(&x.force[side], "N")
                ));
            }
        }
        None => s.push_str("No sensor correction (no rig config).\n"),
    }
    s.push('\n');
    for (name, t) in ["left", "right"].iter().zip(times) {
        let how = match t {
            TimeSource::DeviceTimestamp => {
                "the device's own sample times (CANopen: its SYNC)".to_string()
            }
            TimeSource::FrameNumbers { period_s } => format!(
                "the device's frame numbers at its fixed period ({:.6} ms measured), \
                 anchored by the frames received soonest",
                period_s * 1e3
            ),
            TimeSource::ReceiveTime => {
                "when the loop received the feedback (the recording has neither the \
                 device's frame numbers nor its sample times)"
                    .to_string()
            }
        };
        s.push_str(&format!("- measurement times, {name}: {how}\n"));
    }
    s
}
