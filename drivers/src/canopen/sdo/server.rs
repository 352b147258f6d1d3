//! The SDO server of a simulated node: one request frame in, at most one
//! response frame out, expedited and segmented in both directions, served from
//! any [`ObjectAccess`]. A fixed internal buffer ([`SERVER_BUFFER_BYTES`])
//! holds a segmented value, so no request allocates.

use super::wire::{self, SdoRequest, SdoResponse, EXPEDITED_MAX_BYTES, SEGMENT_MAX_BYTES};
use super::{AbortCode, ObjectAccess};
use crate::canopen::{cob, NodeId};
use crate::protocol::Frame;

/// Largest value (bytes) the server transfers; longer ones abort.
pub const SERVER_BUFFER_BYTES: usize = 256;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Transfer {
    Idle,
    Download {
        index: u16,
        sub: u8,
        size: Option<u32>,
        received: usize,
        toggle: bool,
    },
    Upload {
        index: u16,
        sub: u8,
        len: usize,
        sent: usize,
        toggle: bool,
    },
}

/// The SDO server of one node (requests on 0x600 + node, responses on 0x580 + node).
#[derive(Debug, Clone)]
pub struct SdoServer {
    node: NodeId,
    transfer: Transfer,
    buf: [u8; SERVER_BUFFER_BYTES],
    aborts_sent: u64,
}

impl SdoServer {
    /// The server of `node`, idle.
    pub fn new(node: NodeId) -> SdoServer {
        SdoServer {
            node,
            transfer: Transfer::Idle,
            buf: [0; SERVER_BUFFER_BYTES],
            aborts_sent: 0,
        }
    }

    /// The node it serves.
    pub fn node(&self) -> NodeId {
        self.node
    }

    /// True while a segmented transfer is under way.
    pub fn busy(&self) -> bool {
        self.transfer != Transfer::Idle
    }

    /// Drops a transfer under way (e.g. on NMT reset communication).
    pub fn reset(&mut self) {
        self.transfer = Transfer::Idle;
    }

    /// How many aborts the server has sent.
    pub fn aborts_sent(&self) -> u64 {
        self.aborts_sent
    }

    /// Handles one received frame: the response to send, or `None` for frames
    /// on other COB-IDs and for a client's abort. A new initiate request drops
    /// any transfer under way. A segmented download reaches `store` only once
    /// complete.
    pub fn handle(&mut self, store: &mut dyn ObjectAccess, request: &Frame) -> Option<Frame> {
        if request.id() != cob::sdo_rx(self.node) {
            return None;
        }
        let response = match wire::frame_bytes(request) {
            Err(e) => self.abort_current(e.abort_code()),
            Ok(bytes) => match SdoRequest::decode(&bytes) {
                Err(e) => {
                    let (index, sub) = wire::multiplexer(&bytes);
                    self.abort(index, sub, e.abort_code())
                }
                Ok(req) => self.serve(store, req)?,
            },
        };
        Some(response.frame(self.node))
    }

    fn abort(&mut self, index: u16, sub: u8, code: AbortCode) -> SdoResponse {
        self.transfer = Transfer::Idle;
        self.aborts_sent += 1;
        SdoResponse::Abort { index, sub, code }
    }

    fn abort_current(&mut self, code: AbortCode) -> SdoResponse {
        let (index, sub) = match self.transfer {
            Transfer::Idle => (0, 0),
            Transfer::Download { index, sub, .. } | Transfer::Upload { index, sub, .. } => {
                (index, sub)
            }
        };
        self.abort(index, sub, code)
    }

    fn serve(&mut self, store: &mut dyn ObjectAccess, req: SdoRequest) -> Option<SdoResponse> {
        Some(match req {
            SdoRequest::Abort { .. } => {
                self.transfer = Transfer::Idle;
                return None;
            }
            SdoRequest::UploadInitiate { index, sub } => self.upload_initiate(store, index, sub),
            SdoRequest::UploadSegment { toggle } => self.upload_segment(toggle),
            SdoRequest::DownloadExpedited {
                index,
                sub,
                size,
                data,
            } => self.download_expedited(store, index, sub, size, data),
            SdoRequest::DownloadInitiate { index, sub, size } => {
                self.download_initiate(store, index, sub, size)
            }
            SdoRequest::DownloadSegment {
                toggle,
                last,
                len,
                data,
            } => self.download_segment(store, toggle, last, len, data),
        })
    }

    fn upload_initiate(
        &mut self,
        store: &mut dyn ObjectAccess,
        index: u16,
        sub: u8,
    ) -> SdoResponse {
        self.transfer = Transfer::Idle;
        let len = match store.read(index, sub, &mut self.buf) {
            Ok(len) if len > SERVER_BUFFER_BYTES => {
                return self.abort(index, sub, AbortCode::OUT_OF_MEMORY)
            }
            Ok(len) => len,
            Err(code) => return self.abort(index, sub, code),
        };
        if (1..=EXPEDITED_MAX_BYTES).contains(&len) {
            let mut data = [0u8; 4];
            data[..len].copy_from_slice(&self.buf[..len]);
            return SdoResponse::UploadExpedited {
                index,
                sub,
                size: Some(len as u8),
                data,
            };
        }
        // Empty values go segmented too: expedited cannot say "0 bytes".
        self.transfer = Transfer::Upload {
            index,
            sub,
            len,
            sent: 0,
            toggle: false,
        };
        SdoResponse::UploadInitiate {
            index,
            sub,
            size: Some(len as u32),
        }
    }

    fn upload_segment(&mut self, toggle: bool) -> SdoResponse {
        let Transfer::Upload {
            index,
            sub,
            len,
            sent,
            toggle: expected,
        } = self.transfer
        else {
            return self.abort_current(AbortCode::COMMAND_SPECIFIER_INVALID);
        };
        if toggle != expected {
            return self.abort(index, sub, AbortCode::TOGGLE_BIT_NOT_ALTERNATED);
        }
        let n = (len - sent).min(SEGMENT_MAX_BYTES);
        let mut data = [0u8; 7];
        data[..n].copy_from_slice(&self.buf[sent..sent + n]);
        let last = sent + n == len;
        self.transfer = if last {
            Transfer::Idle
        } else {
            Transfer::Upload {
                index,
                sub,
                len,
                sent: sent + n,
                toggle: !toggle,
            }
        };
        SdoResponse::UploadSegment {
            toggle,
            last,
            len: n as u8,
            data,
        }
    }

    fn download_expedited(
        &mut self,
        store: &mut dyn ObjectAccess,
        index: u16,
        sub: u8,
        size: Option<u8>,
        data: [u8; 4],
    ) -> SdoResponse {
        self.transfer = Transfer::Idle;
        let len = match size {
            Some(n) => n as usize,
            // Size not indicated: the object's own length when it reads, else 4.
            None => match store.read(index, sub, &mut self.buf) {
                Ok(n) if (1..=EXPEDITED_MAX_BYTES).contains(&n) => n,
                _ => EXPEDITED_MAX_BYTES,
            },
        };
        match store.write(index, sub, &data[..len]) {
            Ok(()) => SdoResponse::DownloadInitiate { index, sub },
            Err(code) => self.abort(index, sub, code),
        }
    }

    fn download_initiate(
        &mut self,
        store: &mut dyn ObjectAccess,
        index: u16,
        sub: u8,
        size: Option<u32>,
    ) -> SdoResponse {
        self.transfer = Transfer::Idle;
        if size.is_some_and(|s| s as usize > SERVER_BUFFER_BYTES) {
            return self.abort(index, sub, AbortCode::OUT_OF_MEMORY);
        }
        // Refuse a missing object now rather than after all segments.
        if let Err(
            code @ (AbortCode::OBJECT_DOES_NOT_EXIST | AbortCode::SUB_INDEX_DOES_NOT_EXIST),
        ) = store.read(index, sub, &mut self.buf)
        {
            return self.abort(index, sub, code);
        }
        self.transfer = Transfer::Download {
            index,
            sub,
            size,
            received: 0,
            toggle: false,
        };
        SdoResponse::DownloadInitiate { index, sub }
    }

    fn download_segment(
        &mut self,
        store: &mut dyn ObjectAccess,
        toggle: bool,
        last: bool,
        len: u8,
        data: [u8; 7],
    ) -> SdoResponse {
        let Transfer::Download {
            index,
            sub,
            size,
            received,
            toggle: expected,
        } = self.transfer
        else {
            return self.abort_current(AbortCode::COMMAND_SPECIFIER_INVALID);
        };
        if toggle != expected {
            return self.abort(index, sub, AbortCode::TOGGLE_BIT_NOT_ALTERNATED);
        }
        let len = len as usize;
        let total = received + len;
        if size.is_some_and(|s| total > s as usize) {
            return self.abort(index, sub, AbortCode::LENGTH_TOO_HIGH);
        }
        if total > SERVER_BUFFER_BYTES {
            return self.abort(index, sub, AbortCode::OUT_OF_MEMORY);
        }
        self.buf[received..total].copy_from_slice(&data[..len]);
        if !last {
            self.transfer = Transfer::Download {
                index,
                sub,
                size,
                received: total,
                toggle: !toggle,
            };
            return SdoResponse::DownloadSegment { toggle };
        }
        self.transfer = Transfer::Idle;
        if size.is_some_and(|s| total < s as usize) {
            return self.abort(index, sub, AbortCode::LENGTH_TOO_LOW);
        }
        match store.write(index, sub, &self.buf[..total]) {
            Ok(()) => SdoResponse::DownloadSegment { toggle },
            Err(code) => self.abort(index, sub, code),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::testing::TestStore;
    use super::*;

    fn n(id: u8) -> NodeId {
        NodeId::new(id).unwrap()
    }

    fn ask(server: &mut SdoServer, store: &mut TestStore, req: SdoRequest) -> SdoResponse {
        let f = server
            .handle(store, &req.frame(server.node()))
            .expect("a response");
        assert_eq!(f.id(), cob::sdo_tx(server.node()));
        SdoResponse::from_frame(&f).unwrap()
    }

    fn abort_of(r: SdoResponse) -> AbortCode {
        match r {
            SdoResponse::Abort { code, .. } => code,
            other => panic!("expected an abort, got {other:?}"),
        }
    }

    #[test]
    fn expedited_upload_and_download() {
        let mut store = TestStore::default();
        store.insert(0x1000, 0, &0x0002_0192u32.to_le_bytes(), true);
        store.insert(0x6060, 0, &[0], false);
        let mut s = SdoServer::new(n(4));
        assert_eq!(
            ask(
                &mut s,
                &mut store,
                SdoRequest::UploadInitiate {
                    index: 0x1000,
                    sub: 0
                }
            ),
            SdoResponse::UploadExpedited {
                index: 0x1000,
                sub: 0,
                size: Some(4),
                data: [0x92, 0x01, 0x02, 0x00]
            }
        );
        assert_eq!(
            ask(
                &mut s,
                &mut store,
                SdoRequest::DownloadExpedited {
                    index: 0x6060,
                    sub: 0,
                    size: Some(1),
                    data: [8, 0, 0, 0]
                }
            ),
            SdoResponse::DownloadInitiate {
                index: 0x6060,
                sub: 0
            }
        );
        assert_eq!(store.get(0x6060, 0), Some(&[8u8][..]));
        // Size not indicated: the object's length is used.
        ask(
            &mut s,
            &mut store,
            SdoRequest::DownloadExpedited {
                index: 0x6060,
                sub: 0,
                size: None,
                data: [3, 9, 9, 9],
            },
        );
        assert_eq!(store.get(0x6060, 0), Some(&[3u8][..]));
    }

    #[test]
    fn other_cob_ids_and_client_aborts_get_no_response() {
        let mut store = TestStore::default();
        let mut s = SdoServer::new(n(4));
        let req = SdoRequest::UploadInitiate { index: 0, sub: 0 };
        assert_eq!(s.handle(&mut store, &req.frame(n(5))), None);
        let mut wrong = req.frame(n(4));
        wrong = Frame::new(0x584, wrong.data()).unwrap();
        assert_eq!(s.handle(&mut store, &wrong), None);
        let abort = SdoRequest::Abort {
            index: 0,
            sub: 0,
            code: AbortCode::GENERAL_ERROR,
        };
        assert_eq!(s.handle(&mut store, &abort.frame(n(4))), None);
    }

    #[test]
    fn segmented_upload_toggles_and_ends_with_the_last_flag() {
        let mut store = TestStore::default();
        let text = b"hisrig simulated axis";
        store.insert(0x1008, 0, text, true);
        let mut s = SdoServer::new(n(1));
        assert_eq!(
            ask(
                &mut s,
                &mut store,
                SdoRequest::UploadInitiate {
                    index: 0x1008,
                    sub: 0
                }
            ),
            SdoResponse::UploadInitiate {
                index: 0x1008,
                sub: 0,
                size: Some(21)
            }
        );
        let mut got = Vec::new();
        let mut toggle = false;
        loop {
            match ask(&mut s, &mut store, SdoRequest::UploadSegment { toggle }) {
                SdoResponse::UploadSegment {
                    toggle: t,
                    last,
                    len,
                    data,
                } => {
                    assert_eq!(t, toggle);
                    got.extend_from_slice(&data[..len as usize]);
                    if last {
                        break;
                    }
                }
                other => panic!("{other:?}"),
            }
            toggle = !toggle;
        }
        assert_eq!(got, text);
        assert!(!s.busy());
        // A segment request now is out of place.
        assert_eq!(
            abort_of(ask(
                &mut s,
                &mut store,
                SdoRequest::UploadSegment { toggle: false }
            )),
            AbortCode::COMMAND_SPECIFIER_INVALID
        );
    }

    #[test]
    fn toggle_errors_abort_0x05030000() {
        let mut store = TestStore::default();
        store.insert(0x1008, 0, &[b'x'; 20], false);
        let mut s = SdoServer::new(n(1));
        ask(
            &mut s,
            &mut store,
            SdoRequest::UploadInitiate {
                index: 0x1008,
                sub: 0,
            },
        );
        let r = ask(
            &mut s,
            &mut store,
            SdoRequest::UploadSegment { toggle: true },
        );
        assert_eq!(
            r,
            SdoResponse::Abort {
                index: 0x1008,
                sub: 0,
                code: AbortCode::TOGGLE_BIT_NOT_ALTERNATED
            }
        );
        assert!(!s.busy());
        ask(
            &mut s,
            &mut store,
            SdoRequest::DownloadInitiate {
                index: 0x1008,
                sub: 0,
                size: Some(14),
            },
        );
        let seg = |toggle| SdoRequest::DownloadSegment {
            toggle,
            last: false,
            len: 7,
            data: [b'y'; 7],
        };
        assert_eq!(
            ask(&mut s, &mut store, seg(false)),
            SdoResponse::DownloadSegment { toggle: false }
        );
        assert_eq!(
            abort_of(ask(&mut s, &mut store, seg(false))),
            AbortCode::TOGGLE_BIT_NOT_ALTERNATED
        );
        assert_eq!(
            store.get(0x1008, 0),
            Some(&[b'x'; 20][..]),
            "nothing written"
        );
        assert_eq!(s.aborts_sent(), 2);
    }

    #[test]
    fn segmented_download_writes_only_when_complete() {
        let mut store = TestStore::default();
        store.insert(0x2000, 0, &[0; 10], false);
        let mut s = SdoServer::new(n(1));
        ask(
            &mut s,
            &mut store,
            SdoRequest::DownloadInitiate {
                index: 0x2000,
                sub: 0,
                size: Some(10),
            },
        );
        let r = ask(
            &mut s,
            &mut store,
            SdoRequest::DownloadSegment {
                toggle: false,
                last: false,
                len: 7,
                data: [1, 2, 3, 4, 5, 6, 7],
            },
        );
        assert_eq!(r, SdoResponse::DownloadSegment { toggle: false });
        assert_eq!(store.get(0x2000, 0), Some(&[0u8; 10][..]));
        assert!(s.busy());
        let r = ask(
            &mut s,
            &mut store,
            SdoRequest::DownloadSegment {
                toggle: true,
                last: true,
                len: 3,
                data: [8, 9, 10, 0, 0, 0, 0],
            },
        );
        assert_eq!(r, SdoResponse::DownloadSegment { toggle: true });
        assert_eq!(
            store.get(0x2000, 0),
            Some(&[1u8, 2, 3, 4, 5, 6, 7, 8, 9, 10][..])
        );
        assert!(!s.busy());
    }

    #[test]
    fn bad_requests_abort_with_the_matching_code() {
        let mut store = TestStore::default();
        store.insert(0x1000, 0, &[1, 2, 3, 4], true);
        store.insert(0x1008, 0, &[b'a'; 300], true);
        store.insert(0x2000, 0, &[0; 2], false);
        let mut s = SdoServer::new(n(1));
        let up = |index, sub| SdoRequest::UploadInitiate { index, sub };
        assert_eq!(
            abort_of(ask(&mut s, &mut store, up(0x1234, 0))),
            AbortCode::OBJECT_DOES_NOT_EXIST
        );
        assert_eq!(
            abort_of(ask(&mut s, &mut store, up(0x1000, 1))),
            AbortCode::SUB_INDEX_DOES_NOT_EXIST
        );
        // Longer than the buffer: the store refuses.
        assert_eq!(
            abort_of(ask(&mut s, &mut store, up(0x1008, 0))),
            AbortCode::OUT_OF_MEMORY
        );
        let exp = |index, data: &[u8]| {
            let mut d = [0u8; 4];
            d[..data.len()].copy_from_slice(data);
            SdoRequest::DownloadExpedited {
                index,
                sub: 0,
                size: Some(data.len() as u8),
                data: d,
            }
        };
        assert_eq!(
            abort_of(ask(&mut s, &mut store, exp(0x1000, &[1, 2, 3, 4]))),
            AbortCode::WRITE_OF_READ_ONLY
        );
        assert_eq!(
            abort_of(ask(&mut s, &mut store, exp(0x2000, &[1, 2, 3]))),
            AbortCode::LENGTH_MISMATCH
        );
        // Segmented downloads: too long announced, missing object, too many or too few bytes.
        let init = |index, size| SdoRequest::DownloadInitiate {
            index,
            sub: 0,
            size,
        };
        assert_eq!(
            abort_of(ask(&mut s, &mut store, init(0x2000, Some(257)))),
            AbortCode::OUT_OF_MEMORY
        );
        assert_eq!(
            abort_of(ask(&mut s, &mut store, init(0x4444, Some(8)))),
            AbortCode::OBJECT_DOES_NOT_EXIST
        );
        let seg = |toggle, last, len| SdoRequest::DownloadSegment {
            toggle,
            last,
            len,
            data: [0; 7],
        };
        ask(&mut s, &mut store, init(0x2000, Some(5)));
        assert_eq!(
            abort_of(ask(&mut s, &mut store, seg(false, false, 7))),
            AbortCode::LENGTH_TOO_HIGH
        );
        ask(&mut s, &mut store, init(0x2000, Some(9)));
        assert_eq!(
            abort_of(ask(&mut s, &mut store, seg(false, true, 7))),
            AbortCode::LENGTH_TOO_LOW
        );
        // No size indicated: past the buffer is out of memory.
        ask(&mut s, &mut store, init(0x2000, None));
        let mut toggle = false;
        let mut last = None;
        for _ in 0..40 {
            let r = ask(&mut s, &mut store, seg(toggle, false, 7));
            if let SdoResponse::Abort { code, .. } = r {
                last = Some(code);
                break;
            }
            toggle = !toggle;
        }
        assert_eq!(last, Some(AbortCode::OUT_OF_MEMORY));
        // The store's own length check at the end of a segmented download.
        ask(&mut s, &mut store, init(0x2000, Some(7)));
        assert_eq!(
            abort_of(ask(&mut s, &mut store, seg(false, true, 7))),
            AbortCode::LENGTH_MISMATCH
        );
        // Segments out of place, block transfers, unknown commands, short frames.
        assert_eq!(
            abort_of(ask(&mut s, &mut store, seg(false, true, 1))),
            AbortCode::COMMAND_SPECIFIER_INVALID
        );
        for raw in [
            [0xC0u8, 0x00, 0x10, 0, 0, 0, 0, 0],
            [0xE0, 0x00, 0x10, 0, 0, 0, 0, 0],
        ] {
            let f = Frame::new(0x601, &raw).unwrap();
            let r = SdoResponse::from_frame(&s.handle(&mut store, &f).unwrap()).unwrap();
            assert_eq!(
                r,
                SdoResponse::Abort {
                    index: 0x1000,
                    sub: 0,
                    code: AbortCode::COMMAND_SPECIFIER_INVALID
                }
            );
        }
        let short = Frame::new(0x601, &[0x40, 0, 0x10]).unwrap();
        let r = SdoResponse::from_frame(&s.handle(&mut store, &short).unwrap()).unwrap();
        assert_eq!(abort_of(r), AbortCode::COMMAND_SPECIFIER_INVALID);
    }

    #[test]
    fn empty_values_upload_as_one_empty_segment() {
        let mut store = TestStore::default();
        store.insert(0x1009, 0, &[], true);
        let mut s = SdoServer::new(n(1));
        assert_eq!(
            ask(
                &mut s,
                &mut store,
                SdoRequest::UploadInitiate {
                    index: 0x1009,
                    sub: 0
                }
            ),
            SdoResponse::UploadInitiate {
                index: 0x1009,
                sub: 0,
                size: Some(0)
            }
        );
        assert_eq!(
            ask(
                &mut s,
                &mut store,
                SdoRequest::UploadSegment { toggle: false }
            ),
            SdoResponse::UploadSegment {
                toggle: false,
                last: true,
                len: 0,
                data: [0; 7]
            }
        );
    }

    #[test]
    fn a_new_initiate_replaces_a_transfer_under_way() {
        let mut store = TestStore::default();
        store.insert(0x1008, 0, &[b'z'; 30], true);
        store.insert(0x1000, 0, &[1, 0, 0, 0], true);
        let mut s = SdoServer::new(n(1));
        ask(
            &mut s,
            &mut store,
            SdoRequest::UploadInitiate {
                index: 0x1008,
                sub: 0,
            },
        );
        assert!(s.busy());
        assert!(matches!(
            ask(
                &mut s,
                &mut store,
                SdoRequest::UploadInitiate {
                    index: 0x1000,
                    sub: 0
                }
            ),
            SdoResponse::UploadExpedited { index: 0x1000, .. }
        ));
        assert!(!s.busy());
    }

    /// A store with one variable-length object 0x2000:00, no allocation.
    struct FixedStore {
        value: [u8; 64],
        len: usize,
    }

    impl ObjectAccess for FixedStore {
        fn read(&self, index: u16, sub: u8, out: &mut [u8]) -> Result<usize, AbortCode> {
            if (index, sub) != (0x2000, 0) {
                return Err(AbortCode::OBJECT_DOES_NOT_EXIST);
            }
            out[..self.len].copy_from_slice(&self.value[..self.len]);
            Ok(self.len)
        }
        fn write(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), AbortCode> {
            if (index, sub) != (0x2000, 0) {
                return Err(AbortCode::OBJECT_DOES_NOT_EXIST);
            }
            if data.len() > self.value.len() {
                return Err(AbortCode::LENGTH_TOO_HIGH);
            }
            self.value[..data.len()].copy_from_slice(data);
            self.len = data.len();
            Ok(())
        }
    }

    #[test]
    fn serving_requests_does_not_allocate() {
        let node = n(1);
        let mut store = FixedStore {
            value: [0; 64],
            len: 0,
        };
        let mut s = SdoServer::new(node);
        let before = hisrig_alloc_count::count();
        // Segmented download of 20 bytes, segmented upload, expedited both ways, an abort.
        let mut step = |req: SdoRequest| s.handle(&mut store, &req.frame(node));
        step(SdoRequest::DownloadInitiate {
            index: 0x2000,
            sub: 0,
            size: Some(20),
        });
        for (i, last) in [(0, false), (1, false), (2, true)] {
            step(SdoRequest::DownloadSegment {
                toggle: i % 2 == 1,
                last,
                len: if last { 6 } else { 7 },
                data: [i as u8; 7],
            });
        }
        step(SdoRequest::UploadInitiate {
            index: 0x2000,
            sub: 0,
        });
        for i in 0..3 {
            step(SdoRequest::UploadSegment { toggle: i % 2 == 1 });
        }
        step(SdoRequest::DownloadExpedited {
            index: 0x2000,
            sub: 0,
            size: Some(2),
            data: [1, 2, 0, 0],
        });
        step(SdoRequest::UploadInitiate {
            index: 0x2000,
            sub: 0,
        });
        step(SdoRequest::UploadInitiate {
            index: 0x3000,
            sub: 0,
        });
        assert_eq!(hisrig_alloc_count::count(), before);
        assert_eq!(store.len, 2);
    }
}
