//! When a device sampled each of its periodic frames, on the receiver's clock:
//! from the frames' sequence numbers (a device sampling at a fixed period numbers
//! them with its alive counter) and the times they were received. Every frame is
//! received at or after it was sampled, and the fastest ones with the smallest
//! latency, so the sample clock is the line `t = a + b k` under every point `(k,
//! received)` that lies closest to them: the edge of their lower convex hull over
//! the middle sequence number (the line under the points with the least summed
//! gap, as in one-way clock synchronisation). Its slope `b` is the device's period
//! measured on the receiver's clock (a crystal's drift included); its offset
//! carries the smallest latency seen (a fixed bus latency cannot be told from the
//! sampling instant without the device's own clock).
//!
//! A receiver that stalls, or a link that delays some frames, moves their receive
//! times up, never the line. What the line cannot undo: a latency common to every
//! frame, and, when the receive times are quantised (a loop reading at its ticks)
//! and a lone frame was read sooner after its sample than all the others, a tilt
//! towards it, which misdates the frames by at most the spread of the soonest
//! reads (one loop period); over a long run the soonest reads are many and the
//! tilt negligible.

/// Why sample times cannot be reconstructed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SampleClockError {
    /// Histories of different lengths.
    #[error("{seq} sequence numbers but {received} receive times")]
    LengthMismatch {
        /// Sequence numbers given.
        seq: usize,
        /// Receive times given.
        received: usize,
    },
    /// A sequence number or time is not finite, or the numbers do not increase.
    #[error("frame {index}: {reason}")]
    BadFrame {
        /// Index into the histories.
        index: usize,
        /// What is wrong with it.
        reason: &'static str,
    },
}

/// The fitted sample clock: frame `k` was sampled at `offset_s + period_s * k`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleClock {
    /// Time of frame number 0 (s, receiver's clock).
    pub offset_s: f64,
    /// The device's period on the receiver's clock (s).
    pub period_s: f64,
}

impl SampleClock {
    /// When frame `seq` was sampled (s).
    pub fn time_s(&self, seq: f64) -> f64 {
        self.offset_s + self.period_s * seq
    }
}

/// `(o - a) x (p - a)`'s sign: > 0 when `p` is left of the ray `a -> o`.
fn cross(a: (f64, f64), o: (f64, f64), p: (f64, f64)) -> f64 {
    (o.0 - a.0) * (p.1 - a.1) - (o.1 - a.1) * (p.0 - a.0)
}

/// Fits the sample clock of frames numbered `seq` (strictly increasing) received
/// at `received_s`. `None` for fewer than two frames (no period to measure).
pub fn fit(seq: &[f64], received_s: &[f64]) -> Result<Option<SampleClock>, SampleClockError> {
    if seq.len() != received_s.len() {
        return Err(SampleClockError::LengthMismatch {
            seq: seq.len(),
            received: received_s.len(),
        });
    }
    for i in 0..seq.len() {
        if !(seq[i].is_finite() && received_s[i].is_finite()) {
            return Err(SampleClockError::BadFrame {
                index: i,
                reason: "not a finite number",
            });
        }
        if i > 0 && seq[i] <= seq[i - 1] {
            return Err(SampleClockError::BadFrame {
                index: i,
                reason: "sequence numbers do not increase",
            });
        }
    }
    if seq.len() < 2 {
        return Ok(None);
    }
    // Lower hull, left to right (Andrew's monotone chain).
    let mut hull: Vec<(f64, f64)> = Vec::new();
    for p in seq.iter().copied().zip(received_s.iter().copied()) {
        while hull.len() >= 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
            hull.pop();
        }
        hull.push(p);
    }
    let mean_k = seq.iter().sum::<f64>() / seq.len() as f64;
    // The edge over the mean number: the supporting line with the least summed gap.
    let j = hull
        .windows(2)
        .position(|e| e[1].0 >= mean_k)
        .unwrap_or(hull.len() - 2);
    let (a, b) = (hull[j], hull[j + 1]);
    let period_s = (b.1 - a.1) / (b.0 - a.0);
    Ok(Some(SampleClock {
        offset_s: a.1 - period_s * a.0,
        period_s,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn frames_at_a_fixed_period_with_late_ones_give_the_period_and_instants() {
        // Sampled every 1 ms from 0.2 s; received 0.1 ms later, some much later
        // (a stall of the receiver: a burst read at once).
        let seq: Vec<f64> = (0..200).map(f64::from).collect();
        let mut rx: Vec<f64> = seq.iter().map(|k| 0.2 + 1e-3 * k + 1e-4).collect();
        for r in &mut rx[50..70] {
            *r = 0.2 + 1e-3 * 70.0 + 1e-4;
        }
        let c = fit(&seq, &rx).unwrap().unwrap();
        assert!((c.period_s - 1e-3).abs() < 1e-12, "{c:?}");
        assert!((c.time_s(60.0) - (0.2 + 0.060 + 1e-4)).abs() < 1e-12);
    }

    #[test]
    fn lost_frames_keep_their_numbers_and_few_frames_are_refused_or_none() {
        let seq = [1.0, 2.0, 5.0, 6.0];
        let rx = [0.011, 0.012, 0.015, 0.016];
        let c = fit(&seq, &rx).unwrap().unwrap();
        assert!((c.time_s(5.0) - 0.015).abs() < 1e-12);
        assert_eq!(fit(&[1.0], &[0.0]).unwrap(), None);
        assert!(matches!(
            fit(&[1.0, 1.0], &[0.0, 0.1]),
            Err(SampleClockError::BadFrame { index: 1, .. })
        ));
        assert!(matches!(
            fit(&[1.0], &[]),
            Err(SampleClockError::LengthMismatch { .. })
        ));
    }

    proptest! {
        /// With any period, drift-free offset and non-negative extra latencies on all
        /// but a tenth of the frames, the line is exact and under every frame.
        #[test]
        fn the_line_is_under_every_frame_and_exact_with_some_fast_frames(
            period in 1e-4f64..2e-2, t0 in 0.0f64..10.0,
            lat in proptest::collection::vec(0.0f64..5e-3, 20..200),
        ) {
            let n = lat.len();
            let seq: Vec<f64> = (0..n).map(|k| (3 * k) as f64).collect();
            let rx: Vec<f64> = (0..n)
                .map(|k| t0 + period * seq[k] + if k % 10 == 0 { 0.0 } else { lat[k] })
                .collect();
            let c = fit(&seq, &rx).unwrap().unwrap();
            for k in 0..n {
                prop_assert!(c.time_s(seq[k]) <= rx[k] + 1e-9);
                prop_assert!((c.time_s(seq[k]) - (t0 + period * seq[k])).abs() < 1e-9);
            }
        }
    }
}
