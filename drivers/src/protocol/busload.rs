//! Worst-case bus load of the message set, computed from the catalog.
//!
//! A classical CAN frame with an 11-bit identifier and n data bytes has 44 + 8n bits
//! from start of frame to end of frame, plus 3 bits of interframe space. Bit stuffing
//! applies to the 34 + 8n bits from start of frame to the end of the CRC; in the worst
//! case it adds floor((34 + 8n - 1) / 4) bits (Davis et al., "Controller Area Network
//! schedulability analysis: refuted, revisited and revised", 2007).

use super::catalog::{MessageDef, Timing, MESSAGES};

/// Bits on the wire of one classical standard-id frame with `dlc` bytes, with
/// worst-case stuffing and the interframe space.
pub fn worst_case_frame_bits(dlc: u8) -> u32 {
    let n = dlc as u32;
    let stuffable = 34 + 8 * n;
    44 + 8 * n + 3 + (stuffable - 1) / 4
}

/// One message's share of the bus.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MessageLoad {
    /// The message.
    pub def: &'static MessageDef,
    /// Interval between frames used for the budget (s).
    pub period_s: f64,
    /// Worst-case bits per frame.
    pub frame_bits: u32,
    /// Fraction of the bus's bit time.
    pub load: f64,
}

/// The load of the whole set.
#[derive(Debug, Clone, PartialEq)]
pub struct BusLoad {
    /// Control loop rate (Hz): the rate of every-cycle messages.
    pub rate_hz: f64,
    /// Bus bit rate (bit/s).
    pub bitrate_bps: f64,
    /// Per message.
    pub messages: Vec<MessageLoad>,
    /// Sum over messages (fraction of the bus, 1.0 = saturated).
    pub total: f64,
}

/// The worst-case load at loop rate `rate_hz` on a bus of `bitrate_bps`.
pub fn busload(rate_hz: f64, bitrate_bps: f64) -> BusLoad {
    let messages: Vec<MessageLoad> = MESSAGES
        .iter()
        .map(|def| {
            let period_s = match def.timing {
                Timing::EveryCycle => 1.0 / rate_hz,
                Timing::Period(ms) => ms * 1e-3,
                Timing::Event { budget_ms } => budget_ms * 1e-3,
            };
            let frame_bits = worst_case_frame_bits(def.dlc);
            MessageLoad {
                def,
                period_s,
                frame_bits,
                load: frame_bits as f64 / period_s / bitrate_bps,
            }
        })
        .collect();
    let total = messages.iter().map(|m| m.load).sum();
    BusLoad {
        rate_hz,
        bitrate_bps,
        messages,
        total,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_lengths_match_the_textbook_worst_case() {
        // 8 data bytes: 111 bits unstuffed + 24 stuff bits + 3 interframe = 135.
        assert_eq!(worst_case_frame_bits(8), 135);
        assert_eq!(worst_case_frame_bits(0), 55);
        assert_eq!(worst_case_frame_bits(6), 115);
    }

    #[test]
    fn the_set_fits_half_a_classical_megabit_bus_at_1_khz() {
        let load = busload(1000.0, 1.0e6);
        assert!(load.total <= 0.5, "{:.1} %", load.total * 100.0);
        // And the cyclic part dominates: four 6-byte frames per millisecond.
        assert!(load.total > 4.0 * 115.0 / 1000.0);
    }
}
