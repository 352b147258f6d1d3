//! Excitation motions for characterisation: stepped sines and chirps, in roll or heave.
//!
//! Every signal is a pure function of time, evaluated sample by sample without
//! allocation, and knows its own duration, so the same generator drives the
//! simulated unit and the physical rig. Amplitudes fade in and out with a C2
//! smoothstep envelope, so stroke, velocity and acceleration never jump.

use std::f64::consts::TAU;
use std::fmt;
use std::str::FromStr;

use crate::Strokes;

/// How the two sides move relative to each other (paper eq. 23).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Motion {
    /// z_R = -z_L: the HIS acts mainly as a roll spring.
    Roll,
    /// z_R = z_L: the HIS acts mainly as a damper.
    Heave,
}

impl Motion {
    /// Both motions, in the order a sweep runs them.
    pub const ALL: [Motion; 2] = [Motion::Roll, Motion::Heave];

    /// Name as used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Motion::Roll => "roll",
            Motion::Heave => "heave",
        }
    }

    /// Left and right strokes for a left stroke `z_m` moving at `v_m_s`.
    pub fn strokes(self, z_m: f64, v_m_s: f64) -> Strokes {
        let sign = match self {
            Motion::Roll => -1.0,
            Motion::Heave => 1.0,
        };
        Strokes {
            z_l_m: z_m,
            z_r_m: sign * z_m,
            v_l_m_s: v_m_s,
            v_r_m_s: sign * v_m_s,
        }
    }
}

impl fmt::Display for Motion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Motion {
    type Err = SignalError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "roll" => Ok(Motion::Roll),
            "heave" => Ok(Motion::Heave),
            other => Err(SignalError::Invalid {
                field: "motion".into(),
                value: other.into(),
                reason: "must be roll or heave".into(),
            }),
        }
    }
}

/// A signal definition that cannot be generated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SignalError {
    /// A field is out of its range.
    #[error("{field} = {value}: {reason}")]
    Invalid {
        /// Which field.
        field: String,
        /// Its value as given.
        value: String,
        /// Why, with the allowed range.
        reason: String,
    },
}

fn invalid(field: impl Into<String>, value: impl fmt::Display, reason: &str) -> SignalError {
    SignalError::Invalid {
        field: field.into(),
        value: value.to_string(),
        reason: reason.into(),
    }
}

fn positive(field: &str, value: f64) -> Result<f64, SignalError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(invalid(field, value, "must be a positive finite number"))
    }
}

/// Which part of a segment a sample belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Amplitude rising from zero.
    FadeIn,
    /// Full amplitude.
    Steady,
    /// Amplitude falling to zero.
    FadeOut,
    /// After the end of the signal: at rest at zero.
    Done,
}

/// One sample of an excitation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignalSample {
    /// Strokes and velocities of both sides.
    pub strokes: Strokes,
    /// Index of the segment (stepped sine: the frequency's index; chirp: 0).
    pub segment: usize,
    /// Instantaneous frequency (Hz).
    pub freq_hz: f64,
    /// Time since the start of the segment (s).
    pub segment_t_s: f64,
    /// Fade-in, steady, fade-out or done.
    pub phase: Phase,
}

/// A motion that can be sampled at any instant and knows how long it lasts.
pub trait Excitation {
    /// Total duration (s); after it the signal is at rest at zero.
    fn duration_s(&self) -> f64;
    /// The sample at `t_s` seconds from the start.
    fn sample(&self, t_s: f64) -> SignalSample;
}

/// C2 smoothstep 6x^5 - 15x^4 + 10x^3 on [0, 1] and its derivative.
pub(crate) fn smoothstep(x: f64) -> (f64, f64) {
    let x = x.clamp(0.0, 1.0);
    let x2 = x * x;
    (
        x2 * x * (10.0 + x * (6.0 * x - 15.0)),
        30.0 * x2 * (1.0 - x) * (1.0 - x),
    )
}

/// Envelope (value, time derivative) for a segment of length `len_s` with fades
/// of `fade_s` at both ends.
fn envelope(t_s: f64, len_s: f64, fade_s: f64) -> (f64, f64, Phase) {
    if t_s < fade_s {
        let (e, de) = smoothstep(t_s / fade_s);
        (e, de / fade_s, Phase::FadeIn)
    } else if t_s > len_s - fade_s {
        let (e, de) = smoothstep((len_s - t_s) / fade_s);
        (e, -de / fade_s, Phase::FadeOut)
    } else {
        (1.0, 0.0, Phase::Steady)
    }
}

/// One frequency of a stepped sine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Frequency (Hz).
    pub freq_hz: f64,
    /// Start time within the whole signal (s).
    pub start_s: f64,
    /// Duration including both fades (s).
    pub duration_s: f64,
    /// Start of the full-amplitude cycles, from the segment start (s).
    pub steady_start_s: f64,
    /// End of the full-amplitude cycles, from the segment start (s).
    pub steady_end_s: f64,
}

/// Sines at a list of frequencies, one after the other: each fades in over
/// `fade_cycles`, runs `cycles` full-amplitude cycles and fades out again, ending
/// at zero stroke and zero velocity where the next begins.
#[derive(Debug, Clone, PartialEq)]
pub struct SteppedSine {
    motion: Motion,
    amplitude_m: f64,
    cycles: u32,
    fade_cycles: f64,
    segments: Vec<Segment>,
}

impl SteppedSine {
    /// Validates the definition; errors name the field, the value and the range.
    pub fn new(
        motion: Motion,
        amplitude_m: f64,
        freqs_hz: &[f64],
        cycles: u32,
        fade_cycles: f64,
    ) -> Result<SteppedSine, SignalError> {
        positive("amplitude_m", amplitude_m)?;
        if freqs_hz.is_empty() {
            return Err(invalid("freqs", "[]", "needs at least one frequency"));
        }
        if cycles == 0 {
            return Err(invalid("cycles", 0, "must be at least 1"));
        }
        if !(fade_cycles.is_finite() && fade_cycles > 0.0) {
            return Err(invalid(
                "fade_cycles",
                fade_cycles,
                "must be positive: without a fade the velocity would jump",
            ));
        }
        let mut segments = Vec::with_capacity(freqs_hz.len());
        let mut start_s = 0.0;
        for (i, &f) in freqs_hz.iter().enumerate() {
            positive(&format!("freqs[{i}]"), f)?;
            let period = 1.0 / f;
            let duration_s = (2.0 * fade_cycles + cycles as f64) * period;
            segments.push(Segment {
                freq_hz: f,
                start_s,
                duration_s,
                steady_start_s: fade_cycles * period,
                steady_end_s: (fade_cycles + cycles as f64) * period,
            });
            start_s += duration_s;
        }
        Ok(SteppedSine {
            motion,
            amplitude_m,
            cycles,
            fade_cycles,
            segments,
        })
    }

    /// The segments, one per frequency, in order.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// Roll or heave.
    pub fn motion(&self) -> Motion {
        self.motion
    }

    /// Full amplitude (m).
    pub fn amplitude_m(&self) -> f64 {
        self.amplitude_m
    }

    /// Full-amplitude cycles per frequency.
    pub fn cycles(&self) -> u32 {
        self.cycles
    }

    /// Cycles of each fade.
    pub fn fade_cycles(&self) -> f64 {
        self.fade_cycles
    }
}

impl Excitation for SteppedSine {
    fn duration_s(&self) -> f64 {
        self.segments
            .last()
            .map_or(0.0, |s| s.start_s + s.duration_s)
    }

    fn sample(&self, t_s: f64) -> SignalSample {
        let index = self
            .segments
            .partition_point(|s| s.start_s <= t_s)
            .saturating_sub(1);
        let seg = self.segments[index];
        let local = t_s - seg.start_s;
        if !(0.0..=seg.duration_s).contains(&local) {
            return SignalSample {
                strokes: Strokes::REST,
                segment: index,
                freq_hz: seg.freq_hz,
                segment_t_s: local,
                phase: Phase::Done,
            };
        }
        let fade_s = self.fade_cycles / seg.freq_hz;
        let (e, de, phase) = envelope(local, seg.duration_s, fade_s);
        let w = TAU * seg.freq_hz;
        let (s, c) = (w * local).sin_cos();
        let z = self.amplitude_m * e * s;
        let v = self.amplitude_m * (de * s + e * w * c);
        SignalSample {
            strokes: self.motion.strokes(z, v),
            segment: index,
            freq_hz: seg.freq_hz,
            segment_t_s: local,
            phase,
        }
    }
}

/// How a chirp's frequency moves from start to end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ChirpLaw {
    /// f(t) = f0 + (f1 - f0) t / T.
    Linear,
    /// f(t) = f0 (f1/f0)^(t/T): equal time per octave.
    Logarithmic,
}

/// A continuous sine sweep from `f0` to `f1` over `duration_s`, faded in and out
/// over `fade_s` at each end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chirp {
    motion: Motion,
    amplitude_m: f64,
    f0_hz: f64,
    f1_hz: f64,
    duration_s: f64,
    law: ChirpLaw,
    fade_s: f64,
}

impl Chirp {
    /// Validates the definition; errors name the field, the value and the range.
    pub fn new(
        motion: Motion,
        amplitude_m: f64,
        f0_hz: f64,
        f1_hz: f64,
        duration_s: f64,
        law: ChirpLaw,
        fade_s: f64,
    ) -> Result<Chirp, SignalError> {
        positive("amplitude_m", amplitude_m)?;
        positive("f0_hz", f0_hz)?;
        positive("f1_hz", f1_hz)?;
        positive("duration_s", duration_s)?;
        if !(fade_s.is_finite() && fade_s > 0.0 && fade_s <= 0.5 * duration_s) {
            return Err(invalid(
                "fade_s",
                fade_s,
                "must be positive and at most half the duration",
            ));
        }
        Ok(Chirp {
            motion,
            amplitude_m,
            f0_hz,
            f1_hz,
            duration_s,
            law,
            fade_s,
        })
    }

    /// Roll or heave.
    pub fn motion(&self) -> Motion {
        self.motion
    }

    /// Start and end frequencies (Hz).
    pub fn freqs_hz(&self) -> (f64, f64) {
        (self.f0_hz, self.f1_hz)
    }

    /// Length of each fade (s): the full amplitude runs from here to `duration_s - fade_s`.
    pub fn fade_s(&self) -> f64 {
        self.fade_s
    }

    /// Time (s) at which the instantaneous frequency is `freq_hz` (`None` outside the sweep).
    pub fn time_at_freq_s(&self, freq_hz: f64) -> Option<f64> {
        let (f0, f1, big_t) = (self.f0_hz, self.f1_hz, self.duration_s);
        let (lo, hi) = (f0.min(f1), f0.max(f1));
        if !(freq_hz >= lo && freq_hz <= hi) {
            return None;
        }
        if (f1 / f0 - 1.0).abs() <= 1e-12 {
            return Some(0.0);
        }
        Some(match self.law {
            ChirpLaw::Logarithmic => big_t * (freq_hz / f0).ln() / (f1 / f0).ln(),
            ChirpLaw::Linear => big_t * (freq_hz - f0) / (f1 - f0),
        })
    }

    /// Phase (rad) and instantaneous frequency (Hz) at `t_s`.
    fn phase(&self, t_s: f64) -> (f64, f64) {
        let (f0, f1, big_t) = (self.f0_hz, self.f1_hz, self.duration_s);
        let ratio = f1 / f0;
        match self.law {
            ChirpLaw::Logarithmic if (ratio - 1.0).abs() > 1e-12 => {
                let ln_k = ratio.ln();
                let grow = (ln_k * t_s / big_t).exp();
                (TAU * f0 * big_t * (grow - 1.0) / ln_k, f0 * grow)
            }
            _ => {
                let rate = (f1 - f0) / big_t;
                (TAU * (f0 * t_s + 0.5 * rate * t_s * t_s), f0 + rate * t_s)
            }
        }
    }
}

impl Excitation for Chirp {
    fn duration_s(&self) -> f64 {
        self.duration_s
    }

    fn sample(&self, t_s: f64) -> SignalSample {
        if !(0.0..=self.duration_s).contains(&t_s) {
            return SignalSample {
                strokes: Strokes::REST,
                segment: 0,
                freq_hz: if t_s < 0.0 { self.f0_hz } else { self.f1_hz },
                segment_t_s: t_s,
                phase: Phase::Done,
            };
        }
        let (e, de, phase) = envelope(t_s, self.duration_s, self.fade_s);
        let (theta, f) = self.phase(t_s);
        let (s, c) = theta.sin_cos();
        let z = self.amplitude_m * e * s;
        let v = self.amplitude_m * (de * s + e * TAU * f * c);
        SignalSample {
            strokes: self.motion.strokes(z, v),
            segment: 0,
            freq_hz: f,
            segment_t_s: t_s,
            phase,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sweep() -> SteppedSine {
        SteppedSine::new(Motion::Roll, 0.002, &[0.5, 1.0, 2.0, 4.0, 8.0], 5, 1.0).unwrap()
    }

    /// Velocity is the derivative of the stroke (central differences), everywhere.
    fn check_velocity_is_derivative(sig: &dyn Excitation, amplitude_m: f64, max_freq_hz: f64) {
        let h = 1e-6;
        let n = 20_000;
        let vmax = amplitude_m * TAU * max_freq_hz;
        for i in 1..n {
            let t = sig.duration_s() * i as f64 / n as f64;
            let zp = sig.sample(t + h).strokes.z_l_m;
            let zm = sig.sample(t - h).strokes.z_l_m;
            let v = sig.sample(t).strokes.v_l_m_s;
            assert!(
                ((zp - zm) / (2.0 * h) - v).abs() < 1e-4 * vmax,
                "t = {t}: fd {} vs v {v}",
                (zp - zm) / (2.0 * h)
            );
        }
    }

    #[test]
    fn stepped_sine_velocity_is_the_derivative_of_stroke() {
        check_velocity_is_derivative(&sweep(), 0.002, 8.0);
    }

    #[test]
    fn stepped_sine_starts_and_ends_every_segment_at_rest() {
        let s = sweep();
        for seg in s.segments() {
            for t in [seg.start_s, seg.start_s + seg.duration_s] {
                let p = s.sample(t).strokes;
                assert!(
                    p.z_l_m.abs() < 1e-15 && p.v_l_m_s.abs() < 1e-12,
                    "{t}: {p:?}"
                );
            }
        }
        assert_eq!(s.sample(s.duration_s() + 1.0).phase, Phase::Done);
        assert_eq!(s.sample(s.duration_s() + 1.0).strokes, Strokes::REST);
    }

    #[test]
    fn stepped_sine_has_no_jumps_at_any_sample_rate() {
        // Stroke and velocity change per 1 ms sample by no more than the steady sine's
        // maximum slope allows (plus the envelope's contribution).
        let s = sweep();
        let dt = 1e-3;
        let a = 0.002;
        let mut prev = s.sample(0.0).strokes;
        let n = (s.duration_s() / dt) as usize;
        for k in 1..=n {
            let cur = s.sample(k as f64 * dt).strokes;
            let f = s.sample(k as f64 * dt).freq_hz;
            let w = TAU * f;
            assert!((cur.z_l_m - prev.z_l_m).abs() <= 2.0 * a * w * dt);
            assert!((cur.v_l_m_s - prev.v_l_m_s).abs() <= 3.0 * a * w * w * dt);
            prev = cur;
        }
    }

    #[test]
    fn steady_cycles_reach_full_amplitude_and_duration_adds_up() {
        let s = sweep();
        let expected: f64 = [0.5, 1.0, 2.0, 4.0, 8.0].iter().map(|f| 7.0 / f).sum();
        assert!((s.duration_s() - expected).abs() < 1e-12);
        let seg = s.segments()[2];
        // A quarter period into the steady part is a crest.
        let t = seg.start_s + seg.steady_start_s + 0.25 / seg.freq_hz;
        let p = s.sample(t);
        assert_eq!(p.phase, Phase::Steady);
        assert!((p.strokes.z_l_m - 0.002).abs() < 1e-15);
        assert_eq!(p.segment, 2);
    }

    #[test]
    fn roll_is_antisymmetric_and_heave_symmetric() {
        let roll = sweep();
        let heave =
            SteppedSine::new(Motion::Heave, 0.002, &[0.5, 1.0, 2.0, 4.0, 8.0], 5, 1.0).unwrap();
        for i in 0..500 {
            let t = i as f64 * 0.05;
            let r = roll.sample(t).strokes;
            let h = heave.sample(t).strokes;
            assert_eq!(r.z_r_m, -r.z_l_m);
            assert_eq!(r.v_r_m_s, -r.v_l_m_s);
            assert_eq!(h.z_r_m, h.z_l_m);
            assert_eq!(h.z_l_m, r.z_l_m);
        }
    }

    #[test]
    fn bad_definitions_name_the_field() {
        let msg = |r: Result<SteppedSine, SignalError>| r.unwrap_err().to_string();
        assert!(msg(SteppedSine::new(Motion::Roll, -1.0, &[1.0], 5, 1.0))
            .starts_with("amplitude_m = -1"));
        assert!(
            msg(SteppedSine::new(Motion::Roll, 0.002, &[1.0, 0.0], 5, 1.0))
                .starts_with("freqs[1] = 0")
        );
        assert!(msg(SteppedSine::new(Motion::Roll, 0.002, &[], 5, 1.0)).starts_with("freqs"));
        assert!(
            msg(SteppedSine::new(Motion::Roll, 0.002, &[1.0], 0, 1.0)).starts_with("cycles = 0")
        );
        assert!(
            msg(SteppedSine::new(Motion::Roll, 0.002, &[1.0], 1, 0.0)).starts_with("fade_cycles")
        );
        assert!(Chirp::new(Motion::Heave, 0.002, 1.0, 2.0, 10.0, ChirpLaw::Linear, 6.0).is_err());
        assert!("pitch".parse::<Motion>().is_err());
        assert_eq!("roll".parse::<Motion>().unwrap(), Motion::Roll);
    }

    /// Instantaneous frequency from the phase advance between close samples.
    fn measured_frequency(c: &Chirp, t: f64) -> f64 {
        let h = 1e-6;
        (c.phase(t + h).0 - c.phase(t - h).0) / (2.0 * h) / TAU
    }

    #[test]
    fn chirps_follow_their_frequency_law() {
        let lin = Chirp::new(Motion::Roll, 0.002, 0.5, 8.0, 60.0, ChirpLaw::Linear, 2.0).unwrap();
        let log = Chirp::new(
            Motion::Roll,
            0.002,
            0.5,
            8.0,
            60.0,
            ChirpLaw::Logarithmic,
            2.0,
        )
        .unwrap();
        for t in [0.0, 15.0, 30.0, 45.0, 60.0] {
            let f_lin = 0.5 + 7.5 * t / 60.0;
            let f_log = 0.5 * 16f64.powf(t / 60.0);
            assert!((measured_frequency(&lin, t) - f_lin).abs() < 1e-6);
            assert!((measured_frequency(&log, t) - f_log).abs() < 1e-6);
            assert!((lin.sample(t).freq_hz - f_lin).abs() < 1e-12);
            assert!((log.sample(t).freq_hz - f_log).abs() < 1e-9);
        }
        // Log sweep: equal time per octave (0.5 -> 1 Hz takes a quarter of 4 octaves).
        assert!((measured_frequency(&log, 15.0) - 1.0).abs() < 1e-6);
        // The time of a frequency inverts the law (checked on the measured frequency).
        for c in [lin, log] {
            for f in [0.5, 0.7, 1.0, 3.3, 8.0] {
                let t = c.time_at_freq_s(f).unwrap();
                assert!((measured_frequency(&c, t.clamp(1e-6, 60.0 - 1e-6)) - f).abs() < 1e-5);
            }
            assert_eq!(c.time_at_freq_s(0.4), None);
            assert_eq!(c.time_at_freq_s(8.1), None);
        }
    }

    #[test]
    fn chirp_velocity_is_the_derivative_and_ends_at_rest() {
        let c = Chirp::new(
            Motion::Heave,
            0.003,
            1.0,
            10.0,
            20.0,
            ChirpLaw::Logarithmic,
            1.0,
        )
        .unwrap();
        check_velocity_is_derivative(&c, 0.003, 10.0);
        for t in [0.0, 20.0] {
            let p = c.sample(t).strokes;
            assert!(p.z_l_m.abs() < 1e-15 && p.v_l_m_s.abs() < 1e-12);
        }
        assert_eq!(c.duration_s(), 20.0);
        assert_eq!(c.sample(21.0).phase, Phase::Done);
    }

    #[test]
    fn smoothstep_is_c2_at_its_ends() {
        let (e0, d0) = smoothstep(0.0);
        let (e1, d1) = smoothstep(1.0);
        assert_eq!((e0, d0, e1, d1), (0.0, 0.0, 1.0, 0.0));
        // Second derivative 60x - 180x^2 + 120x^3 vanishes at 0 and 1: check numerically.
        let h = 1e-4;
        let dd0 = (smoothstep(h).1 - smoothstep(0.0).1) / h;
        let dd1 = (smoothstep(1.0).1 - smoothstep(1.0 - h).1) / h;
        assert!(dd0.abs() < 1e-2 && dd1.abs() < 1e-2);
    }
}
