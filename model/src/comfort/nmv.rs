//! N_MV of one floor point (EN 12299 Mean Comfort Standard Method): weighted 5 s
//! RMS values, their 95th percentile per direction, and
//! N_MV = 6 sqrt((a_XP95^Wd)^2 + (a_YP95^Wd)^2 + (a_ZP95^Wb)^2).

use super::{ComfortError, WbSet, Weighting, WeightingFilter};

/// Length of each RMS block (s).
pub const WINDOW_S: f64 = 5.0;

/// Start-up time discarded by default (s): the standards reference asks for at
/// least 10 s of discard or pre-roll so that the 0.4 Hz high-pass has settled.
pub const DEFAULT_DISCARD_S: f64 = 10.0;

/// The percentile taken of the block RMS values.
pub const PERCENTILE_FRACTION: f64 = 0.95;

/// Choices of an N_MV evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NmvOptions {
    /// Parameter set of the vertical weighting Wb.
    pub wb: WbSet,
    /// Time at the start of the record whose weighted signal is not used (s). The
    /// filters also start in the steady state of the first sample (see
    /// [`WeightingFilter::settle`]), so offsets cause no transient either way.
    pub discard_s: f64,
}

impl Default for NmvOptions {
    fn default() -> Self {
        NmvOptions {
            wb: WbSet::En,
            discard_s: DEFAULT_DISCARD_S,
        }
    }
}

/// N_MV of one floor point and the weighted a_95 values it came from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NmvResult {
    /// Mean comfort index N_MV (dimensionless).
    pub nmv: f64,
    /// 95th percentile of the Wd-weighted 5 s RMS of ax (m/s^2).
    pub ax95_mps2: f64,
    /// 95th percentile of the Wd-weighted 5 s RMS of ay (m/s^2).
    pub ay95_mps2: f64,
    /// 95th percentile of the Wb-weighted 5 s RMS of az (m/s^2).
    pub az95_mps2: f64,
    /// Number of 5 s blocks the percentiles were taken over.
    pub windows: usize,
    /// The Wb parameter set used.
    pub wb: WbSet,
}

/// N_MV of one floor point from its accelerations `ax_mps2`, `ay_mps2`, `az_mps2`
/// (same length, uniformly sampled at `sample_rate_hz`).
///
/// Method: each history goes through its weighting (Wd for x and y, Wb for z),
/// started in the steady state of its first sample; the first `discard_s` of the
/// weighted signal is dropped; the rest is cut into consecutive, non-overlapping
/// blocks of round(5 s x rate) samples (a trailing partial block is dropped); each
/// block gives sqrt(mean square) with no taper; the 95th percentile of the block
/// values (see [`percentile`]) is a_95; N_MV = 6 sqrt(a_x95^2 + a_y95^2 + a_z95^2).
pub fn nmv(
    ax_mps2: &[f64],
    ay_mps2: &[f64],
    az_mps2: &[f64],
    sample_rate_hz: f64,
    options: &NmvOptions,
) -> Result<NmvResult, ComfortError> {
    let mut filters = [
        WeightingFilter::new(Weighting::Wd, sample_rate_hz)?,
        WeightingFilter::new(Weighting::Wd, sample_rate_hz)?,
        WeightingFilter::new(Weighting::Wb(options.wb), sample_rate_hz)?,
    ];
    if !(options.discard_s.is_finite() && options.discard_s >= 0.0) {
        return Err(ComfortError::BadDiscard(options.discard_s));
    }
    let (n, ny, nz) = (ax_mps2.len(), ay_mps2.len(), az_mps2.len());
    if n != ny || n != nz {
        return Err(ComfortError::LengthMismatch {
            ax: n,
            ay: ny,
            az: nz,
        });
    }
    let signals = [
        ("ax_mps2", ax_mps2),
        ("ay_mps2", ay_mps2),
        ("az_mps2", az_mps2),
    ];
    for (name, signal) in signals {
        if let Some((index, &value)) = signal.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(ComfortError::NonFinite {
                signal: name,
                index,
                value,
            });
        }
    }
    // Rounded, so a rate such as 1024 Hz or 333.3 Hz still gives whole blocks.
    let window = (WINDOW_S * sample_rate_hz).round() as usize;
    let discard = (options.discard_s * sample_rate_hz).round() as usize;
    let needed = discard + window;
    if n < needed {
        return Err(ComfortError::TooShort {
            samples: n,
            sample_rate_hz,
            record_s: n as f64 / sample_rate_hz,
            discard_s: options.discard_s,
            window_s: WINDOW_S,
            needed,
        });
    }

    let mut a95 = [0.0; 3];
    let mut windows = 0;
    for ((_, signal), (filter, out)) in signals.iter().zip(filters.iter_mut().zip(&mut a95)) {
        filter.settle(signal[0]);
        let weighted: Vec<f64> = signal.iter().map(|&x| filter.step(x)).collect();
        let blocks = block_rms(&weighted[discard..], window);
        windows = blocks.len();
        // Never empty: the length was checked above.
        *out = percentile(&blocks, PERCENTILE_FRACTION).unwrap_or(0.0);
    }
    let [ax95_mps2, ay95_mps2, az95_mps2] = a95;
    Ok(NmvResult {
        nmv: 6.0 * (ax95_mps2.powi(2) + ay95_mps2.powi(2) + az95_mps2.powi(2)).sqrt(),
        ax95_mps2,
        ay95_mps2,
        az95_mps2,
        windows,
        wb: options.wb,
    })
}

/// N_MV of one floor point computed while the accelerations arrive, one sample at
/// a time, with exactly the method of [`nmv`] and without keeping the histories:
/// what a long simulation uses for its 33 floor points. Nothing allocates after
/// [`NmvStream::new`] unless the record runs past the expected length.
#[derive(Debug, Clone)]
pub struct NmvStream {
    filters: [WeightingFilter; 3],
    window: usize,
    discard: usize,
    samples: usize,
    block_sum_sq: [f64; 3],
    block_len: usize,
    blocks: [Vec<f64>; 3],
    first_bad: Option<(usize, usize, f64)>,
    sample_rate_hz: f64,
    discard_s: f64,
    wb: WbSet,
}

impl NmvStream {
    /// A stream at `sample_rate_hz` with `options`, with room for the blocks of
    /// `expected_samples` samples.
    pub fn new(
        sample_rate_hz: f64,
        options: &NmvOptions,
        expected_samples: usize,
    ) -> Result<NmvStream, ComfortError> {
        let filters = [
            WeightingFilter::new(Weighting::Wd, sample_rate_hz)?,
            WeightingFilter::new(Weighting::Wd, sample_rate_hz)?,
            WeightingFilter::new(Weighting::Wb(options.wb), sample_rate_hz)?,
        ];
        if !(options.discard_s.is_finite() && options.discard_s >= 0.0) {
            return Err(ComfortError::BadDiscard(options.discard_s));
        }
        let window = (WINDOW_S * sample_rate_hz).round() as usize;
        let capacity = expected_samples / window.max(1) + 1;
        Ok(NmvStream {
            filters,
            window,
            discard: (options.discard_s * sample_rate_hz).round() as usize,
            samples: 0,
            block_sum_sq: [0.0; 3],
            block_len: 0,
            blocks: std::array::from_fn(|_| Vec::with_capacity(capacity)),
            first_bad: None,
            sample_rate_hz,
            discard_s: options.discard_s,
            wb: options.wb,
        })
    }

    /// Takes the next sample `[ax, ay, az]` (m/s^2).
    pub fn push(&mut self, accel_mps2: [f64; 3]) {
        if self.first_bad.is_none() {
            if let Some(axis) = accel_mps2.iter().position(|a| !a.is_finite()) {
                self.first_bad = Some((axis, self.samples, accel_mps2[axis]));
            }
        }
        for (axis, (&x, filter)) in accel_mps2.iter().zip(&mut self.filters).enumerate() {
            if self.samples == 0 {
                filter.settle(x);
            }
            let y = filter.step(x);
            if self.samples >= self.discard {
                self.block_sum_sq[axis] += y * y;
            }
        }
        if self.samples >= self.discard {
            self.block_len += 1;
            if self.block_len == self.window {
                for (blocks, sum) in self.blocks.iter_mut().zip(&mut self.block_sum_sq) {
                    blocks.push((*sum / self.window as f64).sqrt());
                    *sum = 0.0;
                }
                self.block_len = 0;
            }
        }
        self.samples += 1;
    }

    /// Samples taken so far.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// N_MV of everything pushed so far (whole blocks only).
    pub fn result(&self) -> Result<NmvResult, ComfortError> {
        if let Some((axis, index, value)) = self.first_bad {
            return Err(ComfortError::NonFinite {
                signal: ["ax_mps2", "ay_mps2", "az_mps2"][axis],
                index,
                value,
            });
        }
        if self.blocks[0].is_empty() {
            return Err(ComfortError::TooShort {
                samples: self.samples,
                sample_rate_hz: self.sample_rate_hz,
                record_s: self.samples as f64 / self.sample_rate_hz,
                discard_s: self.discard_s,
                window_s: WINDOW_S,
                needed: self.discard + self.window,
            });
        }
        let a95 = self
            .blocks
            .each_ref()
            .map(|b| percentile(b, PERCENTILE_FRACTION).unwrap_or(0.0));
        let [ax95_mps2, ay95_mps2, az95_mps2] = a95;
        Ok(NmvResult {
            nmv: 6.0 * (ax95_mps2.powi(2) + ay95_mps2.powi(2) + az95_mps2.powi(2)).sqrt(),
            ax95_mps2,
            ay95_mps2,
            az95_mps2,
            windows: self.blocks[0].len(),
            wb: self.wb,
        })
    }
}

/// The rough verbal scale of N_MV (standards reference, confidence M):
/// below 1 very comfortable, 1-2 comfortable, 2-4 medium, 4-5 uncomfortable,
/// above 5 very uncomfortable.
pub fn comfort_scale(nmv: f64) -> &'static str {
    match nmv {
        n if n < 1.0 => "very comfortable",
        n if n < 2.0 => "comfortable",
        n if n < 4.0 => "medium",
        n if n <= 5.0 => "uncomfortable",
        _ => "very uncomfortable",
    }
}

/// RMS (sqrt of the mean square, no taper) of each consecutive, non-overlapping
/// block of `block_len` samples; a trailing partial block is dropped. Empty when
/// `block_len` is zero or longer than the signal.
pub fn block_rms(signal: &[f64], block_len: usize) -> Vec<f64> {
    if block_len == 0 {
        return Vec::new();
    }
    signal
        .chunks_exact(block_len)
        .map(|b| (b.iter().map(|x| x * x).sum::<f64>() / block_len as f64).sqrt())
        .collect()
}

/// The `fraction` quantile (0.95 for the 95th percentile) of `values`, by linear
/// interpolation between order statistics (Hyndman and Fan type 7, the default of
/// numpy, R and spreadsheet PERCENTILE.INC): with the values sorted ascending as
/// v_0 .. v_(M-1), h = (M - 1) fraction, and the result is
/// v_floor(h) + (h - floor(h)) (v_floor(h)+1 - v_floor(h)).
/// For 60 blocks (a 300 s run) that is v_56 + 0.05 (v_57 - v_56); with one block,
/// that block. `None` if `values` is empty, `fraction` is outside [0, 1] or a value
/// is NaN.
pub fn percentile(values: &[f64], fraction: f64) -> Option<f64> {
    if values.is_empty() || !(0.0..=1.0).contains(&fraction) || values.iter().any(|v| v.is_nan()) {
        return None;
    }
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let h = (sorted.len() - 1) as f64 * fraction;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    Some(sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo]))
}

#[cfg(test)]
mod tests {
    use std::f64::consts::{SQRT_2, TAU};

    use super::*;

    const FS_HZ: f64 = 1000.0;

    fn sine(amplitude: f64, freq_hz: f64, duration_s: f64, fs: f64) -> Vec<f64> {
        (0..(duration_s * fs).round() as usize)
            .map(|i| amplitude * (TAU * freq_hz * i as f64 / fs).sin())
            .collect()
    }

    #[test]
    fn sines_at_1_hz_give_the_hand_computed_nmv() {
        // At exactly 1 Hz (a table frequency, and a whole number of cycles per 5 s
        // block) the standards reference tabulates |Wd| = 1.011 and
        // |Wb-EN| = 0.3911, |Wb-ISO| = 0.3853. A sine of amplitude A has RMS A/sqrt 2,
        // the same in every block, so a_95 = |W| A / sqrt 2.
        let (ax, ay, az) = (0.3, 0.5, 0.8);
        for (wb, wb_factor) in [(WbSet::En, 0.3911), (WbSet::Iso, 0.3853)] {
            let r = nmv(
                &sine(ax, 1.0, 60.0, FS_HZ),
                &sine(ay, 1.0, 60.0, FS_HZ),
                &sine(az, 1.0, 60.0, FS_HZ),
                FS_HZ,
                &NmvOptions {
                    wb,
                    ..NmvOptions::default()
                },
            )
            .unwrap();
            let ex = 1.011 * ax / SQRT_2;
            let ey = 1.011 * ay / SQRT_2;
            let ez = wb_factor * az / SQRT_2;
            let expected = 6.0 * (ex * ex + ey * ey + ez * ez).sqrt();
            // 60 s less the 10 s discarded: 10 blocks.
            assert_eq!(r.windows, 10);
            assert_eq!(r.wb, wb);
            for (got, want) in [
                (r.ax95_mps2, ex),
                (r.ay95_mps2, ey),
                (r.az95_mps2, ez),
                (r.nmv, expected),
            ] {
                // The table's 4 figures: 0.1 %.
                assert!((got / want - 1.0).abs() < 1e-3, "{wb:?}: {got} vs {want}");
            }
        }
    }

    #[test]
    fn a_vertical_sine_at_6_3_hz_is_weighted_by_wb() {
        // 10^0.8 = 6.3096 Hz: |Wb-EN| = 1.031 in the table. 31.55 cycles per block:
        // the partial cycle shifts a block's mean square by at most
        // 1/(4 pi f T) = 0.25 %, i.e. 0.13 % on the RMS.
        let f = 10f64.powf(0.8);
        let zero = vec![0.0; 40_000];
        let r = nmv(
            &zero,
            &zero,
            &sine(2.0, f, 40.0, FS_HZ),
            FS_HZ,
            &NmvOptions::default(),
        )
        .unwrap();
        let want = 1.031 * 2.0 / SQRT_2;
        assert!((r.az95_mps2 / want - 1.0).abs() < 2.5e-3, "{}", r.az95_mps2);
        assert!((r.nmv / (6.0 * want) - 1.0).abs() < 2.5e-3);
        assert_eq!((r.ax95_mps2, r.ay95_mps2), (0.0, 0.0));
    }

    #[test]
    fn a_multi_tone_record_adds_up_by_parseval() {
        // Tones with whole cycles in 5 s: the weighted mean square of each block is
        // the sum of (A_k |W(f_k)|)^2 / 2 over the tones (Parseval), with |W| from
        // the analogue formulas (checked against the standard's table elsewhere).
        let tones = [
            (0.8, 0.2),
            (1.0, 0.1),
            (2.2, 0.3),
            (5.0, 0.15),
            (12.0, 0.05),
        ];
        let n = 40_000;
        let multi: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 / FS_HZ;
                tones
                    .iter()
                    .enumerate()
                    .map(|(k, (f, a))| a * (TAU * f * t + k as f64).sin())
                    .sum()
            })
            .collect();
        let expect = |w: Weighting| {
            tones
                .iter()
                .map(|(f, a)| (a * w.magnitude(*f)).powi(2) / 2.0)
                .sum::<f64>()
                .sqrt()
        };
        let r = nmv(&multi, &vec![0.0; n], &multi, FS_HZ, &NmvOptions::default()).unwrap();
        let ex = expect(Weighting::Wd);
        let ez = expect(Weighting::Wb(WbSet::En));
        assert!(
            (r.ax95_mps2 / ex - 1.0).abs() < 2e-3,
            "{} {ex}",
            r.ax95_mps2
        );
        assert!(
            (r.az95_mps2 / ez - 1.0).abs() < 2e-3,
            "{} {ez}",
            r.az95_mps2
        );
        let want = 6.0 * (ex * ex + ez * ez).sqrt();
        assert!((r.nmv / want - 1.0).abs() < 2e-3);
    }

    #[test]
    fn nmv_scales_linearly_with_amplitude_and_ignores_offsets() {
        // A broadband, deterministic signal: a sum of incommensurate sines.
        let sig = |scale: f64, offset: f64| -> Vec<f64> {
            (0..45_000)
                .map(|i| {
                    let t = i as f64 / FS_HZ;
                    offset
                        + scale
                            * (0.7 * (TAU * 0.83 * t).sin()
                                + 0.4 * (TAU * 3.1 * t + 1.0).sin()
                                + 0.2 * (TAU * 11.7 * t).sin() * (TAU * 0.05 * t).sin())
                })
                .collect()
        };
        let opts = NmvOptions::default();
        let base = nmv(&sig(1.0, 0.0), &sig(0.5, 0.0), &sig(2.0, 0.0), FS_HZ, &opts).unwrap();
        for k in [0.1, 3.0, 250.0] {
            let r = nmv(
                &sig(k, 0.0),
                &sig(0.5 * k, 0.0),
                &sig(2.0 * k, 0.0),
                FS_HZ,
                &opts,
            )
            .unwrap();
            assert!((r.nmv / (k * base.nmv) - 1.0).abs() < 1e-9, "k {k}");
            assert!((r.az95_mps2 / (k * base.az95_mps2) - 1.0).abs() < 1e-9);
        }
        // Gravity on the vertical channel, a bias on the lateral one: no change,
        // because the filters start settled on the first sample and block DC.
        let r = nmv(
            &sig(1.0, 0.0),
            &sig(0.5, 0.3),
            &sig(2.0, 9.81),
            FS_HZ,
            &opts,
        )
        .unwrap();
        assert!(
            (r.nmv / base.nmv - 1.0).abs() < 1e-3,
            "{} {}",
            r.nmv,
            base.nmv
        );
    }

    #[test]
    fn the_stream_gives_what_the_whole_record_gives() {
        let fs = 1000.0;
        // A record with tones, an offset and a drift, 62.3 s (a partial last block).
        let n = 62_300;
        let t = |i: usize| i as f64 / fs;
        let ax: Vec<f64> = (0..n).map(|i| 0.1 * (7.0 * t(i)).sin() + 0.02).collect();
        let ay: Vec<f64> = (0..n)
            .map(|i| 0.3 * (3.1 * t(i)).sin() + 0.05 * (40.0 * t(i)).cos())
            .collect();
        let az: Vec<f64> = (0..n)
            .map(|i| 9.81 + 0.4 * (31.0 * t(i)).sin() * (0.2 * t(i)).cos())
            .collect();
        for options in [
            NmvOptions::default(),
            NmvOptions {
                wb: WbSet::Iso,
                discard_s: 0.0,
            },
        ] {
            let whole = nmv(&ax, &ay, &az, fs, &options).unwrap();
            let mut stream = NmvStream::new(fs, &options, n).unwrap();
            for i in 0..n {
                stream.push([ax[i], ay[i], az[i]]);
            }
            let streamed = stream.result().unwrap();
            assert_eq!(streamed.windows, whole.windows);
            for (a, b) in [
                (streamed.nmv, whole.nmv),
                (streamed.ax95_mps2, whole.ax95_mps2),
                (streamed.ay95_mps2, whole.ay95_mps2),
                (streamed.az95_mps2, whole.az95_mps2),
            ] {
                assert!((a - b).abs() <= 1e-12 * b.abs().max(1e-9), "{a} vs {b}");
            }
        }
        let mut short = NmvStream::new(fs, &NmvOptions::default(), 10).unwrap();
        short.push([0.0; 3]);
        assert!(matches!(short.result(), Err(ComfortError::TooShort { .. })));
        let mut bad = NmvStream::new(fs, &NmvOptions::default(), 10).unwrap();
        bad.push([0.0, f64::NAN, 0.0]);
        assert!(matches!(
            bad.result(),
            Err(ComfortError::NonFinite {
                signal: "ay_mps2",
                index: 0,
                ..
            })
        ));
    }

    #[test]
    fn zero_input_gives_zero() {
        let zero = vec![0.0; 20_000];
        let r = nmv(&zero, &zero, &zero, FS_HZ, &NmvOptions::default()).unwrap();
        assert_eq!(r.nmv, 0.0);
        assert_eq!(r.windows, 2);
    }

    #[test]
    fn the_95th_percentile_takes_the_loudest_blocks() {
        // 20 blocks, the last one 10 times louder: h = 19 x 0.95 = 18.05, so a_95 is
        // the quiet value plus 5 % of the step up to the loud one. (The loud block
        // is the last so that the filters' ringing after it reaches no quiet block.)
        let fs = 500.0;
        let window = (WINDOW_S * fs) as usize;
        let n = 20 * window;
        let mut az: Vec<f64> = sine(1.0, 1.0, n as f64 / fs, fs);
        for x in &mut az[19 * window..] {
            *x *= 10.0;
        }
        let zero = vec![0.0; n];
        let opts = NmvOptions {
            discard_s: 0.0,
            ..NmvOptions::default()
        };
        let r = nmv(&zero, &zero, &az, fs, &opts).unwrap();
        assert_eq!(r.windows, 20);
        let quiet = 0.3911 / SQRT_2;
        let want = quiet + 0.05 * (10.0 * quiet - quiet);
        // The switch-on transient changes the loud block a little: 1 %.
        assert!(
            (r.az95_mps2 / want - 1.0).abs() < 0.01,
            "{} {want}",
            r.az95_mps2
        );
    }

    #[test]
    fn percentile_follows_its_definition() {
        assert_eq!(percentile(&[3.0], 0.95), Some(3.0));
        // h = 0.95: 1 + 0.95 (2 - 1).
        assert_eq!(percentile(&[2.0, 1.0], 0.95), Some(1.95));
        // 1..=20: h = 18.05, v = 19.05.
        let v: Vec<f64> = (1..=20).rev().map(f64::from).collect();
        assert!((percentile(&v, 0.95).unwrap() - 19.05).abs() < 1e-12);
        assert_eq!(percentile(&v, 1.0), Some(20.0));
        assert_eq!(percentile(&v, 0.0), Some(1.0));
        assert_eq!(percentile(&[], 0.95), None);
        assert_eq!(percentile(&[1.0, f64::NAN], 0.95), None);
        assert_eq!(percentile(&[1.0], 1.5), None);
    }

    #[test]
    fn the_verbal_scale_has_the_reference_bounds() {
        let names: Vec<&str> = [0.5, 1.0, 1.9, 2.0, 3.9, 4.0, 5.0, 5.1]
            .map(comfort_scale)
            .to_vec();
        assert_eq!(
            names,
            [
                "very comfortable",
                "comfortable",
                "comfortable",
                "medium",
                "medium",
                "uncomfortable",
                "uncomfortable",
                "very uncomfortable"
            ]
        );
    }

    #[test]
    fn block_rms_drops_the_partial_block() {
        let b = block_rms(&[3.0, -3.0, 4.0, 4.0, 100.0], 2);
        assert_eq!(b, vec![3.0, 4.0]);
        assert!(block_rms(&[1.0], 2).is_empty());
        assert!(block_rms(&[1.0], 0).is_empty());
    }

    #[test]
    fn bad_input_is_refused_with_the_value_named() {
        let ok = vec![0.0; 20_000];
        let opts = NmvOptions::default();
        let err = nmv(&ok, &ok, &ok[..100], FS_HZ, &opts).unwrap_err();
        assert!(matches!(err, ComfortError::LengthMismatch { az: 100, .. }));

        let mut bad = ok.clone();
        bad[1234] = f64::NAN;
        let err = nmv(&ok, &bad, &ok, FS_HZ, &opts).unwrap_err();
        assert!(err.to_string().contains("ay_mps2[1234] = NaN"), "{err}");

        // 14.999 s: the 10 s discard plus one 5 s block do not fit.
        let short = vec![0.0; 14_999];
        let err = nmv(&short, &short, &short, FS_HZ, &opts).unwrap_err();
        assert!(
            matches!(err, ComfortError::TooShort { needed: 15_000, .. }),
            "{err}"
        );
        assert!(err.to_string().contains("5 s window"), "{err}");
        let short = vec![0.0; 15_000];
        assert!(nmv(&short, &short, &short, FS_HZ, &opts).is_ok());

        let err = nmv(&ok, &ok, &ok, 100.0, &opts).unwrap_err();
        assert!(matches!(err, ComfortError::BadSampleRate { .. }), "{err}");

        for discard_s in [-1.0, f64::NAN] {
            let err = nmv(&ok, &ok, &ok, FS_HZ, &NmvOptions { discard_s, ..opts }).unwrap_err();
            assert!(matches!(err, ComfortError::BadDiscard(_)), "{err}");
        }
    }
}
