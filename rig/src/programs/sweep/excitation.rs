//! The sweep's excitation program: the motions one after the other, sampled at
//! loop time, each knowing its own duration.

use hisrig_model::multisine::{Multisine, MultisineDesign};
use hisrig_model::signals::{Chirp, ChirpLaw, Excitation, Motion, SignalSample, SteppedSine};

use hisrig_runtime::config::{ConfigError, SweepSection};

/// One motion of the program.
pub enum Part {
    /// Stepped sines.
    Stepped(SteppedSine),
    /// A chirp.
    Chirp(Motion, Chirp),
    /// A multisine (analysed by `report::multisine`, not per cycle).
    Multisine(Multisine),
}

impl Part {
    /// Roll or heave.
    pub fn motion(&self) -> Motion {
        match self {
            Part::Stepped(s) => s.motion(),
            Part::Chirp(m, _) => *m,
            Part::Multisine(m) => m.motion(),
        }
    }

    fn signal(&self) -> &dyn Excitation {
        match self {
            Part::Stepped(s) => s,
            Part::Chirp(_, c) => c,
            Part::Multisine(m) => m,
        }
    }
}

/// The motions in order.
pub struct Program {
    /// The parts.
    pub parts: Vec<Part>,
}

/// What the program asks at one instant.
#[derive(Debug, Clone, Copy)]
pub struct ProgramSample {
    /// Index of the part.
    pub part: usize,
    /// Roll or heave.
    pub motion: Motion,
    /// The signal's sample (strokes, segment, frequency).
    pub signal: SignalSample,
}

impl Program {
    /// Builds the program of a `[sweep]` section.
    pub fn from_section(s: &SweepSection) -> Result<Program, ConfigError> {
        let motions: &[Motion] = match s.motion.as_str() {
            "roll" => &[Motion::Roll],
            "heave" => &[Motion::Heave],
            _ => &Motion::ALL,
        };
        let amplitude_m = s.amplitude_mm * 1e-3;
        let mut parts = Vec::new();
        for &m in motions {
            if let Some(spec) = &s.multisine {
                parts.push(Part::Multisine(multisine(m, spec, s)?));
                continue;
            }
            let part = match &s.chirp {
                Some(spec) => {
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
                        amplitude_m,
                        nums[0],
                        nums[1],
                        nums[2],
                        ChirpLaw::Logarithmic,
                        fade_s,
                    )
                    .map_err(|e| ConfigError(format!("sweep.chirp: {e}")))?;
                    Part::Chirp(m, c)
                }
                None => Part::Stepped(
                    SteppedSine::new(m, amplitude_m, &s.freqs_hz, s.cycles, s.fade_cycles)
                        .map_err(|e| ConfigError(format!("sweep.{e}")))?,
                ),
            };
            parts.push(part);
        }
        Ok(Program { parts })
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
