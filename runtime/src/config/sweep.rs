//! `[sweep]`: the characterisation sweep's excitation (`hisrig sweep`): the
//! stepped sine (at one amplitude or several), chirp, multisine or
//! force-velocity test, or a plan of named tests (`[[sweep.plan]]`).

use std::f64::consts::TAU;

use serde::{Deserialize, Serialize};

use super::plan::{as_plan_key, PlanTest, KEYS, KINDS, MAX_REST_S};
use super::{bad, ConfigError};

/// What kind of test a `[sweep]` section (or one test of a plan) runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TestKind {
    /// Stepped sines, at `amplitude_mm` or at each of `amplitudes_mm`.
    Stepped,
    /// A logarithmic chirp.
    Chirp,
    /// A multisine.
    Multisine,
    /// The force-velocity test: sinusoids reaching the target peak velocities.
    Fv,
    /// At rest at zero stroke for the duration (s): a plan's pause.
    Rest(f64),
}

impl TestKind {
    /// The name a plan uses (`kind = "..."`).
    pub fn name(self) -> &'static str {
        match self {
            TestKind::Stepped => "stepped",
            TestKind::Chirp => "chirp",
            TestKind::Multisine => "multisine",
            TestKind::Fv => "fv",
            TestKind::Rest(_) => "rest",
        }
    }
}

/// How the force-velocity test reaches its velocities.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FvMode {
    /// Constant amplitude `fv_amplitude_mm`, rising frequency.
    Freq,
    /// Constant frequency `fv_freq_hz`, rising amplitude.
    Amp,
}

/// One sinusoid of the force-velocity test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FvSine {
    /// Target peak velocity (m/s).
    pub velocity_m_s: f64,
    /// Stroke amplitude (m, peak).
    pub amplitude_m: f64,
    /// Frequency (Hz).
    pub freq_hz: f64,
}

/// One test to run: its name (the plan's, or the kind's for a lone `[sweep]`),
/// its kind and the `[sweep]` keys it runs with.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedTest {
    /// Name, unique in the plan.
    pub name: String,
    /// What it runs.
    pub kind: TestKind,
    /// The keys it runs with (the plan's test over `[sweep]`).
    pub section: SweepSection,
}

/// `[sweep]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SweepSection {
    /// `roll`, `heave` or `both` (roll, then heave).
    pub motion: String,
    /// Stroke amplitude (mm, peak).
    pub amplitude_mm: f64,
    /// Stepped-sine frequencies (Hz), in order; ignored when a chirp or a
    /// multisine is given.
    pub freqs_hz: Vec<f64>,
    /// Full-amplitude cycles per frequency.
    pub cycles: u32,
    /// Fade-in and fade-out cycles around each frequency.
    pub fade_cycles: f64,
    /// A chirp instead of stepped sines: `"F0:F1:DURATION"` (Hz, Hz, s), logarithmic.
    pub chirp: Option<String>,
    /// A multisine instead of stepped sines or a chirp: `"F0:F1:N:DURATION"` (Hz,
    /// Hz, lines, s): N log-spaced lines with low-crest-factor phases, periodic
    /// over DURATION (several whole periods, the first discarded by the report).
    pub multisine: Option<String>,
    /// RMS stroke of the multisine, all lines together (mm).
    pub multisine_rms_mm: f64,
    /// Stepped-sine amplitudes (mm, peak), run one after the other (amplitude
    /// dependence); empty: `amplitude_mm` alone.
    pub amplitudes_mm: Vec<f64>,
    /// `stiffness` (the stepped sine, chirp or multisine) or `fv` (the
    /// force-velocity test).
    pub test: String,
    /// The force-velocity test's sinusoids: `freq` (constant `fv_amplitude_mm`,
    /// rising frequency) or `amp` (constant `fv_freq_hz`, rising amplitude).
    pub fv_mode: String,
    /// Target peak velocities of the force-velocity test (m/s), in order.
    pub fv_velocities_m_s: Vec<f64>,
    /// Stroke amplitude of the force-velocity test in `freq` mode (mm, peak).
    pub fv_amplitude_mm: f64,
    /// Frequency of the force-velocity test in `amp` mode (Hz).
    pub fv_freq_hz: f64,
    /// A plan: named tests run one after the other (`--plan PLAN.toml`, whose
    /// `[[test]]` tables these are); empty: the section's own test.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub plan: Vec<PlanTest>,
}

impl Default for SweepSection {
    fn default() -> Self {
        SweepSection {
            motion: "both".into(),
            amplitude_mm: 2.0,
            freqs_hz: vec![0.5, 1.0, 2.0, 4.0, 8.0],
            cycles: 5,
            fade_cycles: 1.0,
            chirp: None,
            multisine: None,
            multisine_rms_mm: 2.0,
            amplitudes_mm: Vec::new(),
            test: "stiffness".into(),
            fv_mode: "freq".into(),
            fv_velocities_m_s: vec![0.01, 0.02, 0.05, 0.1, 0.15, 0.2],
            fv_amplitude_mm: 5.0,
            fv_freq_hz: 4.0,
            plan: Vec::new(),
        }
    }
}

impl SweepSection {
    /// Checks the keys that do not need the program built (as `sweep.KEY`).
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !["roll", "heave", "both"].contains(&self.motion.as_str()) {
            return Err(bad(
                "sweep.motion",
                &self.motion,
                "must be roll, heave or both",
            ));
        }
        if !(self.amplitude_mm.is_finite() && self.amplitude_mm > 0.0) {
            return Err(bad(
                "sweep.amplitude_mm",
                self.amplitude_mm,
                "must be positive",
            ));
        }
        if !(self.multisine_rms_mm.is_finite() && self.multisine_rms_mm > 0.0) {
            return Err(bad(
                "sweep.multisine_rms_mm",
                self.multisine_rms_mm,
                "must be positive",
            ));
        }
        if let (Some(c), Some(m)) = (&self.chirp, &self.multisine) {
            return Err(bad(
                "sweep.multisine",
                m,
                &format!("cannot be given with sweep.chirp = {c}: one excitation at a time"),
            ));
        }
        for (i, &a) in self.amplitudes_mm.iter().enumerate() {
            if !(a.is_finite() && a > 0.0) {
                return Err(bad(
                    &format!("sweep.amplitudes_mm[{i}] (--amplitudes-mm)"),
                    a,
                    "must be positive",
                ));
            }
        }
        if !["stiffness", "fv"].contains(&self.test.as_str()) {
            return Err(bad(
                "sweep.test (--test)",
                &self.test,
                "must be stiffness or fv",
            ));
        }
        self.fv_mode()?;
        if self.fv_velocities_m_s.is_empty() {
            return Err(bad(
                "sweep.fv_velocities_m_s (--fv-velocities)",
                "[]",
                "must list at least one velocity",
            ));
        }
        for (i, &v) in self.fv_velocities_m_s.iter().enumerate() {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(
                    &format!("sweep.fv_velocities_m_s[{i}] (--fv-velocities)"),
                    v,
                    "must be positive (m/s)",
                ));
            }
        }
        if !(self.fv_amplitude_mm.is_finite() && self.fv_amplitude_mm > 0.0) {
            return Err(bad(
                "sweep.fv_amplitude_mm (--fv-amplitude-mm)",
                self.fv_amplitude_mm,
                "must be positive",
            ));
        }
        if !(self.fv_freq_hz.is_finite() && self.fv_freq_hz > 0.0) {
            return Err(bad(
                "sweep.fv_freq_hz (--fv-freq-hz)",
                self.fv_freq_hz,
                "must be positive",
            ));
        }
        if !self.plan.is_empty() {
            self.tests()?;
        }
        Ok(())
    }

    /// The force-velocity test's mode (`sweep.fv_mode`).
    pub fn fv_mode(&self) -> Result<FvMode, ConfigError> {
        match self.fv_mode.as_str() {
            "freq" => Ok(FvMode::Freq),
            "amp" => Ok(FvMode::Amp),
            other => Err(bad(
                "sweep.fv_mode (--fv-mode)",
                other,
                "must be freq (constant amplitude, rising frequency) or amp (constant \
                 frequency, rising amplitude)",
            )),
        }
    }

    /// The sinusoids of the force-velocity test, one per target velocity:
    /// `v = 2 pi f A` with `A` or `f` held.
    pub fn fv_sines(&self) -> Result<Vec<FvSine>, ConfigError> {
        let mode = self.fv_mode()?;
        Ok(self
            .fv_velocities_m_s
            .iter()
            .map(|&v| match mode {
                FvMode::Freq => {
                    let a = self.fv_amplitude_mm * 1e-3;
                    FvSine {
                        velocity_m_s: v,
                        amplitude_m: a,
                        freq_hz: v / (TAU * a),
                    }
                }
                FvMode::Amp => FvSine {
                    velocity_m_s: v,
                    amplitude_m: v / (TAU * self.fv_freq_hz),
                    freq_hz: self.fv_freq_hz,
                },
            })
            .collect())
    }

    /// The stepped sine's amplitudes (mm): `amplitudes_mm`, or `amplitude_mm` alone.
    pub fn stepped_amplitudes_mm(&self) -> Vec<f64> {
        if self.amplitudes_mm.is_empty() {
            vec![self.amplitude_mm]
        } else {
            self.amplitudes_mm.clone()
        }
    }

    /// The kind of this section's own test (a plan's tests aside).
    pub fn kind(&self) -> TestKind {
        if self.test == "fv" {
            TestKind::Fv
        } else if self.multisine.is_some() {
            TestKind::Multisine
        } else if self.chirp.is_some() {
            TestKind::Chirp
        } else {
            TestKind::Stepped
        }
    }

    /// The tests to run, in order: the plan's (each its keys over this section's),
    /// or this section's own test named after its kind.
    pub fn tests(&self) -> Result<Vec<ResolvedTest>, ConfigError> {
        if self.plan.is_empty() {
            return Ok(vec![ResolvedTest {
                name: self.kind().name().to_string(),
                kind: self.kind(),
                section: self.clone(),
            }]);
        }
        resolve(&self.plan, self)
    }

    /// Checks every excitation frequency against what the loop at `rate_hz` can
    /// represent: positive, and at most [`max_freq_hz`] (stepped-sine
    /// frequencies and both ends of a chirp; a chirp that does not parse is left to
    /// the program's own check, which names its format).
    pub fn check_frequency_bounds(&self, rate_hz: f64) -> Result<(), ConfigError> {
        if self.plan.is_empty() {
            return self.own_frequency_bounds(rate_hz);
        }
        for t in self.tests()? {
            if matches!(t.kind, TestKind::Rest(_)) {
                continue;
            }
            t.section.own_frequency_bounds(rate_hz).map_err(|e| {
                ConfigError(format!("plan test \"{}\": {}", t.name, as_plan_key(&e.0)))
            })?;
        }
        Ok(())
    }

    fn own_frequency_bounds(&self, rate_hz: f64) -> Result<(), ConfigError> {
        let max = max_freq_hz(rate_hz);
        let check = |key: &str, f: f64| {
            if f.is_finite() && f > 0.0 && f <= max {
                Ok(())
            } else {
                Err(bad(
                    key,
                    f,
                    &format!(
                        "must be in (0, {max}] Hz (rig.rate_hz = {rate_hz} / \
                         {MIN_SAMPLES_PER_CYCLE}: the loop must sample each cycle at least \
                         {MIN_SAMPLES_PER_CYCLE} times)"
                    ),
                ))
            }
        };
        if self.kind() == TestKind::Fv {
            for (i, s) in self.fv_sines()?.iter().enumerate() {
                if !(s.freq_hz.is_finite() && s.freq_hz <= max) {
                    let how = match self.fv_mode()? {
                        FvMode::Freq => {
                            format!("at sweep.fv_amplitude_mm = {}", self.fv_amplitude_mm)
                        }
                        FvMode::Amp => format!("sweep.fv_freq_hz = {}", self.fv_freq_hz),
                    };
                    return Err(bad(
                        &format!("sweep.fv_velocities_m_s[{i}] (--fv-velocities)"),
                        s.velocity_m_s,
                        &format!(
                            "needs {:.3} Hz {how}, above the loop's bound {max} Hz (rig.rate_hz = \
                             {rate_hz} / {MIN_SAMPLES_PER_CYCLE}): lower the velocity or raise \
                             the amplitude",
                            s.freq_hz
                        ),
                    ));
                }
            }
            return Ok(());
        }
        if let Some(spec) = &self.multisine {
            // Both ends of the band; a spec that does not parse is left to the
            // program's own check, which names its format.
            let ends: Vec<f64> = spec
                .split(':')
                .take(2)
                .filter_map(|x| x.trim().parse().ok())
                .collect();
            for f in ends {
                check("sweep.multisine (--multisine) frequency", f)?;
            }
            return Ok(());
        }
        match &self.chirp {
            Some(spec) => {
                let ends: Vec<f64> = spec
                    .split(':')
                    .take(2)
                    .filter_map(|x| x.trim().parse().ok())
                    .collect();
                for f in ends {
                    check("sweep.chirp (--chirp) frequency", f)?;
                }
            }
            None => {
                if self.freqs_hz.is_empty() {
                    return Err(bad(
                        "sweep.freqs_hz",
                        "[]",
                        "must list at least one frequency",
                    ));
                }
                for &f in &self.freqs_hz {
                    check("sweep.freqs_hz (--freqs)", f)?;
                }
            }
        }
        Ok(())
    }
}

/// Fewest loop samples per cycle of an excitation: below it the first harmonic,
/// the envelope's velocity and acceleration limits and the recorded loops lose
/// the shape of the sine (at 20 samples the sampled peak is within 1.3 % of the
/// true one).
pub const MIN_SAMPLES_PER_CYCLE: f64 = 20.0;

/// Highest excitation frequency (Hz) the loop at `rate_hz` may be asked for.
pub fn max_freq_hz(rate_hz: f64) -> f64 {
    rate_hz / MIN_SAMPLES_PER_CYCLE
}

/// The plan's tests over `base` (the config's `[sweep]`), each checked: names
/// unique, kinds known, keys of the kind only, values in range (errors name the
/// test, the key, the value and the range).
fn resolve(plan: &[PlanTest], base: &SweepSection) -> Result<Vec<ResolvedTest>, ConfigError> {
    let mut out: Vec<ResolvedTest> = Vec::with_capacity(plan.len());
    for (i, t) in plan.iter().enumerate() {
        let name = t.name.trim();
        let at = |e: ConfigError| ConfigError(format!("plan test {} (\"{name}\"): {}", i + 1, e.0));
        if name.is_empty() || name.len() > 64 || name.contains(['|', '"', '\n']) {
            return Err(at(bad(
                "name",
                format!("\"{}\"", t.name),
                "must be 1 to 64 characters, without | or \" (it names a report section)",
            )));
        }
        if out.iter().any(|o| o.name == name) {
            return Err(at(bad("name", name, "is already used by an earlier test")));
        }
        if !KINDS.contains(&t.kind.as_str()) {
            return Err(at(bad(
                "kind",
                &t.kind,
                "must be stepped, chirp, multisine, fv or rest",
            )));
        }
        for key in t.keys_set() {
            let applies = KEYS
                .iter()
                .find(|(k, _)| *k == key)
                .map_or(&[][..], |k| k.1);
            if !applies.contains(&t.kind.as_str()) {
                return Err(at(ConfigError(format!(
                    "{key} does not apply to kind = \"{}\" (it is a key of {})",
                    t.kind,
                    applies.join(", ")
                ))));
            }
        }
        let mut s = base.clone();
        s.plan = Vec::new();
        s.chirp = None;
        s.multisine = None;
        s.test = "stiffness".into();
        s.amplitudes_mm = Vec::new();
        let kind = match t.kind.as_str() {
            "rest" => {
                let d = t.duration_s.ok_or_else(|| {
                    at(ConfigError(
                        "duration_s is required for kind = \"rest\"".into(),
                    ))
                })?;
                if !(d.is_finite() && d > 0.0 && d <= MAX_REST_S) {
                    return Err(at(bad(
                        "duration_s",
                        d,
                        &format!("must be in (0, {MAX_REST_S}] s"),
                    )));
                }
                TestKind::Rest(d)
            }
            "chirp" => {
                s.chirp = Some(t.chirp.clone().ok_or_else(|| {
                    at(ConfigError(
                        "chirp = \"F0:F1:DURATION\" is required for kind = \"chirp\"".into(),
                    ))
                })?);
                TestKind::Chirp
            }
            "multisine" => {
                s.multisine = Some(t.multisine.clone().ok_or_else(|| {
                    at(ConfigError(
                        "multisine = \"F0:F1:N:DURATION\" is required for kind = \"multisine\""
                            .into(),
                    ))
                })?);
                TestKind::Multisine
            }
            "fv" => {
                s.test = "fv".into();
                TestKind::Fv
            }
            _ => TestKind::Stepped,
        };
        if let Some(v) = &t.motion {
            s.motion = v.clone();
        }
        if let Some(v) = t.amplitude_mm {
            s.amplitude_mm = v;
        }
        if let Some(v) = &t.amplitudes_mm {
            s.amplitudes_mm = v.clone();
        }
        if let Some(v) = &t.freqs_hz {
            s.freqs_hz = v.clone();
        }
        if let Some(v) = t.cycles {
            s.cycles = v;
        }
        if let Some(v) = t.fade_cycles {
            s.fade_cycles = v;
        }
        if let Some(v) = t.multisine_rms_mm {
            s.multisine_rms_mm = v;
        }
        if let Some(v) = &t.fv_mode {
            s.fv_mode = v.clone();
        }
        if let Some(v) = &t.fv_velocities_m_s {
            s.fv_velocities_m_s = v.clone();
        }
        if let Some(v) = t.fv_amplitude_mm {
            s.fv_amplitude_mm = v;
        }
        if let Some(v) = t.fv_freq_hz {
            s.fv_freq_hz = v;
        }
        // The section's own checks name `sweep.KEY`; in a plan the key is the test's.
        s.validate()
            .map_err(|e| at(ConfigError(as_plan_key(&e.0))))?;
        if s.cycles == 0 {
            return Err(at(bad("cycles", 0, "must be at least 1")));
        }
        out.push(ResolvedTest {
            name: name.to_string(),
            kind,
            section: s,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod plan_tests {
    use super::*;
    use crate::config::PlanFile;

    fn resolve_text(text: &str) -> Result<Vec<ResolvedTest>, ConfigError> {
        let plan = PlanFile::from_toml_str(text)?;
        resolve(&plan.test, &SweepSection::default())
    }

    #[test]
    fn a_plan_resolves_over_the_sweep_section() {
        let t = resolve_text(
            "[[test]]\nname = \"a\"\nkind = \"stepped\"\namplitudes_mm = [1.0, 2.0]\n\
             [[test]]\nname = \"pause\"\nkind = \"rest\"\nduration_s = 2\n\
             [[test]]\nname = \"fv\"\nkind = \"fv\"\nmotion = \"heave\"\nfv_mode = \"amp\"\n",
        )
        .unwrap();
        assert_eq!(t.len(), 3);
        assert_eq!(t[0].kind, TestKind::Stepped);
        assert_eq!(t[0].section.amplitudes_mm, vec![1.0, 2.0]);
        assert_eq!(t[1].kind, TestKind::Rest(2.0));
        assert_eq!(t[2].kind, TestKind::Fv);
        assert_eq!(t[2].section.motion, "heave");
        assert_eq!(t[2].section.fv_mode, "amp");
    }

    #[test]
    fn bad_plans_name_the_test_the_key_and_the_range() {
        let cases = [
            ("[[test]]\nname = \"x\"\nkind = \"stepped\"\nfrobs = 1\n", "unknown field `frobs`"),
            ("[[test]]\nname = \"x\"\nkind = \"sine\"\n", "plan test 1 (\"x\"): kind = sine: must be"),
            (
                "[[test]]\nname = \"x\"\nkind = \"stepped\"\nchirp = \"1:2:3\"\n",
                "plan test 1 (\"x\"): chirp does not apply to kind = \"stepped\"",
            ),
            (
                "[[test]]\nname = \"r\"\nkind = \"rest\"\nduration_s = -1\n",
                "plan test 1 (\"r\"): duration_s = -1: must be in (0, 3600] s",
            ),
            (
                "[[test]]\nname = \"a\"\nkind = \"stepped\"\namplitude_mm = 0\n",
                "plan test 1 (\"a\"): amplitude_mm = 0: must be positive",
            ),
            (
                "[[test]]\nname = \"a\"\nkind = \"rest\"\nduration_s = 1\n[[test]]\nname = \"a\"\nkind = \"rest\"\nduration_s = 1\n",
                "plan test 2 (\"a\"): name = a: is already used",
            ),
            ("", "the plan has no [[test]] table"),
        ];
        for (text, want) in cases {
            let e = resolve_text(text).unwrap_err().0;
            assert!(e.contains(want), "{text}: {e}");
        }
    }
}
