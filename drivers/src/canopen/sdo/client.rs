//! The SDO client for start-up and commissioning: blocking upload and download
//! of one object over any [`Transport`], expedited for up to 4 bytes and
//! segmented otherwise, with a timeout per response. It allocates and blocks,
//! so it belongs off the real-time thread.

use std::fmt;
use std::time::{Duration, Instant};

use super::wire::{SdoRequest, SdoResponse, WireError, EXPEDITED_MAX_BYTES, SEGMENT_MAX_BYTES};
use super::AbortCode;
use crate::canopen::{cob, NodeId};
use crate::protocol::Frame;
use crate::transport::{BusEvent, RecvError, SendError, Transport};

/// Default time to wait for each response: generous, because an emulated
/// guest (QEMU TCG) answers far slower than a drive.
pub const DEFAULT_RESPONSE_TIMEOUT: Duration = Duration::from_secs(1);

/// Default limit on the size of an uploaded value (bytes).
pub const DEFAULT_MAX_UPLOAD_BYTES: usize = 1 << 20;

/// Which half of the bus failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum BusFailure {
    /// Sending a request failed.
    #[error("send failed: {0}")]
    Send(SendError),
    /// Receiving a response failed.
    #[error("receive failed: {0}")]
    Recv(RecvError),
}

/// Why an SDO transfer failed. Every message names the node and the object
/// (`0xIIII:SS`) and, where one was exchanged, the abort code with its meaning.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SdoError {
    /// The server aborted the transfer.
    #[error("SDO {node}, object {index:#06X}:{sub:02X}: the server aborted with {code}")]
    Abort {
        /// The server.
        node: NodeId,
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// The server's abort code.
        code: AbortCode,
    },
    /// No response in time; abort 0x05040000 was sent to the server.
    #[error(
        "SDO {node}, object {index:#06X}:{sub:02X}: no response within {waited_s:.3} s, sent abort {code}",
        code = AbortCode::SDO_TIMEOUT
    )]
    Timeout {
        /// The server.
        node: NodeId,
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// How long the client waited for the missing response (seconds).
        waited_s: f64,
    },
    /// The server broke the protocol (wrong object echoed, toggle bit, an
    /// unexpected command, a length that does not match).
    #[error("SDO {node}, object {index:#06X}:{sub:02X}: protocol violation: {what}; {}", SentAbort(*.abort))]
    Protocol {
        /// The server.
        node: NodeId,
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// What was wrong.
        what: &'static str,
        /// The abort sent to the server; `None` when the transfer was already
        /// complete (a typed upload of the wrong length).
        abort: Option<AbortCode>,
    },
    /// The bus failed.
    #[error("SDO {node}, object {index:#06X}:{sub:02X}: {error}")]
    Bus {
        /// The server.
        node: NodeId,
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// What failed.
        error: BusFailure,
    },
}

struct SentAbort(Option<AbortCode>);

impl fmt::Display for SentAbort {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(code) => write!(f, "sent abort {code}"),
            None => f.write_str("no abort sent (transfer complete)"),
        }
    }
}

impl SdoError {
    /// The server concerned.
    pub fn node(&self) -> NodeId {
        match *self {
            SdoError::Abort { node, .. }
            | SdoError::Timeout { node, .. }
            | SdoError::Protocol { node, .. }
            | SdoError::Bus { node, .. } => node,
        }
    }

    /// The object concerned: (index, sub-index).
    pub fn object(&self) -> (u16, u8) {
        match *self {
            SdoError::Abort { index, sub, .. }
            | SdoError::Timeout { index, sub, .. }
            | SdoError::Protocol { index, sub, .. }
            | SdoError::Bus { index, sub, .. } => (index, sub),
        }
    }

    /// The abort code exchanged: the server's, or the one the client sent.
    pub fn abort_code(&self) -> Option<AbortCode> {
        match *self {
            SdoError::Abort { code, .. } => Some(code),
            SdoError::Timeout { .. } => Some(AbortCode::SDO_TIMEOUT),
            SdoError::Protocol { abort, .. } => abort,
            SdoError::Bus { .. } => None,
        }
    }
}

/// One transfer's addressing, for building requests and errors.
#[derive(Clone, Copy)]
struct Target {
    node: NodeId,
    index: u16,
    sub: u8,
}

impl Target {
    fn matches(&self, index: u16, sub: u8) -> bool {
        self.index == index && self.sub == sub
    }

    fn bus(&self, error: BusFailure) -> SdoError {
        SdoError::Bus {
            node: self.node,
            index: self.index,
            sub: self.sub,
            error,
        }
    }

    fn abort_frame(&self, code: AbortCode) -> Frame {
        SdoRequest::Abort {
            index: self.index,
            sub: self.sub,
            code,
        }
        .frame(self.node)
    }
}

/// A blocking SDO client (one transfer at a time).
#[derive(Debug, Clone)]
pub struct SdoClient {
    response_timeout: Duration,
    max_upload_bytes: usize,
    ignored_frames: u64,
}

impl Default for SdoClient {
    /// A client waiting [`DEFAULT_RESPONSE_TIMEOUT`] (1 s) for each response.
    fn default() -> Self {
        Self::new(DEFAULT_RESPONSE_TIMEOUT)
    }
}

impl SdoClient {
    /// A client waiting `response_timeout` for each response (see
    /// [`DEFAULT_RESPONSE_TIMEOUT`]; `SdoClient::default()` uses it).
    pub fn new(response_timeout: Duration) -> SdoClient {
        SdoClient {
            response_timeout,
            max_upload_bytes: DEFAULT_MAX_UPLOAD_BYTES,
            ignored_frames: 0,
        }
    }

    /// The same client waiting `timeout` for each response.
    pub fn with_timeout(mut self, timeout: Duration) -> SdoClient {
        self.response_timeout = timeout;
        self
    }

    /// Sets the time to wait for each response.
    pub fn set_timeout(&mut self, timeout: Duration) {
        self.response_timeout = timeout;
    }

    /// The time waited for each response.
    pub fn timeout(&self) -> Duration {
        self.response_timeout
    }

    /// The same client refusing uploads longer than `max_bytes` (abort 0x05040005).
    pub fn with_max_upload_bytes(mut self, max_bytes: usize) -> SdoClient {
        self.max_upload_bytes = max_bytes;
        self
    }

    /// Frames on other COB-IDs (and foreign frames) received while waiting for
    /// a response, and dropped.
    pub fn ignored_frames(&self) -> u64 {
        self.ignored_frames
    }

    /// Reads `index`/`sub` of `node`: its bytes, little-endian.
    pub fn upload<T: Transport + ?Sized>(
        &mut self,
        bus: &mut T,
        node: NodeId,
        index: u16,
        sub: u8,
    ) -> Result<Vec<u8>, SdoError> {
        self.upload_sized(bus, node, index, sub)
            .map(|(data, _)| data)
    }

    /// Writes `data` (little-endian bytes) to `index`/`sub` of `node`:
    /// expedited for 1..=4 bytes, segmented otherwise.
    pub fn download<T: Transport + ?Sized>(
        &mut self,
        bus: &mut T,
        node: NodeId,
        index: u16,
        sub: u8,
        data: &[u8],
    ) -> Result<(), SdoError> {
        let t = Target { node, index, sub };
        if (1..=EXPEDITED_MAX_BYTES).contains(&data.len()) {
            let mut d = [0u8; 4];
            d[..data.len()].copy_from_slice(data);
            let req = SdoRequest::DownloadExpedited {
                index,
                sub,
                size: Some(data.len() as u8),
                data: d,
            };
            return match self.exchange(bus, t, req)? {
                SdoResponse::DownloadInitiate { index, sub } if t.matches(index, sub) => Ok(()),
                SdoResponse::DownloadInitiate { .. } => Err(self.protocol(
                    bus,
                    t,
                    "the server answered for another object",
                    AbortCode::GENERAL_ERROR,
                )),
                _ => Err(self.protocol(
                    bus,
                    t,
                    "unexpected response to an initiate download request",
                    AbortCode::COMMAND_SPECIFIER_INVALID,
                )),
            };
        }
        let req = SdoRequest::DownloadInitiate {
            index,
            sub,
            size: u32::try_from(data.len()).ok(),
        };
        match self.exchange(bus, t, req)? {
            SdoResponse::DownloadInitiate { index, sub } if t.matches(index, sub) => {}
            SdoResponse::DownloadInitiate { .. } => {
                return Err(self.protocol(
                    bus,
                    t,
                    "the server answered for another object",
                    AbortCode::GENERAL_ERROR,
                ))
            }
            _ => {
                return Err(self.protocol(
                    bus,
                    t,
                    "unexpected response to an initiate download request",
                    AbortCode::COMMAND_SPECIFIER_INVALID,
                ))
            }
        }
        let mut toggle = false;
        let mut sent = 0;
        loop {
            let n = (data.len() - sent).min(SEGMENT_MAX_BYTES);
            let mut d = [0u8; 7];
            d[..n].copy_from_slice(&data[sent..sent + n]);
            sent += n;
            let last = sent == data.len();
            let req = SdoRequest::DownloadSegment {
                toggle,
                last,
                len: n as u8,
                data: d,
            };
            match self.exchange(bus, t, req)? {
                SdoResponse::DownloadSegment { toggle: echoed } if echoed == toggle => {}
                SdoResponse::DownloadSegment { .. } => {
                    return Err(self.protocol(
                        bus,
                        t,
                        "toggle bit of the download segment response not alternated",
                        AbortCode::TOGGLE_BIT_NOT_ALTERNATED,
                    ))
                }
                _ => {
                    return Err(self.protocol(
                        bus,
                        t,
                        "unexpected response to a download segment",
                        AbortCode::COMMAND_SPECIFIER_INVALID,
                    ))
                }
            }
            if last {
                return Ok(());
            }
            toggle = !toggle;
        }
    }

    /// The uploaded bytes and whether the server indicated their size (an
    /// expedited response without size carries 4 bytes of which the object
    /// may use fewer).
    fn upload_sized<T: Transport + ?Sized>(
        &mut self,
        bus: &mut T,
        node: NodeId,
        index: u16,
        sub: u8,
    ) -> Result<(Vec<u8>, bool), SdoError> {
        let t = Target { node, index, sub };
        let size = match self.exchange(bus, t, SdoRequest::UploadInitiate { index, sub })? {
            SdoResponse::UploadExpedited {
                index,
                sub,
                size,
                data,
            } if t.matches(index, sub) => {
                let n = size.map_or(EXPEDITED_MAX_BYTES, usize::from);
                return Ok((data[..n].to_vec(), size.is_some()));
            }
            SdoResponse::UploadInitiate { index, sub, size } if t.matches(index, sub) => size,
            SdoResponse::UploadExpedited { .. } | SdoResponse::UploadInitiate { .. } => {
                return Err(self.protocol(
                    bus,
                    t,
                    "the server answered for another object",
                    AbortCode::GENERAL_ERROR,
                ))
            }
            _ => {
                return Err(self.protocol(
                    bus,
                    t,
                    "unexpected response to an initiate upload request",
                    AbortCode::COMMAND_SPECIFIER_INVALID,
                ))
            }
        };
        let size = size.map(|s| s as usize);
        if size.is_some_and(|s| s > self.max_upload_bytes) {
            return Err(self.protocol(
                bus,
                t,
                "the indicated size exceeds the client's upload limit",
                AbortCode::OUT_OF_MEMORY,
            ));
        }
        let mut out = Vec::with_capacity(size.unwrap_or(0));
        let mut toggle = false;
        loop {
            let (last, len, data) =
                match self.exchange(bus, t, SdoRequest::UploadSegment { toggle })? {
                    SdoResponse::UploadSegment {
                        toggle: echoed,
                        last,
                        len,
                        data,
                    } if echoed == toggle => (last, len as usize, data),
                    SdoResponse::UploadSegment { .. } => {
                        return Err(self.protocol(
                            bus,
                            t,
                            "toggle bit of the upload segment response not alternated",
                            AbortCode::TOGGLE_BIT_NOT_ALTERNATED,
                        ))
                    }
                    _ => {
                        return Err(self.protocol(
                            bus,
                            t,
                            "unexpected response to an upload segment request",
                            AbortCode::COMMAND_SPECIFIER_INVALID,
                        ))
                    }
                };
            out.extend_from_slice(&data[..len]);
            if size.is_some_and(|s| out.len() > s) {
                return Err(self.protocol(
                    bus,
                    t,
                    "the server sent more data than it indicated",
                    AbortCode::LENGTH_TOO_HIGH,
                ));
            }
            if out.len() > self.max_upload_bytes {
                return Err(self.protocol(
                    bus,
                    t,
                    "the value exceeds the client's upload limit",
                    AbortCode::OUT_OF_MEMORY,
                ));
            }
            if last {
                if size.is_some_and(|s| out.len() < s) {
                    return Err(self.protocol(
                        bus,
                        t,
                        "the server sent less data than it indicated",
                        AbortCode::LENGTH_TOO_LOW,
                    ));
                }
                return Ok((out, true));
            }
            toggle = !toggle;
        }
    }

    /// Sends `abort` for a protocol violation (best effort) and builds the error.
    fn protocol<T: Transport + ?Sized>(
        &mut self,
        bus: &mut T,
        t: Target,
        what: &'static str,
        abort: AbortCode,
    ) -> SdoError {
        let _ = bus.send(&t.abort_frame(abort));
        SdoError::Protocol {
            node: t.node,
            index: t.index,
            sub: t.sub,
            what,
            abort: Some(abort),
        }
    }

    /// Sends `req` and waits for the server's response; a server abort, a
    /// timeout, a bus failure or an undecodable response end the transfer.
    fn exchange<T: Transport + ?Sized>(
        &mut self,
        bus: &mut T,
        t: Target,
        req: SdoRequest,
    ) -> Result<SdoResponse, SdoError> {
        let started = Instant::now();
        let deadline = started + self.response_timeout;
        let frame = req.frame(t.node);
        loop {
            match bus.send(&frame) {
                Ok(()) => break,
                // A full transmit queue drains; keep trying within the timeout.
                Err(SendError::QueueFull) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_micros(200));
                }
                Err(e) => return Err(t.bus(BusFailure::Send(e))),
            }
        }
        let response_id = cob::sdo_tx(t.node);
        loop {
            let now = Instant::now();
            if now >= deadline {
                let _ = bus.send(&t.abort_frame(AbortCode::SDO_TIMEOUT));
                return Err(SdoError::Timeout {
                    node: t.node,
                    index: t.index,
                    sub: t.sub,
                    waited_s: (now - started).as_secs_f64(),
                });
            }
            match bus.recv_timeout(deadline - now) {
                Ok(None) => {}
                Ok(Some(BusEvent::Frame(r))) if r.frame.id() == response_id => {
                    return match SdoResponse::from_frame(&r.frame) {
                        Ok(SdoResponse::Abort { code, .. }) => Err(SdoError::Abort {
                            node: t.node,
                            index: t.index,
                            sub: t.sub,
                            code,
                        }),
                        Ok(resp) => Ok(resp),
                        Err(e) => {
                            let what = match e {
                                WireError::Length { .. } => "a response that is not 8 bytes long",
                                WireError::BlockTransfer { .. } => "a block transfer response",
                                WireError::UnknownCommand { .. } => {
                                    "an unknown server command specifier"
                                }
                            };
                            Err(self.protocol(bus, t, what, e.abort_code()))
                        }
                    };
                }
                Ok(Some(BusEvent::Frame(_) | BusEvent::Foreign { .. })) => {
                    self.ignored_frames += 1;
                }
                // Error frames: the timeout decides.
                Ok(Some(BusEvent::Error(_))) => {}
                Err(e) => return Err(t.bus(BusFailure::Recv(e))),
            }
        }
    }

    fn upload_exact<T: Transport + ?Sized, const N: usize>(
        &mut self,
        bus: &mut T,
        node: NodeId,
        index: u16,
        sub: u8,
        what: &'static str,
    ) -> Result<[u8; N], SdoError> {
        let (data, sized) = self.upload_sized(bus, node, index, sub)?;
        // Without size indication an expedited response carries 4 bytes of
        // which a shorter object uses the first.
        if data.len() == N || (!sized && data.len() > N) {
            let mut out = [0u8; N];
            out.copy_from_slice(&data[..N]);
            Ok(out)
        } else {
            Err(SdoError::Protocol {
                node,
                index,
                sub,
                what,
                abort: None,
            })
        }
    }

    /// Reads an UNSIGNED8 object (exactly 1 byte, else a protocol error).
    pub fn upload_u8<T: Transport + ?Sized>(
        &mut self,
        bus: &mut T,
        node: NodeId,
        index: u16,
        sub: u8,
    ) -> Result<u8, SdoError> {
        let what = "an UNSIGNED8 object answered with a length other than 1 byte";
        self.upload_exact::<T, 1>(bus, node, index, sub, what)
            .map(u8::from_le_bytes)
    }

    /// Reads an UNSIGNED16 object (exactly 2 bytes, else a protocol error).
    pub fn upload_u16<T: Transport + ?Sized>(
        &mut self,
        bus: &mut T,
        node: NodeId,
        index: u16,
        sub: u8,
    ) -> Result<u16, SdoError> {
        let what = "an UNSIGNED16 object answered with a length other than 2 bytes";
        self.upload_exact::<T, 2>(bus, node, index, sub, what)
            .map(u16::from_le_bytes)
    }

    /// Reads an UNSIGNED32 object (exactly 4 bytes, else a protocol error).
    pub fn upload_u32<T: Transport + ?Sized>(
        &mut self,
        bus: &mut T,
        node: NodeId,
        index: u16,
        sub: u8,
    ) -> Result<u32, SdoError> {
        let what = "an UNSIGNED32 object answered with a length other than 4 bytes";
        self.upload_exact::<T, 4>(bus, node, index, sub, what)
            .map(u32::from_le_bytes)
    }

    /// Reads an INTEGER8 object (exactly 1 byte, else a protocol error).
    pub fn upload_i8<T: Transport + ?Sized>(
        &mut self,
        bus: &mut T,
        node: NodeId,
        index: u16,
        sub: u8,
    ) -> Result<i8, SdoError> {
        let what = "an INTEGER8 object answered with a length other than 1 byte";
        self.upload_exact::<T, 1>(bus, node, index, sub, what)
            .map(i8::from_le_bytes)
    }

    /// Reads an INTEGER16 object (exactly 2 bytes, else a protocol error).
    pub fn upload_i16<T: Transport + ?Sized>(
        &mut self,
        bus: &mut T,
        node: NodeId,
        index: u16,
        sub: u8,
    ) -> Result<i16, SdoError> {
        let what = "an INTEGER16 object answered with a length other than 2 bytes";
        self.upload_exact::<T, 2>(bus, node, index, sub, what)
            .map(i16::from_le_bytes)
    }

    /// Reads an INTEGER32 object (exactly 4 bytes, else a protocol error).
    pub fn upload_i32<T: Transport + ?Sized>(
        &mut self,
        bus: &mut T,
        node: NodeId,
        index: u16,
        sub: u8,
    ) -> Result<i32, SdoError> {
        let what = "an INTEGER32 object answered with a length other than 4 bytes";
        self.upload_exact::<T, 4>(bus, node, index, sub, what)
            .map(i32::from_le_bytes)
    }

    /// Reads a VISIBLE_STRING object; trailing NUL bytes are dropped and
    /// invalid UTF-8 replaced.
    pub fn upload_string<T: Transport + ?Sized>(
        &mut self,
        bus: &mut T,
        node: NodeId,
        index: u16,
        sub: u8,
    ) -> Result<String, SdoError> {
        let data = self.upload(bus, node, index, sub)?;
        Ok(String::from_utf8_lossy(&data)
            .trim_end_matches('\0')
            .to_owned())
    }

    /// Writes an UNSIGNED8 object.
    pub fn download_u8<T: Transport + ?Sized>(
        &mut self,
        bus: &mut T,
        node: NodeId,
        index: u16,
        sub: u8,
        value: u8,
    ) -> Result<(), SdoError> {
        self.download(bus, node, index, sub, &value.to_le_bytes())
    }

    /// Writes an UNSIGNED16 object.
    pub fn download_u16<T: Transport + ?Sized>(
        &mut self,
        bus: &mut T,
        node: NodeId,
        index: u16,
        sub: u8,
        value: u16,
    ) -> Result<(), SdoError> {
        self.download(bus, node, index, sub, &value.to_le_bytes())
    }

    /// Writes an UNSIGNED32 object.
    pub fn download_u32<T: Transport + ?Sized>(
        &mut self,
        bus: &mut T,
        node: NodeId,
        index: u16,
        sub: u8,
        value: u32,
    ) -> Result<(), SdoError> {
        self.download(bus, node, index, sub, &value.to_le_bytes())
    }

    /// Writes an INTEGER8 object.
    pub fn download_i8<T: Transport + ?Sized>(
        &mut self,
        bus: &mut T,
        node: NodeId,
        index: u16,
        sub: u8,
        value: i8,
    ) -> Result<(), SdoError> {
        self.download(bus, node, index, sub, &value.to_le_bytes())
    }

    /// Writes an INTEGER16 object.
    pub fn download_i16<T: Transport + ?Sized>(
        &mut self,
        bus: &mut T,
        node: NodeId,
        index: u16,
        sub: u8,
        value: i16,
    ) -> Result<(), SdoError> {
        self.download(bus, node, index, sub, &value.to_le_bytes())
    }

    /// Writes an INTEGER32 object.
    pub fn download_i32<T: Transport + ?Sized>(
        &mut self,
        bus: &mut T,
        node: NodeId,
        index: u16,
        sub: u8,
        value: i32,
    ) -> Result<(), SdoError> {
        self.download(bus, node, index, sub, &value.to_le_bytes())
    }
}

#[cfg(test)]
mod tests {
    use std::thread::JoinHandle;

    use super::super::server::SdoServer;
    use super::super::testing::TestStore;
    use super::*;
    use crate::transport::memory::{pair, MemoryPort};
    use proptest::prelude::*;

    fn n(id: u8) -> NodeId {
        NodeId::new(id).unwrap()
    }

    /// Runs an SDO server for `node` on the far end of a memory bus until the
    /// near end is dropped; the thread returns the store.
    fn serve(node: NodeId, mut store: TestStore) -> (MemoryPort, JoinHandle<TestStore>) {
        let (near, mut far) = pair(64);
        let handle = std::thread::spawn(move || {
            let mut server = SdoServer::new(node);
            loop {
                match far.recv_timeout(Duration::from_millis(5)) {
                    Ok(Some(BusEvent::Frame(r))) => {
                        if let Some(resp) = server.handle(&mut store, &r.frame) {
                            let _ = far.send(&resp);
                        }
                    }
                    Ok(_) => {}
                    Err(_) => return store,
                }
            }
        });
        (near, handle)
    }

    /// Every frame pending on `port`.
    fn drain(port: &mut MemoryPort) -> Vec<Frame> {
        std::iter::from_fn(|| match port.try_recv() {
            Ok(Some(BusEvent::Frame(r))) => Some(r.frame),
            _ => None,
        })
        .collect()
    }

    fn rig_store() -> TestStore {
        let mut s = TestStore::default();
        s.insert(0x1000, 0, &0x0002_0192u32.to_le_bytes(), true);
        s.insert(0x1001, 0, &[0], true);
        s.insert_variable(0x1008, 0, b"hisrig simulated axis");
        s.insert(0x1017, 0, &[0, 0], false);
        s.insert(0x6060, 0, &[0], false);
        s.insert(0x605A, 0, &2i16.to_le_bytes(), false);
        s.insert(0x607A, 0, &[0; 4], false);
        s.insert(0x6064, 0, &[0; 4], true);
        s.insert_write_only(0x2100, 8, &[0, 0]);
        s.insert_variable(0x2200, 0, &[]);
        s
    }

    #[test]
    fn expedited_round_trips_of_1_2_and_4_bytes_and_typed_helpers() {
        let node = n(3);
        let (mut bus, server) = serve(node, rig_store());
        let mut c = SdoClient::default();
        assert_eq!(c.timeout(), Duration::from_secs(1));
        assert_eq!(c.upload_u32(&mut bus, node, 0x1000, 0), Ok(0x0002_0192));
        assert_eq!(
            c.upload(&mut bus, node, 0x1000, 0),
            Ok(vec![0x92, 0x01, 0x02, 0x00])
        );
        c.download_i8(&mut bus, node, 0x6060, 0, 8).unwrap();
        assert_eq!(c.upload_i8(&mut bus, node, 0x6060, 0), Ok(8));
        c.download_u8(&mut bus, node, 0x6060, 0, 0xFE).unwrap();
        assert_eq!(c.upload_u8(&mut bus, node, 0x6060, 0), Ok(0xFE));
        c.download_u16(&mut bus, node, 0x1017, 0, 500).unwrap();
        assert_eq!(c.upload_u16(&mut bus, node, 0x1017, 0), Ok(500));
        c.download_i16(&mut bus, node, 0x605A, 0, -3).unwrap();
        assert_eq!(c.upload_i16(&mut bus, node, 0x605A, 0), Ok(-3));
        c.download_i32(&mut bus, node, 0x607A, 0, -123_456).unwrap();
        assert_eq!(c.upload_i32(&mut bus, node, 0x607A, 0), Ok(-123_456));
        c.download_u32(&mut bus, node, 0x607A, 0, 0xDEAD_BEEF)
            .unwrap();
        assert_eq!(c.upload_u32(&mut bus, node, 0x607A, 0), Ok(0xDEAD_BEEF));
        assert_eq!(
            c.upload_string(&mut bus, node, 0x1008, 0).as_deref(),
            Ok("hisrig simulated axis")
        );
        // Empty values go segmented both ways.
        assert_eq!(c.upload(&mut bus, node, 0x2200, 0), Ok(vec![]));
        c.download(&mut bus, node, 0x1008, 0, b"").unwrap();
        assert_eq!(c.ignored_frames(), 0);
        drop(bus);
        let store = server.join().unwrap();
        assert_eq!(store.get(0x1008, 0), Some(&[][..]));
        assert_eq!(
            store.get(0x607A, 0),
            Some(&0xDEAD_BEEFu32.to_le_bytes()[..])
        );
    }

    #[test]
    fn segmented_round_trips_for_every_length_up_to_200() {
        let node = n(1);
        let (mut bus, server) = serve(node, rig_store());
        let mut c = SdoClient::default();
        for len in 0..=200usize {
            let value: Vec<u8> = (0..len).map(|i| (i * 7 + len) as u8).collect();
            c.download(&mut bus, node, 0x1008, 0, &value).unwrap();
            assert_eq!(
                c.upload(&mut bus, node, 0x1008, 0).unwrap(),
                value,
                "length {len}"
            );
        }
        drop(bus);
        let store = server.join().unwrap();
        assert_eq!(store.writes.len(), 201);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn client_and_server_agree_on_any_value(value in proptest::collection::vec(any::<u8>(), 1..=200)) {
            let node = n(9);
            let (mut bus, server) = serve(node, rig_store());
            let mut c = SdoClient::default();
            c.download(&mut bus, node, 0x1008, 0, &value).unwrap();
            prop_assert_eq!(c.upload(&mut bus, node, 0x1008, 0).unwrap(), value.clone());
            drop(bus);
            let store = server.join().unwrap();
            prop_assert_eq!(store.get(0x1008, 0), Some(&value[..]));
        }
    }

    fn assert_names_everything(e: &SdoError, node: u8, object: &str, code: AbortCode) {
        let msg = e.to_string();
        assert!(msg.contains(&format!("node {node}")), "{msg}");
        assert!(msg.contains(object), "{msg}");
        assert!(msg.contains(&code.to_string()), "{msg}");
        assert_eq!(e.abort_code(), Some(code));
    }

    #[test]
    fn server_aborts_reach_the_client_with_node_object_and_code() {
        let node = n(3);
        let (mut bus, server) = serve(node, rig_store());
        let mut c = SdoClient::default();

        let e = c.upload(&mut bus, node, 0x1234, 0).unwrap_err();
        assert_eq!(
            e,
            SdoError::Abort {
                node,
                index: 0x1234,
                sub: 0,
                code: AbortCode::OBJECT_DOES_NOT_EXIST
            }
        );
        assert_eq!(
            e.to_string(),
            "SDO node 3, object 0x1234:00: the server aborted with 0x06020000 (object does not exist)"
        );
        let e = c.upload_u8(&mut bus, node, 0x1000, 5).unwrap_err();
        assert_names_everything(&e, 3, "0x1000:05", AbortCode::SUB_INDEX_DOES_NOT_EXIST);

        let e = c.download_u32(&mut bus, node, 0x1000, 0, 1).unwrap_err();
        assert_names_everything(&e, 3, "0x1000:00", AbortCode::WRITE_OF_READ_ONLY);
        // Segmented download to a read-only object: refused when complete.
        let e = c.download(&mut bus, node, 0x6064, 0, &[0; 9]).unwrap_err();
        assert_names_everything(&e, 3, "0x6064:00", AbortCode::WRITE_OF_READ_ONLY);

        let e = c.download_u32(&mut bus, node, 0x1017, 0, 1).unwrap_err();
        assert_names_everything(&e, 3, "0x1017:00", AbortCode::LENGTH_MISMATCH);

        let e = c.upload(&mut bus, node, 0x2100, 8).unwrap_err();
        assert_names_everything(&e, 3, "0x2100:08", AbortCode::READ_OF_WRITE_ONLY);
        let e = c
            .download(&mut bus, node, 0x4000, 1, &[0; 300])
            .unwrap_err();
        assert_names_everything(&e, 3, "0x4000:01", AbortCode::OUT_OF_MEMORY);
        // Writes to a write-only object still work.
        c.download_u16(&mut bus, node, 0x2100, 8, 0x8611).unwrap();
        drop(bus);
        let store = server.join().unwrap();
        assert_eq!(store.get(0x2100, 8), Some(&[0x11, 0x86][..]));
        assert_eq!(store.get(0x1017, 0), Some(&[0, 0][..]));
    }

    #[test]
    fn a_typed_upload_of_the_wrong_length_is_a_protocol_error_naming_the_object() {
        let node = n(2);
        let (mut bus, _server) = serve(node, rig_store());
        let mut c = SdoClient::default();
        // 0x1000 is 4 bytes, asked as UNSIGNED16.
        let e = c.upload_u16(&mut bus, node, 0x1000, 0).unwrap_err();
        assert!(matches!(
            e,
            SdoError::Protocol {
                index: 0x1000,
                sub: 0,
                abort: None,
                ..
            }
        ));
        let msg = e.to_string();
        assert!(msg.contains("node 2") && msg.contains("0x1000:00"), "{msg}");
        assert!(msg.contains("UNSIGNED16"), "{msg}");
        assert!(c.upload_i32(&mut bus, node, 0x1017, 0).is_err());
    }

    #[test]
    fn a_silent_server_times_out_and_is_sent_an_abort() {
        let node = n(4);
        let (mut bus, mut peer) = pair(16);
        let mut c = SdoClient::new(Duration::from_millis(50));
        let t0 = Instant::now();
        let e = c.upload(&mut bus, node, 0x6041, 0).unwrap_err();
        assert!(t0.elapsed() >= Duration::from_millis(50));
        match e {
            SdoError::Timeout {
                node: en,
                index: 0x6041,
                sub: 0,
                waited_s,
            } => {
                assert_eq!(en, node);
                assert!((0.05..1.0).contains(&waited_s), "{waited_s}");
            }
            ref other => panic!("{other:?}"),
        }
        assert_names_everything(&e, 4, "0x6041:00", AbortCode::SDO_TIMEOUT);
        let frames = drain(&mut peer);
        assert_eq!(frames.len(), 2);
        assert_eq!(
            SdoRequest::from_frame(&frames[0]),
            Ok(SdoRequest::UploadInitiate {
                index: 0x6041,
                sub: 0
            })
        );
        assert_eq!(frames[1].id(), 0x604);
        assert_eq!(
            SdoRequest::from_frame(&frames[1]),
            Ok(SdoRequest::Abort {
                index: 0x6041,
                sub: 0,
                code: AbortCode::SDO_TIMEOUT
            })
        );
    }

    /// Queues `responses` from a scripted server before the client asks.
    fn scripted(responses: &[Frame]) -> (MemoryPort, MemoryPort) {
        let (client_end, mut server_end) = pair(64);
        for r in responses {
            server_end.send(r).unwrap();
        }
        (client_end, server_end)
    }

    fn last_abort(port: &mut MemoryPort) -> Option<AbortCode> {
        drain(port)
            .iter()
            .rev()
            .find_map(|f| match SdoRequest::from_frame(f) {
                Ok(SdoRequest::Abort { code, .. }) => Some(code),
                _ => None,
            })
    }

    #[test]
    fn a_toggle_error_aborts_0x05030000() {
        let node = n(5);
        let init = SdoResponse::UploadInitiate {
            index: 0x1008,
            sub: 0,
            size: Some(14),
        };
        let bad_seg = SdoResponse::UploadSegment {
            toggle: true,
            last: false,
            len: 7,
            data: [1; 7],
        };
        let (mut bus, mut server) = scripted(&[init.frame(node), bad_seg.frame(node)]);
        let mut c = SdoClient::new(Duration::from_millis(200));
        let e = c.upload(&mut bus, node, 0x1008, 0).unwrap_err();
        assert_names_everything(&e, 5, "0x1008:00", AbortCode::TOGGLE_BIT_NOT_ALTERNATED);
        assert!(matches!(e, SdoError::Protocol { .. }));
        assert_eq!(
            last_abort(&mut server),
            Some(AbortCode::TOGGLE_BIT_NOT_ALTERNATED)
        );

        // Download side: the first segment response echoes the wrong toggle.
        let ack = SdoResponse::DownloadInitiate {
            index: 0x1008,
            sub: 0,
        };
        let bad = SdoResponse::DownloadSegment { toggle: true };
        let (mut bus, mut server) = scripted(&[ack.frame(node), bad.frame(node)]);
        let e = c.download(&mut bus, node, 0x1008, 0, &[0; 10]).unwrap_err();
        assert_names_everything(&e, 5, "0x1008:00", AbortCode::TOGGLE_BIT_NOT_ALTERNATED);
        assert_eq!(
            last_abort(&mut server),
            Some(AbortCode::TOGGLE_BIT_NOT_ALTERNATED)
        );
    }

    #[test]
    fn protocol_violations_send_the_matching_abort() {
        let node = n(6);
        let mut c = SdoClient::new(Duration::from_millis(200));
        // Wrong multiplexer echoed.
        let other = SdoResponse::UploadExpedited {
            index: 0x1001,
            sub: 0,
            size: Some(1),
            data: [0; 4],
        };
        let (mut bus, mut server) = scripted(&[other.frame(node)]);
        let e = c.upload(&mut bus, node, 0x1000, 0).unwrap_err();
        assert_names_everything(&e, 6, "0x1000:00", AbortCode::GENERAL_ERROR);
        assert_eq!(last_abort(&mut server), Some(AbortCode::GENERAL_ERROR));
        // Unexpected command: a download response to an upload.
        let wrong = SdoResponse::DownloadInitiate {
            index: 0x1000,
            sub: 0,
        };
        let (mut bus, mut server) = scripted(&[wrong.frame(node)]);
        let e = c.upload(&mut bus, node, 0x1000, 0).unwrap_err();
        assert_names_everything(&e, 6, "0x1000:00", AbortCode::COMMAND_SPECIFIER_INVALID);
        assert_eq!(
            last_abort(&mut server),
            Some(AbortCode::COMMAND_SPECIFIER_INVALID)
        );
        // A short frame on the response COB-ID.
        let short = Frame::new(0x586, &[0x60, 0, 0x10]).unwrap();
        let (mut bus, mut server) = scripted(&[short]);
        let e = c.download_u8(&mut bus, node, 0x1000, 0, 1).unwrap_err();
        assert_names_everything(&e, 6, "0x1000:00", AbortCode::COMMAND_SPECIFIER_INVALID);
        assert_eq!(
            last_abort(&mut server),
            Some(AbortCode::COMMAND_SPECIFIER_INVALID)
        );
        // More data than indicated.
        let init = SdoResponse::UploadInitiate {
            index: 0x1008,
            sub: 0,
            size: Some(3),
        };
        let seg = SdoResponse::UploadSegment {
            toggle: false,
            last: true,
            len: 7,
            data: [1; 7],
        };
        let (mut bus, mut server) = scripted(&[init.frame(node), seg.frame(node)]);
        let e = c.upload(&mut bus, node, 0x1008, 0).unwrap_err();
        assert_names_everything(&e, 6, "0x1008:00", AbortCode::LENGTH_TOO_HIGH);
        assert_eq!(last_abort(&mut server), Some(AbortCode::LENGTH_TOO_HIGH));
        // An upload past the client's limit.
        let big = SdoResponse::UploadInitiate {
            index: 0x1008,
            sub: 0,
            size: Some(1000),
        };
        let (mut bus, mut server) = scripted(&[big.frame(node)]);
        let mut small = SdoClient::default().with_max_upload_bytes(100);
        let e = small.upload(&mut bus, node, 0x1008, 0).unwrap_err();
        assert_names_everything(&e, 6, "0x1008:00", AbortCode::OUT_OF_MEMORY);
        assert_eq!(last_abort(&mut server), Some(AbortCode::OUT_OF_MEMORY));
    }

    #[test]
    fn frames_on_other_cob_ids_are_ignored_and_counted() {
        let node = n(7);
        let reply = SdoResponse::UploadExpedited {
            index: 0x1017,
            sub: 0,
            size: None,
            data: [0x34, 0x12, 0xAA, 0xBB],
        };
        let noise = [
            crate::canopen::nmt::heartbeat_frame(node, crate::canopen::nmt::NmtState::Operational),
            // Another node's SDO response.
            SdoResponse::Abort {
                index: 0x1017,
                sub: 0,
                code: AbortCode::GENERAL_ERROR,
            }
            .frame(n(8)),
            Frame::new(0x187, &[1, 2, 3]).unwrap(),
            reply.frame(node),
        ];
        let (mut bus, _server) = scripted(&noise);
        let mut c = SdoClient::default();
        // Size not indicated: a 16-bit read takes the first 2 of the 4 bytes.
        assert_eq!(c.upload_u16(&mut bus, node, 0x1017, 0), Ok(0x1234));
        assert_eq!(c.ignored_frames(), 3);
    }

    #[test]
    fn a_closed_bus_is_a_bus_error() {
        let node = n(8);
        let (mut bus, peer) = pair(4);
        drop(peer);
        let mut c = SdoClient::default();
        let e = c.upload(&mut bus, node, 0x1000, 0).unwrap_err();
        assert_eq!(
            e,
            SdoError::Bus {
                node,
                index: 0x1000,
                sub: 0,
                error: BusFailure::Send(SendError::Closed)
            }
        );
        assert_eq!(
            e.to_string(),
            "SDO node 8, object 0x1000:00: send failed: bus closed"
        );
        assert_eq!(e.abort_code(), None);
        assert_eq!(e.node(), node);
        assert_eq!(e.object(), (0x1000, 0));
    }
}
