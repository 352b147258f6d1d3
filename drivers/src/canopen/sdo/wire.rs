//! The SDO frame codec (CiA 301 §7.2.4.3): client requests and server
//! responses of the expedited and segmented transfers and the abort, as
//! values, to and from the always-8-byte frame. Decoding is total: any 8 bytes
//! give a value or a typed error, never a panic. Block transfers are
//! recognised and refused. No allocation.

use super::AbortCode;
use crate::canopen::{cob, NodeId};
use crate::protocol::Frame;

/// Bytes of data in an expedited transfer.
pub const EXPEDITED_MAX_BYTES: usize = 4;
/// Bytes of data in one segment.
pub const SEGMENT_MAX_BYTES: usize = 7;

/// Why 8 bytes (or a frame) are not an SDO request or response this codec handles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// SDO frames always carry 8 data bytes.
    #[error("SDO frame with {len} data bytes (expected 8)")]
    Length {
        /// The frame's data length.
        len: usize,
    },
    /// A block transfer command (not supported here).
    #[error("SDO block transfer (command byte {byte:#04X}) not supported")]
    BlockTransfer {
        /// The command byte.
        byte: u8,
    },
    /// A command specifier CiA 301 does not define for this direction.
    #[error("unknown SDO command specifier (command byte {byte:#04X})")]
    UnknownCommand {
        /// The command byte.
        byte: u8,
    },
}

impl WireError {
    /// The abort code a peer answers this with.
    pub const fn abort_code(&self) -> AbortCode {
        AbortCode::COMMAND_SPECIFIER_INVALID
    }
}

/// A client request (client to server, COB-ID 0x600 + node).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SdoRequest {
    /// Initiate download, expedited: the value travels in the request.
    DownloadExpedited {
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// Bytes of `data` that are valid (1..=4) when the size is indicated;
        /// `None`: not indicated (all 4 bytes sent, the server knows the size).
        size: Option<u8>,
        /// The value, little-endian; bytes past `size` are zero.
        data: [u8; 4],
    },
    /// Initiate download, segmented: segments follow.
    DownloadInitiate {
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// Total bytes to follow, when indicated.
        size: Option<u32>,
    },
    /// Download segment.
    DownloadSegment {
        /// Toggle bit (0 for the first segment, alternating).
        toggle: bool,
        /// No more segments follow.
        last: bool,
        /// Valid bytes in `data` (0..=7).
        len: u8,
        /// The segment data; bytes past `len` are zero.
        data: [u8; 7],
    },
    /// Initiate upload.
    UploadInitiate {
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
    },
    /// Upload segment request.
    UploadSegment {
        /// Toggle bit (0 for the first segment, alternating).
        toggle: bool,
    },
    /// Abort transfer.
    Abort {
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// Why.
        code: AbortCode,
    },
}

/// A server response (server to client, COB-ID 0x580 + node).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SdoResponse {
    /// Initiate upload response, expedited: the value travels in the response.
    UploadExpedited {
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// Bytes of `data` that are valid (1..=4) when the size is indicated;
        /// `None`: not indicated (4 bytes, the client knows the size).
        size: Option<u8>,
        /// The value, little-endian; bytes past `size` are zero.
        data: [u8; 4],
    },
    /// Initiate upload response, segmented: the client requests segments.
    UploadInitiate {
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// Total bytes to follow, when indicated.
        size: Option<u32>,
    },
    /// Upload segment response.
    UploadSegment {
        /// Toggle bit (echoes the request).
        toggle: bool,
        /// No more segments follow.
        last: bool,
        /// Valid bytes in `data` (0..=7).
        len: u8,
        /// The segment data; bytes past `len` are zero.
        data: [u8; 7],
    },
    /// Initiate download response.
    DownloadInitiate {
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
    },
    /// Download segment response.
    DownloadSegment {
        /// Toggle bit (echoes the request).
        toggle: bool,
    },
    /// Abort transfer.
    Abort {
        /// Object index.
        index: u16,
        /// Sub-index.
        sub: u8,
        /// Why.
        code: AbortCode,
    },
}

const TOGGLE: u8 = 0x10;
const LAST: u8 = 0x01;
const EXPEDITED: u8 = 0x02;
const SIZED: u8 = 0x01;

/// The multiplexer (index, sub-index) in bytes 1..4 of `bytes`; meaningful
/// for initiate and abort frames only.
pub fn multiplexer(bytes: &[u8; 8]) -> (u16, u8) {
    (u16::from_le_bytes([bytes[1], bytes[2]]), bytes[3])
}

/// The 8 bytes of `frame`, or [`WireError::Length`].
pub fn frame_bytes(frame: &Frame) -> Result<[u8; 8], WireError> {
    frame.data().try_into().map_err(|_| WireError::Length {
        len: frame.data().len(),
    })
}

fn with_mux(cs: u8, index: u16, sub: u8, tail: [u8; 4]) -> [u8; 8] {
    let i = index.to_le_bytes();
    [cs, i[0], i[1], sub, tail[0], tail[1], tail[2], tail[3]]
}

fn expedited_bytes(cs: u8, index: u16, sub: u8, size: Option<u8>, data: [u8; 4]) -> [u8; 8] {
    let (flags, data) = match size {
        Some(n) => {
            let n = n.clamp(1, 4);
            let mut d = [0u8; 4];
            d[..n as usize].copy_from_slice(&data[..n as usize]);
            (EXPEDITED | SIZED | ((4 - n) << 2), d)
        }
        None => (EXPEDITED, data),
    };
    with_mux(cs | flags, index, sub, data)
}

fn initiate_bytes(cs: u8, index: u16, sub: u8, size: Option<u32>) -> [u8; 8] {
    match size {
        Some(s) => with_mux(cs | SIZED, index, sub, s.to_le_bytes()),
        None => with_mux(cs, index, sub, [0; 4]),
    }
}

fn segment_bytes(cs: u8, toggle: bool, last: bool, len: u8, data: [u8; 7]) -> [u8; 8] {
    let len = len.min(7);
    let mut out = [0u8; 8];
    out[0] = cs | toggle_bit(toggle) | ((7 - len) << 1) | if last { LAST } else { 0 };
    out[1..1 + len as usize].copy_from_slice(&data[..len as usize]);
    out
}

fn toggle_bit(toggle: bool) -> u8 {
    if toggle {
        TOGGLE
    } else {
        0
    }
}

/// Decoded initiate fields shared by download requests and upload responses.
enum Initiate {
    Expedited(Option<u8>, [u8; 4]),
    Segmented(Option<u32>),
}

fn decode_initiate(b: &[u8; 8]) -> Initiate {
    let tail = [b[4], b[5], b[6], b[7]];
    match (b[0] & EXPEDITED != 0, b[0] & SIZED != 0) {
        (true, true) => {
            let n = 4 - ((b[0] >> 2) & 0x03);
            let mut d = [0u8; 4];
            d[..n as usize].copy_from_slice(&tail[..n as usize]);
            Initiate::Expedited(Some(n), d)
        }
        (true, false) => Initiate::Expedited(None, tail),
        (false, true) => Initiate::Segmented(Some(u32::from_le_bytes(tail))),
        (false, false) => Initiate::Segmented(None),
    }
}

fn decode_segment(b: &[u8; 8]) -> (bool, bool, u8, [u8; 7]) {
    let len = 7 - ((b[0] >> 1) & 0x07);
    let mut d = [0u8; 7];
    d[..len as usize].copy_from_slice(&b[1..1 + len as usize]);
    (b[0] & TOGGLE != 0, b[0] & LAST != 0, len, d)
}

fn abort_code(b: &[u8; 8]) -> AbortCode {
    AbortCode(u32::from_le_bytes([b[4], b[5], b[6], b[7]]))
}

impl SdoRequest {
    /// The 8 data bytes. Out-of-range sizes are clamped (expedited 1..=4,
    /// segment 0..=7); reserved bits and unused bytes are zero.
    pub fn to_bytes(&self) -> [u8; 8] {
        match *self {
            SdoRequest::DownloadExpedited {
                index,
                sub,
                size,
                data,
            } => expedited_bytes(0x20, index, sub, size, data),
            SdoRequest::DownloadInitiate { index, sub, size } => {
                initiate_bytes(0x20, index, sub, size)
            }
            SdoRequest::DownloadSegment {
                toggle,
                last,
                len,
                data,
            } => segment_bytes(0x00, toggle, last, len, data),
            SdoRequest::UploadInitiate { index, sub } => with_mux(0x40, index, sub, [0; 4]),
            SdoRequest::UploadSegment { toggle } => {
                [0x60 | toggle_bit(toggle), 0, 0, 0, 0, 0, 0, 0]
            }
            SdoRequest::Abort { index, sub, code } => {
                with_mux(0x80, index, sub, code.0.to_le_bytes())
            }
        }
    }

    /// The request frame to `node` (COB-ID 0x600 + node).
    pub fn frame(&self, node: NodeId) -> Frame {
        Frame::new(cob::sdo_rx(node), &self.to_bytes()).expect("an 8-byte frame on 0x6xx is valid")
    }

    /// Decodes 8 data bytes. Reserved bits are ignored.
    pub fn decode(b: &[u8; 8]) -> Result<SdoRequest, WireError> {
        let (index, sub) = multiplexer(b);
        Ok(match b[0] >> 5 {
            0 => {
                let (toggle, last, len, data) = decode_segment(b);
                SdoRequest::DownloadSegment {
                    toggle,
                    last,
                    len,
                    data,
                }
            }
            1 => match decode_initiate(b) {
                Initiate::Expedited(size, data) => SdoRequest::DownloadExpedited {
                    index,
                    sub,
                    size,
                    data,
                },
                Initiate::Segmented(size) => SdoRequest::DownloadInitiate { index, sub, size },
            },
            2 => SdoRequest::UploadInitiate { index, sub },
            3 => SdoRequest::UploadSegment {
                toggle: b[0] & TOGGLE != 0,
            },
            4 => SdoRequest::Abort {
                index,
                sub,
                code: abort_code(b),
            },
            5 | 6 => return Err(WireError::BlockTransfer { byte: b[0] }),
            _ => return Err(WireError::UnknownCommand { byte: b[0] }),
        })
    }

    /// Decodes a frame's data (refusing lengths other than 8; the COB-ID is not checked).
    pub fn from_frame(frame: &Frame) -> Result<SdoRequest, WireError> {
        SdoRequest::decode(&frame_bytes(frame)?)
    }
}

impl SdoResponse {
    /// The 8 data bytes. Out-of-range sizes are clamped (expedited 1..=4,
    /// segment 0..=7); reserved bits and unused bytes are zero.
    pub fn to_bytes(&self) -> [u8; 8] {
        match *self {
            SdoResponse::UploadExpedited {
                index,
                sub,
                size,
                data,
            } => expedited_bytes(0x40, index, sub, size, data),
            SdoResponse::UploadInitiate { index, sub, size } => {
                initiate_bytes(0x40, index, sub, size)
            }
            SdoResponse::UploadSegment {
                toggle,
                last,
                len,
                data,
            } => segment_bytes(0x00, toggle, last, len, data),
            SdoResponse::DownloadInitiate { index, sub } => with_mux(0x60, index, sub, [0; 4]),
            SdoResponse::DownloadSegment { toggle } => {
                [0x20 | toggle_bit(toggle), 0, 0, 0, 0, 0, 0, 0]
            }
            SdoResponse::Abort { index, sub, code } => {
                with_mux(0x80, index, sub, code.0.to_le_bytes())
            }
        }
    }

    /// The response frame of `node` (COB-ID 0x580 + node).
    pub fn frame(&self, node: NodeId) -> Frame {
        Frame::new(cob::sdo_tx(node), &self.to_bytes()).expect("an 8-byte frame on 0x5xx is valid")
    }

    /// Decodes 8 data bytes. Reserved bits are ignored.
    pub fn decode(b: &[u8; 8]) -> Result<SdoResponse, WireError> {
        let (index, sub) = multiplexer(b);
        Ok(match b[0] >> 5 {
            0 => {
                let (toggle, last, len, data) = decode_segment(b);
                SdoResponse::UploadSegment {
                    toggle,
                    last,
                    len,
                    data,
                }
            }
            1 => SdoResponse::DownloadSegment {
                toggle: b[0] & TOGGLE != 0,
            },
            2 => match decode_initiate(b) {
                Initiate::Expedited(size, data) => SdoResponse::UploadExpedited {
                    index,
                    sub,
                    size,
                    data,
                },
                Initiate::Segmented(size) => SdoResponse::UploadInitiate { index, sub, size },
            },
            3 => SdoResponse::DownloadInitiate { index, sub },
            4 => SdoResponse::Abort {
                index,
                sub,
                code: abort_code(b),
            },
            5 | 6 => return Err(WireError::BlockTransfer { byte: b[0] }),
            _ => return Err(WireError::UnknownCommand { byte: b[0] }),
        })
    }

    /// Decodes a frame's data (refusing lengths other than 8; the COB-ID is not checked).
    pub fn from_frame(frame: &Frame) -> Result<SdoResponse, WireError> {
        SdoResponse::decode(&frame_bytes(frame)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn n(id: u8) -> NodeId {
        NodeId::new(id).unwrap()
    }

    #[test]
    fn known_frames_match_cia_301() {
        // Upload 0x1000:00 from node 5.
        let f = SdoRequest::UploadInitiate {
            index: 0x1000,
            sub: 0,
        }
        .frame(n(5));
        assert_eq!(f.id(), 0x605);
        assert_eq!(f.data(), &[0x40, 0x00, 0x10, 0x00, 0, 0, 0, 0]);
        // Expedited upload response, 4 bytes: 0x43.
        let r = SdoResponse::UploadExpedited {
            index: 0x1000,
            sub: 0,
            size: Some(4),
            data: 0x0002_0192u32.to_le_bytes(),
        };
        let f = r.frame(n(5));
        assert_eq!(f.id(), 0x585);
        assert_eq!(f.data(), &[0x43, 0x00, 0x10, 0x00, 0x92, 0x01, 0x02, 0x00]);
        assert_eq!(SdoResponse::from_frame(&f), Ok(r));
        // Expedited download of 2 bytes: 0x2B; 1 byte: 0x2F.
        let d2 = SdoRequest::DownloadExpedited {
            index: 0x1017,
            sub: 0,
            size: Some(2),
            data: [0xE8, 0x03, 0, 0],
        };
        assert_eq!(d2.to_bytes(), [0x2B, 0x17, 0x10, 0x00, 0xE8, 0x03, 0, 0]);
        let d1 = SdoRequest::DownloadExpedited {
            index: 0x6060,
            sub: 0,
            size: Some(1),
            data: [8, 0xAA, 0xBB, 0xCC],
        };
        assert_eq!(d1.to_bytes(), [0x2F, 0x60, 0x60, 0x00, 8, 0, 0, 0]);
        // Segmented download initiate with size: 0x21; response 0x60.
        assert_eq!(
            SdoRequest::DownloadInitiate {
                index: 0x1008,
                sub: 0,
                size: Some(21)
            }
            .to_bytes(),
            [0x21, 0x08, 0x10, 0x00, 21, 0, 0, 0]
        );
        assert_eq!(
            SdoResponse::DownloadInitiate {
                index: 0x1008,
                sub: 0
            }
            .to_bytes()[0],
            0x60
        );
        // Last segment with 3 bytes, toggle 1: 0x10 | (4 << 1) | 1 = 0x19.
        let seg = SdoRequest::DownloadSegment {
            toggle: true,
            last: true,
            len: 3,
            data: [1, 2, 3, 0, 0, 0, 0],
        };
        assert_eq!(seg.to_bytes(), [0x19, 1, 2, 3, 0, 0, 0, 0]);
        // Upload segment request 0x60 / 0x70; download segment response 0x20 / 0x30.
        assert_eq!(
            SdoRequest::UploadSegment { toggle: true }.to_bytes()[0],
            0x70
        );
        assert_eq!(
            SdoResponse::DownloadSegment { toggle: false }.to_bytes()[0],
            0x20
        );
        // Abort: 0x80 with the code little-endian.
        assert_eq!(
            SdoResponse::Abort {
                index: 0x6041,
                sub: 0,
                code: AbortCode::WRITE_OF_READ_ONLY
            }
            .to_bytes(),
            [0x80, 0x41, 0x60, 0x00, 0x02, 0x00, 0x01, 0x06]
        );
    }

    #[test]
    fn other_lengths_and_block_or_unknown_commands_are_refused() {
        for len in 0..8usize {
            let f = Frame::new(0x605, &[0x40; 8][..len]).unwrap();
            assert_eq!(SdoRequest::from_frame(&f), Err(WireError::Length { len }));
            assert_eq!(SdoResponse::from_frame(&f), Err(WireError::Length { len }));
        }
        assert_eq!(
            SdoRequest::decode(&[0xC0, 0, 0, 0, 0, 0, 0, 0]),
            Err(WireError::BlockTransfer { byte: 0xC0 })
        );
        assert_eq!(
            SdoResponse::decode(&[0xA4, 0, 0, 0, 0, 0, 0, 0]),
            Err(WireError::BlockTransfer { byte: 0xA4 })
        );
        assert_eq!(
            SdoRequest::decode(&[0xE0, 0, 0, 0, 0, 0, 0, 0]),
            Err(WireError::UnknownCommand { byte: 0xE0 })
        );
    }

    fn mux() -> impl Strategy<Value = (u16, u8)> {
        (any::<u16>(), any::<u8>())
    }

    fn request() -> impl Strategy<Value = SdoRequest> {
        prop_oneof![
            (mux(), 1u8..=4, any::<[u8; 4]>()).prop_map(|((index, sub), n, mut data)| {
                data[n as usize..].fill(0);
                SdoRequest::DownloadExpedited {
                    index,
                    sub,
                    size: Some(n),
                    data,
                }
            }),
            (mux(), any::<[u8; 4]>()).prop_map(|((index, sub), data)| {
                SdoRequest::DownloadExpedited {
                    index,
                    sub,
                    size: None,
                    data,
                }
            }),
            (mux(), any::<Option<u32>>())
                .prop_map(|((index, sub), size)| SdoRequest::DownloadInitiate { index, sub, size }),
            (any::<bool>(), any::<bool>(), 0u8..=7, any::<[u8; 7]>()).prop_map(
                |(toggle, last, len, mut data)| {
                    data[len as usize..].fill(0);
                    SdoRequest::DownloadSegment {
                        toggle,
                        last,
                        len,
                        data,
                    }
                }
            ),
            mux().prop_map(|(index, sub)| SdoRequest::UploadInitiate { index, sub }),
            any::<bool>().prop_map(|toggle| SdoRequest::UploadSegment { toggle }),
            (mux(), any::<u32>()).prop_map(|((index, sub), c)| SdoRequest::Abort {
                index,
                sub,
                code: AbortCode(c)
            }),
        ]
    }

    fn response() -> impl Strategy<Value = SdoResponse> {
        prop_oneof![
            (mux(), 1u8..=4, any::<[u8; 4]>()).prop_map(|((index, sub), n, mut data)| {
                data[n as usize..].fill(0);
                SdoResponse::UploadExpedited {
                    index,
                    sub,
                    size: Some(n),
                    data,
                }
            }),
            (mux(), any::<[u8; 4]>()).prop_map(|((index, sub), data)| {
                SdoResponse::UploadExpedited {
                    index,
                    sub,
                    size: None,
                    data,
                }
            }),
            (mux(), any::<Option<u32>>())
                .prop_map(|((index, sub), size)| SdoResponse::UploadInitiate { index, sub, size }),
            (any::<bool>(), any::<bool>(), 0u8..=7, any::<[u8; 7]>()).prop_map(
                |(toggle, last, len, mut data)| {
                    data[len as usize..].fill(0);
                    SdoResponse::UploadSegment {
                        toggle,
                        last,
                        len,
                        data,
                    }
                }
            ),
            mux().prop_map(|(index, sub)| SdoResponse::DownloadInitiate { index, sub }),
            any::<bool>().prop_map(|toggle| SdoResponse::DownloadSegment { toggle }),
            (mux(), any::<u32>()).prop_map(|((index, sub), c)| SdoResponse::Abort {
                index,
                sub,
                code: AbortCode(c)
            }),
        ]
    }

    proptest! {
        #[test]
        fn any_8_bytes_decode_to_a_value_or_an_error(b in any::<[u8; 8]>()) {
            // Total: no panic; a decoded value re-encodes to bytes that decode to it again.
            if let Ok(r) = SdoRequest::decode(&b) {
                prop_assert_eq!(SdoRequest::decode(&r.to_bytes()), Ok(r));
            }
            if let Ok(r) = SdoResponse::decode(&b) {
                prop_assert_eq!(SdoResponse::decode(&r.to_bytes()), Ok(r));
            }
        }

        #[test]
        fn any_frame_decodes_without_panicking(id in 0u16..0x800, data in proptest::collection::vec(any::<u8>(), 0..=8)) {
            let f = Frame::new(id, &data).unwrap();
            let req = SdoRequest::from_frame(&f);
            let resp = SdoResponse::from_frame(&f);
            if data.len() != 8 {
                prop_assert_eq!(req, Err(WireError::Length { len: data.len() }));
                prop_assert_eq!(resp, Err(WireError::Length { len: data.len() }));
            }
        }

        #[test]
        fn requests_round_trip(r in request()) {
            prop_assert_eq!(SdoRequest::decode(&r.to_bytes()), Ok(r));
            prop_assert_eq!(SdoRequest::from_frame(&r.frame(n(9))), Ok(r));
        }

        #[test]
        fn responses_round_trip(r in response()) {
            prop_assert_eq!(SdoResponse::decode(&r.to_bytes()), Ok(r));
            prop_assert_eq!(SdoResponse::from_frame(&r.frame(n(9))), Ok(r));
        }
    }
}
