//! The Modbus RTU client of the HPU over a serial port (RS-485 adapter, or a
//! pseudo-terminal in tests): tokio-modbus on a current-thread tokio runtime owned
//! by the caller's thread, never the real-time loop's.

use std::time::Duration;

use tokio_modbus::client::{Context, Reader, Writer};
use tokio_modbus::Slave;
use tokio_serial::SerialPort as _;

use super::registers::{
    HpuStatus, PressureMode, RegisterError, PRESSURE_COMMAND, PUMP_COMMAND, SIM_FAULT, SIM_SILENCE,
    STATUS_REGISTERS,
};

/// Where and how to reach the HPU.
#[derive(Debug, Clone, PartialEq)]
pub struct HpuPort {
    /// Serial device (e.g. /dev/ttyUSB0).
    pub path: String,
    /// Baud rate (8N1).
    pub baud: u32,
    /// Modbus unit (slave) id, 1..=247.
    pub unit: u8,
    /// Longest wait for one reply (s).
    pub reply_timeout_s: f64,
}

/// A failed exchange with the HPU.
#[derive(Debug, thiserror::Error)]
pub enum HpuError {
    /// The serial port would not open.
    #[error("cannot open {path}: {source}")]
    Open {
        /// The device.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// No reply in time.
    #[error("no reply from unit {unit} within {timeout_s} s")]
    Timeout {
        /// The unit.
        unit: u8,
        /// The reply timeout (s).
        timeout_s: f64,
    },
    /// The link failed (I/O or a malformed frame).
    #[error("link: {0}")]
    Link(String),
    /// The HPU answered with a Modbus exception.
    #[error("the HPU refused {what}: exception {code}")]
    Exception {
        /// The request.
        what: &'static str,
        /// The exception.
        code: String,
    },
    /// The status block did not decode.
    #[error(transparent)]
    Decode(#[from] RegisterError),
}

/// An open connection to the HPU. Create and use it inside a tokio runtime.
pub struct HpuClient {
    ctx: Context,
    port: HpuPort,
}

impl std::fmt::Debug for HpuClient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HpuClient")
            .field("port", &self.port)
            .finish()
    }
}

impl HpuClient {
    /// Opens the serial port (8N1, no flow control) for unit `port.unit`. Must run
    /// inside a tokio runtime with I/O enabled.
    pub fn open(port: &HpuPort) -> Result<HpuClient, HpuError> {
        let builder = tokio_serial::new(&port.path, port.baud)
            .data_bits(tokio_serial::DataBits::Eight)
            .parity(tokio_serial::Parity::None)
            .stop_bits(tokio_serial::StopBits::One)
            .flow_control(tokio_serial::FlowControl::None);
        let serial = tokio_serial::SerialStream::open(&builder).map_err(|e| HpuError::Open {
            path: port.path.clone(),
            source: e.into(),
        })?;
        // A reply that arrived after its timeout may still wait in the input
        // buffer: it must not be taken for the answer to the next request.
        let _ = serial.clear(tokio_serial::ClearBuffer::All);
        let ctx = tokio_modbus::client::rtu::attach_slave(serial, Slave(port.unit));
        Ok(HpuClient {
            ctx,
            port: port.clone(),
        })
    }

    /// The port this client talks on.
    pub fn port(&self) -> &HpuPort {
        &self.port
    }

    fn timeout(&self) -> Duration {
        Duration::from_secs_f64(self.port.reply_timeout_s.clamp(0.001, 60.0))
    }

    fn timed_out(&self) -> HpuError {
        HpuError::Timeout {
            unit: self.port.unit,
            timeout_s: self.port.reply_timeout_s,
        }
    }

    /// Reads and decodes the status block (one request of function 04).
    pub async fn read_status(&mut self) -> Result<HpuStatus, HpuError> {
        let t = self.timeout();
        let r = tokio::time::timeout(t, self.ctx.read_input_registers(0, STATUS_REGISTERS))
            .await
            .map_err(|_| self.timed_out())?;
        let words = flatten(r, "read status")?;
        Ok(HpuStatus::from_registers(&words)?)
    }

    /// Writes one holding register (function 06).
    pub async fn write(
        &mut self,
        address: u16,
        value: u16,
        what: &'static str,
    ) -> Result<(), HpuError> {
        let t = self.timeout();
        let r = tokio::time::timeout(t, self.ctx.write_single_register(address, value))
            .await
            .map_err(|_| self.timed_out())?;
        flatten(r, what)
    }

    /// Commands the pump on or off.
    pub async fn set_pump(&mut self, run: bool) -> Result<(), HpuError> {
        let what = if run { "pump start" } else { "pump stop" };
        self.write(PUMP_COMMAND, u16::from(run), what).await
    }

    /// Commands the pressure level.
    pub async fn set_pressure(&mut self, mode: PressureMode) -> Result<(), HpuError> {
        self.write(PRESSURE_COMMAND, mode as u16, "pressure command")
            .await
    }

    /// Simulated HPU only: sets the injected faults (`SIM_FAULT_*` bits).
    pub async fn set_sim_fault(&mut self, bits: u16) -> Result<(), HpuError> {
        self.write(SIM_FAULT, bits, "sim fault").await
    }

    /// Simulated HPU only: silences the link for `ms` milliseconds.
    pub async fn set_sim_silence(&mut self, ms: u16) -> Result<(), HpuError> {
        self.write(SIM_SILENCE, ms, "sim silence").await
    }
}

fn flatten<T>(r: tokio_modbus::Result<T>, what: &'static str) -> Result<T, HpuError> {
    match r {
        Ok(Ok(v)) => Ok(v),
        Ok(Err(code)) => Err(HpuError::Exception {
            what,
            code: format!("{code:?}"),
        }),
        Err(e) => Err(HpuError::Link(e.to_string())),
    }
}

/// A current-thread tokio runtime for the HPU's thread (I/O and timers).
pub fn runtime() -> std::io::Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
}
