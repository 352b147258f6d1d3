//! Multisine excitation and its analysis. The one multisine design of the
//! model: lines on exact bins of one period ([`MultisineDesign::from_bins`]: any
//! bins, amplitude shape, phases and level; [`MultisineDesign::new`]: the
//! sweep's log-spaced equal lines with refined Schroeder phases; the
//! identification's interleaved, shaped lines in `identify::multisine`); the
//! spectra of whole periods ([`period_spectra`], also read by the
//! identification's line response); and the complex stiffness at every line
//! from them, with the noise and nonlinear distortion estimated as in the "best
//! linear approximation" practice of system identification (Pintelon and
//! Schoukens): the period-to-period spread gives the noise, the force at the
//! bins that were not excited gives the nonlinear distortion.
//!
//! The signal is periodic in its period `T`, every line an integer multiple of
//! `1/T`, so an FFT of exactly one period sees each line on one bin with no
//! leakage. The first period after the fade-in is discarded (the unit's
//! transient), the others are averaged.

use std::f64::consts::{PI, TAU};

use rustfft::num_complex::Complex64;
use rustfft::FftPlanner;

use crate::sensors::{correct_stiffness, SensorResponse};
use crate::signals::{smoothstep, Excitation, Motion, Phase, SignalError, SignalSample};

/// Most periods a design uses: more would only coarsen the frequency grid.
pub const MAX_PERIODS: usize = 8;
/// Fewest periods: one discarded as the transient, two to estimate the noise.
pub const MIN_PERIODS: usize = 3;
/// Most lines of a design.
pub const MAX_LINES: usize = 100;

pub(crate) fn invalid(
    field: &str,
    value: impl std::fmt::Display,
    reason: impl Into<String>,
) -> SignalError {
    SignalError::Invalid {
        field: field.into(),
        value: value.to_string(),
        reason: reason.into(),
    }
}

/// `Ok` for a positive finite `value`, else the error naming `field`.
fn positive(field: &str, value: f64) -> Result<(), SignalError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(invalid(field, value, "must be a positive finite number"))
    }
}

/// One excited line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line {
    /// Bin: the line is `bin / period_s` Hz.
    pub bin: usize,
    /// Frequency (Hz).
    pub freq_hz: f64,
    /// Stroke amplitude of this line (m, peak).
    pub amplitude_m: f64,
    /// Phase of its cosine (rad).
    pub phase_rad: f64,
}

/// A periodic multisine: lines on the bins of one period.
#[derive(Debug, Clone, PartialEq)]
pub struct MultisineDesign {
    period_s: f64,
    periods: usize,
    rms_m: f64,
    lines: Vec<Line>,
}

/// Stroke, velocity and acceleration at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kinematics {
    /// Stroke (m).
    pub z_m: f64,
    /// Velocity (m/s).
    pub v_m_s: f64,
    /// Acceleration (m/s^2).
    pub a_m_s2: f64,
}

/// How the phases of a design's lines are chosen.
#[derive(Debug, Clone, PartialEq)]
pub enum Phases {
    /// Schroeder's phases for the lines' bins and amplitudes ([`schroeder_phases`]).
    Schroeder,
    /// Schroeder's phases refined by iterative clipping ([`refine_phases`]): the
    /// lowest crest factor, for [`REFINE_ITERATIONS`] pairs of FFTs.
    Refined,
    /// One phase per line, lowest first, as given (rad).
    Given(Vec<f64>),
}

/// What a design's amplitudes are scaled to (the shape's ratios kept).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Level {
    /// The RMS stroke of the whole signal (m).
    Rms {
        /// RMS stroke (m).
        rms_m: f64,
    },
    /// The largest |stroke| over `samples` equally spaced instants of a period
    /// ([`MultisineDesign::stroke_table`]): the peak command of a loop running at
    /// `samples` a period.
    Peak {
        /// Peak stroke (m).
        peak_m: f64,
        /// Instants a period, above twice the top bin.
        samples: usize,
    },
}

/// `count` log-spaced values from `lo` to `hi` (both included; `lo` alone for a
/// count of 1): the targets the lines of a design are snapped to.
pub fn log_spaced(lo: f64, hi: f64, count: usize) -> impl Iterator<Item = f64> {
    let ratio = hi / lo;
    (0..count).map(move |i| {
        let x = if count > 1 {
            i as f64 / (count - 1) as f64
        } else {
            0.0
        };
        lo * ratio.powf(x)
    })
}

impl MultisineDesign {
    /// `lines` log-spaced lines from `f0_hz` to `f1_hz` over `duration_s` of whole
    /// periods, at `rms_m` RMS stroke in total.
    ///
    /// The number of periods is the most (up to [`MAX_PERIODS`]) that keeps the
    /// period at least `1 / f0_hz`, so the lowest line is on a bin; at least
    /// [`MIN_PERIODS`] must fit. Each log-spaced target is snapped to the nearest
    /// bin of `1 / period`, then pushed up (or, at the top, down) to keep the bins
    /// distinct, so at the low end, where bins are coarse, lines sit on
    /// consecutive bins; every line lies within `[f0_hz, f1_hz]`. Equal
    /// amplitudes, Schroeder phases refined by [`refine_phases`]
    /// ([`Phases::Refined`] in [`MultisineDesign::from_bins`]).
    pub fn new(
        f0_hz: f64,
        f1_hz: f64,
        lines: usize,
        duration_s: f64,
        rms_m: f64,
    ) -> Result<MultisineDesign, SignalError> {
        for (field, v) in [
            ("f0_hz", f0_hz),
            ("f1_hz", f1_hz),
            ("duration_s", duration_s),
            ("rms_m", rms_m),
        ] {
            positive(field, v)?;
        }
        if f1_hz <= f0_hz {
            return Err(invalid(
                "f1_hz",
                f1_hz,
                format!("must be above f0_hz = {f0_hz}"),
            ));
        }
        if !(2..=MAX_LINES).contains(&lines) {
            return Err(invalid(
                "lines",
                lines,
                format!("must be in [2, {MAX_LINES}]"),
            ));
        }
        // Periods of at least 1/f0: floor(duration * f0), with rounding slack.
        let fit = (duration_s * f0_hz * (1.0 + 1e-9)).floor();
        if fit < MIN_PERIODS as f64 {
            return Err(invalid(
                "duration_s",
                duration_s,
                format!(
                    "must be at least {MIN_PERIODS} periods of the lowest line ({} s at {f0_hz} Hz): \
                     one is discarded as the transient, two estimate the noise",
                    MIN_PERIODS as f64 / f0_hz
                ),
            ));
        }
        let periods = (fit as usize).min(MAX_PERIODS);
        let period_s = duration_s / periods as f64;
        // Lines within [f0, f1]: the band's bins rounded inwards (with rounding slack).
        let k0 = ((f0_hz * period_s - 1e-9).ceil() as usize).max(1);
        let k1 = (f1_hz * period_s + 1e-9).floor() as usize;
        if k1 + 1 < k0 + lines {
            return Err(invalid(
                "lines",
                lines,
                format!(
                    "only {} distinct bins of 1/{period_s:.3} s lie between {f0_hz} and {f1_hz} Hz \
                     ({periods} periods of {period_s:.3} s): ask for fewer lines or a longer duration",
                    (k1 + 1).saturating_sub(k0)
                ),
            ));
        }
        let mut bins: Vec<usize> = log_spaced(k0 as f64, k1 as f64, lines)
            .map(|k| k.round() as usize)
            .collect();
        for i in 1..lines {
            bins[i] = bins[i].max(bins[i - 1] + 1);
        }
        // Pushing up may overrun the top bin: pull back down from there.
        bins[lines - 1] = bins[lines - 1].min(k1);
        for i in (0..lines - 1).rev() {
            bins[i] = bins[i].min(bins[i + 1] - 1);
        }
        MultisineDesign::from_bins(
            period_s,
            periods,
            &bins,
            &vec![1.0; lines],
            Phases::Refined,
            Level::Rms { rms_m },
        )
    }

    /// Lines on `bins` (distinct, increasing, not DC) of a period of `period_s`,
    /// `periods` of them in the record (1 where the user repeats the period
    /// itself, as the identification program does), with amplitudes in the
    /// ratios of `shape` (one positive number per line) scaled to `level`, and
    /// `phases`.
    pub fn from_bins(
        period_s: f64,
        periods: usize,
        bins: &[usize],
        shape: &[f64],
        phases: Phases,
        level: Level,
    ) -> Result<MultisineDesign, SignalError> {
        positive("period_s", period_s)?;
        if periods == 0 {
            return Err(invalid("periods", periods, "must be at least 1"));
        }
        if bins.is_empty() || bins[0] == 0 || bins.windows(2).any(|w| w[1] <= w[0]) {
            return Err(invalid(
                "bins",
                format!("{bins:?}"),
                "must be at least one, distinct, increasing and above 0 (DC)",
            ));
        }
        if shape.len() != bins.len() || !shape.iter().all(|a| a.is_finite() && *a > 0.0) {
            return Err(invalid(
                "shape",
                format!("{shape:?}"),
                format!(
                    "must be {} positive finite numbers, one per line",
                    bins.len()
                ),
            ));
        }
        if let Phases::Given(p) = &phases {
            if p.len() != bins.len() || !p.iter().all(|p| p.is_finite()) {
                return Err(invalid(
                    "phases",
                    format!("{p:?}"),
                    format!("must be {} finite numbers, one per line", bins.len()),
                ));
            }
        }
        let top = bins[bins.len() - 1];
        let (amplitudes, rms_m) = match level {
            Level::Rms { rms_m } => {
                positive("rms_m", rms_m)?;
                // Each line's RMS is its amplitude / sqrt(2).
                let scale = rms_m * (2.0 / shape.iter().map(|a| a * a).sum::<f64>()).sqrt();
                (shape.iter().map(|a| a * scale).collect(), rms_m)
            }
            Level::Peak { peak_m, samples } => {
                positive("peak_m", peak_m)?;
                if samples <= 2 * top {
                    return Err(invalid(
                        "samples",
                        samples,
                        format!("must be above twice the top bin ({top})"),
                    ));
                }
                // Scaled once the phases, and so the peak, are known.
                (shape.to_vec(), f64::NAN)
            }
        };
        let phases = match phases {
            Phases::Schroeder => schroeder_phases(bins, &amplitudes),
            Phases::Refined => {
                refine_phases(bins, &amplitudes, schroeder_phases(bins, &amplitudes))
            }
            Phases::Given(p) => p,
        };
        let mut design = MultisineDesign {
            period_s,
            periods,
            rms_m,
            lines: bins
                .iter()
                .zip(amplitudes)
                .zip(phases)
                .map(|((&bin, amplitude_m), phase_rad)| Line {
                    bin,
                    freq_hz: bin as f64 / period_s,
                    amplitude_m,
                    phase_rad,
                })
                .collect(),
        };
        if let Level::Peak { peak_m, samples } = level {
            let peak = design
                .stroke_table(samples)
                .iter()
                .fold(0.0, |p: f64, x| p.max(x.abs()));
            for l in &mut design.lines {
                l.amplitude_m *= peak_m / peak;
            }
            design.rms_m = (design
                .lines
                .iter()
                .map(|l| l.amplitude_m.powi(2))
                .sum::<f64>()
                / 2.0)
                .sqrt();
        }
        Ok(design)
    }

    /// The period (s).
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// Whole periods in the record (the first is discarded by the analysis).
    pub fn periods(&self) -> usize {
        self.periods
    }

    /// Length of the periodic part, all periods (s).
    pub fn duration_s(&self) -> f64 {
        self.period_s * self.periods as f64
    }

    /// RMS stroke (m).
    pub fn rms_m(&self) -> f64 {
        self.rms_m
    }

    /// The lines, lowest first.
    pub fn lines(&self) -> &[Line] {
        &self.lines
    }

    /// Stroke, velocity and acceleration of the periodic signal at `t_s`.
    pub fn sample(&self, t_s: f64) -> Kinematics {
        let mut k = Kinematics {
            z_m: 0.0,
            v_m_s: 0.0,
            a_m_s2: 0.0,
        };
        for l in &self.lines {
            let w = TAU * l.freq_hz;
            // The phase within one period keeps the argument small over long runs.
            let (s, c) =
                (TAU * (l.bin as f64 * (t_s / self.period_s).fract()) + l.phase_rad).sin_cos();
            k.z_m += l.amplitude_m * c;
            k.v_m_s -= l.amplitude_m * w * s;
            k.a_m_s2 -= l.amplitude_m * w * w * c;
        }
        k
    }

    /// The stroke at the `samples` instants `m period / samples`, `m` from 0, of
    /// one period: what a loop running at `samples` a period commands. Each
    /// line's bin times `m` is reduced modulo `samples` in whole numbers first, so
    /// the table is exactly periodic whatever the bin.
    pub fn stroke_table(&self, samples: usize) -> Vec<f64> {
        let mut x = vec![0.0; samples];
        for l in &self.lines {
            for (m, x) in x.iter_mut().enumerate() {
                let turns = ((l.bin * m) % samples) as f64 / samples as f64;
                *x += l.amplitude_m * (TAU * turns + l.phase_rad).cos();
            }
        }
        x
    }

    /// Largest |stroke| over one period divided by the RMS stroke, from
    /// `samples` instants of the period.
    pub fn crest_factor(&self, samples: usize) -> f64 {
        let peak = self
            .stroke_table(samples)
            .iter()
            .fold(0.0, |p: f64, z| p.max(z.abs()));
        peak / self.rms_m
    }
}

/// Schroeder's phases for lines on `bins` with `amplitudes`: the phases of a
/// swept sine that spends at each line a time proportional to its power,
/// `phi_i = -2 pi sum_{l<i} (k_i - k_l) p_l` with `p_l` the line's share of the
/// power (Schroeder 1970, generalised from consecutive to arbitrary bins), which
/// keeps the crest factor low.
pub fn schroeder_phases(bins: &[usize], amplitudes: &[f64]) -> Vec<f64> {
    let total: f64 = amplitudes.iter().map(|a| a * a).sum();
    let p: Vec<f64> = amplitudes.iter().map(|a| a * a / total).collect();
    (0..bins.len())
        .map(|i| {
            let s: f64 = (0..i).map(|l| (bins[i] - bins[l]) as f64 * p[l]).sum();
            (-2.0 * PI * s).rem_euclid(TAU)
        })
        .collect()
}

/// Iterations of [`refine_phases`].
pub const REFINE_ITERATIONS: usize = 200;

/// Lowers the crest factor of lines on `bins` with `amplitudes`, starting from
/// `phases`, by iterative clipping (van der Ouderaa, Schoukens and Renneboog
/// 1988): clip the time signal of one period to a fraction of its peak, keep the
/// phases of the clipped signal's excited bins and the amplitudes as designed;
/// the best phases found are returned. Schroeder's phases assume dense
/// consecutive lines; on the sparse lines of a log-spaced design they leave
/// crest factors near 3, which this brings down to about 1.5.
pub fn refine_phases(bins: &[usize], amplitudes: &[f64], phases: Vec<f64>) -> Vec<f64> {
    let top = bins.iter().copied().max().unwrap_or(1);
    // Enough samples a period that the sampled peak is near the true one.
    let m = (32 * top).next_power_of_two().max(256);
    let mut planner = FftPlanner::<f64>::new();
    let inverse = planner.plan_fft_inverse(m);
    let forward = planner.plan_fft_forward(m);
    let synthesise = |ph: &[f64]| -> Vec<f64> {
        let mut buf = vec![Complex64::new(0.0, 0.0); m];
        for ((&k, &a), &p) in bins.iter().zip(amplitudes).zip(ph) {
            // Half the amplitude at +k (and the conjugate at -k) gives a cos(...).
            buf[k % m] += Complex64::from_polar(0.5 * a, p);
            buf[(m - k % m) % m] += Complex64::from_polar(0.5 * a, -p);
        }
        inverse.process(&mut buf);
        buf.iter().map(|c| c.re).collect()
    };
    let crest = |x: &[f64]| -> f64 {
        let peak = x.iter().fold(0.0f64, |p, v| p.max(v.abs()));
        let rms = (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt();
        peak / rms
    };
    let mut best = phases.clone();
    let mut current = phases;
    let mut x = synthesise(&current);
    let mut best_cf = crest(&x);
    for _ in 0..REFINE_ITERATIONS {
        let peak = x.iter().fold(0.0f64, |p, v| p.max(v.abs()));
        let limit = 0.85 * peak;
        let mut buf: Vec<Complex64> = x
            .iter()
            .map(|&v| Complex64::new(v.clamp(-limit, limit), 0.0))
            .collect();
        forward.process(&mut buf);
        current = bins
            .iter()
            .map(|&k| buf[k % m].arg().rem_euclid(TAU))
            .collect();
        x = synthesise(&current);
        let cf = crest(&x);
        if cf < best_cf {
            best_cf = cf;
            best.clone_from(&current);
        }
    }
    best
}

/// A multisine in roll or heave as an excitation: faded in over `fade_s`, the
/// design's periods at full amplitude, faded out over `fade_s`. Time 0 of the
/// periodic signal is the end of the fade-in.
#[derive(Debug, Clone, PartialEq)]
pub struct Multisine {
    motion: Motion,
    design: MultisineDesign,
    fade_s: f64,
}

impl Multisine {
    /// `design` in `motion`, with fades of `fade_s` (at most one period).
    pub fn new(
        motion: Motion,
        design: MultisineDesign,
        fade_s: f64,
    ) -> Result<Multisine, SignalError> {
        if !(fade_s.is_finite() && fade_s > 0.0 && fade_s <= design.period_s * (1.0 + 1e-9)) {
            return Err(invalid(
                "fade_s",
                fade_s,
                format!(
                    "must be positive and at most one period ({} s)",
                    design.period_s
                ),
            ));
        }
        Ok(Multisine {
            motion,
            design,
            fade_s,
        })
    }

    /// Roll or heave.
    pub fn motion(&self) -> Motion {
        self.motion
    }

    /// The design.
    pub fn design(&self) -> &MultisineDesign {
        &self.design
    }

    /// Length of each fade (s).
    pub fn fade_s(&self) -> f64 {
        self.fade_s
    }

    /// Start of period `p` (0-based) from the start of the signal (s).
    pub fn period_start_s(&self, p: usize) -> f64 {
        self.fade_s + p as f64 * self.design.period_s
    }

    /// Stroke, velocity and acceleration (left side) at `t_s` from the start,
    /// fades included.
    pub fn kinematics(&self, t_s: f64) -> (Kinematics, Phase) {
        let steady = self.design.duration_s();
        let total = steady + 2.0 * self.fade_s;
        if !(0.0..=total).contains(&t_s) {
            let rest = Kinematics {
                z_m: 0.0,
                v_m_s: 0.0,
                a_m_s2: 0.0,
            };
            return (rest, Phase::Done);
        }
        let k = self.design.sample(t_s - self.fade_s);
        // Envelope value, first and second derivatives.
        let (e, de, dde, phase) = if t_s < self.fade_s {
            let (e, de, dde) = smoothstep2(t_s / self.fade_s);
            (
                e,
                de / self.fade_s,
                dde / self.fade_s.powi(2),
                Phase::FadeIn,
            )
        } else if t_s > self.fade_s + steady {
            let (e, de, dde) = smoothstep2((total - t_s) / self.fade_s);
            (
                e,
                -de / self.fade_s,
                dde / self.fade_s.powi(2),
                Phase::FadeOut,
            )
        } else {
            (1.0, 0.0, 0.0, Phase::Steady)
        };
        (
            Kinematics {
                z_m: e * k.z_m,
                v_m_s: de * k.z_m + e * k.v_m_s,
                a_m_s2: dde * k.z_m + 2.0 * de * k.v_m_s + e * k.a_m_s2,
            },
            phase,
        )
    }
}

/// The C2 smoothstep, its first and its second derivative.
fn smoothstep2(x: f64) -> (f64, f64, f64) {
    let (e, de) = smoothstep(x);
    let x = x.clamp(0.0, 1.0);
    (e, de, 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x))
}

impl Excitation for Multisine {
    fn duration_s(&self) -> f64 {
        self.design.duration_s() + 2.0 * self.fade_s
    }

    fn sample(&self, t_s: f64) -> SignalSample {
        let (k, phase) = self.kinematics(t_s);
        SignalSample {
            strokes: self.motion.strokes(k.z_m, k.v_m_s),
            segment: 0,
            // The fundamental: the multisine repeats at this frequency.
            freq_hz: 1.0 / self.design.period_s,
            segment_t_s: t_s,
            phase,
        }
    }
}

/// Linear interpolation of the record (`t_s`, `x`) (time increasing) at `n`
/// instants `t0_s + i dt_s`; `None` if an instant lies outside the record.
pub fn resample(t_s: &[f64], x: &[f64], t0_s: f64, dt_s: f64, n: usize) -> Option<Vec<f64>> {
    if t_s.len() != x.len() || t_s.len() < 2 {
        return None;
    }
    let mut out = Vec::with_capacity(n);
    let mut j = 0;
    let slack = 1e-9 * dt_s;
    for i in 0..n {
        let t = t0_s + i as f64 * dt_s;
        if t < t_s[0] - slack || t > t_s[t_s.len() - 1] + slack {
            return None;
        }
        while j + 2 < t_s.len() && t_s[j + 1] <= t {
            j += 1;
        }
        let span = t_s[j + 1] - t_s[j];
        let frac = if span > 0.0 {
            ((t - t_s[j]) / span).clamp(0.0, 1.0)
        } else {
            0.0
        };
        out.push(x[j] + frac * (x[j + 1] - x[j]));
    }
    Some(out)
}

/// The figures of one line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineResult {
    /// Frequency (Hz).
    pub freq_hz: f64,
    /// Bin of the period.
    pub bin: usize,
    /// Measured stroke amplitude at the line (m, peak).
    pub amplitude_m: f64,
    /// Storage stiffness K' = Re(F/Z) (N/m).
    pub k_storage_n_per_m: f64,
    /// Loss stiffness K'' = Im(F/Z) (N/m).
    pub k_loss_n_per_m: f64,
    /// Loss angle atan2(K'', K') (degrees).
    pub loss_angle_deg: f64,
    /// Standard deviation of |K*| from the period-to-period spread, relative to
    /// |K*| (the noise left in the average of the periods).
    pub noise_rel: f64,
    /// Force and stroke at the nearest non-excited bins relative to the line's
    /// (in quadrature): the size of the nonlinear distortion (plus noise) that
    /// the line's K* carries.
    pub distortion_rel: f64,
}

/// The whole analysis of one multisine record.
#[derive(Debug, Clone, PartialEq)]
pub struct MultisineAnalysis {
    /// One per excited line, lowest first.
    pub lines: Vec<LineResult>,
    /// Periods averaged (the first of the record is discarded).
    pub periods_used: usize,
    /// RMS force at the non-excited odd bins (up to three times the top line),
    /// relative to the RMS force at the excited lines.
    pub distortion_odd_rel: f64,
    /// The same at the non-excited even bins.
    pub distortion_even_rel: f64,
    /// The noise floor of the averaged force (period-to-period spread over the
    /// same non-excited bins, divided by the square root of the periods),
    /// relative to the RMS force at the excited lines: distortion well above it
    /// is the unit's nonlinearity, not noise.
    pub noise_floor_rel: f64,
}

impl MultisineAnalysis {
    /// The analysis of the true stroke and force from that of the readings of
    /// channels with the known responses `position` and `force`: at each line
    /// `K* H_position / H_force` and amplitude `|Z| / |H_position|`
    /// ([`crate::sensors::correct_stiffness`]). Exact for linear channels; the
    /// noise, distortion and noise floor are ratios at one line or over a band
    /// and are kept as read.
    pub fn corrected(mut self, position: &SensorResponse, force: &SensorResponse) -> Self {
        for l in &mut self.lines {
            let k = correct_stiffness(
                Complex64::new(l.k_storage_n_per_m, l.k_loss_n_per_m),
                position,
                force,
                l.freq_hz,
            );
            l.amplitude_m /= position.response(l.freq_hz).norm();
            l.k_storage_n_per_m = k.re;
            l.k_loss_n_per_m = k.im;
            l.loss_angle_deg = k.im.atan2(k.re).to_degrees();
        }
        self
    }
}

/// Why a record cannot be analysed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MultisineError {
    /// Stroke and force records differ in length, or do not hold whole periods.
    #[error("records of {z} stroke and {f} force samples do not hold whole periods of {per_period} samples")]
    NotWholePeriods {
        /// Stroke samples.
        z: usize,
        /// Force samples.
        f: usize,
        /// Samples per period.
        per_period: usize,
    },
    /// Too few periods.
    #[error("{got} periods recorded: at least {MIN_PERIODS} are needed (the first is discarded)")]
    TooFewPeriods {
        /// Periods in the record.
        got: usize,
    },
    /// A line lies at or above the Nyquist bin of the sampling.
    #[error("line at bin {bin} is not below the Nyquist bin {nyquist} of {per_period} samples per period")]
    AboveNyquist {
        /// Its bin.
        bin: usize,
        /// Nyquist bin.
        nyquist: usize,
        /// Samples per period.
        per_period: usize,
    },
    /// A sample is not finite.
    #[error("sample {0} is not a finite number")]
    NotFinite(usize),
    /// No stroke at a line.
    #[error("no stroke at the {0} Hz line: stiffness undefined")]
    NoMotion(f64),
}

/// Analyses `z_m` (stroke) and `force_n` (force applied to the unit), sampled
/// uniformly at `per_period` samples per period of `design` and starting at a
/// period boundary (any phase relative to the design: only F/Z matters). The
/// first period is discarded, the others averaged.
pub fn analyse(
    design: &MultisineDesign,
    z_m: &[f64],
    force_n: &[f64],
    per_period: usize,
) -> Result<MultisineAnalysis, MultisineError> {
    if per_period == 0 || z_m.len() != force_n.len() || !z_m.len().is_multiple_of(per_period) {
        return Err(MultisineError::NotWholePeriods {
            z: z_m.len(),
            f: force_n.len(),
            per_period,
        });
    }
    let periods = z_m.len() / per_period;
    if periods < MIN_PERIODS {
        return Err(MultisineError::TooFewPeriods { got: periods });
    }
    let nyquist = per_period / 2;
    if let Some(l) = design.lines.iter().find(|l| l.bin >= nyquist) {
        return Err(MultisineError::AboveNyquist {
            bin: l.bin,
            nyquist,
            per_period,
        });
    }
    if let Some(i) = (0..z_m.len()).find(|&i| !(z_m[i].is_finite() && force_n[i].is_finite())) {
        return Err(MultisineError::NotFinite(i));
    }
    let used = periods - 1;
    let zs = period_spectra(&z_m[per_period..], per_period);
    let fs = period_spectra(&force_n[per_period..], per_period);
    let mean = |s: &[Vec<Complex64>], k: usize| -> Complex64 {
        s.iter().map(|v| v[k]).sum::<Complex64>() / used as f64
    };
    // Standard deviation of the mean over the periods.
    let std_of_mean = |s: &[Vec<Complex64>], k: usize| -> f64 {
        let m = mean(s, k);
        let var = s.iter().map(|v| (v[k] - m).norm_sqr()).sum::<f64>() / (used - 1) as f64;
        (var / used as f64).sqrt()
    };
    let excited: Vec<bool> = {
        let mut e = vec![false; nyquist];
        for l in &design.lines {
            e[l.bin] = true;
        }
        e
    };
    let scale = 2.0 / per_period as f64;
    let mut lines = Vec::with_capacity(design.lines.len());
    for l in &design.lines {
        let (z, f) = (mean(&zs, l.bin), mean(&fs, l.bin));
        if z.norm() == 0.0 {
            return Err(MultisineError::NoMotion(l.freq_hz));
        }
        let k = f / z;
        let per: Vec<Complex64> = zs
            .iter()
            .zip(&fs)
            .map(|(z, f)| f[l.bin] / z[l.bin])
            .collect();
        let per_mean = per.iter().sum::<Complex64>() / used as f64;
        let var = per.iter().map(|x| (x - per_mean).norm_sqr()).sum::<f64>() / (used - 1) as f64;
        let noise_rel = (var / used as f64).sqrt() / k.norm();
        let det = detection_bins(&excited, l.bin);
        let rel = |s: &[Vec<Complex64>], at: Complex64| -> f64 {
            if det.is_empty() {
                return f64::NAN;
            }
            let p = det.iter().map(|&b| mean(s, b).norm_sqr()).sum::<f64>() / det.len() as f64;
            p.sqrt() / at.norm()
        };
        let distortion_rel = rel(&fs, f).hypot(rel(&zs, z));
        lines.push(LineResult {
            freq_hz: l.freq_hz,
            bin: l.bin,
            amplitude_m: z.norm() * scale,
            k_storage_n_per_m: k.re,
            k_loss_n_per_m: k.im,
            loss_angle_deg: k.im.atan2(k.re).to_degrees(),
            noise_rel,
            distortion_rel,
        });
    }
    let top = design.lines.last().map_or(1, |l| l.bin);
    let excited_rms = (design
        .lines
        .iter()
        .map(|l| mean(&fs, l.bin).norm_sqr())
        .sum::<f64>()
        / design.lines.len() as f64)
        .sqrt();
    let band = 1..(3 * top + 1).min(nyquist);
    let rms_over = |keep: &dyn Fn(usize) -> bool, value: &dyn Fn(usize) -> f64| -> f64 {
        let sel: Vec<usize> = band.clone().filter(|&b| !excited[b] && keep(b)).collect();
        if sel.is_empty() {
            return f64::NAN;
        }
        (sel.iter().map(|&b| value(b).powi(2)).sum::<f64>() / sel.len() as f64).sqrt() / excited_rms
    };
    let level = |b: usize| mean(&fs, b).norm();
    let noise = |b: usize| std_of_mean(&fs, b);
    Ok(MultisineAnalysis {
        lines,
        periods_used: used,
        distortion_odd_rel: rms_over(&|b| b % 2 == 1, &level),
        distortion_even_rel: rms_over(&|b| b % 2 == 0, &level),
        noise_floor_rel: rms_over(&|_| true, &noise),
        // (the noise floor over every non-excited bin of the band)
    })
}

/// The FFT of every whole period of `x`, `samples_per_period` samples each
/// from the start (a partial period at the end is left out), unscaled, bins 0
/// to `samples_per_period / 2`: each line of a periodic signal, period by
/// period, on its own bin with no window and no leakage. Shared by the
/// multisine analysis here and the identification's line response.
pub fn period_spectra(x: &[f64], samples_per_period: usize) -> Vec<Vec<Complex64>> {
    if samples_per_period == 0 {
        return Vec::new();
    }
    let fft = FftPlanner::<f64>::new().plan_fft_forward(samples_per_period);
    x.chunks_exact(samples_per_period)
        .map(|period| {
            let mut buf: Vec<Complex64> = period.iter().map(|&v| Complex64::new(v, 0.0)).collect();
            fft.process(&mut buf);
            buf.truncate(samples_per_period / 2 + 1);
            buf
        })
        .collect()
}

/// The nearest non-excited bins below and above `bin` (not DC), at most one on
/// each side: where the nonlinear distortion around the line is read.
fn detection_bins(excited: &[bool], bin: usize) -> Vec<usize> {
    let below = (1..bin).rev().find(|&b| !excited[b]);
    let above = (bin + 1..excited.len()).find(|&b| !excited[b]);
    below.into_iter().chain(above).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn design() -> MultisineDesign {
        MultisineDesign::new(0.5, 8.0, 8, 10.0, 0.002).unwrap()
    }

    /// Samples `f(t)` over the design's periods at `per_period` samples a period.
    fn record(
        d: &MultisineDesign,
        per_period: usize,
        f: impl Fn(f64, Kinematics) -> f64,
    ) -> Vec<f64> {
        let dt = d.period_s() / per_period as f64;
        (0..per_period * d.periods())
            .map(|i| {
                let t = i as f64 * dt;
                f(t, d.sample(t))
            })
            .collect()
    }

    #[test]
    fn lines_sit_on_distinct_bins_of_the_period_between_the_ends() {
        let d = design();
        assert_eq!(d.periods(), 5);
        assert!((d.period_s() - 2.0).abs() < 1e-12);
        let l = d.lines();
        assert_eq!(l.len(), 8);
        assert!((l[0].freq_hz - 0.5).abs() < 1e-12);
        assert!((l[7].freq_hz - 8.0).abs() < 1e-12);
        for w in l.windows(2) {
            assert!(w[1].bin > w[0].bin);
        }
        for x in l {
            // Exactly bin / period: periodic in the record.
            assert!((x.freq_hz * d.period_s() - x.bin as f64).abs() < 1e-9);
        }
        // Bins rounded inwards: every line within the band, whatever the period.
        let d = MultisineDesign::new(0.3, 50.0, 20, 10.0, 0.001).unwrap();
        assert!((d.period_s() - 10.0 / 3.0).abs() < 1e-12);
        for l in d.lines() {
            assert!(
                l.freq_hz >= 0.3 - 1e-12 && l.freq_hz <= 50.0 + 1e-12,
                "{l:?}"
            );
        }
        // A design whose low end is fine enough for log spacing keeps the ratios.
        let d = MultisineDesign::new(1.0, 64.0, 7, 40.0, 0.001).unwrap();
        let f: Vec<f64> = d.lines().iter().map(|l| l.freq_hz).collect();
        for w in f.windows(2) {
            assert!((w[1] / w[0] - 2.0).abs() < 0.05, "{f:?}");
        }
    }

    #[test]
    fn the_rms_stroke_is_the_requested_one() {
        let d = design();
        let n = 4000;
        let z = record(&d, n, |_, k| k.z_m);
        let rms = (z[..n].iter().map(|z| z * z).sum::<f64>() / n as f64).sqrt();
        assert!((rms - 0.002).abs() < 1e-12, "{rms}");
    }

    #[test]
    fn schroeder_phases_refined_keep_the_crest_factor_low() {
        for lines in [3, 4, 6, 8, 12, 16] {
            let d = MultisineDesign::new(0.5, 8.0, lines, 10.0, 0.002).unwrap();
            let cf = d.crest_factor(20_000);
            if lines >= 6 {
                assert!(cf < 1.8, "{lines} lines: crest factor {cf}");
            }
            // Zero phases: all lines peak together, sqrt(2 N).
            let mut flat = d.clone();
            flat.lines.iter_mut().for_each(|l| l.phase_rad = 0.0);
            let flat_cf = flat.crest_factor(20_000);
            assert!((flat_cf - (2.0 * lines as f64).sqrt()).abs() < 1e-9);
            // Schroeder's own phases, before the clipping refinement.
            let bins: Vec<usize> = d.lines().iter().map(|l| l.bin).collect();
            let mut schroeder = d.clone();
            let p = schroeder_phases(&bins, &vec![1.0; lines]);
            schroeder
                .lines
                .iter_mut()
                .zip(p)
                .for_each(|(l, p)| l.phase_rad = p);
            let s_cf = schroeder.crest_factor(20_000);
            assert!(
                cf <= s_cf * 1.01 && s_cf <= flat_cf + 1e-9,
                "{lines}: {cf} {s_cf} {flat_cf}"
            );
        }
        // Consecutive bins: Schroeder's classic phases -pi k (k - 1) / N.
        let p = schroeder_phases(&[1, 2, 3, 4, 5], &[1.0; 5]);
        for (i, ph) in p.iter().enumerate() {
            let k = (i + 1) as f64;
            let want = (-PI * k * (k - 1.0) / 5.0).rem_euclid(TAU);
            assert!((ph - want).abs() < 1e-9 || (ph - want).abs() > TAU - 1e-9);
        }
    }

    #[test]
    fn velocity_and_acceleration_are_the_derivatives_with_the_fades() {
        let d = MultisineDesign::new(0.5, 8.0, 6, 6.0, 0.002).unwrap();
        let m = Multisine::new(Motion::Roll, d, 1.0).unwrap();
        let h = 1e-6;
        let total = m.duration_s();
        let mut t = 0.003;
        while t < total - 0.003 {
            let (k, _) = m.kinematics(t);
            let (kp, _) = m.kinematics(t + h);
            let (km, _) = m.kinematics(t - h);
            let v = (kp.z_m - km.z_m) / (2.0 * h);
            let a = (kp.v_m_s - km.v_m_s) / (2.0 * h);
            assert!((v - k.v_m_s).abs() < 1e-6, "t {t}: {v} vs {}", k.v_m_s);
            assert!((a - k.a_m_s2).abs() < 1e-4, "t {t}: {a} vs {}", k.a_m_s2);
            t += 0.0137;
        }
        // Starts and ends at rest.
        for t in [0.0, total] {
            let (k, _) = m.kinematics(t);
            assert!(k.z_m.abs() < 1e-15 && k.v_m_s.abs() < 1e-12, "{k:?}");
        }
        assert_eq!(m.kinematics(total + 0.1).1, Phase::Done);
        assert_eq!(m.kinematics(m.period_start_s(0) + 0.1).1, Phase::Steady);
    }

    #[test]
    fn a_kelvin_voigt_element_gives_exactly_k_and_c_omega() {
        let (k, c) = (2.0e6, 3.0e4);
        let d = design();
        let n = 1000;
        let z = record(&d, n, |_, s| s.z_m);
        let f = record(&d, n, |_, s| k * s.z_m + c * s.v_m_s);
        let a = analyse(&d, &z, &f, n).unwrap();
        assert_eq!(a.periods_used, 4);
        for (r, l) in a.lines.iter().zip(d.lines()) {
            let w = TAU * l.freq_hz;
            assert!((r.k_storage_n_per_m / k - 1.0).abs() < 1e-9, "{r:?}");
            assert!((r.k_loss_n_per_m / (c * w) - 1.0).abs() < 1e-9, "{r:?}");
            assert!((r.loss_angle_deg - (c * w / k).atan().to_degrees()).abs() < 1e-7);
            assert!((r.amplitude_m / l.amplitude_m - 1.0).abs() < 1e-9);
            assert!(r.noise_rel < 1e-9 && r.distortion_rel < 1e-9, "{r:?}");
        }
        assert!(a.distortion_odd_rel < 1e-9 && a.distortion_even_rel < 1e-9);
    }

    #[test]
    fn nonlinearity_shows_at_the_non_excited_bins_and_noise_in_the_spread() {
        let d = design();
        let n = 1000;
        let z = record(&d, n, |_, s| s.z_m);
        // A hardening spring: odd distortion only.
        let cubic = record(&d, n, |_, s| 1e6 * s.z_m + 5e10 * s.z_m.powi(3));
        let a = analyse(&d, &z, &cubic, n).unwrap();
        assert!(a.distortion_odd_rel > 1e-3, "{a:?}");
        // A symmetric nonlinearity of a signal with lines on odd and even bins puts
        // distortion on both; a square law (asymmetric) as well.
        assert!(a
            .lines
            .iter()
            .all(|l| l.distortion_rel > 1e-4 && l.noise_rel < 1e-9));
        // Noise that differs from period to period: the spread sees it.
        let mut seed = 12345u64;
        let mut noise = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 200.0
        };
        let noisy: Vec<f64> = z.iter().map(|z| 1e6 * z + noise()).collect();
        let b = analyse(&d, &z, &noisy, n).unwrap();
        assert!(b.noise_floor_rel > 1e-5, "{b:?}");
        assert!(b
            .lines
            .iter()
            .all(|l| l.noise_rel > 1e-6 && l.noise_rel < 0.05));
        for l in &b.lines {
            assert!((l.k_storage_n_per_m / 1e6 - 1.0).abs() < 0.05);
        }
    }

    #[test]
    fn sensor_dynamics_are_undone_at_every_line() {
        use crate::sensors::LowPass;
        // A Kelvin-Voigt element read through a 100 Hz first-order load cell and a
        // 2 ms late, 1.02 gain position channel: K*_read = K* H_force / H_position.
        let (k, c) = (2.0e6, 3.0e4);
        let force = SensorResponse {
            low_pass: LowPass::FirstOrder { cutoff_hz: 100.0 },
            ..SensorResponse::IDENTITY
        };
        let position = SensorResponse {
            gain: 1.02,
            delay_s: 0.002,
            ..SensorResponse::IDENTITY
        };
        let d = design();
        let n = 1000;
        let z = record(&d, n, |_, s| s.z_m);
        let f = record(&d, n, |_, s| k * s.z_m + c * s.v_m_s);
        let truth = analyse(&d, &z, &f, n).unwrap();
        let mut read = truth.clone();
        for l in &mut read.lines {
            let h = force.response(l.freq_hz) / position.response(l.freq_hz);
            let kr = Complex64::new(l.k_storage_n_per_m, l.k_loss_n_per_m) * h;
            l.k_storage_n_per_m = kr.re;
            l.k_loss_n_per_m = kr.im;
            l.amplitude_m *= position.response(l.freq_hz).norm();
        }
        let back = read.corrected(&position, &force);
        for (b, t) in back.lines.iter().zip(&truth.lines) {
            assert!((b.k_storage_n_per_m / t.k_storage_n_per_m - 1.0).abs() < 1e-12);
            assert!((b.k_loss_n_per_m / t.k_loss_n_per_m - 1.0).abs() < 1e-12);
            assert!((b.amplitude_m / t.amplitude_m - 1.0).abs() < 1e-12);
            assert!((b.loss_angle_deg - t.loss_angle_deg).abs() < 1e-9);
        }
    }

    #[test]
    fn a_design_from_bins_keeps_the_shape_the_phases_and_the_level() {
        let bins = [3, 5, 9];
        let shape = [1.0, 0.5, 0.25];
        let given = vec![0.3, -1.0, 2.0];
        let d = MultisineDesign::from_bins(
            2.0,
            4,
            &bins,
            &shape,
            Phases::Given(given.clone()),
            Level::Rms { rms_m: 0.001 },
        )
        .unwrap();
        assert_eq!((d.period_s(), d.periods(), d.rms_m()), (2.0, 4, 0.001));
        // RMS of a sum of cosines on distinct bins: sqrt(sum a^2 / 2).
        let a: Vec<f64> = d.lines().iter().map(|l| l.amplitude_m).collect();
        let rms = (a.iter().map(|a| a * a).sum::<f64>() / 2.0).sqrt();
        assert!((rms - 0.001).abs() < 1e-15);
        for ((l, s), (&k, p)) in d.lines().iter().zip(shape).zip(bins.iter().zip(&given)) {
            assert!((l.amplitude_m / a[0] - s).abs() < 1e-12);
            assert_eq!((l.bin, l.phase_rad), (k, *p));
            assert!((l.freq_hz - k as f64 / 2.0).abs() < 1e-12);
        }
        // Schroeder's phases for the scaled lines.
        let s = MultisineDesign::from_bins(
            2.0,
            4,
            &bins,
            &shape,
            Phases::Schroeder,
            Level::Rms { rms_m: 0.001 },
        )
        .unwrap();
        let p: Vec<f64> = s.lines().iter().map(|l| l.phase_rad).collect();
        assert_eq!(p, schroeder_phases(&bins, &a));
        // Zero phases peak at t = 0 with the sum of the amplitudes: scaled to the
        // peak, a_i = peak shape_i / sum(shape).
        let z = MultisineDesign::from_bins(
            1.0,
            1,
            &bins,
            &shape,
            Phases::Given(vec![0.0; 3]),
            Level::Peak {
                peak_m: 0.002,
                samples: 64,
            },
        )
        .unwrap();
        for (l, s) in z.lines().iter().zip(shape) {
            assert!((l.amplitude_m - 0.002 * s / 1.75).abs() < 1e-15, "{l:?}");
        }
        let a: Vec<f64> = z.lines().iter().map(|l| l.amplitude_m).collect();
        assert!((z.rms_m() - (a.iter().map(|a| a * a).sum::<f64>() / 2.0).sqrt()).abs() < 1e-18);
        assert!((z.crest_factor(64) - 0.002 / z.rms_m()).abs() < 1e-9);
    }

    #[test]
    fn the_stroke_table_is_the_signal_at_its_instants_and_repeats() {
        let d = design();
        let n = 200;
        let table = d.stroke_table(n);
        for (m, x) in table.iter().enumerate() {
            let t = m as f64 * d.period_s() / n as f64;
            assert!((x - d.sample(t).z_m).abs() < 1e-15);
            assert!((x - d.sample(t + 3.0 * d.period_s()).z_m).abs() < 1e-15);
        }
    }

    #[test]
    fn period_spectra_put_each_line_on_its_bin_period_by_period() {
        // a cos(2 pi k m / N + phi) has a N / 2 e^(j phi) at bin k and nothing
        // elsewhere below Nyquist; half a period at the end is left out.
        let (n, k, a, phi) = (64, 5, 1.5, 0.7);
        let x: Vec<f64> = (0..n * 5 / 2)
            .map(|m| a * (TAU * ((k * m) % n) as f64 / n as f64 + phi).cos())
            .collect();
        let s = period_spectra(&x, n);
        assert_eq!(s.len(), 2);
        for p in &s {
            assert_eq!(p.len(), n / 2 + 1);
            for (b, v) in p.iter().enumerate() {
                let want = if b == k {
                    Complex64::from_polar(a * n as f64 / 2.0, phi)
                } else {
                    Complex64::new(0.0, 0.0)
                };
                assert!((v - want).norm() < 1e-12, "bin {b}: {v}");
            }
        }
        assert!(period_spectra(&x, 0).is_empty());
        assert!(period_spectra(&x[..10], n).is_empty());
    }

    #[test]
    fn log_spacing_keeps_a_constant_ratio_between_the_ends() {
        let v: Vec<f64> = log_spaced(2.0, 128.0, 7).collect();
        assert_eq!(v.len(), 7);
        for (i, v) in v.iter().enumerate() {
            assert!((v - 2.0 * 2f64.powi(i as i32)).abs() < 1e-12, "{v}");
        }
        assert_eq!(log_spaced(3.0, 9.0, 1).collect::<Vec<_>>(), vec![3.0]);
    }

    #[test]
    fn bad_lines_name_the_field() {
        let d = |bins: &[usize], shape: &[f64], phases: Phases, level: Level| {
            MultisineDesign::from_bins(1.0, 1, bins, shape, phases, level)
                .unwrap_err()
                .to_string()
        };
        let rms = Level::Rms { rms_m: 0.001 };
        let e = d(&[3, 3], &[1.0, 1.0], Phases::Schroeder, rms);
        assert!(e.starts_with("bins = [3, 3]"), "{e}");
        let e = d(&[0, 3], &[1.0, 1.0], Phases::Schroeder, rms);
        assert!(e.starts_with("bins = [0, 3]"), "{e}");
        let e = d(&[1, 3], &[1.0], Phases::Schroeder, rms);
        assert!(e.starts_with("shape = [1.0]"), "{e}");
        let e = d(&[1, 3], &[1.0, 1.0], Phases::Given(vec![0.0]), rms);
        assert!(e.starts_with("phases = [0.0]"), "{e}");
        let peak = Level::Peak {
            peak_m: 0.001,
            samples: 6,
        };
        let e = d(&[1, 3], &[1.0, 1.0], Phases::Schroeder, peak);
        assert!(
            e.starts_with("samples = 6: must be above twice the top bin (3)"),
            "{e}"
        );
        let e = d(
            &[1, 3],
            &[1.0, 1.0],
            Phases::Schroeder,
            Level::Rms { rms_m: -1.0 },
        );
        assert!(e.starts_with("rms_m = -1"), "{e}");
        let e = MultisineDesign::from_bins(1.0, 0, &[1], &[1.0], Phases::Schroeder, rms)
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("periods = 0"), "{e}");
    }

    #[test]
    fn resampling_a_line_is_exact_and_refuses_outside() {
        let t: Vec<f64> = (0..11).map(|i| i as f64 * 0.1).collect();
        let x: Vec<f64> = t.iter().map(|t| 3.0 * t - 1.0).collect();
        let y = resample(&t, &x, 0.05, 0.2, 5).unwrap();
        for (i, y) in y.iter().enumerate() {
            let ti = 0.05 + i as f64 * 0.2;
            assert!((y - (3.0 * ti - 1.0)).abs() < 1e-12);
        }
        assert!(resample(&t, &x, 0.05, 0.2, 6).is_none());
        assert!(resample(&t, &x, -0.1, 0.2, 2).is_none());
    }

    #[test]
    fn bad_designs_and_records_name_the_field() {
        let e = MultisineDesign::new(0.5, 8.0, 8, 4.0, 0.002).unwrap_err();
        assert!(e.to_string().starts_with("duration_s = 4"), "{e}");
        let e = MultisineDesign::new(0.5, 2.0, 8, 10.0, 0.002).unwrap_err();
        assert!(e.to_string().starts_with("lines = 8"), "{e}");
        let e = MultisineDesign::new(8.0, 0.5, 8, 10.0, 0.002).unwrap_err();
        assert!(e.to_string().starts_with("f1_hz = 0.5"), "{e}");
        let e = MultisineDesign::new(0.5, 8.0, 8, 10.0, f64::NAN).unwrap_err();
        assert!(e.to_string().starts_with("rms_m = NaN"), "{e}");
        let d = design();
        assert!(matches!(
            analyse(&d, &[0.0; 1000], &[0.0; 1000], 1000),
            Err(MultisineError::TooFewPeriods { got: 1 })
        ));
        assert!(matches!(
            analyse(&d, &[0.0; 999], &[0.0; 999], 1000),
            Err(MultisineError::NotWholePeriods { .. })
        ));
        assert!(matches!(
            analyse(&d, &[0.0; 300], &[0.0; 300], 30),
            Err(MultisineError::AboveNyquist { .. })
        ));
        let e = Multisine::new(Motion::Heave, d, 3.0).unwrap_err();
        assert!(e.to_string().starts_with("fade_s = 3"), "{e}");
    }
}
