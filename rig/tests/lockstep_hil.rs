//! The real hardware-in-the-loop program (`hisrig::programs::hil::program::HilProgram`,
//! a short crosswind) in the real rig task with the strict envelope, against the
//! simulated device, stepped deterministically on a synthetic clock
//! (`hisrig_runtime::lockstep`): no threads, no sleeping, no wall-clock timing.
//! The program is built as `hisrig hil` builds it (`rig/src/commands/hil.rs`).

use hisrig::programs::hil::prediction;
use hisrig::programs::hil::program::HilProgram;
use hisrig::programs::hil::HilState;
use hisrig::scenario::{Scenario, ScenarioFile};
use hisrig_drivers::protocol::DeviceState;
use hisrig_model::compensation::{CompensationKind, Compensator};
use hisrig_model::vehicle::Vehicle;
use hisrig_runtime::config::RigConfig;
use hisrig_runtime::lockstep::Lockstep;
use hisrig_runtime::record::{EventKind, Sample};
use hisrig_runtime::task::Outcome;

const RATE_HZ: f64 = 1000.0;
const DT: f64 = 1.0 / RATE_HZ;
const RUNNING: u8 = 2;
const ESTOP: u8 = 5;

/// Seconds of crosswind.
const SCENARIO_S: f64 = 2.5;
/// The default gust (35 m/s mean, 50 m/s peak) compressed into the short run: the
/// mean wind ramps up from 0.2 s over 0.8 s and the gust peaks at 1.5 s (flanks of
/// 0.4 s), so the prototype is loaded and moved for most of the scenario; the
/// default gust would peak at 10 s and barely start in 2.5 s.
const GUST: &str = "[gust]\nramp_start_s = 0.2\nramp_duration_s = 0.8\npeak_time_s = 1.5\ngust_time_scale_s = 0.4\n";
/// The approach (and the return), shorter than the default 1 s to keep runs short.
const APPROACH_S: f64 = 0.5;
/// The start position: the model's zero stroke 2 mm up the rig's stroke, so the
/// approach moves from the armed position (0) to somewhere else.
const START_M: f64 = 0.002;

/// What these tests read of a recorded cycle, flattened from the recorder's
/// topics (`/rig/setpoint`, `/rig/measured`, `/rig/state`, `/loop/timing`, `/hil/state`):
/// the one place that follows the recorder's layout.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Rec {
    cycle: u64,
    t_s: f64,
    run_state: u8,
    requested_m: [f64; 2],
    setpoint_m: [f64; 2],
    setpoint_velocity_m_s: [f64; 2],
    measured_position_m: [f64; 2],
    measured_force_n: [f64; 2],
    segment: u32,
    segment_t_s: f64,
    wake_latency_s: f64,
    overruns: u64,
    /// `/hil/state`'s model time (NaN outside the scenario).
    model_t_s: f64,
}

fn rec(s: &Sample<HilState>) -> Rec {
    Rec {
        cycle: s.cycle(),
        t_s: s.t_s(),
        run_state: s.state.run_state,
        requested_m: s.setpoint.requested_m(),
        setpoint_m: s.setpoint.setpoint_m(),
        setpoint_velocity_m_s: s.setpoint.velocity_m_s(),
        measured_position_m: s.measured.position_m(),
        measured_force_n: s.measured.force_n(),
        segment: s.state.segment,
        segment_t_s: s.state.segment_t_s,
        wake_latency_s: s.timing.wake_latency_s,
        overruns: s.timing.overruns,
        model_t_s: s.program.model_t_s,
    }
}

/// Every cycle recorded so far.
fn recs(ls: &Lockstep<HilProgram>) -> Vec<Rec> {
    ls.samples.iter().map(rec).collect()
}

/// The rig config of the HIL tests: `hil_cli.rs`'s crosswind config (strokes of
/// 25 mm: the gust needs 16.4 mm; the rest the defaults, here including the
/// rig PC's own 5 ms feedback timeout and 20 ms device watchdog: the lockstep
/// does not stall unless a test says so).
fn config() -> RigConfig {
    let mut cfg = RigConfig::default();
    cfg.rig.rate_hz = RATE_HZ;
    cfg.safety.left.stroke_m = 0.025;
    cfg.safety.right.stroke_m = 0.025;
    cfg.hil.approach_s = APPROACH_S;
    cfg.hil.mapping.stroke_offset_m = START_M;
    cfg.validate().expect("a valid rig config");
    cfg
}

fn scenario_file() -> ScenarioFile {
    let mut file = ScenarioFile::from_toml_str(GUST, "lockstep_hil").unwrap();
    file.set_duration(Scenario::Crosswind, SCENARIO_S).unwrap();
    file
}

/// The HIL program of `cfg` for the short crosswind, as `hisrig hil` builds it.
fn program(cfg: &RigConfig) -> HilProgram {
    let file = scenario_file();
    let ws = cfg.hil.wheelset_index();
    let vehicle = Vehicle::new(&file.vehicle, &prediction::vehicle_config(&file, Some(ws)))
        .expect("the vehicle");
    let run = prediction::scenario_run(&file, Scenario::Crosswind, &vehicle).expect("the run");
    let comp = || Compensator::new(&cfg.hil.compensation, DT).expect("the compensator");
    HilProgram::new(vehicle, run, &cfg.hil, [comp(), comp()], RATE_HZ).expect("the program")
}

/// The HIL of `cfg` in the lockstep, with the strict envelope as `hisrig hil`.
fn lockstep(cfg: &RigConfig) -> Lockstep<HilProgram> {
    Lockstep::new(cfg, program(cfg), true).expect("the lockstep")
}

fn approach_ticks() -> usize {
    (APPROACH_S * RATE_HZ).round() as usize
}

fn scenario_ticks() -> usize {
    (SCENARIO_S * RATE_HZ).round() as usize
}

/// The Running samples in which the program was asked (the cycle that enters
/// Running holds the armed position: no request of the program's yet).
fn program_samples(samples: &[Rec]) -> &[Rec] {
    let first = samples
        .iter()
        .position(|s| s.run_state == RUNNING)
        .expect("the run reached Running");
    let end = samples[first..]
        .iter()
        .position(|s| s.run_state != RUNNING)
        .map_or(samples.len(), |n| first + n);
    &samples[first + 1..end]
}

/// Steps until the program is `k` ticks in.
fn run_to_tick(ls: &mut Lockstep<HilProgram>, k: usize) {
    // The cycle that enters Running, then k + 1 program ticks (0..=k).
    let got = ls.run_until(20_000, |l| {
        let running = l
            .samples
            .iter()
            .rev()
            .take_while(|s| s.state.run_state == RUNNING);
        running.count() > k + 1
    });
    assert!(got, "never reached program tick {k}: {:?}", ls.events);
}

fn peak_force_n(samples: &[Rec]) -> f64 {
    samples
        .iter()
        .flat_map(|s| s.measured_force_n)
        .filter(|f| f.is_finite())
        .fold(0.0f64, |m, f| m.max(f.abs()))
}

#[test]
fn the_config_passes_the_commands_own_envelope_check() {
    // What `hisrig hil` checks before anything moves: the all-numerical
    // prediction's strokes, rates and forces mapped to the rig.
    let cfg = config();
    let (_, extremes) = prediction::predict(
        &scenario_file(),
        Scenario::Crosswind,
        &cfg.hil,
        None,
        &mut |_| {},
    )
    .expect("the prediction runs");
    prediction::check_envelope(&extremes, &cfg.hil, &cfg.safety).expect("the envelope fits");
}

#[test]
fn the_phases_approach_scenario_return_are_in_the_recording_and_it_completes() {
    let cfg = config();
    let mut ls = lockstep(&cfg);
    let total_s = ls.program().duration_s(RATE_HZ);
    let outcome = ls.run(20_000);
    assert_eq!(outcome, Outcome::Completed, "events: {:?}", ls.events);
    assert!(ls.event_texts(EventKind::Fault).is_empty());
    assert!(
        ls.event_texts(EventKind::LimitApplied).is_empty(),
        "strict: nothing shaped"
    );

    let r = recs(&ls);
    let p = program_samples(&r);
    let (na, ns) = (approach_ticks(), scenario_ticks());
    assert_eq!(p.len(), 2 * na + ns, "program ticks (duration {total_s} s)");
    assert!((total_s - (2 * na + ns) as f64 * DT).abs() < 1e-9);
    let (approach, rest) = p.split_at(na);
    let (scenario, back) = rest.split_at(ns);

    // The model runs only in the scenario: its time is NaN in the approach and
    // the return, finite and advancing one step per tick in between.
    assert!(
        approach.iter().all(|s| s.model_t_s.is_nan()),
        "approach: no model"
    );
    assert!(
        back.iter().all(|s| s.model_t_s.is_nan()),
        "return: no model"
    );
    for (k, s) in scenario.iter().enumerate() {
        assert!(
            (s.model_t_s - (k + 1) as f64 * DT).abs() < 1e-9,
            "scenario tick {k}: model time {} s",
            s.model_t_s
        );
    }

    // The approach: a cosine blend from the armed position to the start
    // position, zero velocity at both ends.
    let from = approach[0].requested_m;
    let armed = recs(&ls)[approach[0].cycle as usize - 1].setpoint_m;
    for i in 0..2 {
        assert!(
            (from[i] - armed[i]).abs() <= 1e-6,
            "side {i}: the approach starts at the armed position {} m, asked {} m",
            armed[i],
            from[i]
        );
    }
    for (k, s) in approach.iter().enumerate() {
        let w = 0.5 - 0.5 * (std::f64::consts::PI * k as f64 / na as f64).cos();
        for (i, from) in from.iter().enumerate() {
            let want = from + w * (START_M - from);
            assert!(
                (s.requested_m[i] - want).abs() < 1e-12,
                "approach tick {k} side {i}: asked {} m, the blend {want} m",
                s.requested_m[i]
            );
        }
    }
    // Smooth: the largest acceleration of the approach is the blend's,
    // pi^2 / 2 * 2 mm / (0.5 s)^2 = 0.04 m/s^2, far inside the limit.
    let accel = approach
        .windows(3)
        .map(|w| {
            (w[2].requested_m[0] - 2.0 * w[1].requested_m[0] + w[0].requested_m[0]).abs()
                / (DT * DT)
        })
        .fold(0.0f64, f64::max);
    assert!(accel < 0.05, "approach acceleration {accel} m/s^2");
    // The scenario starts where the approach ended.
    let jump = (scenario[0].requested_m[0] - approach[na - 1].requested_m[0]).abs();
    assert!(jump < 1e-4, "approach -> scenario: {jump} m in one tick");
    // The return ends at the start position; then the safe stop to zero.
    let end = back.last().unwrap().requested_m;
    assert!(
        end.iter().all(|z| (z - START_M).abs() < 1e-6),
        "the return ends at {end:?} m"
    );
    assert_eq!(recs(&ls).last().unwrap().setpoint_m, [0.0; 2]);
    eprintln!(
        "HIL crosswind {SCENARIO_S} s: {} cycles, peak |request| in the scenario {:.2} mm, peak force {:.0} N",
        ls.samples.len(),
        scenario
            .iter()
            .flat_map(|s| s.requested_m)
            .fold(0.0f64, |m, z| m.max((z - START_M).abs()))
            * 1e3,
        peak_force_n(&recs(&ls))
    );
}

/// Interrupts the HIL `into_s` into the scenario; returns the lockstep, the
/// cycle of the interrupt and the largest |request - start| then (m).
fn interrupt_at(cfg: &RigConfig, into_s: f64) -> (Lockstep<HilProgram>, usize, f64) {
    let mut ls = lockstep(cfg);
    run_to_tick(&mut ls, approach_ticks() + (into_s * RATE_HZ) as usize);
    let last = *recs(&ls).last().unwrap();
    assert!(last.model_t_s.is_finite(), "in the scenario");
    let stroke = last
        .requested_m
        .iter()
        .fold(0.0f64, |m, z| m.max((z - START_M).abs()));
    let at = ls.samples.len();
    ls.interrupt();
    ls.run(20_000);
    (ls, at, stroke)
}

#[test]
fn an_interrupt_during_the_scenario_stops_safely() {
    // The wind ramping up, 0.8 s in: the right actuator 3.5 mm from the start
    // position and moving. (From 9.5 mm on, 1 s in, the safe stop trips the
    // force limit: see the ignored test below.)
    let cfg = config();
    let (ls, at, stroke) = interrupt_at(&cfg, 0.8);
    let outcome = ls.shared().outcome();
    assert_eq!(outcome, Outcome::Interrupted, "events: {:?}", ls.events);
    assert!(
        ls.event_texts(EventKind::Fault).is_empty(),
        "{:?}",
        ls.events
    );
    assert!(
        stroke > 0.003,
        "interrupted {stroke} m from the start position"
    );
    let bound = ls.supervisor().safe_stop_bound_cycles() as usize;
    let zero = recs(&ls)[at..]
        .iter()
        .position(|s| s.setpoint_m == [0.0; 2])
        .expect("the setpoints reach zero");
    assert!(zero < bound, "zero after {zero} cycles (bound {bound})");
    // The safe stop continues the motion within the envelope.
    let l = cfg.safety.left;
    for w in recs(&ls)[at - 1..at + zero + 1].windows(2) {
        for i in 0..2 {
            let a = (w[1].setpoint_velocity_m_s[i] - w[0].setpoint_velocity_m_s[i]).abs() / DT;
            let v = w[1].setpoint_velocity_m_s[i].abs();
            assert!(
                a <= l.acceleration_m_s2 * (1.0 + 1e-9) && v <= l.velocity_m_s * (1.0 + 1e-9),
                "cycle {}: side {i} {v} m/s, {a} m/s^2",
                w[1].cycle
            );
        }
    }
    let fmax = peak_force_n(&recs(&ls)[at..]);
    assert!(
        fmax < cfg.safety.left.force_n,
        "peak force in the stop {fmax} N"
    );
    eprintln!(
        "interrupt 0.8 s into the scenario, {:.2} mm from the start position: setpoints at zero after {zero} cycles (bound {bound}), peak force in the stop {fmax:.0} N",
        stroke * 1e3
    );
}

/// What the brief asks and the rig task does not do at the gust's strokes: an
/// interrupt (Ctrl-C) is the supervisor's time-optimal safe stop, straight to
/// zero at the full acceleration limit, not the program's return: from the
/// gust's 16 mm it drives the prototype's load cells into their 60 kN range
/// (measured here; 55 kN from 9.5 mm) past the 40 kN force limit, and the run
/// ends as a Fault. The return to the start position the HIL program has (after
/// 36-51 kN were measured from a safe stop at the wind's strokes) covers only the
/// program's own end, not an interrupt.
#[test]
#[ignore = "known gap: the time-optimal safe stop from the gust's strokes pushes the prototype past the force limit, so Ctrl-C there ends as a fault; a HIL interrupt should return along the program's own path"]
fn an_interrupt_at_the_gusts_strokes_stops_without_a_fault() {
    let cfg = config();
    let (ls, at, stroke) = interrupt_at(&cfg, 1.5);
    assert_eq!(
        ls.shared().outcome(),
        Outcome::Interrupted,
        "interrupted {:.2} mm from the start position, peak force in the stop {:.0} N: {:?}",
        stroke * 1e3,
        peak_force_n(&recs(&ls)[at..]),
        ls.event_texts(EventKind::Fault)
    );
}

#[test]
fn an_estop_during_the_approach_ends_as_estop() {
    let cfg = config();
    let mut ls = lockstep(&cfg);
    run_to_tick(&mut ls, approach_ticks() / 2);
    assert!(
        recs(&ls).last().unwrap().model_t_s.is_nan(),
        "in the approach"
    );
    ls.press_estop();
    assert_eq!(ls.device().state(), DeviceState::EStop);
    let outcome = ls.run(20_000);
    assert_eq!(outcome, Outcome::EStop, "events: {:?}", ls.events);
    assert_eq!(recs(&ls).last().unwrap().run_state, ESTOP);
    assert!(
        ls.event_texts(EventKind::Fault)
            .iter()
            .any(|t| t == "device e-stop"),
        "{:?}",
        ls.event_texts(EventKind::Fault)
    );
}

#[test]
fn a_stall_past_the_timeouts_during_the_scenario_faults_the_run() {
    // 0.2 s, against the 5 ms feedback timeout and the device's 20 ms setpoint
    // watchdog: the device faults itself (WATCHDOG) and the run follows.
    let cfg = config();
    let mut ls = lockstep(&cfg);
    run_to_tick(&mut ls, approach_ticks() + scenario_ticks() / 2);
    ls.stall(0.2);
    let outcome = ls.run(20_000);
    assert_eq!(outcome, Outcome::Fault, "events: {:?}", ls.events);
    let faults = ls.event_texts(EventKind::Fault);
    assert!(
        faults
            .iter()
            .any(|t| t.starts_with("device fault") && t.contains("bits 0x0001")),
        "{faults:?}"
    );
}

#[test]
fn the_energy_indicator_aborts_the_loop_as_a_fault() {
    // Without compensation the actuator's 11 ms lag makes the loop add energy
    // to the model; judged once the prototype has dissipated 1 J (the default),
    // against a stop ratio of 0.001.
    let mut cfg = config();
    cfg.hil.compensation.kind = CompensationKind::None;
    cfg.hil.energy_warn_ratio = 0.001;
    cfg.hil.energy_stop_ratio = 0.001;
    cfg.validate().expect("a valid config");
    let mut ls = lockstep(&cfg);
    let outcome = ls.run(20_000);
    assert_eq!(outcome, Outcome::Fault, "events: {:?}", ls.events);
    let faults = ls.event_texts(EventKind::Fault);
    assert!(
        faults
            .iter()
            .any(|t| t.contains("energy") && t.contains("past the limit 0.001")),
        "{faults:?}"
    );
    let at = recs(&ls)
        .iter()
        .position(|s| s.run_state == 4)
        .expect("a Fault state recorded");
    let model_t = recs(&ls)[..at]
        .iter()
        .rev()
        .find(|s| s.model_t_s.is_finite())
        .map(|s| s.model_t_s);
    eprintln!("energy abort at cycle {at}, model time {model_t:?} s: {faults:?}");
    assert!(model_t.is_some(), "aborted in the scenario");
}
