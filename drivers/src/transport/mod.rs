//! Transports: how frames get on and off a bus. One small trait, two
//! implementations (SocketCAN for real adapters and vcan, an in-memory pair for
//! in-process use), so the same controller and device code runs on both.

mod accounting;
pub mod memory;
pub mod socketcan;

use std::time::{Duration, SystemTime};

use crate::protocol::Frame;

pub use accounting::LinkAccounting;

/// A frame as received, with its receive timestamp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Received {
    /// The frame.
    pub frame: Frame,
    /// When it was received: the kernel's receive timestamp on SocketCAN, the
    /// send time on the in-memory bus (wall clock either way).
    pub timestamp: SystemTime,
}

/// Something that came off the bus.
#[derive(Debug, Clone, PartialEq)]
pub enum BusEvent {
    /// A classical data frame with an 11-bit identifier.
    Frame(Received),
    /// A bus error reported by the controller (error frame).
    Error(BusError),
    /// A frame outside the rig's protocol (extended id, remote frame, CAN FD):
    /// reported so it can be counted, never decoded.
    Foreign {
        /// Raw identifier as received.
        raw_id: u32,
    },
}

/// What an error frame says, as far as the controller acts on it. Plain data, so
/// a real-time loop can take it without allocating.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BusError {
    /// The controller went bus-off.
    BusOff,
    /// An error counter passed the error-passive level (127).
    Passive,
    /// An error counter passed the warning level (96).
    Warning,
    /// The controller is error-active again.
    Active,
    /// The controller restarted after bus-off.
    Restarted,
    /// Any other bus error (no acknowledgement, protocol violation, arbitration
    /// lost, transceiver, ...): counted.
    Other,
}

/// Why a frame was not sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SendError {
    /// The transmit queue is full: the frame was dropped. Not fatal; count it.
    #[error("transmit queue full, frame dropped")]
    QueueFull,
    /// The other end is gone.
    #[error("bus closed")]
    Closed,
    /// The interface is down or gone (ENETDOWN, ENODEV, ENXIO).
    #[error("bus down")]
    Down,
    /// The frame cannot be put on this bus (an identifier or payload it cannot carry).
    #[error("frame not representable on this bus")]
    Invalid,
    /// Any other failure of the operating system (errno).
    #[error("send failed (os error {0})")]
    Io(i32),
}

/// Why receiving failed (as opposed to nothing being pending).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum RecvError {
    /// The other end is gone.
    #[error("bus closed")]
    Closed,
    /// The interface is down or gone (ENETDOWN, ENODEV, ENXIO).
    #[error("bus down")]
    Down,
    /// Any other failure of the operating system (errno).
    #[error("receive failed (os error {0})")]
    Io(i32),
}

/// True for the errno values that mean the interface is down or gone.
pub fn errno_is_down(errno: Option<i32>) -> bool {
    matches!(errno, Some(libc::ENETDOWN | libc::ENODEV | libc::ENXIO))
}

/// A bus endpoint.
pub trait Transport: Send {
    /// Queues one frame for transmission without blocking.
    fn send(&mut self, frame: &Frame) -> Result<(), SendError>;
    /// The next pending event, if any, without blocking.
    fn try_recv(&mut self) -> Result<Option<BusEvent>, RecvError>;
    /// The next event, waiting at most `timeout`.
    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<BusEvent>, RecvError>;
}
