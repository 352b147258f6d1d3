//! SDO (service data objects, CiA 301 §7.2.4): confirmed access to one object
//! dictionary entry, expedited (up to 4 bytes) or segmented. The client side is
//! for start-up and commissioning, off the real-time thread; the server side
//! answers for a simulated node.

pub mod abort;
pub mod client;
pub mod server;
pub mod wire;

pub use abort::AbortCode;
pub use client::{BusFailure, SdoClient, SdoError};
pub use server::SdoServer;
pub use wire::{SdoRequest, SdoResponse, WireError};

/// The object dictionary as an SDO server sees it: read and write one entry as
/// its little-endian bytes. Implemented by `od::ObjectDictionary`.
pub trait ObjectAccess {
    /// Copies the value of `index`/`sub` into `out` and returns its length in
    /// bytes; refuses with the abort code a server sends (object or sub-index
    /// does not exist, write-only, value longer than `out`).
    fn read(&self, index: u16, sub: u8, out: &mut [u8]) -> Result<usize, AbortCode>;
    /// Writes `data` into `index`/`sub`; refuses with the abort code a server
    /// sends (does not exist, read-only, length or range wrong).
    fn write(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), AbortCode>;
}

/// A small object store for the SDO tests (the real one is `od::ObjectDictionary`).
#[cfg(test)]
pub(crate) mod testing {
    use std::collections::BTreeMap;

    use super::{AbortCode, ObjectAccess};

    #[derive(Debug, Clone)]
    struct Entry {
        value: Vec<u8>,
        readable: bool,
        writable: bool,
        variable: bool,
    }

    /// Objects by (index, sub).
    #[derive(Debug, Clone, Default)]
    pub struct TestStore {
        entries: BTreeMap<(u16, u8), Entry>,
        /// Successful writes, in order.
        pub writes: Vec<(u16, u8, Vec<u8>)>,
    }

    impl TestStore {
        /// A fixed-length object, read-only or read-write.
        pub fn insert(&mut self, index: u16, sub: u8, value: &[u8], read_only: bool) {
            self.put(index, sub, value, true, !read_only, false);
        }

        /// A read-write object of any length (a visible or octet string, a domain).
        pub fn insert_variable(&mut self, index: u16, sub: u8, value: &[u8]) {
            self.put(index, sub, value, true, true, true);
        }

        /// A write-only fixed-length object.
        pub fn insert_write_only(&mut self, index: u16, sub: u8, value: &[u8]) {
            self.put(index, sub, value, false, true, false);
        }

        fn put(&mut self, index: u16, sub: u8, value: &[u8], r: bool, w: bool, var: bool) {
            self.entries.insert(
                (index, sub),
                Entry {
                    value: value.to_vec(),
                    readable: r,
                    writable: w,
                    variable: var,
                },
            );
        }

        /// The stored value.
        pub fn get(&self, index: u16, sub: u8) -> Option<&[u8]> {
            self.entries.get(&(index, sub)).map(|e| e.value.as_slice())
        }

        fn missing(&self, index: u16) -> AbortCode {
            if self.entries.keys().any(|&(i, _)| i == index) {
                AbortCode::SUB_INDEX_DOES_NOT_EXIST
            } else {
                AbortCode::OBJECT_DOES_NOT_EXIST
            }
        }
    }

    impl ObjectAccess for TestStore {
        fn read(&self, index: u16, sub: u8, out: &mut [u8]) -> Result<usize, AbortCode> {
            let e = self.entries.get(&(index, sub)).ok_or(self.missing(index))?;
            if !e.readable {
                return Err(AbortCode::READ_OF_WRITE_ONLY);
            }
            let n = e.value.len();
            if n > out.len() {
                return Err(AbortCode::OUT_OF_MEMORY);
            }
            out[..n].copy_from_slice(&e.value);
            Ok(n)
        }

        fn write(&mut self, index: u16, sub: u8, data: &[u8]) -> Result<(), AbortCode> {
            let missing = self.missing(index);
            let e = self.entries.get_mut(&(index, sub)).ok_or(missing)?;
            if !e.writable {
                return Err(AbortCode::WRITE_OF_READ_ONLY);
            }
            if !e.variable && data.len() != e.value.len() {
                return Err(AbortCode::LENGTH_MISMATCH);
            }
            e.value = data.to_vec();
            self.writes.push((index, sub, data.to_vec()));
            Ok(())
        }
    }
}
