//! The simulated HPU: the same register map as a real one, a pump with its
//! pressure build-up and run-down, the interlock chain, and fault injection
//! (alarms, supply pressure loss, an open interlock, link silence) through the
//! simulation-only registers or scheduled at start-up. Served as a Modbus RTU
//! server on a serial port by [`serve`] (`hisrig simhpu`).

use std::future::{ready, Ready};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use serde::{Deserialize, Serialize};
use tokio_modbus::{ExceptionCode, Request, Response, SlaveRequest};

use super::client::{runtime, HpuError};
use super::registers::*;
use crate::clock;

/// Parameters of the simulated HPU.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimHpuConfig {
    /// Supply pressure at low (standby) level (Pa).
    pub low_pressure_pa: f64,
    /// Supply pressure at high (working) level (Pa).
    pub high_pressure_pa: f64,
    /// Time constant of the supply pressure (s): build-up, run-down, changes.
    pub pressure_time_constant_s: f64,
    /// Supply pressure left with the pressure-loss fault (Pa).
    pub lost_pressure_pa: f64,
    /// Return pressure with the pump running (Pa).
    pub return_pressure_pa: f64,
    /// Oil temperature (°C).
    pub oil_temperature_c: f64,
}

impl Default for SimHpuConfig {
    fn default() -> Self {
        SimHpuConfig {
            low_pressure_pa: 5.0e6,
            high_pressure_pa: 16.0e6,
            pressure_time_constant_s: 0.1,
            lost_pressure_pa: 0.5e6,
            return_pressure_pa: 0.3e6,
            oil_temperature_c: 40.0,
        }
    }
}

/// A fault the simulated HPU switches on at a given time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScheduledFault {
    /// Seconds after the pump first reached its running state.
    pub after_running_s: f64,
    /// `SIM_FAULT_*` bits to set (added to those already set).
    pub fault_bits: u16,
    /// Link silence to start then (ms; 0: none).
    pub silence_ms: u16,
}

/// Rate of the HPU controller's internal cycle (its alive counter), Hz.
pub const INTERNAL_RATE_HZ: f64 = 100.0;

/// The simulated HPU's state. Time comes in as arguments (s, any origin).
#[derive(Debug, Clone, PartialEq)]
pub struct SimHpu {
    cfg: SimHpuConfig,
    t_s: f64,
    pump: PumpState,
    pressure_command: PressureMode,
    supply_pa: f64,
    fault_bits: u16,
    silent_until_s: f64,
    first_running_s: Option<f64>,
    schedule: Vec<ScheduledFault>,
    start_s: f64,
    cycles: u64,
}

impl SimHpu {
    /// A stopped HPU at time `t_s`, low pressure selected, interlock closed.
    pub fn new(cfg: SimHpuConfig, t_s: f64) -> SimHpu {
        SimHpu {
            cfg,
            t_s,
            pump: PumpState::Off,
            pressure_command: PressureMode::High,
            supply_pa: 0.0,
            fault_bits: 0,
            silent_until_s: f64::NEG_INFINITY,
            first_running_s: None,
            schedule: Vec::new(),
            start_s: t_s,
            cycles: 0,
        }
    }

    /// Adds faults to switch on later.
    pub fn schedule(&mut self, faults: &[ScheduledFault]) {
        self.schedule.extend_from_slice(faults);
    }

    /// The alarms present now (`ALARM_*`).
    pub fn alarms(&self) -> u16 {
        let f = self.fault_bits;
        let mut a = 0;
        if f & SIM_FAULT_FILTER_ALARM != 0 {
            a |= ALARM_FILTER_CLOGGED;
        }
        if f & SIM_FAULT_LEVEL_ALARM != 0 {
            a |= ALARM_OIL_LEVEL_LOW;
        }
        if f & SIM_FAULT_TEMPERATURE_ALARM != 0 {
            a |= ALARM_OIL_OVER_TEMPERATURE;
        }
        a
    }

    /// The interlock bits now (`INTERLOCK_*`).
    pub fn interlock(&self) -> u16 {
        let mut i = 0;
        if self.fault_bits & SIM_FAULT_ESTOP_OPEN == 0 {
            i |= INTERLOCK_ESTOP_CHAIN_CLOSED;
        }
        if self.fault_bits & SIM_FAULT_DOOR_OPEN == 0 {
            i |= INTERLOCK_DOOR_CLOSED;
        }
        i
    }

    fn interlock_closed(&self) -> bool {
        self.interlock() == INTERLOCK_ESTOP_CHAIN_CLOSED | INTERLOCK_DOOR_CLOSED
    }

    /// The supply pressure the pump is heading for.
    fn target_pa(&self) -> f64 {
        match self.pump {
            PumpState::Off | PumpState::Stopping => 0.0,
            _ if self.fault_bits & SIM_FAULT_PRESSURE_LOSS != 0 => self.cfg.lost_pressure_pa,
            _ => match self.pressure_command {
                PressureMode::Low => self.cfg.low_pressure_pa,
                PressureMode::High => self.cfg.high_pressure_pa,
            },
        }
    }

    /// Advances to `t_s`: pressure dynamics, the pump's state machine, scheduled
    /// faults.
    pub fn advance(&mut self, t_s: f64) {
        let dt = t_s - self.t_s;
        // Also refuses a NaN step.
        if dt.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
            return;
        }
        self.t_s = t_s;
        // From the start, not summed per step: short steps must not round away.
        self.cycles = ((t_s - self.start_s) * INTERNAL_RATE_HZ) as u64;
        // An open interlock or an alarm that endangers the pump stops it at once,
        // as a real HPU's contactor does.
        if (!self.interlock_closed() || self.alarms() & ALARM_OIL_LEVEL_LOW != 0)
            && matches!(self.pump, PumpState::Starting | PumpState::Running)
        {
            self.pump = PumpState::Stopping;
        }
        let target = self.target_pa();
        let k = 1.0 - (-dt / self.cfg.pressure_time_constant_s.max(1e-3)).exp();
        self.supply_pa += (target - self.supply_pa) * k;
        match self.pump {
            PumpState::Starting if self.supply_pa >= 0.95 * target => {
                self.pump = PumpState::Running;
                self.first_running_s.get_or_insert(t_s);
            }
            PumpState::Stopping if self.supply_pa < 0.2e6 => self.pump = PumpState::Off,
            _ => {}
        }
        if let Some(t0) = self.first_running_s {
            let now = t_s - t0;
            let (due, later): (Vec<_>, Vec<_>) =
                self.schedule.iter().partition(|f| f.after_running_s <= now);
            self.schedule = later;
            for f in due {
                self.fault_bits |= f.fault_bits;
                if f.silence_ms > 0 {
                    self.silent_until_s = t_s + f64::from(f.silence_ms) * 1e-3;
                }
            }
        }
    }

    /// The status block now.
    pub fn status(&self) -> HpuStatus {
        let running = !matches!(self.pump, PumpState::Off);
        HpuStatus {
            supply_pressure_pa: self.supply_pa,
            return_pressure_pa: if running {
                self.cfg.return_pressure_pa
            } else {
                0.0
            },
            oil_temperature_c: if self.alarms() & ALARM_OIL_OVER_TEMPERATURE != 0 {
                self.cfg.oil_temperature_c + 40.0
            } else {
                self.cfg.oil_temperature_c
            },
            alarms: self.alarms(),
            pump: self.pump,
            pressure_mode: self.pressure_command,
            interlock: self.interlock(),
            alive_counter: self.cycles as u16,
        }
    }

    /// True while the link is silenced at `t_s`.
    pub fn silent(&self, t_s: f64) -> bool {
        t_s < self.silent_until_s
    }

    /// A holding register's value.
    pub fn holding(&self, address: u16) -> Result<u16, ExceptionCode> {
        Ok(match address {
            PUMP_COMMAND => u16::from(matches!(
                self.pump,
                PumpState::Starting | PumpState::Running
            )),
            PRESSURE_COMMAND => self.pressure_command as u16,
            SIM_FAULT => self.fault_bits,
            SIM_SILENCE => 0,
            _ => return Err(ExceptionCode::IllegalDataAddress),
        })
    }

    /// Writes a holding register at `t_s`.
    pub fn write(&mut self, address: u16, value: u16, t_s: f64) -> Result<(), ExceptionCode> {
        match (address, value) {
            (PUMP_COMMAND, 0) => {
                if matches!(self.pump, PumpState::Starting | PumpState::Running) {
                    self.pump = PumpState::Stopping;
                }
            }
            (PUMP_COMMAND, 1) => {
                if !self.interlock_closed() || self.alarms() != 0 {
                    return Err(ExceptionCode::ServerDeviceFailure);
                }
                if matches!(self.pump, PumpState::Off | PumpState::Stopping) {
                    self.pump = PumpState::Starting;
                }
            }
            (PRESSURE_COMMAND, v) => {
                self.pressure_command =
                    PressureMode::from_raw(v).ok_or(ExceptionCode::IllegalDataValue)?;
            }
            (SIM_FAULT, v) => self.fault_bits = v,
            (SIM_SILENCE, ms) => self.silent_until_s = t_s + f64::from(ms) * 1e-3,
            (PUMP_COMMAND, _) => return Err(ExceptionCode::IllegalDataValue),
            _ => return Err(ExceptionCode::IllegalDataAddress),
        }
        Ok(())
    }

    /// Answers one request at `t_s`: `None` for no reply (silenced).
    pub fn handle(
        &mut self,
        request: &Request<'_>,
        t_s: f64,
    ) -> Option<Result<Response, ExceptionCode>> {
        self.advance(t_s);
        if self.silent(t_s) {
            return None;
        }
        let range = |addr: u16, n: u16, len: u16| -> Result<(), ExceptionCode> {
            if n == 0 || u32::from(addr) + u32::from(n) > u32::from(len) {
                Err(ExceptionCode::IllegalDataAddress)
            } else {
                Ok(())
            }
        };
        Some(match request {
            Request::ReadInputRegisters(addr, n) => range(*addr, *n, STATUS_REGISTERS).map(|()| {
                let block = self.status().to_registers();
                Response::ReadInputRegisters(block[*addr as usize..(*addr + *n) as usize].to_vec())
            }),
            Request::ReadHoldingRegisters(addr, n) => (*addr..addr.saturating_add(*n))
                .map(|a| self.holding(a))
                .collect::<Result<Vec<_>, _>>()
                .map(Response::ReadHoldingRegisters),
            Request::WriteSingleRegister(addr, v) => self
                .write(*addr, *v, t_s)
                .map(|()| Response::WriteSingleRegister(*addr, *v)),
            _ => Err(ExceptionCode::IllegalFunction),
        })
    }
}

/// The Modbus service of the simulated HPU: answers its unit only.
struct Service {
    unit: u8,
    hpu: Arc<Mutex<SimHpu>>,
    start_s: f64,
}

impl tokio_modbus::server::Service for Service {
    type Request = SlaveRequest<'static>;
    type Response = Option<Response>;
    type Exception = ExceptionCode;
    type Future = Ready<Result<Option<Response>, ExceptionCode>>;

    fn call(&self, req: Self::Request) -> Self::Future {
        if req.slave != self.unit {
            // Another unit on the bus: stay quiet, as RS-485 slaves do.
            return ready(Ok(None));
        }
        let t = clock::now_s() - self.start_s;
        let Ok(mut hpu) = self.hpu.lock() else {
            return ready(Err(ExceptionCode::ServerDeviceFailure));
        };
        ready(match hpu.handle(&req.request, t) {
            None => Ok(None),
            Some(r) => r.map(Some),
        })
    }
}

/// Serves `hpu` as Modbus unit `unit` on the serial device `path` until `stop`.
pub fn serve(
    path: &str,
    baud: u32,
    unit: u8,
    hpu: SimHpu,
    stop: Arc<AtomicBool>,
) -> Result<(), HpuError> {
    let rt = runtime().map_err(|e| HpuError::Link(e.to_string()))?;
    rt.block_on(async move {
        let serial =
            tokio_serial::SerialStream::open(&tokio_serial::new(path, baud)).map_err(|e| {
                HpuError::Open {
                    path: path.to_string(),
                    source: e.into(),
                }
            })?;
        let server = tokio_modbus::server::rtu::Server::new(serial);
        let service = Service {
            unit,
            hpu: Arc::new(Mutex::new(hpu)),
            start_s: clock::now_s(),
        };
        let stopped = async move {
            while !stop.load(Ordering::Relaxed) {
                tokio::time::sleep(std::time::Duration::from_millis(50)).await;
            }
        };
        server
            .serve_until(service, stopped)
            .await
            .map(|_| ())
            .map_err(|e| HpuError::Link(e.to_string()))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run_until(h: &mut SimHpu, t: &mut f64, until: f64) {
        while *t < until {
            *t += 0.01;
            h.advance(*t);
        }
    }

    #[test]
    fn the_pump_builds_pressure_runs_and_stops() {
        let mut t = 0.0;
        let mut h = SimHpu::new(SimHpuConfig::default(), t);
        assert_eq!(h.status().pump, PumpState::Off);
        assert_eq!(h.status().supply_pressure_pa, 0.0);
        h.write(PUMP_COMMAND, 1, t).unwrap();
        h.advance(t + 0.01);
        t += 0.01;
        assert_eq!(h.status().pump, PumpState::Starting);
        run_until(&mut h, &mut t, 1.0);
        let s = h.status();
        assert_eq!(s.pump, PumpState::Running);
        assert!((s.supply_pressure_pa - 16e6).abs() < 0.1e6, "{s:?}");
        assert!(s.interlock_closed() && s.alarms == 0);
        h.write(PRESSURE_COMMAND, 0, t).unwrap();
        run_until(&mut h, &mut t, 2.0);
        assert!((h.status().supply_pressure_pa - 5e6).abs() < 0.1e6);
        assert_eq!(h.status().pressure_mode, PressureMode::Low);
        h.write(PUMP_COMMAND, 0, t).unwrap();
        assert_eq!(h.status().pump, PumpState::Stopping);
        run_until(&mut h, &mut t, 3.0);
        assert_eq!(h.status().pump, PumpState::Off);
        assert!(h.status().alive_counter >= 299, "{:?}", h.status());
    }

    #[test]
    fn faults_are_injected_and_guard_the_pump() {
        let mut t = 0.0;
        let mut h = SimHpu::new(SimHpuConfig::default(), t);
        h.write(PUMP_COMMAND, 1, t).unwrap();
        run_until(&mut h, &mut t, 0.5);
        // Pressure loss: the pump runs, the supply collapses.
        h.write(SIM_FAULT, SIM_FAULT_PRESSURE_LOSS, t).unwrap();
        run_until(&mut h, &mut t, 1.5);
        assert_eq!(h.status().pump, PumpState::Running);
        assert!(h.status().supply_pressure_pa < 0.6e6);
        // An open door stops the pump, and it cannot be started.
        h.write(SIM_FAULT, SIM_FAULT_DOOR_OPEN, t).unwrap();
        run_until(&mut h, &mut t, 2.5);
        assert_eq!(h.status().pump, PumpState::Off);
        assert_eq!(h.status().interlock, INTERLOCK_ESTOP_CHAIN_CLOSED);
        assert_eq!(
            h.write(PUMP_COMMAND, 1, t),
            Err(ExceptionCode::ServerDeviceFailure)
        );
        h.write(SIM_FAULT, SIM_FAULT_FILTER_ALARM, t).unwrap();
        assert_eq!(h.status().alarms, ALARM_FILTER_CLOGGED);
        assert_eq!(h.holding(SIM_FAULT), Ok(SIM_FAULT_FILTER_ALARM));
        // Silence: no reply for the given time.
        h.write(SIM_FAULT, 0, t).unwrap();
        h.write(SIM_SILENCE, 300, t).unwrap();
        let read = Request::ReadInputRegisters(0, STATUS_REGISTERS);
        assert!(h.handle(&read, t + 0.1).is_none());
        assert!(matches!(
            h.handle(&read, t + 0.31),
            Some(Ok(Response::ReadInputRegisters(v))) if v.len() == 8
        ));
        assert!(matches!(
            h.handle(&Request::ReadInputRegisters(4, 5), t + 0.32),
            Some(Err(ExceptionCode::IllegalDataAddress))
        ));
        assert_eq!(h.write(40, 1, t), Err(ExceptionCode::IllegalDataAddress));
    }

    #[test]
    fn scheduled_faults_count_from_the_pump_running() {
        let mut t = 0.0;
        let mut h = SimHpu::new(SimHpuConfig::default(), t);
        h.schedule(&[ScheduledFault {
            after_running_s: 1.0,
            fault_bits: SIM_FAULT_LEVEL_ALARM,
            silence_ms: 0,
        }]);
        run_until(&mut h, &mut t, 2.0);
        assert_eq!(h.status().alarms, 0, "not before the pump runs");
        h.write(PUMP_COMMAND, 1, t).unwrap();
        run_until(&mut h, &mut t, 2.5);
        assert_eq!(h.status().alarms, 0);
        run_until(&mut h, &mut t, 3.6);
        assert_eq!(h.status().alarms, ALARM_OIL_LEVEL_LOW);
        assert_eq!(
            h.status().pump,
            PumpState::Stopping,
            "a low level stops the pump"
        );
        run_until(&mut h, &mut t, 4.5);
        assert_eq!(h.status().pump, PumpState::Off);
    }
}
