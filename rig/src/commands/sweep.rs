//! `hisrig sweep`: the product's main job, a roll/heave characterisation of an HIS
//! prototype on the rig or on the simulated device, through the real-time loop and
//! the safety layer, recorded to MCAP.

use std::path::PathBuf;
use std::sync::atomic::Ordering;

use clap::Args as ClapArgs;
use hisrig_drivers::hpu::HpuSnapshot;
use hisrig_model::his::{HisModel, MIN_RESIDUAL_VOLUME_FRACTION};
use hisrig_model::signals::Motion;
use hisrig_model::Strokes;
use hisrig_runtime::config::{PlanFile, RigConfig};
use hisrig_runtime::record::topics;
use hisrig_runtime::session::{Session, SessionOptions};
use hisrig_runtime::synthetic;
use hisrig_runtime::task::Shared;

use crate::exit::{self, CommandError};
use crate::programs::sweep::{Program, SweepProgram};
use crate::report;
use crate::run_dir;

/// Arguments of `hisrig sweep`; each overrides the rig config.
#[derive(Debug, Clone, ClapArgs)]
#[command(allow_negative_numbers = true)]
pub struct Args {
    /// Rig config (TOML: [rig], [sweep], [safety], [simdev], [his]) [default: built-in defaults].
    #[arg(long, value_name = "RIG.toml")]
    pub config: Option<PathBuf>,
    /// sim (in-process simulated device), sim:canopen (the simulated CANopen
    /// rig, in-process), hisrig-can:IFACE (e.g. hisrig-can:vcan0; can:IFACE is the
    /// same) or canopen:IFACE (CiA 402 drives described by the config's
    /// [canopen] table).
    #[arg(long, value_name = "sim|sim:canopen|can:IFACE|canopen:IFACE")]
    pub device: Option<String>,
    /// roll, heave or both [default: both].
    #[arg(long, value_name = "roll|heave|both")]
    pub motion: Option<String>,
    /// Stroke amplitude (mm, peak) [default: 2].
    #[arg(long, value_name = "MM")]
    pub amplitude_mm: Option<f64>,
    /// Stepped-sine frequencies, comma-separated (Hz) [default: 0.5,1,2,4,8].
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "LIST",
        conflicts_with_all = ["chirp", "multisine"]
    )]
    pub freqs: Option<Vec<f64>>,
    /// A logarithmic chirp instead: F0:F1:DURATION (Hz, Hz, s).
    #[arg(long, value_name = "F0:F1:DURATION", conflicts_with = "multisine")]
    pub chirp: Option<String>,
    /// A multisine instead: N log-spaced lines from F0 to F1 (Hz) on the bins of
    /// a period, low-crest-factor (Schroeder) phases, DURATION (s) of whole
    /// periods (the first is discarded as the transient), faded in and out; the
    /// report gives K', K'' and the loss angle at every line in multisine.csv.
    /// E.g. 0.5:8:8:10.
    #[arg(long, value_name = "F0:F1:N:DURATION")]
    pub multisine: Option<String>,
    /// RMS stroke of the multisine, all lines together (mm) [default: 2].
    #[arg(long, value_name = "MM")]
    pub multisine_rms_mm: Option<f64>,
    /// Run the stepped sine at each of these amplitudes in turn, comma-separated
    /// (mm, peak), for the amplitude dependence of K' and K''
    /// (amplitude_dependence.png); replaces --amplitude-mm for the stepped sine.
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "LIST",
        conflicts_with_all = ["chirp", "multisine"]
    )]
    pub amplitudes_mm: Option<Vec<f64>>,
    /// stiffness (the stepped sine, chirp or multisine) or fv: the force-velocity
    /// test, sinusoids reaching each of --fv-velocities (fv.csv,
    /// force_velocity.png, fv_loops.png) [default: stiffness].
    #[arg(long, value_name = "stiffness|fv")]
    pub test: Option<String>,
    /// How the force-velocity test reaches its velocities: freq (constant
    /// --fv-amplitude-mm, rising frequency) or amp (constant --fv-freq-hz,
    /// rising amplitude) [default: freq].
    #[arg(long, value_name = "freq|amp")]
    pub fv_mode: Option<String>,
    /// Target peak velocities of the force-velocity test, comma-separated (m/s)
    /// [default: 0.01,0.02,0.05,0.1,0.15,0.2].
    #[arg(long, value_delimiter = ',', value_name = "LIST")]
    pub fv_velocities: Option<Vec<f64>>,
    /// Stroke amplitude of the force-velocity test in freq mode (mm, peak) [default: 5].
    #[arg(long, value_name = "MM")]
    pub fv_amplitude_mm: Option<f64>,
    /// Frequency of the force-velocity test in amp mode (Hz) [default: 4].
    #[arg(long, value_name = "HZ")]
    pub fv_freq_hz: Option<f64>,
    /// A test plan: named tests ([[test]] tables: stepped, chirp, multisine, fv,
    /// rest) run one after the other in one run folder, each reported in its own
    /// section (see rig/plan.example.toml); the other excitation options are
    /// then refused, the config's [sweep] gives the keys a test leaves out.
    #[arg(
        long,
        value_name = "PLAN.toml",
        conflicts_with_all = ["freqs", "chirp", "multisine", "amplitudes_mm", "test"]
    )]
    pub plan: Option<PathBuf>,
    /// Full-amplitude cycles per frequency [default: 5].
    #[arg(long, value_name = "N")]
    pub cycles: Option<u32>,
    /// Loop rate (Hz) [default: 1000].
    #[arg(long, value_name = "HZ")]
    pub rate_hz: Option<f64>,
    /// Run folder to create (must not exist or be empty) [default: runs/sweep-<time>].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Step the loop and the built-in simulated device together on a synthetic
    /// clock, as fast as the CPU goes, instead of in real time: the same program,
    /// safety layer, recording and report, with results that do not depend on how
    /// loaded the machine is. For checking a test plan or the analysis; no timing
    /// is measured. Only with the device `sim` and no HPU.
    #[arg(long)]
    pub synthetic_clock: bool,
}

/// The effective config: the file (or defaults) with the command line on top.
pub fn effective_config(args: &Args) -> Result<RigConfig, CommandError> {
    let mut cfg = super::rig_config(args.config.as_deref(), args.device.as_deref())?;
    if let Some(m) = &args.motion {
        cfg.sweep.motion = m.clone();
    }
    if let Some(a) = args.amplitude_mm {
        cfg.sweep.amplitude_mm = a;
    }
    if let Some(f) = &args.freqs {
        cfg.sweep.freqs_hz = f.clone();
        cfg.sweep.chirp = None;
        cfg.sweep.multisine = None;
    }
    if let Some(c) = &args.chirp {
        cfg.sweep.chirp = Some(c.clone());
        cfg.sweep.multisine = None;
    }
    if let Some(m) = &args.multisine {
        cfg.sweep.multisine = Some(m.clone());
        cfg.sweep.chirp = None;
    }
    if let Some(r) = args.multisine_rms_mm {
        cfg.sweep.multisine_rms_mm = r;
    }
    if let Some(a) = &args.amplitudes_mm {
        cfg.sweep.amplitudes_mm = a.clone();
    }
    if let Some(t) = &args.test {
        cfg.sweep.test = t.clone();
    }
    if let Some(m) = &args.fv_mode {
        cfg.sweep.fv_mode = m.clone();
    }
    if let Some(v) = &args.fv_velocities {
        cfg.sweep.fv_velocities_m_s = v.clone();
    }
    if let Some(a) = args.fv_amplitude_mm {
        cfg.sweep.fv_amplitude_mm = a;
    }
    if let Some(f) = args.fv_freq_hz {
        cfg.sweep.fv_freq_hz = f;
    }
    if let Some(n) = args.cycles {
        cfg.sweep.cycles = n;
    }
    if let Some(path) = &args.plan {
        let text = std::fs::read_to_string(path).map_err(|e| {
            CommandError::Usage(format!("--plan {}: cannot read: {e}", path.display()))
        })?;
        let plan = PlanFile::from_toml_str(&text)
            .map_err(|e| CommandError::Usage(format!("--plan {}: {}", path.display(), e.0)))?;
        cfg.sweep.plan = plan.test;
    }
    if let Some(r) = args.rate_hz {
        cfg.rig.rate_hz = r;
    }
    cfg.validate().map_err(|e| CommandError::Usage(e.0))?;
    // The sweep's own: other commands read the same config and leave [sweep] alone.
    cfg.sweep
        .check_frequency_bounds(cfg.rig.rate_hz)
        .map_err(|e| CommandError::Usage(e.0))?;
    Ok(cfg)
}

/// Checks the program against the safety envelope, and its stepped sines against
/// the unit's stroke, before anything moves; a refusal names the test, the motion,
/// amplitude and frequency, and the limit.
fn check_program(cfg: &RigConfig, program: &Program) -> Result<(), CommandError> {
    for e in program.extremes_by_segment(cfg.rig.rate_hz) {
        for (side, l) in [("left", &cfg.safety.left), ("right", &cfg.safety.right)] {
            let checks = [
                ("stroke_m", e.stroke_m, l.stroke_m, "m"),
                ("velocity_m_s", e.velocity_m_s, l.velocity_m_s, "m/s"),
                (
                    "acceleration_m_s2",
                    e.acceleration_m_s2,
                    l.acceleration_m_s2,
                    "m/s^2",
                ),
            ];
            for (key, (need, freq_hz), limit, unit) in checks {
                if need > limit {
                    return Err(CommandError::Usage(format!(
                        "{} needs {need:.4} {unit} but safety.{side}.{key} = {limit}: lower the \
                         amplitude (sweep.multisine_rms_mm for a multisine, the velocities or \
                         the amplitude of an fv test) or the frequency, or raise the limit \
                         (nothing moved)",
                        program.describe(e.part, e.segment, freq_hz)
                    )));
                }
            }
        }
    }
    check_predicted_force(cfg, program)?;
    // The unit: a chamber must keep its residual volume, and in roll the expanding
    // side's accumulator its oil.
    let his = &cfg.his;
    let chamber_m = his.chamber_stroke_capacity_m() * (1.0 - MIN_RESIDUAL_VOLUME_FRACTION);
    let roll_m = his.roll_stroke_capacity_m();
    for (i, part) in program.parts.iter().enumerate() {
        let crate::programs::sweep::excitation::Part::Stepped(s) = part else {
            continue;
        };
        let a = s.amplitude_m();
        let (limit, what) = match s.motion() {
            Motion::Roll if roll_m < chamber_m => {
                (roll_m, "his: roll stroke capacity (the accumulator's oil)")
            }
            _ => (
                chamber_m,
                "his: chamber stroke capacity (keeping its residual volume)",
            ),
        };
        if a > limit {
            let f = s.segments().first().map_or(f64::NAN, |g| g.freq_hz);
            return Err(CommandError::Usage(format!(
                "{} needs a {:.2} mm stroke but the unit allows {:.2} mm ({what}): lower the \
                 amplitude (nothing moved)",
                program.describe(i, 0, f),
                a * 1e3,
                limit * 1e3
            )));
        }
    }
    Ok(())
}

/// Runs the HIS model (`[his]`: the simulated device's unit, the report's model)
/// along the program at the loop rate and refuses a segment whose predicted force
/// goes beyond a side's `safety.*.force_n`, the limit that would stop the run.
fn check_predicted_force(cfg: &RigConfig, program: &Program) -> Result<(), CommandError> {
    let mut model = HisModel::new(&cfg.his).map_err(|e| CommandError::Usage(e.to_string()))?;
    let dt = 1.0 / cfg.rig.rate_hz;
    let n = (program.duration_s() * cfg.rig.rate_hz).ceil() as usize;
    model.reset_at(Strokes::REST);
    for k in 1..=n {
        let Some(s) = program.sample(k as f64 * dt) else {
            break;
        };
        let o = model.step(s.signal.strokes, dt);
        for (side, f, l) in [
            ("left", o.f_l_n, &cfg.safety.left),
            ("right", o.f_r_n, &cfg.safety.right),
        ] {
            if f.abs() > l.force_n {
                return Err(CommandError::Usage(format!(
                    "{}: the HIS model ([his]) predicts {:.1} kN at {:.2} s, beyond \
                     safety.{side}.force_n = {}: lower the amplitude or the frequency, or \
                     raise the limit (nothing moved)",
                    program.describe(s.part, s.signal.segment, s.signal.freq_hz),
                    f.abs() / 1e3,
                    s.signal.segment_t_s,
                    l.force_n
                )));
            }
        }
    }
    Ok(())
}

/// Runs the command.
pub fn command(args: &Args) -> Result<(), CommandError> {
    let cfg = effective_config(args)?;
    let program = Program::from_section(&cfg.sweep).map_err(|e| CommandError::Usage(e.0))?;
    check_program(&cfg, &program)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| run_dir::default_path("sweep"));
    run_dir::check_usable(&out).map_err(|e| CommandError::Usage(e.to_string()))?;
    let rate_hz = cfg.rig.rate_hz;
    let mcap_path = out.join("run.mcap");
    let duration_s = program.duration_s();
    let program = SweepProgram::new(program, rate_hz);
    let display = program.display();
    let session = if args.synthetic_clock {
        None
    } else {
        Some(Session::<()>::open(&cfg, &out, SessionOptions::default())?)
    };
    let hpu = session.as_ref().and_then(Session::hpu_shared);
    let status = move |shared: &Shared| {
        let motion = topics::motion_name(display.motion.load(Ordering::Relaxed));
        let freq = f64::from_bits(display.freq_bits.load(Ordering::Relaxed));
        let state = shared.state.load(Ordering::Relaxed);
        // The display thread reads the same hand-over as the loop (it never blocks it).
        let hpu = hpu
            .as_ref()
            .and_then(|h| h.read())
            .map_or(String::new(), |h| {
                format!(", HPU {:.1} MPa", h.status.supply_pressure_pa / 1e6)
            });
        format!(
            "{motion} {freq} Hz ({}{hpu})",
            topics::run_state_name(state)
        )
    };
    let finished = match session {
        Some(session) => session.run(program, duration_s, &status)?,
        None => synthetic::run(
            &cfg,
            &out,
            SessionOptions::default(),
            program,
            duration_s,
            &status,
        )?,
    };
    if let Some(h) = &finished.hpu {
        print_hpu(&cfg, h.as_ref());
    }
    super::print_run(rate_hz, &finished);
    match report::write(&mcap_path, &out) {
        Ok(r) => {
            report::print_characterisation(&r);
            report::print_events(&r);
            println!("report: {}", out.join("report.md").display());
        }
        // The run and its recording stand without the report: say so, keep the exit code.
        Err(e) => eprintln!(
            "warning: no report written ({e:#}); retry with `hisrig report {}`",
            mcap_path.display()
        ),
    }
    println!("run folder: {}", out.display());
    exit::outcome_result(finished.outcome)
}

/// Prints the HPU poller's last word.
fn print_hpu(cfg: &RigConfig, last: Option<&HpuSnapshot>) {
    match last {
        Some(h) => println!(
            "HPU: {} polls answered, {} failed; last: pump {}, supply {:.2} MPa, alarms 0x{:04X}, interlock {}",
            h.polls_ok,
            h.polls_failed,
            h.status.pump.name(),
            h.status.supply_pressure_pa / 1e6,
            h.status.alarms,
            if h.status.interlock_closed() { "closed" } else { "open" }
        ),
        None => println!("HPU: no status received from {}", cfg.hpu.port),
    }
}
