//! The sweep's excitation program: the motions one after the other, sampled at
//! loop time, each knowing its own duration, each tagged with the test (of a
//! plan) it belongs to.

use std::collections::BTreeMap;

use hisrig_model::multisine::{Multisine, MultisineDesign};
use hisrig_model::signals::{
    Chirp, ChirpLaw, Excitation, Motion, Phase, SignalSample, SteppedSine,
};
use hisrig_model::Strokes;

use hisrig_runtime::config::{ConfigError, SweepSection, TestKind};

/// One motion of the program.
pub enum Part {
    /// Stepped sines (also each sinusoid series of the force-velocity test).
    Stepped(SteppedSine),
    /// A chirp.
    Chirp(Motion, Chirp),
    /// A multisine (analysed by `report::multisine`, not per cycle).
    Multisine(Multisine),
    /// At rest at zero stroke (a plan's pause).
    Rest(Rest),
}

impl Part {
    /// Roll or heave; `None` at rest.
    pub fn motion(&self) -> Option<Motion> {
        match self {
            Part::Stepped(s) => Some(s.motion()),
            Part::Chirp(m, _) => Some(*m),
            Part::Multisine(m) => Some(m.motion()),
            Part::Rest(_) => None,
        }
    }

    fn signal(&self) -> &dyn Excitation {
        match self {
            Part::Stepped(s) => s,
            Part::Chirp(_, c) => c,
            Part::Multisine(m) => m,
            Part::Rest(r) => r,
        }
    }
}

/// Zero stroke for a while.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rest {
    /// How long (s).
    pub duration_s: f64,
}

impl Excitation for Rest {
    fn duration_s(&self) -> f64 {
        self.duration_s
    }

    fn sample(&self, t_s: f64) -> SignalSample {
        SignalSample {
            strokes: Strokes::REST,
            segment: 0,
            freq_hz: 0.0,
            segment_t_s: t_s,
            phase: if t_s <= self.duration_s {
                Phase::Steady
            } else {
                Phase::Done
            },
        }
    }
}

/// Which test a part belongs to.
#[derive(Debug, Clone, PartialEq)]
pub struct PartTag {
    /// The test's name (a plan's, or the kind's: `stepped`, `fv`, ...).
    pub test: String,
    /// What kind of test it is.
    pub kind: TestKind,
}

/// The motions in order.
pub struct Program {
    /// The parts.
    pub parts: Vec<Part>,
    /// The test of each part, one per part.
    pub tags: Vec<PartTag>,
}

/// What the program asks at one instant.
#[derive(Debug, Clone, Copy)]
pub struct ProgramSample {
    /// Index of the part.
    pub part: usize,
    /// Roll or heave; `None` at rest.
    pub motion: Option<Motion>,
    /// The signal's sample (strokes, segment, frequency).
    pub signal: SignalSample,
}

/// The largest |stroke|, |velocity| and |acceleration| one segment of one part
/// asks (sampled at the loop rate), with the frequency where each was reached.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentExtremes {
    /// Index of the part.
    pub part: usize,
    /// Segment within the part.
    pub segment: usize,
    /// Largest |stroke| (m) and the frequency there (Hz).
    pub stroke_m: (f64, f64),
    /// Largest |velocity| (m/s) and the frequency there.
    pub velocity_m_s: (f64, f64),
    /// Largest |acceleration| (m/s^2) and the frequency there.
    pub acceleration_m_s2: (f64, f64),
}

impl Program {
    /// Builds the program of a `[sweep]` section: its plan's tests in order, or
    /// its own test.
    pub fn from_section(s: &SweepSection) -> Result<Program, ConfigError> {
        let mut program = Program {
            parts: Vec::new(),
            tags: Vec::new(),
        };
        let in_plan = !s.plan.is_empty();
        for t in s.tests()? {
            let parts = test_parts(t.kind, &t.section).map_err(|e| {
                if in_plan {
                    ConfigError(format!("plan test \"{}\": {}", t.name, e.0))
                } else {
                    e
                }
            })?;
            for p in parts {
                program.parts.push(p);
                program.tags.push(PartTag {
                    test: t.name.clone(),
                    kind: t.kind,
                });
            }
        }
        Ok(program)
    }

    /// The distinct test names, in program order.
    pub fn tests(&self) -> Vec<&str> {
        let mut out: Vec<&str> = Vec::new();
        for t in &self.tags {
            if !out.contains(&t.test.as_str()) {
                out.push(&t.test);
            }
        }
        out
    }

    /// The multisine parts, with their index in the program (the recorded
    /// segment of part `i` is `i * 1000`).
    pub fn multisines(&self) -> impl Iterator<Item = (usize, &Multisine)> {
        self.parts.iter().enumerate().filter_map(|(i, p)| match p {
            Part::Multisine(m) => Some((i, m)),
            _ => None,
        })
    }

    /// Total duration (s).
    pub fn duration_s(&self) -> f64 {
        self.parts.iter().map(|p| p.signal().duration_s()).sum()
    }

    /// The sample at program time `t_s`; `None` after the end.
    pub fn sample(&self, t_s: f64) -> Option<ProgramSample> {
        let mut start = 0.0;
        for (i, p) in self.parts.iter().enumerate() {
            let d = p.signal().duration_s();
            if t_s <= start + d {
                return Some(ProgramSample {
                    part: i,
                    motion: p.motion(),
                    signal: p.signal().sample(t_s - start),
                });
            }
            start += d;
        }
        None
    }

    /// Largest |stroke|, |velocity| and |acceleration| of the program (sampled at
    /// `rate_hz`), to check against the safety envelope before anything moves.
    pub fn extremes(&self, rate_hz: f64) -> (f64, f64, f64) {
        let dt = 1.0 / rate_hz;
        let n = (self.duration_s() * rate_hz).ceil() as usize;
        let (mut z, mut v, mut a) = (0.0f64, 0.0f64, 0.0f64);
        let mut prev_v = 0.0;
        for k in 0..=n {
            if let Some(s) = self.sample(k as f64 * dt) {
                let st = s.signal.strokes;
                z = z.max(st.z_l_m.abs()).max(st.z_r_m.abs());
                v = v.max(st.v_l_m_s.abs()).max(st.v_r_m_s.abs());
                if k > 0 {
                    a = a.max((st.v_l_m_s - prev_v).abs() / dt);
                }
                prev_v = st.v_l_m_s;
            }
        }
        (z, v, a)
    }
}

impl Program {
    /// [`Program::extremes`] per part and segment (sampled at `rate_hz`), in
    /// program order: which test, amplitude and frequency ask what.
    pub fn extremes_by_segment(&self, rate_hz: f64) -> Vec<SegmentExtremes> {
        let dt = 1.0 / rate_hz;
        let n = (self.duration_s() * rate_hz).ceil() as usize;
        let mut out: BTreeMap<(usize, usize), SegmentExtremes> = BTreeMap::new();
        let mut prev_v = 0.0;
        for k in 0..=n {
            let Some(s) = self.sample(k as f64 * dt) else {
                continue;
            };
            let st = s.signal.strokes;
            let f = s.signal.freq_hz;
            let e = out
                .entry((s.part, s.signal.segment))
                .or_insert(SegmentExtremes {
                    part: s.part,
                    segment: s.signal.segment,
                    stroke_m: (0.0, f),
                    velocity_m_s: (0.0, f),
                    acceleration_m_s2: (0.0, f),
                });
            let z = st.z_l_m.abs().max(st.z_r_m.abs());
            let v = st.v_l_m_s.abs().max(st.v_r_m_s.abs());
            let a = if k > 0 {
                (st.v_l_m_s - prev_v).abs() / dt
            } else {
                0.0
            };
            prev_v = st.v_l_m_s;
            for (slot, x) in [
                (&mut e.stroke_m, z),
                (&mut e.velocity_m_s, v),
                (&mut e.acceleration_m_s2, a),
            ] {
                if x > slot.0 {
                    *slot = (x, f);
                }
            }
        }
        out.into_values().collect()
    }

    /// What part `part`'s segment `segment` is, for a message: the test, the
    /// motion, and the amplitude and frequency of a sine.
    pub fn describe(&self, part: usize, segment: usize, freq_hz: f64) -> String {
        let tag = &self.tags[part];
        let motion = self.parts[part].motion().map_or("rest", |m| m.name());
        let what = match &self.parts[part] {
            Part::Stepped(s) => {
                let f = s.segments().get(segment).map_or(freq_hz, |g| g.freq_hz);
                format!("{motion} {:.3} mm at {f:.3} Hz", s.amplitude_m() * 1e3)
            }
            Part::Chirp(_, _) => format!("{motion} chirp near {freq_hz:.3} Hz"),
            Part::Multisine(_) => format!("{motion} multisine"),
            Part::Rest(_) => "rest".to_string(),
        };
        format!("test \"{}\" ({}): {what}", tag.test, tag.kind.name())
    }
}

/// The parts of one test of kind `kind` with the keys of `s`, roll then heave:
/// stepped sines at each amplitude in turn, the force-velocity sinusoids (one
/// part per amplitude), a chirp, a multisine, or a rest.
fn test_parts(kind: TestKind, s: &SweepSection) -> Result<Vec<Part>, ConfigError> {
    if let TestKind::Rest(d) = kind {
        return Ok(vec![Part::Rest(Rest { duration_s: d })]);
    }
    let motions: &[Motion] = match s.motion.as_str() {
        "roll" => &[Motion::Roll],
        "heave" => &[Motion::Heave],
        _ => &Motion::ALL,
    };
    let stepped = |m: Motion, a_m: f64, freqs: &[f64]| {
        SteppedSine::new(m, a_m, freqs, s.cycles, s.fade_cycles)
            .map(Part::Stepped)
            .map_err(|e| ConfigError(format!("sweep.{e}")))
    };
    let mut parts = Vec::new();
    for &m in motions {
        match kind {
            TestKind::Multisine => {
                let spec = s.multisine.as_deref().unwrap_or_default();
                parts.push(Part::Multisine(multisine(m, spec, s)?));
            }
            TestKind::Chirp => {
                let spec = s.chirp.as_deref().unwrap_or_default();
                parts.push(chirp(m, spec, s)?);
            }
            TestKind::Stepped => {
                for a in s.stepped_amplitudes_mm() {
                    parts.push(stepped(m, a * 1e-3, &s.freqs_hz)?);
                }
            }
            TestKind::Fv => {
                // Consecutive sines of one amplitude make one part (freq mode:
                // all of them; amp mode: one each).
                let sines = s.fv_sines()?;
                let mut i = 0;
                while i < sines.len() {
                    let a = sines[i].amplitude_m;
                    let mut freqs = Vec::new();
                    while i < sines.len() && sines[i].amplitude_m == a {
                        freqs.push(sines[i].freq_hz);
                        i += 1;
                    }
                    parts.push(stepped(m, a, &freqs)?);
                }
            }
            TestKind::Rest(_) => {}
        }
    }
    Ok(parts)
}

/// The chirp of `sweep.chirp = spec` in `motion`.
fn chirp(m: Motion, spec: &str, s: &SweepSection) -> Result<Part, ConfigError> {
    let fields: Vec<&str> = spec.split(':').collect();
    let nums: Vec<f64> = fields
        .iter()
        .filter_map(|f| f.trim().parse().ok())
        .collect();
    if fields.len() != 3 || nums.len() != 3 {
        return Err(ConfigError(format!(
            "sweep.chirp = {spec}: must be F0:F1:DURATION (Hz, Hz, s), e.g. 0.5:8:60"
        )));
    }
    let fade_s = (s.fade_cycles / nums[0]).min(0.5 * nums[2]);
    let c = Chirp::new(
        m,
        s.amplitude_mm * 1e-3,
        nums[0],
        nums[1],
        nums[2],
        ChirpLaw::Logarithmic,
        fade_s,
    )
    .map_err(|e| ConfigError(format!("sweep.chirp: {e}")))?;
    Ok(Part::Chirp(m, c))
}

/// The multisine of `sweep.multisine = spec` in `motion`: `F0:F1:N:DURATION`, at
/// `sweep.multisine_rms_mm`, faded in and out over `sweep.fade_cycles` periods of
/// the lowest line (at most one period of the multisine).
fn multisine(motion: Motion, spec: &str, s: &SweepSection) -> Result<Multisine, ConfigError> {
    let fields: Vec<&str> = spec.split(':').map(str::trim).collect();
    let format = || {
        ConfigError(format!(
            "sweep.multisine = {spec}: must be F0:F1:N:DURATION (Hz, Hz, lines, s), e.g. 0.5:8:8:10"
        ))
    };
    if fields.len() != 4 {
        return Err(format());
    }
    let num = |i: usize| fields[i].parse::<f64>().map_err(|_| format());
    let (f0, f1, duration) = (num(0)?, num(1)?, num(3)?);
    let lines: usize = fields[2].parse().map_err(|_| format())?;
    let design = MultisineDesign::new(f0, f1, lines, duration, s.multisine_rms_mm * 1e-3)
        .map_err(|e| ConfigError(format!("sweep.multisine = {spec}: {e}")))?;
    let fade_s = (s.fade_cycles / f0).min(design.period_s());
    Multisine::new(motion, design, fade_s).map_err(|e| {
        ConfigError(format!(
            "sweep.multisine = {spec} (with sweep.fade_cycles): {e}"
        ))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn amplitudes_make_one_part_each_per_motion() {
        let s = SweepSection {
            amplitudes_mm: vec![1.0, 2.0, 5.0],
            freqs_hz: vec![1.0, 4.0],
            ..SweepSection::default()
        };
        let p = Program::from_section(&s).unwrap();
        assert_eq!(p.parts.len(), 6);
        let amps: Vec<f64> = p
            .parts
            .iter()
            .map(|x| match x {
                Part::Stepped(s) => s.amplitude_m() * 1e3,
                _ => f64::NAN,
            })
            .collect();
        assert_eq!(amps, [1.0, 2.0, 5.0, 1.0, 2.0, 5.0]);
        assert_eq!(p.parts[0].motion(), Some(Motion::Roll));
        assert_eq!(p.parts[3].motion(), Some(Motion::Heave));
        assert!(p.tags.iter().all(|t| t.kind == TestKind::Stepped));
    }

    #[test]
    fn the_fv_sines_reach_their_velocities() {
        // Freq mode: one part per motion, a segment per velocity at v / (2 pi A).
        let s = SweepSection {
            test: "fv".into(),
            motion: "heave".into(),
            fv_velocities_m_s: vec![0.05, 0.1],
            ..SweepSection::default()
        };
        let p = Program::from_section(&s).unwrap();
        assert_eq!(p.parts.len(), 1);
        let Part::Stepped(sine) = &p.parts[0] else {
            panic!("not a stepped sine")
        };
        for (seg, v) in sine.segments().iter().zip([0.05, 0.1]) {
            let peak = std::f64::consts::TAU * seg.freq_hz * sine.amplitude_m();
            assert!((peak - v).abs() < 1e-12);
        }
        // Amp mode: one part per velocity, all at fv_freq_hz.
        let s = SweepSection {
            fv_mode: "amp".into(),
            ..s
        };
        let p = Program::from_section(&s).unwrap();
        assert_eq!(p.parts.len(), 2);
        assert!(p
            .tags
            .iter()
            .all(|t| t.kind == TestKind::Fv && t.test == "fv"));
    }

    #[test]
    fn a_rest_is_at_zero_without_a_motion() {
        let r = Rest { duration_s: 2.0 };
        let x = r.sample(1.0);
        assert_eq!(x.strokes, Strokes::REST);
        assert_eq!(x.phase, Phase::Steady);
        assert_eq!(r.sample(2.5).phase, Phase::Done);
        assert_eq!(Part::Rest(r).motion(), None);
    }
}
