//! The HPU poll: a thread of its own with a current-thread tokio runtime reads the
//! status block at `poll_hz` and publishes it through a seqlock ([`HpuShared`]),
//! which the real-time loop reads without locking, allocating or waiting.
//!
//! After a failed exchange the port is closed and reopened: a reply arriving after
//! its timeout would otherwise be taken for the answer to the next request, and a
//! vanished device (a pulled adapter, a killed pseudo-terminal) comes back by
//! itself when it reappears.

use std::sync::atomic::{fence, AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use super::client::{runtime, HpuClient, HpuPort};
use super::registers::{HpuStatus, PressureMode, PumpState};
use crate::clock;

/// One status as the poller got it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HpuSnapshot {
    /// The decoded status.
    pub status: HpuStatus,
    /// When it was read (the monotonic clock of [`clock::now_s`], s).
    pub received_mono_s: f64,
    /// Successful polls so far (wraps at 2^32).
    pub polls_ok: u32,
    /// Failed polls so far (wraps at 2^32).
    pub polls_failed: u32,
}

/// The latest snapshot, written by the poller and read by the loop: a seqlock
/// over a few atomics (one writer; readers never block the writer or each other).
#[derive(Debug, Default)]
pub struct HpuShared {
    /// Even: stable; odd: a write is in progress. 0: nothing published yet.
    seq: AtomicU64,
    received_bits: AtomicU64,
    supply_bits: AtomicU64,
    return_bits: AtomicU64,
    temperature_bits: AtomicU64,
    /// alarms | pump << 16 | mode << 24 | interlock << 32 | alive << 48.
    packed: AtomicU64,
    /// polls_ok | polls_failed << 32.
    counters: AtomicU64,
}

impl HpuShared {
    /// Publishes `s`. Only one thread may publish.
    pub fn publish(&self, s: &HpuSnapshot) {
        let seq = self.seq.load(Ordering::Relaxed);
        self.seq.store(seq.wrapping_add(1), Ordering::Relaxed);
        // The odd sequence number becomes visible before any field changes.
        fence(Ordering::Release);
        let st = &s.status;
        self.received_bits
            .store(s.received_mono_s.to_bits(), Ordering::Relaxed);
        self.supply_bits
            .store(st.supply_pressure_pa.to_bits(), Ordering::Relaxed);
        self.return_bits
            .store(st.return_pressure_pa.to_bits(), Ordering::Relaxed);
        self.temperature_bits
            .store(st.oil_temperature_c.to_bits(), Ordering::Relaxed);
        let packed = u64::from(st.alarms)
            | (st.pump as u64) << 16
            | (st.pressure_mode as u64) << 24
            | u64::from(st.interlock) << 32
            | u64::from(st.alive_counter) << 48;
        self.packed.store(packed, Ordering::Relaxed);
        self.counters.store(
            u64::from(s.polls_ok) | u64::from(s.polls_failed) << 32,
            Ordering::Relaxed,
        );
        self.seq.store(seq.wrapping_add(2), Ordering::Release);
    }

    /// Counts a failed poll without touching the status.
    pub fn count_failure(&self) {
        // A lone field outside the seqlock: the loop only reports it.
        self.counters.fetch_add(1 << 32, Ordering::Relaxed);
    }

    /// The latest snapshot; `None` before the first, or when a write raced every
    /// one of a few attempts (the caller keeps its previous one: a status that is
    /// a few microseconds older).
    pub fn read(&self) -> Option<HpuSnapshot> {
        for _ in 0..4 {
            let s1 = self.seq.load(Ordering::Acquire);
            if s1 == 0 {
                return None;
            }
            if s1 % 2 == 1 {
                std::hint::spin_loop();
                continue;
            }
            let received = f64::from_bits(self.received_bits.load(Ordering::Relaxed));
            let supply = f64::from_bits(self.supply_bits.load(Ordering::Relaxed));
            let ret = f64::from_bits(self.return_bits.load(Ordering::Relaxed));
            let temp = f64::from_bits(self.temperature_bits.load(Ordering::Relaxed));
            let packed = self.packed.load(Ordering::Relaxed);
            let counters = self.counters.load(Ordering::Relaxed);
            // The field loads complete before the sequence is checked again.
            fence(Ordering::Acquire);
            if self.seq.load(Ordering::Relaxed) != s1 {
                continue;
            }
            let pump = PumpState::from_raw((packed >> 16) as u8 as u16)?;
            let pressure_mode = PressureMode::from_raw((packed >> 24) as u8 as u16)?;
            return Some(HpuSnapshot {
                status: HpuStatus {
                    supply_pressure_pa: supply,
                    return_pressure_pa: ret,
                    oil_temperature_c: temp,
                    alarms: packed as u16,
                    pump,
                    pressure_mode,
                    interlock: (packed >> 32) as u16,
                    alive_counter: (packed >> 48) as u16,
                },
                received_mono_s: received,
                polls_ok: counters as u32,
                polls_failed: (counters >> 32) as u32,
            });
        }
        None
    }
}

/// The running poll thread. Dropping it stops the thread and waits for it.
#[derive(Debug)]
pub struct HpuPoller {
    shared: Arc<HpuShared>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl HpuPoller {
    /// Starts polling `port` at `poll_hz` (clamped to [0.1, 1000]) on a new thread.
    pub fn spawn(port: HpuPort, poll_hz: f64) -> std::io::Result<HpuPoller> {
        let shared = Arc::new(HpuShared::default());
        let stop = Arc::new(AtomicBool::new(false));
        let rt = runtime()?;
        let (s, st) = (shared.clone(), stop.clone());
        let period = Duration::from_secs_f64(1.0 / poll_hz.clamp(0.1, 1000.0));
        let thread = std::thread::Builder::new()
            .name("hpu-poll".into())
            .spawn(move || rt.block_on(poll(port, period, &s, &st)))?;
        Ok(HpuPoller {
            shared,
            stop,
            thread: Some(thread),
        })
    }

    /// What the loop reads.
    pub fn shared(&self) -> Arc<HpuShared> {
        self.shared.clone()
    }
}

impl Drop for HpuPoller {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

async fn poll(port: HpuPort, period: Duration, shared: &HpuShared, stop: &AtomicBool) {
    let mut client: Option<HpuClient> = None;
    let (mut ok, mut failed) = (0u32, 0u32);
    // Logged on changes only, so a dead link does not flood the log.
    let mut last_error = String::new();
    let mut ticker = tokio::time::interval(period);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    while !stop.load(Ordering::Relaxed) {
        ticker.tick().await;
        if client.is_none() {
            match HpuClient::open(&port) {
                Ok(c) => client = Some(c),
                Err(e) => {
                    failed = failed.wrapping_add(1);
                    shared.count_failure();
                    report(&mut last_error, e.to_string());
                    continue;
                }
            }
        }
        let Some(c) = client.as_mut() else { continue };
        match c.read_status().await {
            Ok(status) => {
                ok = ok.wrapping_add(1);
                if !last_error.is_empty() {
                    tracing::info!("HPU link on {} back", port.path);
                    last_error.clear();
                }
                shared.publish(&HpuSnapshot {
                    status,
                    received_mono_s: clock::now_s(),
                    polls_ok: ok,
                    polls_failed: failed,
                });
            }
            Err(e) => {
                failed = failed.wrapping_add(1);
                shared.count_failure();
                report(&mut last_error, e.to_string());
                client = None;
            }
        }
    }
}

fn report(last: &mut String, now: String) {
    if *last != now {
        tracing::warn!("HPU poll: {now}");
        *last = now;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hpu::registers::{INTERLOCK_DOOR_CLOSED, INTERLOCK_ESTOP_CHAIN_CLOSED};

    fn snap(i: u32) -> HpuSnapshot {
        HpuSnapshot {
            status: HpuStatus {
                supply_pressure_pa: 1e6 * f64::from(i),
                return_pressure_pa: 2e5,
                oil_temperature_c: 41.5,
                alarms: i as u16,
                pump: PumpState::Running,
                pressure_mode: PressureMode::High,
                interlock: INTERLOCK_DOOR_CLOSED | INTERLOCK_ESTOP_CHAIN_CLOSED,
                alive_counter: i as u16,
            },
            received_mono_s: f64::from(i),
            polls_ok: i,
            polls_failed: 7,
        }
    }

    #[test]
    fn the_seqlock_hands_over_whole_snapshots() {
        let shared = Arc::new(HpuShared::default());
        assert_eq!(shared.read(), None);
        shared.publish(&snap(3));
        assert_eq!(shared.read(), Some(snap(3)));
        shared.count_failure();
        assert_eq!(shared.read().map(|s| s.polls_failed), Some(8));

        // A writer hammering it: every snapshot read is one that was written.
        let w = shared.clone();
        let writer = std::thread::spawn(move || {
            for i in 0..200_000 {
                w.publish(&snap(i));
            }
        });
        let mut reads = 0;
        // At least once, even if the writer is done before this thread runs.
        let mut done = false;
        while !done {
            done = writer.is_finished();
            if let Some(s) = shared.read() {
                let i = s.polls_ok;
                assert_eq!(s.status, snap(i).status, "torn read");
                assert_eq!(s.received_mono_s, f64::from(i));
                reads += 1;
            }
        }
        writer.join().unwrap();
        assert!(reads > 0);
    }
}
