//! `hisrig track generate`: a seeded ERRI B176 track as CSV, with a plot of its
//! PSDs against the formulas.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args, Subcommand, ValueEnum};
use hisrig_model::track::{psd, welch_psd, Band, Channel, Level, Track, TrackError, TrackSpec};

use crate::exit::CommandError;
use crate::plot::{write_png, Panel, Series};

/// Fewest samples for the PSD plot: below, Welch segments are too short to show
/// anything.
const MIN_PLOT_SAMPLES: usize = 64;
/// Longest Welch segment of the plot (samples); shorter ones average more.
const MAX_PLOT_SEGMENT: usize = 8192;

/// `hisrig track ...`
#[derive(Debug, Subcommand)]
pub enum TrackCommand {
    /// Generate vertical, lateral, cross-level and gauge irregularities after ERRI
    /// B176 (one-sided PSDs per rad/m, random phases, seeded) as a CSV with columns
    /// x_m,vertical_m,lateral_m,cross_level_rad,gauge_m, and a PSD plot
    /// <name>_psd.png next to it.
    Generate(GenerateArgs),
}

/// Irregularity level, as named on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LevelChoice {
    /// ERRI B176 low level (good track).
    Low,
    /// ERRI B176 high level.
    High,
}

impl From<LevelChoice> for Level {
    fn from(c: LevelChoice) -> Level {
        match c {
            LevelChoice::Low => Level::Low,
            LevelChoice::High => Level::High,
        }
    }
}

/// Arguments of `hisrig track generate`.
#[derive(Debug, Clone, Args)]
// Negative values must reach validation (and its clear message).
#[command(allow_negative_numbers = true)]
pub struct GenerateArgs {
    /// Irregularity level.
    #[arg(long, value_enum, default_value_t = LevelChoice::Low)]
    pub level: LevelChoice,
    /// Track length (m); at least the longest wavelength of the band.
    #[arg(long, value_name = "M")]
    pub length_m: f64,
    /// Sample spacing (m); at most a quarter of the shortest wavelength.
    #[arg(long, default_value_t = 0.25, value_name = "M")]
    pub dx_m: f64,
    /// Seed of the random phases: the same arguments give the same file.
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub seed: u64,
    /// Wavelength band MIN:MAX (m).
    #[arg(long, default_value = "3:150", value_name = "MIN:MAX")]
    pub band_m: String,
    /// CSV file to write (overwritten); the plot goes next to it.
    #[arg(long, value_name = "FILE.csv")]
    pub out: PathBuf,
}

/// Runs a `track` subcommand.
pub fn command(cmd: &TrackCommand) -> Result<(), CommandError> {
    match cmd {
        TrackCommand::Generate(args) => generate(args),
    }
}

/// A library validation error as the command line names it: field `dx_m` is
/// option `--dx-m`.
fn usage(e: TrackError) -> CommandError {
    match e {
        TrackError::Invalid {
            field,
            value,
            reason,
        } => CommandError::Usage(format!("--{} = {value}: {reason}", field.replace('_', "-"))),
    }
}

/// The plot's file: `<stem>_psd.png` in the CSV's folder.
fn plot_path(csv: &Path) -> PathBuf {
    let stem = csv
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "track".into());
    csv.with_file_name(format!("{stem}_psd.png"))
}

fn generate(args: &GenerateArgs) -> Result<(), CommandError> {
    let band: Band = args.band_m.parse().map_err(usage)?;
    let spec = TrackSpec {
        level: args.level.into(),
        length_m: args.length_m,
        dx_m: args.dx_m,
        band_m: band,
        seed: args.seed,
    };
    spec.validate().map_err(usage)?;
    if args.out.is_dir() {
        return Err(CommandError::Usage(format!(
            "--out = {}: is a folder, give a file name",
            args.out.display()
        )));
    }
    // Opening the file is the one reliable writability check; done before the
    // (possibly long) generation so bad input costs nothing.
    let file = File::create(&args.out).map_err(|e| {
        CommandError::Usage(format!("--out = {}: cannot write: {e}", args.out.display()))
    })?;

    let track = spec.generate().map_err(usage)?;
    write_csv(file, &track).with_context(|| format!("writing {}", args.out.display()))?;
    let png = plot_path(&args.out);
    if track.len() >= MIN_PLOT_SAMPLES {
        write_plot(&png, &track)?;
    } else {
        tracing::warn!(
            "{} samples are too few for a PSD plot; none written",
            track.len()
        );
    }

    println!(
        "ERRI B176 {} level, {} m at dx {} m ({} samples), band {} m, seed {}",
        spec.level,
        spec.length_m,
        spec.dx_m,
        track.len(),
        band,
        spec.seed
    );
    println!("{:<16} {:>14} {:>14}", "channel", "std", "band std");
    for c in Channel::ALL {
        let s = track.samples(c);
        let std = (s.iter().map(|z| z * z).sum::<f64>() / s.len() as f64).sqrt();
        println!(
            "{:<16} {:>14.6e} {:>14.6e}",
            c.column(),
            std,
            band.variance(spec.level, c).sqrt()
        );
    }
    println!("wrote {}", args.out.display());
    if track.len() >= MIN_PLOT_SAMPLES {
        println!("wrote {}", png.display());
    }
    Ok(())
}

fn write_csv(file: File, track: &Track) -> anyhow::Result<()> {
    let mut w = BufWriter::new(file);
    let header: Vec<&str> = std::iter::once("x_m")
        .chain(Channel::ALL.iter().map(|c| c.column()))
        .collect();
    writeln!(w, "{}", header.join(","))?;
    for i in 0..track.len() {
        let s = track.sample(i);
        // {:e} is the shortest representation that reads back to the same f64.
        writeln!(
            w,
            "{},{:e},{:e},{:e},{:e}",
            track.x_m(i),
            s.vertical_m,
            s.lateral_m,
            s.cross_level_rad,
            s.gauge_m
        )?;
    }
    w.flush()?;
    Ok(())
}

/// Welch PSD of each channel against the formula, log-log (log10 of the PSD on a
/// logarithmic frequency axis), inside the band only.
fn write_plot(path: &Path, track: &Track) -> anyhow::Result<()> {
    let spec = track.spec();
    let seg = (track.len() / 8)
        .max(MIN_PLOT_SAMPLES)
        .next_power_of_two()
        .min(MAX_PLOT_SEGMENT)
        .min(track.len());
    let (lo, hi) = (
        spec.band_m.omega_min_rad_per_m(),
        spec.band_m.omega_max_rad_per_m(),
    );
    let in_band = |w: f64| (lo..=hi).contains(&w);
    let mut panels = Vec::new();
    for c in Channel::ALL {
        let est = welch_psd(track.samples(c), spec.dx_m, seg)?;
        let log_in_band = |w: f64, s: f64| {
            if in_band(w) && s > 0.0 {
                s.log10()
            } else {
                f64::NAN
            }
        };
        let generated = Series {
            label: format!("generated (Welch, {} segments)", est.segments),
            x: est.omega_rad_per_m.clone(),
            y: est
                .omega_rad_per_m
                .iter()
                .zip(&est.psd)
                .map(|(&w, &s)| log_in_band(w, s))
                .collect(),
            ..Default::default()
        };
        let formula = Series {
            label: format!("ERRI B176 {}", spec.level),
            x: est.omega_rad_per_m.clone(),
            y: est
                .omega_rad_per_m
                .iter()
                .map(|&w| log_in_band(w, psd(spec.level, c, w)))
                .collect(),
            dashed: true,
            ..Default::default()
        };
        panels.push(Panel {
            title: c.column().to_string(),
            x_label: "spatial frequency Omega [rad/m]".into(),
            y_label: format!("log10 S [{}^2/(rad/m)]", c.unit()),
            series: vec![generated, formula],
            log_x: true,
        });
    }
    write_png(
        path,
        &format!(
            "Track irregularity PSDs: {} level, band {} m, seed {}",
            spec.level, spec.band_m, spec.seed
        ),
        &panels,
        2,
        1600,
        1200,
    )?;
    Ok(())
}
