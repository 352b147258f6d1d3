//! The HPU's Modbus register map: the single source of truth for the client, the
//! simulated HPU and the document (`drivers/hpu-registers.md`, generated from
//! [`register_table_markdown`] and checked by a test).
//!
//! Everything the controller reads is one block of input registers (function 04)
//! read in one request, so a status is always consistent; commands are single
//! holding-register writes (function 06). Addresses are the protocol's 0-based
//! ones.

use std::fmt::Write as _;

/// Which Modbus table a register is in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Table {
    /// Read-only, function 04.
    Input,
    /// Read/write, functions 03 and 06.
    Holding,
}

/// One register of the map.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Register {
    /// The table.
    pub table: Table,
    /// 0-based address.
    pub address: u16,
    /// Name (the unit in the name, as the decoded field is called).
    pub name: &'static str,
    /// Raw encoding: `u16`, `i16`, `bits` or `enum`.
    pub encoding: &'static str,
    /// Physical value per count (1 for bits and enums).
    pub scale: f64,
    /// Unit of the decoded value.
    pub unit: &'static str,
    /// Meaning, values and bits.
    pub meaning: &'static str,
}

/// Input register: supply pressure.
pub const SUPPLY_PRESSURE: u16 = 0;
/// Input register: return pressure.
pub const RETURN_PRESSURE: u16 = 1;
/// Input register: oil temperature.
pub const OIL_TEMPERATURE: u16 = 2;
/// Input register: alarm bits.
pub const ALARMS: u16 = 3;
/// Input register: pump state.
pub const PUMP_STATE: u16 = 4;
/// Input register: pressure mode in effect.
pub const PRESSURE_MODE: u16 = 5;
/// Input register: interlock chain bits.
pub const INTERLOCK: u16 = 6;
/// Input register: alive counter.
pub const ALIVE_COUNTER: u16 = 7;
/// Number of input registers (the status block read in one request).
pub const STATUS_REGISTERS: u16 = 8;

/// Holding register: pump command.
pub const PUMP_COMMAND: u16 = 0;
/// Holding register: pressure command.
pub const PRESSURE_COMMAND: u16 = 1;
/// Holding register: simulation only, faults to inject.
pub const SIM_FAULT: u16 = 16;
/// Holding register: simulation only, silence the link for this long.
pub const SIM_SILENCE: u16 = 17;

/// Alarm bit: return filter clogged.
pub const ALARM_FILTER_CLOGGED: u16 = 1 << 0;
/// Alarm bit: oil level low.
pub const ALARM_OIL_LEVEL_LOW: u16 = 1 << 1;
/// Alarm bit: oil over temperature.
pub const ALARM_OIL_OVER_TEMPERATURE: u16 = 1 << 2;
/// Alarm bit: pump motor tripped (overload).
pub const ALARM_MOTOR_TRIP: u16 = 1 << 3;

/// Interlock bit: the e-stop chain is closed.
pub const INTERLOCK_ESTOP_CHAIN_CLOSED: u16 = 1 << 0;
/// Interlock bit: the test-cell door is closed.
pub const INTERLOCK_DOOR_CLOSED: u16 = 1 << 1;

/// Sim-fault bit: raise the filter alarm.
pub const SIM_FAULT_FILTER_ALARM: u16 = 1 << 0;
/// Sim-fault bit: raise the oil level alarm.
pub const SIM_FAULT_LEVEL_ALARM: u16 = 1 << 1;
/// Sim-fault bit: raise the over-temperature alarm.
pub const SIM_FAULT_TEMPERATURE_ALARM: u16 = 1 << 2;
/// Sim-fault bit: lose supply pressure (a burst hose, a failing pump).
pub const SIM_FAULT_PRESSURE_LOSS: u16 = 1 << 3;
/// Sim-fault bit: open the e-stop chain.
pub const SIM_FAULT_ESTOP_OPEN: u16 = 1 << 4;
/// Sim-fault bit: open the door.
pub const SIM_FAULT_DOOR_OPEN: u16 = 1 << 5;

/// Pressure per count of the pressure registers (Pa): 1 kPa, so 0..65.5 MPa.
pub const PRESSURE_PA_PER_COUNT: f64 = 1000.0;
/// Temperature per count (°C): 0.1 °C, signed.
pub const TEMPERATURE_C_PER_COUNT: f64 = 0.1;

/// The register map, input registers first, in address order.
pub const REGISTERS: [Register; 12] = [
    Register {
        table: Table::Input,
        address: SUPPLY_PRESSURE,
        name: "supply_pressure_pa",
        encoding: "u16",
        scale: PRESSURE_PA_PER_COUNT,
        unit: "Pa",
        meaning: "pressure line at the HPU outlet",
    },
    Register {
        table: Table::Input,
        address: RETURN_PRESSURE,
        name: "return_pressure_pa",
        encoding: "u16",
        scale: PRESSURE_PA_PER_COUNT,
        unit: "Pa",
        meaning: "return line before the filter",
    },
    Register {
        table: Table::Input,
        address: OIL_TEMPERATURE,
        name: "oil_temperature_c",
        encoding: "i16",
        scale: TEMPERATURE_C_PER_COUNT,
        unit: "°C",
        meaning: "tank oil temperature",
    },
    Register {
        table: Table::Input,
        address: ALARMS,
        name: "alarms",
        encoding: "bits",
        scale: 1.0,
        unit: "",
        meaning: "bit 0 return filter clogged, bit 1 oil level low, bit 2 oil over temperature, bit 3 pump motor tripped; any bit set is an alarm",
    },
    Register {
        table: Table::Input,
        address: PUMP_STATE,
        name: "pump_state",
        encoding: "enum",
        scale: 1.0,
        unit: "",
        meaning: "0 off, 1 starting (pressure building), 2 running, 3 stopping",
    },
    Register {
        table: Table::Input,
        address: PRESSURE_MODE,
        name: "pressure_mode",
        encoding: "enum",
        scale: 1.0,
        unit: "",
        meaning: "pressure level in effect: 0 low (standby), 1 high (working)",
    },
    Register {
        table: Table::Input,
        address: INTERLOCK,
        name: "interlock",
        encoding: "bits",
        scale: 1.0,
        unit: "",
        meaning: "bit 0 e-stop chain closed, bit 1 test-cell door closed; the chain is closed when both are set; opening it stops the pump",
    },
    Register {
        table: Table::Input,
        address: ALIVE_COUNTER,
        name: "alive_counter",
        encoding: "u16",
        scale: 1.0,
        unit: "",
        meaning: "incremented by the HPU controller every internal cycle (wraps): a frozen controller shows",
    },
    Register {
        table: Table::Holding,
        address: PUMP_COMMAND,
        name: "pump_command",
        encoding: "enum",
        scale: 1.0,
        unit: "",
        meaning: "0 stop, 1 run (refused with exception 04 while the interlock chain is open or an alarm is present)",
    },
    Register {
        table: Table::Holding,
        address: PRESSURE_COMMAND,
        name: "pressure_command",
        encoding: "enum",
        scale: 1.0,
        unit: "",
        meaning: "0 low (standby), 1 high (working)",
    },
    Register {
        table: Table::Holding,
        address: SIM_FAULT,
        name: "sim_fault",
        encoding: "bits",
        scale: 1.0,
        unit: "",
        meaning: "simulated HPU only (a real one answers exception 02): bit 0 filter alarm, bit 1 level alarm, bit 2 temperature alarm, bit 3 supply pressure loss, bit 4 e-stop chain open, bit 5 door open; 0 clears",
    },
    Register {
        table: Table::Holding,
        address: SIM_SILENCE,
        name: "sim_silence_ms",
        encoding: "u16",
        scale: 1.0,
        unit: "ms",
        meaning: "simulated HPU only: answer nothing for this long (link silence), starting after this write's reply",
    },
];

/// The state of the pump.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PumpState {
    /// Off.
    Off = 0,
    /// Started, pressure building.
    Starting = 1,
    /// Running.
    Running = 2,
    /// Stop commanded, running down.
    Stopping = 3,
}

impl PumpState {
    /// The register value's state, `None` for a value outside the map.
    pub fn from_raw(v: u16) -> Option<PumpState> {
        Some(match v {
            0 => PumpState::Off,
            1 => PumpState::Starting,
            2 => PumpState::Running,
            3 => PumpState::Stopping,
            _ => return None,
        })
    }

    /// Lower-case name, for the command line.
    pub fn name(self) -> &'static str {
        match self {
            PumpState::Off => "off",
            PumpState::Starting => "starting",
            PumpState::Running => "running",
            PumpState::Stopping => "stopping",
        }
    }
}

/// The pressure level of the HPU.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PressureMode {
    /// Low (standby) pressure.
    Low = 0,
    /// High (working) pressure.
    High = 1,
}

impl PressureMode {
    /// The register value's mode, `None` outside the map.
    pub fn from_raw(v: u16) -> Option<PressureMode> {
        match v {
            0 => Some(PressureMode::Low),
            1 => Some(PressureMode::High),
            _ => None,
        }
    }

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            PressureMode::Low => "low",
            PressureMode::High => "high",
        }
    }
}

/// A register block that does not decode.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RegisterError {
    /// Fewer registers than the status block has.
    #[error("HPU status block has {got} registers, expected {expected}")]
    Length {
        /// Registers received.
        got: usize,
        /// Registers expected.
        expected: usize,
    },
    /// A value outside what its register may hold.
    #[error("HPU register {name} = {value}: not a valid value")]
    Value {
        /// The register.
        name: &'static str,
        /// Its raw value.
        value: u16,
    },
}

/// One decoded HPU status (the input-register block).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HpuStatus {
    /// Supply pressure (Pa).
    pub supply_pressure_pa: f64,
    /// Return pressure (Pa).
    pub return_pressure_pa: f64,
    /// Oil temperature (°C).
    pub oil_temperature_c: f64,
    /// Alarm bits (`ALARM_*`).
    pub alarms: u16,
    /// The pump.
    pub pump: PumpState,
    /// The pressure level in effect.
    pub pressure_mode: PressureMode,
    /// Interlock bits (`INTERLOCK_*`).
    pub interlock: u16,
    /// The HPU controller's alive counter.
    pub alive_counter: u16,
}

impl HpuStatus {
    /// Decodes the status block (input registers 0..[`STATUS_REGISTERS`]).
    pub fn from_registers(r: &[u16]) -> Result<HpuStatus, RegisterError> {
        let n = STATUS_REGISTERS as usize;
        if r.len() != n {
            return Err(RegisterError::Length {
                got: r.len(),
                expected: n,
            });
        }
        let at = |a: u16| r[a as usize];
        let pump = PumpState::from_raw(at(PUMP_STATE)).ok_or(RegisterError::Value {
            name: "pump_state",
            value: at(PUMP_STATE),
        })?;
        let pressure_mode =
            PressureMode::from_raw(at(PRESSURE_MODE)).ok_or(RegisterError::Value {
                name: "pressure_mode",
                value: at(PRESSURE_MODE),
            })?;
        Ok(HpuStatus {
            supply_pressure_pa: f64::from(at(SUPPLY_PRESSURE)) * PRESSURE_PA_PER_COUNT,
            return_pressure_pa: f64::from(at(RETURN_PRESSURE)) * PRESSURE_PA_PER_COUNT,
            // The register carries an i16 in two's complement.
            oil_temperature_c: f64::from(at(OIL_TEMPERATURE) as i16) * TEMPERATURE_C_PER_COUNT,
            alarms: at(ALARMS),
            pump,
            pressure_mode,
            interlock: at(INTERLOCK),
            alive_counter: at(ALIVE_COUNTER),
        })
    }

    /// Encodes the status block (values rounded to the nearest count and clamped
    /// to what the register holds; non-finite values read 0).
    pub fn to_registers(&self) -> [u16; STATUS_REGISTERS as usize] {
        let pressure = |p: f64| {
            let c = (p / PRESSURE_PA_PER_COUNT).round();
            if c.is_finite() {
                c.clamp(0.0, f64::from(u16::MAX)) as u16
            } else {
                0
            }
        };
        let t = (self.oil_temperature_c / TEMPERATURE_C_PER_COUNT).round();
        let t = if t.is_finite() {
            t.clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
        } else {
            0
        };
        let mut r = [0u16; STATUS_REGISTERS as usize];
        r[SUPPLY_PRESSURE as usize] = pressure(self.supply_pressure_pa);
        r[RETURN_PRESSURE as usize] = pressure(self.return_pressure_pa);
        r[OIL_TEMPERATURE as usize] = t as u16;
        r[ALARMS as usize] = self.alarms;
        r[PUMP_STATE as usize] = self.pump as u16;
        r[PRESSURE_MODE as usize] = self.pressure_mode as u16;
        r[INTERLOCK as usize] = self.interlock;
        r[ALIVE_COUNTER as usize] = self.alive_counter;
        r
    }

    /// True when the e-stop chain and the door are both closed.
    pub fn interlock_closed(&self) -> bool {
        let both = INTERLOCK_ESTOP_CHAIN_CLOSED | INTERLOCK_DOOR_CLOSED;
        self.interlock & both == both
    }

    /// The names of the alarms set, for messages.
    pub fn alarm_names(&self) -> Vec<&'static str> {
        alarm_names(self.alarms)
    }
}

/// The names of the alarm bits in `bits` (unknown bits as "alarm bit N").
pub fn alarm_names(bits: u16) -> Vec<&'static str> {
    const NAMES: [&str; 16] = [
        "filter clogged",
        "oil level low",
        "oil over temperature",
        "pump motor tripped",
        "alarm bit 4",
        "alarm bit 5",
        "alarm bit 6",
        "alarm bit 7",
        "alarm bit 8",
        "alarm bit 9",
        "alarm bit 10",
        "alarm bit 11",
        "alarm bit 12",
        "alarm bit 13",
        "alarm bit 14",
        "alarm bit 15",
    ];
    (0..16)
        .filter(|b| bits & (1 << b) != 0)
        .map(|b| NAMES[b])
        .collect()
}

/// The register map as a Markdown table (what `drivers/hpu-registers.md` holds).
pub fn register_table_markdown() -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| table | address | name | encoding | scale | unit | meaning |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for r in &REGISTERS {
        let table = match r.table {
            Table::Input => "input (04)",
            Table::Holding => "holding (03/06)",
        };
        let _ = writeln!(
            s,
            "| {table} | {} | {} | {} | {} | {} | {} |",
            r.address, r.name, r.encoding, r.scale, r.unit, r.meaning
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn status() -> HpuStatus {
        HpuStatus {
            supply_pressure_pa: 16.0e6,
            return_pressure_pa: 0.35e6,
            oil_temperature_c: -4.5,
            alarms: ALARM_OIL_LEVEL_LOW,
            pump: PumpState::Running,
            pressure_mode: PressureMode::High,
            interlock: INTERLOCK_ESTOP_CHAIN_CLOSED | INTERLOCK_DOOR_CLOSED,
            alive_counter: 65535,
        }
    }

    #[test]
    fn the_status_block_round_trips_with_its_scaling() {
        let s = status();
        let r = s.to_registers();
        assert_eq!(r, [16000, 350, (-45i16) as u16, 2, 2, 1, 3, 65535]);
        assert_eq!(HpuStatus::from_registers(&r).unwrap(), s);
        assert!(s.interlock_closed());
        assert_eq!(s.alarm_names(), vec!["oil level low"]);
    }

    #[test]
    fn out_of_range_values_clamp_and_bad_blocks_are_refused() {
        let mut s = status();
        s.supply_pressure_pa = 1e9;
        s.return_pressure_pa = f64::NAN;
        s.oil_temperature_c = -1e6;
        let r = s.to_registers();
        assert_eq!(r[0], u16::MAX);
        assert_eq!(r[1], 0);
        assert_eq!(r[2] as i16, i16::MIN);
        assert_eq!(
            HpuStatus::from_registers(&r[..7]),
            Err(RegisterError::Length {
                got: 7,
                expected: 8
            })
        );
        let mut r = status().to_registers();
        r[PUMP_STATE as usize] = 9;
        assert_eq!(
            HpuStatus::from_registers(&r).unwrap_err().to_string(),
            "HPU register pump_state = 9: not a valid value"
        );
        let mut s = status();
        s.interlock = INTERLOCK_DOOR_CLOSED;
        assert!(!s.interlock_closed());
    }

    #[test]
    fn the_map_is_consistent() {
        let inputs: Vec<_> = REGISTERS
            .iter()
            .filter(|r| r.table == Table::Input)
            .map(|r| r.address)
            .collect();
        assert_eq!(inputs, (0..STATUS_REGISTERS).collect::<Vec<_>>());
        for r in &REGISTERS {
            assert!(!r.meaning.is_empty() && !r.name.is_empty());
        }
    }

    /// `drivers/hpu-registers.md` carries the table verbatim; regenerate with
    /// `HISRIG_WRITE_DOCS=1 cargo test -p hisrig-drivers hpu_register_doc`.
    #[test]
    fn hpu_register_doc_is_current() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/hpu-registers.md");
        let doc = std::fs::read_to_string(path).unwrap_or_default();
        let table = register_table_markdown();
        const BEGIN: &str = "<!-- BEGIN GENERATED: register table -->\n";
        const END: &str = "<!-- END GENERATED -->";
        if std::env::var_os("HISRIG_WRITE_DOCS").is_some() {
            let (head, tail) = match (doc.find(BEGIN), doc.find(END)) {
                (Some(b), Some(e)) => (&doc[..b], &doc[e..]),
                _ => panic!("{path}: no generated-section markers"),
            };
            std::fs::write(path, format!("{head}{BEGIN}{table}{tail}")).unwrap();
            return;
        }
        assert!(
            doc.contains(&format!("{BEGIN}{table}{END}")),
            "drivers/hpu-registers.md register table is stale: regenerate it with \
             HISRIG_WRITE_DOCS=1 cargo test -p hisrig-drivers hpu_register_doc"
        );
    }
}
