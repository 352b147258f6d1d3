//! A classical CAN data frame as the protocol sees it, independent of any transport.

/// Largest classical CAN payload (bytes).
pub const MAX_DLC: usize = 8;

/// A classical CAN 2.0A data frame: 11-bit identifier, 0-8 data bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Frame {
    id: u16,
    len: u8,
    data: [u8; MAX_DLC],
}

impl Frame {
    /// A frame with identifier `id` (11 bits) and `data` (at most 8 bytes); `None`
    /// when either does not fit a classical standard frame.
    pub fn new(id: u16, data: &[u8]) -> Option<Frame> {
        if id > 0x7FF || data.len() > MAX_DLC {
            return None;
        }
        let mut buf = [0u8; MAX_DLC];
        buf[..data.len()].copy_from_slice(data);
        Some(Frame {
            id,
            len: data.len() as u8,
            data: buf,
        })
    }

    /// The 11-bit identifier.
    pub fn id(&self) -> u16 {
        self.id
    }

    /// The payload.
    pub fn data(&self) -> &[u8] {
        &self.data[..self.len as usize]
    }

    /// The payload, mutable (for fault injection and tests).
    pub fn data_mut(&mut self) -> &mut [u8] {
        &mut self.data[..self.len as usize]
    }
}
