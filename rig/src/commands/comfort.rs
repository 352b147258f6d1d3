//! `hisrig comfort ...`: EN 12299 ride comfort (N_MV) of measured car-body floor
//! accelerations read from a CSV file.

use std::path::{Path, PathBuf};

use clap::{Args, Subcommand, ValueEnum};
use hisrig_model::comfort::{
    comfort_scale, nmv, ComfortError, NmvOptions, NmvResult, WbSet, DEFAULT_DISCARD_S,
    MAX_SAMPLE_RATE_HZ, MIN_SAMPLE_RATE_HZ, WINDOW_S,
};

use crate::exit::CommandError;

/// Columns the input must have (in any order; other columns are ignored).
pub const COLUMNS: [&str; 4] = ["t_s", "ax_mps2", "ay_mps2", "az_mps2"];

/// Largest deviation of a time step from the median step, as a fraction of the
/// median, before the record counts as non-uniformly sampled (or as having a gap).
pub const MAX_STEP_DEVIATION: f64 = 0.01;

/// Subcommands of `hisrig comfort`.
#[derive(Debug, Subcommand)]
pub enum ComfortCommand {
    /// Mean comfort N_MV (EN 12299 standard method) of one floor point from a CSV of
    /// measured accelerations: columns t_s, ax_mps2, ay_mps2, az_mps2, uniformly
    /// sampled at 500 Hz or more.
    ///
    /// Exit codes: 0 done, 2 bad input (the message names the row and column).
    Nmv(NmvArgs),
}

/// Arguments of `hisrig comfort nmv`.
#[derive(Debug, Clone, Args)]
// Negative values must reach validation (and its clear message), not clap's
// "unexpected argument".
#[command(allow_negative_numbers = true)]
pub struct NmvArgs {
    /// CSV with header t_s,ax_mps2,ay_mps2,az_mps2 (s, m/s^2), uniformly sampled.
    #[arg(long, value_name = "ACC.csv")]
    pub input: PathBuf,
    /// Parameter set of the vertical weighting Wb.
    #[arg(long, value_enum, default_value_t = WbChoice::En)]
    pub wb: WbChoice,
    /// Time at the start of the record not evaluated (s), while the 0.4 Hz high-pass
    /// settles.
    #[arg(long, default_value_t = DEFAULT_DISCARD_S, value_name = "S")]
    pub discard_s: f64,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Wb parameter sets, as named on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum WbChoice {
    /// EN 12299 set (Q4 0.63, Q5 0.8, Q6 0.8).
    En,
    /// ISO 2631-4 / ISO 8041-1 set (Q4 0.55, Q5 0.9, Q6 0.95).
    Iso,
}

impl From<WbChoice> for WbSet {
    fn from(c: WbChoice) -> Self {
        match c {
            WbChoice::En => WbSet::En,
            WbChoice::Iso => WbSet::Iso,
        }
    }
}

/// Runs a `hisrig comfort` subcommand.
pub fn command(cmd: &ComfortCommand) -> Result<(), CommandError> {
    match cmd {
        ComfortCommand::Nmv(args) => nmv_command(args),
    }
}

/// A uniformly sampled record of floor accelerations.
#[derive(Debug, Clone, PartialEq)]
pub struct FloorRecord {
    /// Sample times (s), strictly increasing and uniform.
    pub t_s: Vec<f64>,
    /// Longitudinal acceleration (m/s^2).
    pub ax_mps2: Vec<f64>,
    /// Lateral acceleration (m/s^2).
    pub ay_mps2: Vec<f64>,
    /// Vertical acceleration (m/s^2).
    pub az_mps2: Vec<f64>,
    /// Sample rate, (rows - 1) / (last time - first time) (Hz).
    pub sample_rate_hz: f64,
}

fn nmv_command(args: &NmvArgs) -> Result<(), CommandError> {
    let path = &args.input;
    if !(args.discard_s.is_finite() && args.discard_s >= 0.0) {
        return Err(CommandError::Usage(format!(
            "--discard-s = {}: must be a finite number >= 0 s",
            args.discard_s
        )));
    }
    let rec = read_floor_csv(path)?;
    let options = NmvOptions {
        wb: args.wb.into(),
        discard_s: args.discard_s,
    };
    let r = nmv(
        &rec.ax_mps2,
        &rec.ay_mps2,
        &rec.az_mps2,
        rec.sample_rate_hz,
        &options,
    )
    .map_err(|e| {
        let hint = match e {
            ComfortError::TooShort { .. } => {
                "; a smaller --discard-s helps if the record starts in steady running"
            }
            _ => "",
        };
        CommandError::Usage(format!("{}: {e}{hint}", path.display()))
    })?;
    if args.json {
        println!("{}", json_line(&r, &rec, args.discard_s));
    } else {
        print_text(&r, &rec, args.discard_s);
    }
    Ok(())
}

fn json_line(r: &NmvResult, rec: &FloorRecord, discard_s: f64) -> String {
    serde_json::json!({
        "nmv": r.nmv,
        "ax95_mps2": r.ax95_mps2,
        "ay95_mps2": r.ay95_mps2,
        "az95_mps2": r.az95_mps2,
        "windows": r.windows,
        "window_s": WINDOW_S,
        "discard_s": discard_s,
        "wb": r.wb.name(),
        "sample_rate_hz": rec.sample_rate_hz,
        "samples": rec.t_s.len(),
    })
    .to_string()
}

fn print_text(r: &NmvResult, rec: &FloorRecord, discard_s: f64) {
    println!("N_MV   {:8.3}   ({})", r.nmv, comfort_scale(r.nmv));
    println!("a_x95  {:8.4}   m/s^2, Wd", r.ax95_mps2);
    println!("a_y95  {:8.4}   m/s^2, Wd", r.ay95_mps2);
    println!(
        "a_z95  {:8.4}   m/s^2, Wb ({} set)",
        r.az95_mps2,
        r.wb.name()
    );
    let n = rec.t_s.len();
    println!(
        "from {} blocks of {WINDOW_S} s after discarding {discard_s} s; {n} samples at {:.3} Hz ({:.3} s)",
        r.windows,
        rec.sample_rate_hz,
        n as f64 / rec.sample_rate_hz
    );
}

/// Reads and checks a floor-acceleration CSV: the four columns of [`COLUMNS`]
/// (any order, extra columns ignored), numbers in every cell, time strictly
/// increasing and uniform within [`MAX_STEP_DEVIATION`] of the median step, and a
/// sample rate the weighting filters support. Every refusal is a
/// [`CommandError::Usage`] naming the file, line and column at fault.
pub fn read_floor_csv(path: &Path) -> Result<FloorRecord, CommandError> {
    let shown = path.display();
    let usage = |msg: String| CommandError::Usage(format!("{shown}: {msg}"));
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(path)
        .map_err(|e| usage(format!("cannot read the file: {e}")))?;
    let headers = reader
        .headers()
        .map_err(|e| usage(format!("cannot read the header: {e}")))?
        .clone();
    let found: Vec<String> = headers
        .iter()
        .map(|h| h.trim_start_matches('\u{feff}').to_string())
        .collect();
    let mut index = [0usize; 4];
    let mut missing = Vec::new();
    for (slot, name) in index.iter_mut().zip(COLUMNS) {
        let hits: Vec<usize> = (0..found.len()).filter(|&i| found[i] == name).collect();
        match hits.as_slice() {
            [i] => *slot = *i,
            [] => missing.push(name),
            _ => return Err(usage(format!("column {name} appears {} times", hits.len()))),
        }
    }
    if !missing.is_empty() {
        return Err(usage(format!(
            "missing column(s) {}; found columns: {}; expected a header with {} (s and m/s^2)",
            missing.join(", "),
            if found.iter().all(String::is_empty) {
                "(none)".to_string()
            } else {
                found.join(",")
            },
            COLUMNS.join(",")
        )));
    }

    let mut cols: [Vec<f64>; 4] = Default::default();
    let mut lines = Vec::new();
    for row in reader.records() {
        let row = row.map_err(|e| usage(format!("{e}")))?;
        let line = row.position().map_or(0, |p| p.line());
        for ((col, &i), name) in cols.iter_mut().zip(&index).zip(COLUMNS) {
            let cell = row.get(i).unwrap_or("");
            let value: f64 = cell.parse().map_err(|_| {
                usage(format!(
                    "line {line}, column {name}: {cell:?} is not a number"
                ))
            })?;
            if !value.is_finite() {
                return Err(usage(format!(
                    "line {line}, column {name}: {cell:?} is not a finite number"
                )));
            }
            col.push(value);
        }
        lines.push(line);
    }
    let [t_s, ax_mps2, ay_mps2, az_mps2] = cols;
    let sample_rate_hz = check_sampling(&t_s, &lines).map_err(usage)?;
    Ok(FloorRecord {
        t_s,
        ax_mps2,
        ay_mps2,
        az_mps2,
        sample_rate_hz,
    })
}

/// Checks that time increases uniformly; returns the sample rate (Hz). `lines` are
/// the file line numbers of the samples, for the messages.
fn check_sampling(t_s: &[f64], lines: &[u64]) -> Result<f64, String> {
    let n = t_s.len();
    if n < 2 {
        return Err(format!(
            "{n} data row(s): a record needs at least {WINDOW_S} s of uniformly sampled rows"
        ));
    }
    for i in 1..n {
        if t_s[i] <= t_s[i - 1] {
            return Err(format!(
                "line {}: t_s = {} does not increase (previous row t_s = {})",
                lines[i],
                t_s[i],
                t_s[i - 1]
            ));
        }
    }
    let mut steps: Vec<f64> = t_s.windows(2).map(|w| w[1] - w[0]).collect();
    let steps_in_order = steps.clone();
    steps.sort_by(f64::total_cmp);
    let median_s = steps[steps.len() / 2];
    for (i, &dt) in steps_in_order.iter().enumerate() {
        let deviation = dt / median_s - 1.0;
        if deviation.abs() > MAX_STEP_DEVIATION {
            let what = if deviation > 0.0 {
                "a gap or non-uniform sampling"
            } else {
                "non-uniform sampling"
            };
            return Err(format!(
                "line {}: time step {} s from the previous row (t_s {} -> {}) differs by {:+.1} % \
                 from the median step {} s ({what}); the method needs uniform sampling, \
                 within {} %",
                lines[i + 1],
                to_ns(dt),
                t_s[i],
                t_s[i + 1],
                deviation * 100.0,
                to_ns(median_s),
                MAX_STEP_DEVIATION * 100.0
            ));
        }
    }
    let sample_rate_hz = (n - 1) as f64 / (t_s[n - 1] - t_s[0]);
    if !(MIN_SAMPLE_RATE_HZ..=MAX_SAMPLE_RATE_HZ).contains(&sample_rate_hz) {
        return Err(format!(
            "sample rate {sample_rate_hz:.3} Hz (step {} s) is outside the \
             {MIN_SAMPLE_RATE_HZ}-{MAX_SAMPLE_RATE_HZ} Hz the weighting filters support: \
             their 100 Hz band limit needs at least {MIN_SAMPLE_RATE_HZ} Hz (resample the \
             record first)",
            to_ns(median_s)
        ));
    }
    Ok(sample_rate_hz)
}

/// A time step rounded to whole nanoseconds, so that the rounding of the time
/// column's decimals does not clutter a message (0.0009999999999998899 -> 0.001).
fn to_ns(step_s: f64) -> f64 {
    (step_s * 1e9).round() / 1e9
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines(n: usize) -> Vec<u64> {
        (2..2 + n as u64).collect()
    }

    #[test]
    fn uniform_sampling_gives_its_rate() {
        let t: Vec<f64> = (0..1001).map(|i| 1.5 + f64::from(i) * 0.002).collect();
        let fs = check_sampling(&t, &lines(t.len())).unwrap();
        assert!((fs - 500.0).abs() < 1e-6, "{fs}");
    }

    #[test]
    fn a_gap_is_named_by_line_and_step() {
        let mut t: Vec<f64> = (0..1000).map(|i| f64::from(i) * 0.001).collect();
        for x in &mut t[500..] {
            *x += 0.004;
        }
        let err = check_sampling(&t, &lines(t.len())).unwrap_err();
        // Sample 500 is on line 502 (header on line 1).
        assert!(err.starts_with("line 502: time step 0.005"), "{err}");
        assert!(err.contains("gap"), "{err}");
    }

    #[test]
    fn a_low_rate_states_the_minimum() {
        let t: Vec<f64> = (0..100).map(|i| f64::from(i) * 0.005).collect();
        let err = check_sampling(&t, &lines(t.len())).unwrap_err();
        assert!(
            err.contains("200.000 Hz") && err.contains("at least 500 Hz"),
            "{err}"
        );
    }
}
