//! SocketCAN transport through the `socketcan` crate: real adapters and vcan.
//!
//! Non-blocking raw socket with kernel receive timestamps (SO_TIMESTAMP) and all
//! error frames enabled, so bus errors reach the caller instead of vanishing.

use std::io::ErrorKind;
use std::os::fd::AsRawFd;
use std::time::{Duration, SystemTime};

use socketcan::{
    CanFrame, CanSocket, EmbeddedFrame, Frame as _, Socket, SocketOptions, StandardId,
};

use super::{errno_is_down, BusError, BusEvent, Received, RecvError, SendError, Transport};
use crate::protocol::Frame;

/// Why a SocketCAN interface could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum OpenError {
    /// The kernel has no AF_CAN support at all.
    #[error(
        "{iface}: this kernel has no SocketCAN support (socket(AF_CAN) failed: {error}); \
         on such a machine run the CAN tests through tests/vcan-vm/run"
    )]
    NoKernelSupport {
        /// Interface asked for.
        iface: String,
        /// The OS error.
        error: std::io::Error,
    },
    /// Any other failure (no such interface, permissions...).
    #[error("{iface}: cannot open CAN interface: {error}")]
    Io {
        /// Interface asked for.
        iface: String,
        /// The OS error.
        error: std::io::Error,
    },
}

/// A SocketCAN raw socket bound to one interface.
pub struct SocketCanTransport {
    socket: CanSocket,
    iface: String,
}

impl SocketCanTransport {
    /// Opens `iface` (e.g. `can0`, `vcan0`).
    pub fn open(iface: &str) -> Result<SocketCanTransport, OpenError> {
        let socket = CanSocket::open(iface).map_err(|error| match kernel_support() {
            Err(error) => OpenError::NoKernelSupport {
                iface: iface.to_string(),
                error,
            },
            Ok(()) => OpenError::Io {
                iface: iface.to_string(),
                error,
            },
        })?;
        let io = |error| OpenError::Io {
            iface: iface.to_string(),
            error,
        };
        socket.set_nonblocking(true).map_err(io)?;
        socket.set_recv_timestamp(true).map_err(io)?;
        socket.set_error_filter_accept_all().map_err(io)?;
        Ok(SocketCanTransport {
            socket,
            iface: iface.to_string(),
        })
    }

    /// The interface name.
    pub fn iface(&self) -> &str {
        &self.iface
    }

    fn convert(frame: CanFrame, timestamp: SystemTime) -> BusEvent {
        match frame {
            CanFrame::Data(d) => match d.id() {
                socketcan::Id::Standard(id) => match Frame::new(id.as_raw(), d.data()) {
                    Some(frame) => BusEvent::Frame(Received { frame, timestamp }),
                    None => BusEvent::Foreign { raw_id: d.raw_id() },
                },
                socketcan::Id::Extended(_) => BusEvent::Foreign { raw_id: d.raw_id() },
            },
            CanFrame::Remote(r) => BusEvent::Foreign { raw_id: r.raw_id() },
            CanFrame::Error(e) => BusEvent::Error(bus_error(&e)),
        }
    }
}

/// What the controller acts on in an error frame, from its raw class bits and
/// controller byte (linux/can/error.h).
fn bus_error(e: &socketcan::CanErrorFrame) -> BusError {
    const CAN_ERR_CRTL: u32 = 0x004;
    const CAN_ERR_BUSOFF: u32 = 0x040;
    const CAN_ERR_RESTARTED: u32 = 0x100;
    const CRTL_WARNING: u8 = 0x04 | 0x08;
    const CRTL_PASSIVE: u8 = 0x10 | 0x20;
    const CRTL_ACTIVE: u8 = 0x40;
    let bits = e.error_bits();
    let crtl = e.data().get(1).copied().unwrap_or(0);
    if bits & CAN_ERR_BUSOFF != 0 {
        BusError::BusOff
    } else if bits & CAN_ERR_RESTARTED != 0 {
        BusError::Restarted
    } else if bits & CAN_ERR_CRTL != 0 && crtl & CRTL_PASSIVE != 0 {
        BusError::Passive
    } else if bits & CAN_ERR_CRTL != 0 && crtl & CRTL_WARNING != 0 {
        BusError::Warning
    } else if bits & CAN_ERR_CRTL != 0 && crtl & CRTL_ACTIVE != 0 {
        BusError::Active
    } else {
        BusError::Other
    }
}

/// The send error of an OS error.
fn send_error(e: &std::io::Error) -> SendError {
    // ENOBUFS: the interface's tx queue is full; EAGAIN: the socket's.
    if e.kind() == ErrorKind::WouldBlock || e.raw_os_error() == Some(libc::ENOBUFS) {
        SendError::QueueFull
    } else if errno_is_down(e.raw_os_error()) {
        SendError::Down
    } else {
        SendError::Io(e.raw_os_error().unwrap_or(0))
    }
}

/// The receive error of an OS error.
fn recv_error(e: &std::io::Error) -> RecvError {
    if errno_is_down(e.raw_os_error()) {
        RecvError::Down
    } else {
        RecvError::Io(e.raw_os_error().unwrap_or(0))
    }
}

/// Whether the kernel can create CAN raw sockets at all. Opening an interface
/// looks its name up first, so without this a kernel lacking AF_CAN would only
/// say "no such device".
pub fn kernel_support() -> std::io::Result<()> {
    // SAFETY: plain socket(2) call; the descriptor is closed right away.
    let fd = unsafe { libc::socket(libc::AF_CAN, libc::SOCK_RAW, libc::CAN_RAW) };
    if fd < 0 {
        return Err(std::io::Error::last_os_error());
    }
    // SAFETY: closing the descriptor just created.
    unsafe { libc::close(fd) };
    Ok(())
}

impl Transport for SocketCanTransport {
    fn send(&mut self, frame: &Frame) -> Result<(), SendError> {
        let id = StandardId::new(frame.id()).ok_or(SendError::Invalid)?;
        let data = socketcan::CanDataFrame::new(id, frame.data()).ok_or(SendError::Invalid)?;
        self.socket.write_frame(&data).map_err(|e| send_error(&e))
    }

    fn try_recv(&mut self) -> Result<Option<BusEvent>, RecvError> {
        match self.socket.read_frame_with_timestamp() {
            Ok((frame, ts)) => Ok(Some(Self::convert(frame, ts))),
            Err(e) if e.kind() == ErrorKind::WouldBlock || e.kind() == ErrorKind::Interrupted => {
                Ok(None)
            }
            Err(e) => Err(recv_error(&e)),
        }
    }

    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<BusEvent>, RecvError> {
        if let Some(e) = self.try_recv()? {
            return Ok(Some(e));
        }
        let mut fds = libc::pollfd {
            fd: self.socket.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        let ms = timeout.as_millis().min(i32::MAX as u128) as i32;
        // SAFETY: one valid pollfd on a socket this struct owns, for the duration of the call.
        let n = unsafe { libc::poll(&mut fds, 1, ms) };
        if n < 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() == ErrorKind::Interrupted {
                return Ok(None);
            }
            return Err(recv_error(&e));
        }
        self.try_recv()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn opening_without_kernel_support_says_what_to_do() {
        // On machines without AF_CAN (like CI's kernel) the error must be explicit;
        // where CAN exists, a missing interface is an I/O error naming it.
        match SocketCanTransport::open("hisrig-no-such0") {
            Err(OpenError::NoKernelSupport { iface, .. }) => assert_eq!(iface, "hisrig-no-such0"),
            Err(OpenError::Io { iface, .. }) => assert_eq!(iface, "hisrig-no-such0"),
            Ok(_) => panic!("an interface that does not exist opened"),
        }
    }
}
