//! `hisrig identify`: the actuators' command -> measured position response,
//! per side, from a low-amplitude multisine run through the real-time loop, the
//! safety layer and the recorder (as `hisrig sweep`), with a fitted pure delay +
//! second-order model written as a TOML snippet for `[hil.compensation]` and
//! `[simdev]`.

use std::path::PathBuf;
use std::sync::atomic::Ordering;

use clap::Args as ClapArgs;
use hisrig_model::identify::IdentMultisine;
use hisrig_runtime::config::RigConfig;
use hisrig_runtime::record::log::RunLog;
use hisrig_runtime::record::topics;
use hisrig_runtime::session::{Session, SessionOptions};
use hisrig_runtime::synthetic;
use hisrig_runtime::task::Shared;

use crate::exit::{self, CommandError};
use crate::programs::identify::analysis::{self, Identification, SIDES};
use crate::programs::identify::{files, IdentifyProgram};
use crate::run_dir;

/// Default peak command per actuator (mm).
pub const DEFAULT_AMPLITUDE_MM: f64 = 0.5;
/// Default band (Hz).
pub const DEFAULT_BAND: &str = "2:120";
/// Default full periods (the first is discarded).
pub const DEFAULT_PERIODS: u32 = 4;
/// Period of the multisine (s): its line spacing is 1 / period.
pub const PERIOD_S: f64 = 1.0;
/// Lines in all over the band, shared out left, right, left, ...
pub const LINES: usize = 40;

/// Arguments of `hisrig identify`; each overrides the rig config.
#[derive(Debug, Clone, ClapArgs)]
pub struct Args {
    /// Rig config (TOML: [rig], [safety], [simdev], [his]) [default: built-in defaults].
    #[arg(long, value_name = "RIG.toml")]
    pub config: Option<PathBuf>,
    /// sim (in-process simulated device), sim:canopen, hisrig-can:IFACE (can:IFACE
    /// is the same) or canopen:IFACE, as `hisrig sweep`.
    #[arg(long, value_name = "sim|sim:canopen|can:IFACE|canopen:IFACE")]
    pub device: Option<String>,
    /// Peak command per actuator (mm), about the centre [default: 0.5]. The
    /// multisine's displacement per line is flat to 50 Hz and falls as 1/f^2
    /// above (equal acceleration per line); at 0.5 mm over 2:120 Hz it needs
    /// 22.5 m/s^2 of the default 30. Refused (exit 2, nothing moves) when it
    /// exceeds the safety envelope.
    #[arg(long, value_name = "MM")]
    pub amplitude_mm: Option<f64>,
    /// Band F0:F1 (Hz) [default: 2:120]: 40 log-spaced lines on a 1 Hz grid,
    /// left and right actuators on alternate lines. F0 >= 1 Hz; F1 <= loop rate / 8.
    #[arg(long, value_name = "F0:F1")]
    pub band: Option<String>,
    /// Full periods of 1 s [default: 4]: the first is discarded (transient), the
    /// others give the response and its coherence; 3 to 100.
    #[arg(long, value_name = "N")]
    pub periods: Option<u32>,
    /// Run folder to create (must not exist or be empty) [default: runs/identify-<time>].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Step the loop and the built-in simulated device together on a synthetic
    /// clock, as `hisrig sweep --synthetic-clock`: deterministic, as fast as the
    /// CPU goes, the loop's timing not measured. Only with the device `sim`.
    #[arg(long)]
    pub synthetic_clock: bool,
}

/// The band of `--band`.
fn parse_band(spec: &str) -> Result<(f64, f64), CommandError> {
    let nums: Vec<f64> = spec
        .split(':')
        .filter_map(|f| f.trim().parse().ok())
        .collect();
    match nums[..] {
        [f0, f1] if spec.split(':').count() == 2 => Ok((f0, f1)),
        _ => Err(CommandError::Usage(format!(
            "--band = {spec}: must be F0:F1 (Hz), e.g. 2:120"
        ))),
    }
}

/// The effective config and the excitation, or the bad input named.
fn setup(args: &Args) -> Result<(RigConfig, IdentifyProgram, String), CommandError> {
    let cfg = super::rig_config(args.config.as_deref(), args.device.as_deref())?;
    cfg.validate().map_err(|e| CommandError::Usage(e.0))?;
    let amplitude_mm = args.amplitude_mm.unwrap_or(DEFAULT_AMPLITUDE_MM);
    let band = args.band.clone().unwrap_or_else(|| DEFAULT_BAND.into());
    let (f0, f1) = parse_band(&band)?;
    let periods = args.periods.unwrap_or(DEFAULT_PERIODS);
    if !(3..=100).contains(&periods) {
        return Err(CommandError::Usage(format!(
            "--periods = {periods}: must be in [3, 100] (the first is discarded, two or more give the coherence)"
        )));
    }
    let rate_hz = cfg.rig.rate_hz;
    let signal = IdentMultisine::new(rate_hz, PERIOD_S, f0, f1, LINES, amplitude_mm * 1e-3)
        .map_err(|e| {
            let e = e.to_string();
            let e = e
                .replacen("f0_hz", "--band F0", 1)
                .replacen("f1_hz", "--band F1", 1)
                .replacen("amplitude_m = ", "--amplitude-mm (in m) = ", 1);
            CommandError::Usage(e)
        })?;
    let program = IdentifyProgram::new(signal, periods, rate_hz);
    let header = format!(
        "hisrig identify: band {f0}:{f1} Hz, amplitude {amplitude_mm} mm peak, {periods} periods of {PERIOD_S} s, loop {rate_hz} Hz"
    );
    Ok((cfg, program, header))
}

/// Checks the excitation against the safety envelope before anything moves.
fn check_program(cfg: &RigConfig, program: &IdentifyProgram) -> Result<(), CommandError> {
    let (z, v, a) = program.extremes();
    for (side, l) in [("left", &cfg.safety.left), ("right", &cfg.safety.right)] {
        let checks = [
            ("stroke_m", z, l.stroke_m, "m"),
            ("velocity_m_s", v, l.velocity_m_s, "m/s"),
            ("acceleration_m_s2", a, l.acceleration_m_s2, "m/s^2"),
        ];
        for (key, need, limit, unit) in checks {
            if need > limit {
                return Err(CommandError::Usage(format!(
                    "the identification needs {need:.4} {unit} but safety.{side}.{key} = {limit}: lower \
                     --amplitude-mm or the top of --band, or raise the limit (nothing moved)"
                )));
            }
        }
    }
    Ok(())
}

/// Runs the command.
pub fn command(args: &Args) -> Result<(), CommandError> {
    let (cfg, program, header) = setup(args)?;
    check_program(&cfg, &program)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| run_dir::default_path("identify"));
    run_dir::check_usable(&out).map_err(|e| CommandError::Usage(e.to_string()))?;
    let rate_hz = cfg.rig.rate_hz;
    let duration_s = program.duration_s();
    let total = program.total_periods();
    let display = program.display();
    let opts = SessionOptions {
        metadata: vec![("identify".into(), vec![("what".into(), header.clone())])],
        strict_envelope: false,
    };
    let session = if args.synthetic_clock {
        None
    } else {
        Some(Session::<()>::open(&cfg, &out, opts.clone())?)
    };
    let status = move |shared: &Shared| {
        let p = display.period.load(Ordering::Relaxed);
        let state = shared.state.load(Ordering::Relaxed);
        format!(
            "period {}/{total} ({})",
            p + 1,
            topics::run_state_name(state)
        )
    };
    let finished = match session {
        Some(session) => session.run(program, duration_s, &status)?,
        None => synthetic::run(&cfg, &out, opts, program, duration_s, &status)?,
    };
    super::print_run(rate_hz, &finished);
    let outcome = exit::outcome_result(finished.outcome);
    if outcome.is_err() {
        println!("run folder: {}", out.display());
        return outcome;
    }
    let mcap = out.join("run.mcap");
    let log = RunLog::read(&mcap).map_err(|e| CommandError::Failed(e.into()))?;
    let id = analysis::identify(&finished.program, &log.rows, rate_hz)
        .map_err(|e| CommandError::Failed(anyhow::anyhow!("no identification: {e}")))?;
    files::write_all(&out, &id, &header).map_err(CommandError::Failed)?;
    print_summary(&id);
    println!(
        "written: identify.csv, identify.toml (for [hil.compensation] and [simdev]), bode.png"
    );
    println!("run folder: {}", out.display());
    for (s, r) in id.sides.iter().enumerate() {
        if let Err(e) = r.chain.as_ref().and(r.actuator.as_ref()) {
            return Err(CommandError::Failed(anyhow::anyhow!(
                "no model of the {} actuator: {e}",
                SIDES[s]
            )));
        }
    }
    Ok(())
}

/// Prints both sides' fits.
fn print_summary(id: &Identification) {
    println!(
        "identified over {} periods, lines every {} Hz:",
        id.periods, id.resolution_hz
    );
    println!(
        "{:<6} {:<9} {:>9} {:>9} {:>7} {:>7} {:>9} {:>8}",
        "side", "model", "delay_ms", "f_n_Hz", "zeta", "gain", "fit_err%", "min_coh"
    );
    for (s, r) in id.sides.iter().enumerate() {
        let min_coh = r.points.iter().map(|p| p.coherence).fold(1.0, f64::min);
        for (name, fit) in [("chain", &r.chain), ("actuator", &r.actuator)] {
            match fit {
                Ok(f) => println!(
                    "{:<6} {:<9} {:>9.3} {:>9.2} {:>7.3} {:>7.4} {:>9.3} {:>8.4}",
                    SIDES[s],
                    name,
                    f.model.delay_s * 1e3,
                    f.model.natural_freq_hz,
                    f.model.damping_ratio,
                    f.model.gain,
                    f.rms_relative_error * 100.0,
                    min_coh
                ),
                Err(e) => println!("{:<6} {:<9} no fit: {e}", SIDES[s], name),
            }
        }
        println!(
            "{}: loop's share {:.3} ms (half-cycle hold + position age {:.3} ms; position dated by {})",
            SIDES[s],
            r.loop_delay_s * 1e3,
            r.feedback_age_s * 1e3,
            analysis::time_source_text(&r.time_source)
        );
        if r.limited_max_m > 1e-9 {
            println!(
                "warning: the safety envelope shaped the {} command by up to {:.1} um; the response \
                 is from the command sent, so it stands, but the excitation was not the one designed",
                SIDES[s],
                r.limited_max_m * 1e6
            );
        }
    }
    if id.overruns > 0 {
        println!(
            "warning: {} loop overruns during the analysed periods: the response takes the cycles \
             as evenly spaced; if the coherence is low, repeat the run",
            id.overruns
        );
    }
    println!(
        "chain: setpoint sent -> position measured as the loop sees it (for [hil.compensation]); \
         actuator: the loop's half-cycle hold and feedback age taken out (for [simdev])"
    );
}
