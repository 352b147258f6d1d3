//! `hisrig hpu status|start|stop|watch|inject`: the hydraulic power unit over Modbus
//! RTU from the command line, and `hisrig simhpu`: the simulated HPU as a process
//! on a serial port (see `drivers/hpu-registers.md`).

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

use clap::{Args, Subcommand, ValueEnum};
use hisrig_drivers::hpu::registers::{self, alarm_names, HpuStatus, PressureMode};
use hisrig_drivers::hpu::{client, HpuClient, HpuPoller, HpuPort, ScheduledFault, SimHpu};

use crate::exit::CommandError;
use hisrig_runtime::config::{HpuSection, RigConfig};

/// Where the HPU is: the `[hpu]` table of a rig config, the command line on top.
#[derive(Debug, Clone, Args)]
pub struct PortArgs {
    /// Serial device [default: hpu.port of the config, /dev/ttyUSB0].
    #[arg(long, value_name = "DEV")]
    pub port: Option<String>,
    /// Baud rate, 8N1 [default: hpu.baud, 115200].
    #[arg(long, value_name = "B")]
    pub baud: Option<u32>,
    /// Modbus unit id [default: hpu.unit, 1].
    #[arg(long, value_name = "ID")]
    pub unit: Option<u8>,
    /// Rig config with an [hpu] table.
    #[arg(long, value_name = "RIG.toml")]
    pub config: Option<PathBuf>,
}

impl PortArgs {
    /// The effective `[hpu]` settings, validated (bad input: exit 2).
    pub fn section(&self) -> Result<HpuSection, CommandError> {
        let mut hpu = match &self.config {
            Some(p) => {
                RigConfig::load(p)
                    .map_err(|e| CommandError::Usage(e.0))?
                    .hpu
            }
            None => HpuSection::default(),
        };
        if let Some(p) = &self.port {
            hpu.port = p.clone();
        }
        if let Some(b) = self.baud {
            if !(1200..=921_600).contains(&b) {
                return Err(CommandError::Usage(format!(
                    "--baud {b}: must be in [1200, 921600]"
                )));
            }
            hpu.baud = b;
        }
        if let Some(u) = self.unit {
            if !(1..=247).contains(&u) {
                return Err(CommandError::Usage(format!(
                    "--unit {u}: must be in [1, 247]"
                )));
            }
            hpu.unit = u;
        }
        hpu.validate().map_err(|e| CommandError::Usage(e.0))?;
        Ok(hpu)
    }
}

/// Faults of the simulated HPU, as named on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SimHpuFault {
    /// Return filter clogged alarm.
    FilterAlarm,
    /// Oil level low alarm (stops the pump).
    LevelAlarm,
    /// Oil over-temperature alarm.
    TemperatureAlarm,
    /// Supply pressure lost with the pump running.
    PressureLoss,
    /// E-stop chain open (stops the pump).
    EstopOpen,
    /// Test-cell door open (stops the pump).
    DoorOpen,
}

impl SimHpuFault {
    fn bits(self) -> u16 {
        match self {
            SimHpuFault::FilterAlarm => registers::SIM_FAULT_FILTER_ALARM,
            SimHpuFault::LevelAlarm => registers::SIM_FAULT_LEVEL_ALARM,
            SimHpuFault::TemperatureAlarm => registers::SIM_FAULT_TEMPERATURE_ALARM,
            SimHpuFault::PressureLoss => registers::SIM_FAULT_PRESSURE_LOSS,
            SimHpuFault::EstopOpen => registers::SIM_FAULT_ESTOP_OPEN,
            SimHpuFault::DoorOpen => registers::SIM_FAULT_DOOR_OPEN,
        }
    }
}

/// Pressure levels, as named on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum PressureChoice {
    /// Standby pressure.
    Low,
    /// Working pressure.
    High,
}

/// `hisrig hpu ...`.
#[derive(Debug, Subcommand)]
pub enum HpuCommand {
    /// Read and print the HPU status once (exit 1 when it does not answer).
    Status(PortArgs),
    /// Start the pump at the given pressure level.
    Start {
        #[command(flatten)]
        port: PortArgs,
        /// Pressure level.
        #[arg(long, value_enum, default_value_t = PressureChoice::High)]
        pressure: PressureChoice,
    },
    /// Stop the pump.
    Stop(PortArgs),
    /// Poll as a sweep does and print every change; exits 1 when the link is lost
    /// for longer than hpu.link_timeout_s, 0 after --duration-s.
    Watch {
        #[command(flatten)]
        port: PortArgs,
        /// How long to watch (s).
        #[arg(long, default_value_t = 10.0, value_name = "S")]
        duration_s: f64,
    },
    /// Switch faults of a running `hisrig simhpu` (a real HPU refuses: exception 02).
    Inject {
        #[command(flatten)]
        port: PortArgs,
        /// Faults to set (comma-separated); none clears them all.
        #[arg(long, value_enum, value_delimiter = ',')]
        fault: Vec<SimHpuFault>,
        /// Instead: no reply for this long (ms), starting after this request's reply.
        #[arg(long, value_name = "MS", conflicts_with = "fault")]
        silence_ms: Option<u16>,
    },
}

/// Runs `hisrig hpu ...`.
pub fn command(cmd: &HpuCommand) -> Result<(), CommandError> {
    match cmd {
        HpuCommand::Status(p) => {
            let hpu = p.section()?;
            let s = exchange(&hpu.port(), |c| Box::pin(c.read_status()))?;
            println!("HPU on {} (unit {}, {} baud)", hpu.port, hpu.unit, hpu.baud);
            print!("{}", describe(&s, hpu.min_supply_pressure_pa));
            Ok(())
        }
        HpuCommand::Start { port, pressure } => {
            let hpu = port.section()?;
            let mode = match pressure {
                PressureChoice::Low => PressureMode::Low,
                PressureChoice::High => PressureMode::High,
            };
            exchange(&hpu.port(), |c| {
                Box::pin(async move {
                    c.set_pressure(mode).await?;
                    c.set_pump(true).await
                })
            })?;
            println!("HPU pump start commanded ({} pressure)", mode.name());
            Ok(())
        }
        HpuCommand::Stop(p) => {
            let hpu = p.section()?;
            exchange(&hpu.port(), |c| Box::pin(c.set_pump(false)))?;
            println!("HPU pump stop commanded");
            Ok(())
        }
        HpuCommand::Watch { port, duration_s } => watch(&port.section()?, *duration_s),
        HpuCommand::Inject {
            port,
            fault,
            silence_ms,
        } => {
            let hpu = port.section()?;
            match silence_ms {
                Some(ms) => {
                    let ms = *ms;
                    exchange(&hpu.port(), |c| Box::pin(c.set_sim_silence(ms)))?;
                    println!("simulated HPU silent for {ms} ms");
                }
                None => {
                    let bits = fault.iter().fold(0, |b, f| b | f.bits());
                    exchange(&hpu.port(), |c| Box::pin(c.set_sim_fault(bits)))?;
                    println!("simulated HPU faults set: 0x{bits:04X}");
                }
            }
            Ok(())
        }
    }
}

type Exchange<'a, T> = std::pin::Pin<
    Box<dyn std::future::Future<Output = Result<T, hisrig_drivers::hpu::HpuError>> + 'a>,
>;

/// Opens the port, runs `f` on a current-thread runtime, closes it.
fn exchange<T>(
    port: &HpuPort,
    f: impl for<'a> FnOnce(&'a mut HpuClient) -> Exchange<'a, T>,
) -> Result<T, CommandError> {
    let rt = client::runtime().map_err(|e| CommandError::Failed(e.into()))?;
    rt.block_on(async {
        let mut c = HpuClient::open(port)?;
        f(&mut c).await
    })
    .map_err(|e| CommandError::Failed(anyhow::anyhow!("HPU on {}: {e}", port.path)))
}

/// The status as text, one item per line.
pub fn describe(s: &HpuStatus, min_supply_pressure_pa: f64) -> String {
    let alarms = if s.alarms == 0 {
        "none".to_string()
    } else {
        alarm_names(s.alarms).join(", ")
    };
    let at_pressure =
        s.pump == registers::PumpState::Running && s.supply_pressure_pa >= min_supply_pressure_pa;
    format!(
        "pump: {} ({} pressure selected)\n\
         supply_pressure_pa: {:.0} ({:.2} MPa, {} for hpu.min_supply_pressure_pa = {:.2} MPa)\n\
         return_pressure_pa: {:.0}\n\
         oil_temperature_c: {:.1}\n\
         alarms: {alarms}\n\
         interlock: {} (e-stop chain {}, door {})\n\
         alive_counter: {}\n",
        s.pump.name(),
        s.pressure_mode.name(),
        s.supply_pressure_pa,
        s.supply_pressure_pa / 1e6,
        if at_pressure {
            "at pressure"
        } else {
            "NOT at pressure"
        },
        min_supply_pressure_pa / 1e6,
        s.return_pressure_pa,
        s.oil_temperature_c,
        if s.interlock_closed() {
            "closed"
        } else {
            "OPEN"
        },
        open_closed(s.interlock & registers::INTERLOCK_ESTOP_CHAIN_CLOSED != 0),
        open_closed(s.interlock & registers::INTERLOCK_DOOR_CLOSED != 0),
        s.alive_counter
    )
}

fn open_closed(closed: bool) -> &'static str {
    if closed {
        "closed"
    } else {
        "open"
    }
}

/// `hisrig hpu watch`: the sweep's poller and link watchdog, without a sweep.
fn watch(hpu: &HpuSection, duration_s: f64) -> Result<(), CommandError> {
    if !(duration_s.is_finite() && duration_s > 0.0) {
        return Err(CommandError::Usage(format!(
            "--duration-s {duration_s}: must be positive"
        )));
    }
    let poller =
        HpuPoller::spawn(hpu.port(), hpu.poll_hz).map_err(|e| CommandError::Failed(e.into()))?;
    let shared = poller.shared();
    let start = Instant::now();
    let mut last_change: Option<(u16, u16, u16, u8)> = None;
    let mut polls = 0u32;
    println!(
        "watching the HPU on {} at {} Hz, link timeout {} s",
        hpu.port, hpu.poll_hz, hpu.link_timeout_s
    );
    while start.elapsed().as_secs_f64() < duration_s {
        std::thread::sleep(Duration::from_millis(5));
        let now = hisrig_drivers::clock::now_s();
        let snap = shared.read();
        // Before the first status the link counts from the start of the watch.
        let age = snap.map_or(start.elapsed().as_secs_f64(), |s| now - s.received_mono_s);
        if age > hpu.link_timeout_s {
            return Err(CommandError::Failed(anyhow::anyhow!(
                "HPU link lost: no status for {:.0} ms (limit {:.0} ms, {} polls answered)",
                age * 1e3,
                hpu.link_timeout_s * 1e3,
                polls
            )));
        }
        if let Some(s) = snap {
            polls = s.polls_ok;
            let st = &s.status;
            let key = (
                (st.supply_pressure_pa / 1e6).round() as u16,
                st.alarms,
                st.interlock,
                st.pump as u8,
            );
            if last_change != Some(key) {
                last_change = Some(key);
                println!(
                    "t={:.3} s pump {} supply {:.2} MPa alarms 0x{:04X} interlock {}",
                    start.elapsed().as_secs_f64(),
                    st.pump.name(),
                    st.supply_pressure_pa / 1e6,
                    st.alarms,
                    if st.interlock_closed() {
                        "closed"
                    } else {
                        "OPEN"
                    }
                );
            }
        }
    }
    println!("HPU link healthy for {duration_s} s ({polls} polls answered)");
    Ok(())
}

/// Parses `KIND@SECONDS` (`silence:MS@SECONDS` for a silence).
fn parse_scheduled(spec: &str) -> Result<ScheduledFault, CommandError> {
    let bad = || {
        CommandError::Usage(format!(
            "--fault-after {spec}: expected KIND@SECONDS (KIND: filter-alarm, level-alarm, \
             temperature-alarm, pressure-loss, estop-open, door-open, or silence:MS), \
             SECONDS >= 0 after the pump first runs"
        ))
    };
    let (kind, at) = spec.split_once('@').ok_or_else(bad)?;
    let after_running_s: f64 = at.parse().map_err(|_| bad())?;
    if !(after_running_s.is_finite() && after_running_s >= 0.0) {
        return Err(bad());
    }
    if let Some(ms) = kind.strip_prefix("silence:") {
        let silence_ms: u16 = ms.parse().map_err(|_| bad())?;
        return Ok(ScheduledFault {
            after_running_s,
            fault_bits: 0,
            silence_ms,
        });
    }
    let fault = SimHpuFault::from_str(kind, true).map_err(|_| bad())?;
    Ok(ScheduledFault {
        after_running_s,
        fault_bits: fault.bits(),
        silence_ms: 0,
    })
}

/// Runs `hisrig simhpu` until SIGINT or SIGTERM.
/// Arguments of `hisrig simhpu`.
#[derive(Debug, Clone, Args)]
pub struct SimhpuArgs {
    #[command(flatten)]
    pub port: PortArgs,
    /// Switch a fault on a given time after the pump first runs: KIND@SECONDS,
    /// KIND one of filter-alarm, level-alarm, temperature-alarm, pressure-loss,
    /// estop-open, door-open, or silence:MS (repeatable).
    #[arg(long, value_name = "KIND@S")]
    pub fault_after: Vec<String>,
}

/// Runs `hisrig simhpu`.
pub fn simhpu_command(args: &SimhpuArgs) -> Result<(), CommandError> {
    let port = &args.port;
    let fault_after = args.fault_after.as_slice();
    let hpu = port.section()?;
    let schedule = fault_after
        .iter()
        .map(|s| parse_scheduled(s))
        .collect::<Result<Vec<_>, _>>()?;
    let mut sim = SimHpu::new(Default::default(), 0.0);
    sim.schedule(&schedule);
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, stop.clone())
            .map_err(|e| CommandError::Failed(e.into()))?;
    }
    tracing::info!(
        "simhpu on {} (unit {}, {} baud), {} scheduled faults; SIGINT or SIGTERM stops",
        hpu.port,
        hpu.unit,
        hpu.baud,
        schedule.len()
    );
    hisrig_drivers::hpu::sim::serve(&hpu.port, hpu.baud, hpu.unit, sim, stop)
        .map_err(|e| CommandError::Failed(anyhow::anyhow!("simhpu on {}: {e}", hpu.port)))?;
    tracing::info!("simhpu stopped");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scheduled_faults_parse_or_name_the_option() {
        let f = parse_scheduled("level-alarm@1.5").unwrap();
        assert_eq!(f.fault_bits, registers::SIM_FAULT_LEVEL_ALARM);
        assert_eq!(f.after_running_s, 1.5);
        let f = parse_scheduled("silence:800@2").unwrap();
        assert_eq!((f.silence_ms, f.fault_bits), (800, 0));
        for bad in ["level-alarm", "nothing@1", "door-open@-1", "silence:x@1"] {
            let e = parse_scheduled(bad).unwrap_err().to_string();
            assert!(e.starts_with(&format!("--fault-after {bad}:")), "{e}");
        }
    }

    #[test]
    fn port_options_are_validated() {
        let p = PortArgs {
            port: Some("/dev/null".into()),
            baud: Some(10),
            unit: None,
            config: None,
        };
        let e = p.section().unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert_eq!(e.to_string(), "--baud 10: must be in [1200, 921600]");
        let p = PortArgs {
            unit: Some(0),
            baud: None,
            ..p
        };
        assert_eq!(
            p.section().unwrap_err().to_string(),
            "--unit 0: must be in [1, 247]"
        );
    }
}
