//! How a device counts what its transport reports: error frames move the bus
//! state, failed sends and receives are counted and turned into the device's
//! error, in the device-neutral terms of `LinkDiagnostics`. Every device built
//! on a transport uses it, so all report their link the same way.

use crate::device::{BusState, DeviceError, LinkDiagnostics};

/// Counting a transport's outcomes into a device's link diagnostics.
pub trait LinkAccounting {
    /// Counts an error frame and moves the bus state as it says.
    fn on_bus_error(&mut self, e: super::BusError);
    /// Counts the outcome of one send and turns a failure into the device's
    /// error.
    fn on_send(&mut self, result: Result<(), super::SendError>) -> Result<(), DeviceError>;
    /// Counts a failed receive.
    fn on_recv_error(&mut self, e: super::RecvError);
}

impl LinkAccounting for LinkDiagnostics {
    /// Counts an error frame and moves the bus state as it says.
    fn on_bus_error(&mut self, e: super::BusError) {
        use super::BusError;
        self.error_frames += 1;
        self.bus = match e {
            BusError::BusOff => BusState::BusOff,
            BusError::Passive => BusState::Passive,
            BusError::Warning if self.bus != BusState::Passive => BusState::Warning,
            BusError::Active | BusError::Restarted => BusState::Active,
            BusError::Warning | BusError::Other => self.bus,
        };
    }

    /// Counts the outcome of one send and turns a failure into the device's
    /// error.
    fn on_send(&mut self, result: Result<(), super::SendError>) -> Result<(), DeviceError> {
        use super::SendError;
        match result {
            Ok(()) => {
                if self.bus == BusState::Down {
                    self.bus = BusState::Active;
                }
                Ok(())
            }
            Err(SendError::QueueFull) => {
                self.tx_queue_full += 1;
                Err(DeviceError::QueueFull)
            }
            Err(e) => {
                self.tx_errors += 1;
                Err(match e {
                    SendError::Down => {
                        self.bus = BusState::Down;
                        DeviceError::BusDown
                    }
                    SendError::Closed => DeviceError::Closed,
                    SendError::Io(errno) => DeviceError::Io(errno),
                    // A frame the bus cannot carry is the encoder's mistake.
                    SendError::Invalid => DeviceError::OutOfRange,
                    SendError::QueueFull => DeviceError::QueueFull,
                })
            }
        }
    }

    /// Counts a failed receive.
    fn on_recv_error(&mut self, e: super::RecvError) {
        use super::RecvError;
        self.rx_errors += 1;
        if matches!(e, RecvError::Down | RecvError::Closed) {
            self.bus = BusState::Down;
        }
    }
}
