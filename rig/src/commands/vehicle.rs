//! `hisrig vehicle ...`: the rail vehicle model without rig or hardware. `modes`
//! prints the natural modes about the static equilibrium beside Table 1 of the study.

use std::path::{Path, PathBuf};

use clap::{Args, Subcommand};
use hisrig_model::his::HisParams;
use hisrig_model::vehicle::modes::{modes, HisLinearisation, Mode, NOT_MODELLED, REFERENCE_MODES};
use hisrig_model::vehicle::{TrainType, Vehicle, VehicleParams};

use crate::exit::CommandError;

/// Modes above this frequency (Hz) are not listed: Table 1 stops at 14 Hz and the
/// wheelset modes beyond are of no use for ride comfort.
const MAX_LISTED_HZ: f64 = 30.0;

/// Subcommands of `hisrig vehicle`.
#[derive(Debug, Subcommand)]
pub enum VehicleCommand {
    /// Natural frequencies and damping ratios of the vehicle model at its running
    /// speed, each mode named from its shape, beside the study's Table 1.
    Modes(ModesArgs),
}

/// Arguments of `hisrig vehicle modes`.
#[derive(Debug, Clone, Args)]
pub struct ModesArgs {
    /// TOML file with a [vehicle] table (missing keys take the defaults) and, for the
    /// HIS layout, optionally a [his] table [default: built-in defaults].
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Train type of the study: 1-9 (5 is the standard car) or "his" (soft springs,
    /// no primary dampers, HIS units linearised by their design formulas).
    #[arg(long, default_value = "5", value_name = "1-9|his")]
    pub train_type: String,
    /// Print a JSON list of {name, freq_hz, damping_ratio, reference_hz} instead.
    #[arg(long)]
    pub json: bool,
}

/// Runs a `hisrig vehicle` subcommand.
pub fn command(cmd: &VehicleCommand) -> Result<(), CommandError> {
    match cmd {
        VehicleCommand::Modes(args) => modes_command(args),
    }
}

fn parse_train_type(text: &str) -> Result<TrainType, CommandError> {
    if text.eq_ignore_ascii_case("his") {
        return Ok(TrainType::His);
    }
    text.parse::<u8>()
        .ok()
        .and_then(TrainType::from_number)
        .ok_or_else(|| CommandError::Usage(format!("--train-type = {text}: must be 1-9 or his")))
}

/// Reads `[vehicle]` (required) and `[his]` (optional) from a config file.
fn load_config(path: &Path) -> Result<(VehicleParams, HisParams), CommandError> {
    let name = path.display();
    let text = std::fs::read_to_string(path)
        .map_err(|e| CommandError::Usage(format!("--config {name}: cannot read: {e}")))?;
    let vehicle = VehicleParams::from_toml_str(&text)
        .map_err(|e| CommandError::Usage(format!("--config {name}: {e}")))?;
    let has_his = text
        .parse::<toml::Table>()
        .map(|t| t.contains_key("his"))
        .unwrap_or(false);
    let his = if has_his {
        HisParams::from_toml_str(&text)
            .map_err(|e| CommandError::Usage(format!("--config {name}: {e}")))?
    } else {
        HisParams::default()
    };
    Ok((vehicle, his))
}

fn modes_command(args: &ModesArgs) -> Result<(), CommandError> {
    let train = parse_train_type(&args.train_type)?;
    let (params, his) = match &args.config {
        Some(path) => load_config(path)?,
        None => (VehicleParams::default(), HisParams::default()),
    };
    let config = train.config_with_his(hisrig_model::vehicle::HisSource::Numerical, his);
    let vehicle = Vehicle::new(&params, &config).map_err(|e| CommandError::Usage(e.to_string()))?;
    let list = modes(&vehicle, HisLinearisation::DesignFormulas, MAX_LISTED_HZ);
    if args.json {
        println!("{}", to_json(&list));
    } else {
        print!("{}", table(&list, &params, train));
    }
    Ok(())
}

/// The JSON list: one object per mode.
pub fn to_json(list: &[Mode]) -> String {
    let items: Vec<serde_json::Value> = list
        .iter()
        .map(|m| {
            serde_json::json!({
                "name": m.name,
                "freq_hz": m.freq_hz,
                "damping_ratio": m.damping_ratio,
                "reference_hz": m.reference_hz(),
            })
        })
        .collect();
    serde_json::Value::Array(items).to_string()
}

/// The human-readable table, with the reference modes the model cannot have.
pub fn table(list: &[Mode], params: &VehicleParams, train: TrainType) -> String {
    let mut s = format!(
        "Vehicle modes at {} km/h, {train:?} (damped frequencies; reference: the study's Table 1)\n\
         {:<34} {:>9} {:>8} {:>9} {:>8}\n",
        params.speed_km_h, "mode", "freq Hz", "damping", "ref Hz", "error"
    );
    for m in list {
        let (reference, error) = match m.reference_hz() {
            Some(r) => (
                format!("{r:.2}"),
                format!("{:+.1} %", 100.0 * (m.freq_hz / r - 1.0)),
            ),
            None => ("-".into(), String::new()),
        };
        s += &format!(
            "{:<34} {:>9.3} {:>8.3} {:>9} {:>8}\n",
            m.name, m.freq_hz, m.damping_ratio, reference, error
        );
    }
    if train != TrainType::Type5 {
        s +=
            "(Table 1 is the study's standard car, Type 5: the error column compares against it)\n";
    }
    for (name, f) in REFERENCE_MODES {
        if NOT_MODELLED.contains(&name) {
            s += &format!(
                "{name:<34} {:>9} {:>8} {f:>9.2}   not in the reduced model (a beam has no \
                 cross-section deformation)\n",
                "-", "-"
            );
        }
    }
    s
}
