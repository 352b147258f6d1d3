//! An in-memory bus between two endpoints, for in-process controller and device.
//!
//! Each direction is a wait-free single-producer single-consumer ring buffer
//! (`rtrb`), so a real-time loop can send and receive without locking or
//! allocating. Like CAN, a full queue drops the frame and says so.

use std::time::{Duration, Instant, SystemTime};

use rtrb::{Consumer, Producer, RingBuffer};

use super::{BusEvent, Received, RecvError, SendError, Transport};
use crate::protocol::Frame;

/// One end of an in-memory bus.
pub struct MemoryPort {
    tx: Producer<Received>,
    rx: Consumer<Received>,
}

/// Two connected endpoints; each holds up to `capacity` frames in flight per direction.
pub fn pair(capacity: usize) -> (MemoryPort, MemoryPort) {
    let (a_tx, b_rx) = RingBuffer::new(capacity);
    let (b_tx, a_rx) = RingBuffer::new(capacity);
    (
        MemoryPort { tx: a_tx, rx: a_rx },
        MemoryPort { tx: b_tx, rx: b_rx },
    )
}

impl Transport for MemoryPort {
    fn send(&mut self, frame: &Frame) -> Result<(), SendError> {
        if self.tx.is_abandoned() {
            return Err(SendError::Closed);
        }
        self.tx
            .push(Received {
                frame: *frame,
                timestamp: SystemTime::now(),
            })
            .map_err(|_| SendError::QueueFull)
    }

    fn try_recv(&mut self) -> Result<Option<BusEvent>, RecvError> {
        match self.rx.pop() {
            Ok(r) => Ok(Some(BusEvent::Frame(r))),
            Err(_) if self.rx.is_abandoned() => Err(RecvError::Closed),
            Err(_) => Ok(None),
        }
    }

    fn recv_timeout(&mut self, timeout: Duration) -> Result<Option<BusEvent>, RecvError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(e) = self.try_recv()? {
                return Ok(Some(e));
            }
            if Instant::now() >= deadline {
                return Ok(None);
            }
            // Off the real-time path (device runners, tests): a short sleep is fine.
            std::thread::sleep(Duration::from_micros(50));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_cross_in_order_and_a_full_queue_is_reported() {
        let (mut a, mut b) = pair(2);
        let f1 = Frame::new(0x100, &[1, 2]).unwrap();
        let f2 = Frame::new(0x101, &[3]).unwrap();
        a.send(&f1).unwrap();
        a.send(&f2).unwrap();
        assert_eq!(a.send(&f1), Err(SendError::QueueFull));
        let got: Vec<Frame> = std::iter::from_fn(|| match b.try_recv().unwrap() {
            Some(BusEvent::Frame(r)) => Some(r.frame),
            _ => None,
        })
        .collect();
        assert_eq!(got, vec![f1, f2]);
        assert_eq!(b.recv_timeout(Duration::from_millis(1)).unwrap(), None);
        drop(a);
        assert_eq!(b.try_recv(), Err(RecvError::Closed));
        assert_eq!(b.send(&f1), Err(SendError::Closed));
    }
}
