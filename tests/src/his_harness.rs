//! Runs `HisModel` and the reference on the same motion and measures their disagreement.

use std::fmt::Write as _;
use std::ops::RangeInclusive;
use std::time::{Duration, Instant};

use hisrig_model::his::{HisModel, HisParams};

use crate::his_reference::{self, Mode, Sinusoid, StrokeMotion, Tolerance};

/// The rig's loop rate: the model is stepped once per sample (s).
pub const SAMPLE_DT_S: f64 = 1e-3;

/// Acceptance limit: worst force error over a steady cycle, relative to the peak force.
pub const ACCEPTANCE_RELATIVE_ERROR: f64 = 0.01;

/// Runs `HisModel` from rest (equilibrium, pistons centred) at 1 kHz, giving it the
/// exact strokes and velocities of `motion` at t_k = k `dt_s`, k = 1..=`n_samples`.
/// Returns [F_L, F_R] (N) at every t_k, k = 0..=n (k = 0 is the initial output).
///
/// `max_substep_s = None` keeps the model's default substep. Fails if any step
/// reports a physical limit: the comparison is only meaningful inside them.
pub fn run_model<M: StrokeMotion>(
    params: &HisParams,
    motion: &M,
    dt_s: f64,
    n_samples: usize,
    max_substep_s: Option<f64>,
) -> Result<Vec<[f64; 2]>, String> {
    let mut model = HisModel::new(params).map_err(|e| e.to_string())?;
    if let Some(h) = max_substep_s {
        model = model.with_max_substep(h);
    }
    let first = model.last_output();
    let mut forces = Vec::with_capacity(n_samples + 1);
    forces.push([first.f_l_n, first.f_r_n]);
    for k in 1..=n_samples {
        let t = k as f64 * dt_s;
        let out = model.step(motion.at(t), dt_s);
        if !out.limits.is_empty() {
            let names: Vec<&str> = out.limits.names().collect();
            return Err(format!(
                "model reached a limit at t = {t:.3} s: {}",
                names.join(", ")
            ));
        }
        forces.push([out.f_l_n, out.f_r_n]);
    }
    Ok(forces)
}

/// Worst |F_model - F_ref| over the samples in `range`, divided by the peak |F_ref|
/// over the same samples, for the left and the right cylinder separately.
pub fn relative_force_error(
    model: &[[f64; 2]],
    reference: &[[f64; 2]],
    range: RangeInclusive<usize>,
) -> [f64; 2] {
    let mut out = [0.0; 2];
    for (side, o) in out.iter_mut().enumerate() {
        let mut worst: f64 = 0.0;
        let mut peak: f64 = 0.0;
        for k in range.clone() {
            worst = worst.max((model[k][side] - reference[k][side]).abs());
            peak = peak.max(reference[k][side].abs());
        }
        *o = worst / peak;
    }
    out
}

/// One accuracy case: a parameter set and a characterisation motion.
#[derive(Debug, Clone)]
pub struct Case {
    /// Name of the parameter set, for the table.
    pub set: &'static str,
    /// The parameters.
    pub params: HisParams,
    /// Heave or roll.
    pub mode: Mode,
    /// Amplitude (m).
    pub amplitude_m: f64,
    /// Frequency (Hz); 1000 / f must be a whole number of samples.
    pub frequency_hz: f64,
}

impl Case {
    /// The motion of the case.
    pub fn motion(&self) -> Sinusoid {
        Sinusoid::new(self.mode, self.amplitude_m, self.frequency_hz)
    }

    /// Cycles simulated: three (compared over the third), or two at 0.1 Hz and below
    /// (compared over the second) to keep the explicit reference affordable.
    pub fn cycles(&self) -> usize {
        if self.frequency_hz <= 0.1 + 1e-12 {
            2
        } else {
            3
        }
    }

    /// Samples per cycle at the 1 kHz loop rate.
    pub fn samples_per_cycle(&self) -> usize {
        let n = 1.0 / (self.frequency_hz * SAMPLE_DT_S);
        assert!(
            (n - n.round()).abs() < 1e-9,
            "{} Hz is not a whole number of samples per cycle",
            self.frequency_hz
        );
        n.round() as usize
    }

    /// The samples of the last, compared cycle.
    pub fn compared_range(&self) -> RangeInclusive<usize> {
        let n = self.samples_per_cycle();
        (self.cycles() - 1) * n..=self.cycles() * n
    }
}

/// What one case gave.
#[derive(Debug, Clone)]
pub struct CaseResult {
    /// The case.
    pub case: Case,
    /// Worst relative error [left, right] for each requested substep, in order.
    pub errors: Vec<Result<[f64; 2], String>>,
    /// Peak reference force over the compared cycle [left, right] (N).
    pub peak_force_n: [f64; 2],
    /// Reference solver steps (accepted).
    pub reference_steps: u32,
    /// Wall time of the reference solve.
    pub reference_time: Duration,
}

impl CaseResult {
    /// Worst of both cylinders for substep entry `i` (`None` when the model failed).
    pub fn worst(&self, i: usize) -> Option<f64> {
        self.errors[i].as_ref().ok().map(|e| e[0].max(e[1]))
    }
}

/// Solves the reference once and runs the model for each of `substeps`
/// (`None` = the model's default). Panics if the reference itself leaves the
/// physical range (cavitation, empty accumulator): such a case is mis-specified.
pub fn run_case(case: &Case, substeps: &[Option<f64>]) -> CaseResult {
    let motion = case.motion();
    let n = case.cycles() * case.samples_per_cycle();
    let pm = case.params.mean_pressure_pa;
    let start = Instant::now();
    let reference = his_reference::solve(
        &case.params,
        &motion,
        [pm; 6],
        SAMPLE_DT_S,
        n,
        Tolerance::default(),
    )
    .unwrap_or_else(|e| panic!("reference failed for {case:?}: {e}"));
    let reference_time = start.elapsed();
    let min_p = reference.min_chamber_pressure_pa();
    let min_gas = reference.min_gas_pressure_pa();
    assert!(
        min_p > 10.0 * hisrig_model::his::VAPOUR_PRESSURE_PA
            && min_gas > case.params.gas_precharge_pa,
        "{}: the reference leaves the physical range (min chamber {min_p:.3e} Pa, min gas \
         {min_gas:.3e} Pa); pick a smaller amplitude",
        label(case)
    );
    let f_ref = reference.forces();
    let range = case.compared_range();
    let mut peak_force_n = [0.0f64; 2];
    for f in &f_ref[range.clone()] {
        peak_force_n[0] = peak_force_n[0].max(f[0].abs());
        peak_force_n[1] = peak_force_n[1].max(f[1].abs());
    }
    let errors = substeps
        .iter()
        .map(|h| {
            run_model(&case.params, &motion, SAMPLE_DT_S, n, *h)
                .map(|f_model| relative_force_error(&f_model, &f_ref, range.clone()))
        })
        .collect();
    CaseResult {
        case: case.clone(),
        errors,
        peak_force_n,
        reference_steps: reference.accepted_steps,
        reference_time,
    }
}

/// Short description of a case: set, motion, frequency, amplitude.
pub fn label(case: &Case) -> String {
    format!(
        "{:<8} {:<5} {:>5} Hz {:>5} mm",
        case.set,
        case.mode.name(),
        case.frequency_hz,
        case.amplitude_m * 1e3
    )
}

/// A table of the results, one line per case, one error column per substep.
pub fn table(results: &[CaseResult], substep_names: &[&str]) -> String {
    let mut s = String::new();
    let _ = write!(s, "{:<34} {:>10}", "case", "peak F (N)");
    for name in substep_names {
        let _ = write!(s, " {name:>13}");
    }
    let _ = writeln!(s, " {:>9} {:>7}", "ref steps", "ref s");
    for r in results {
        let _ = write!(
            s,
            "{:<34} {:>10.1}",
            label(&r.case),
            r.peak_force_n[0].max(r.peak_force_n[1])
        );
        for e in &r.errors {
            match e {
                Ok(e) => {
                    let _ = write!(s, " {:>12.4}%", 100.0 * e[0].max(e[1]));
                }
                Err(_) => {
                    let _ = write!(s, " {:>13}", "LIMIT");
                }
            }
        }
        let _ = writeln!(
            s,
            " {:>9} {:>7.2}",
            r.reference_steps,
            r.reference_time.as_secs_f64()
        );
    }
    s
}

/// Runs every case (substep entry 0 is the one asserted), prints the table, and
/// panics listing every case whose entry-0 error is not below the acceptance limit
/// or whose model run reached a limit.
pub fn assert_cases(title: &str, cases: &[Case], substeps: &[Option<f64>], names: &[&str]) {
    assert_eq!(substeps.len(), names.len());
    let results: Vec<CaseResult> = cases.iter().map(|c| run_case(c, substeps)).collect();
    println!(
        "\n{title}: worst |F_model - F_ref| / peak |F_ref| over the last cycle\n{}",
        table(&results, names)
    );
    let failures: Vec<String> = results
        .iter()
        .filter_map(|r| match &r.errors[0] {
            Ok(e) if e[0].max(e[1]) < ACCEPTANCE_RELATIVE_ERROR => None,
            Ok(e) => Some(format!(
                "{}: {:.3} % (L) {:.3} % (R)",
                label(&r.case),
                100.0 * e[0],
                100.0 * e[1]
            )),
            Err(msg) => Some(format!("{}: {msg}", label(&r.case))),
        })
        .collect();
    assert!(
        failures.is_empty(),
        "{title}: {} case(s) outside {} %:\n{}",
        failures.len(),
        100.0 * ACCEPTANCE_RELATIVE_ERROR,
        failures.join("\n")
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_error_is_per_side_and_over_the_range_only() {
        let reference = [[0.0, 0.0], [10.0, -20.0], [-5.0, 4.0], [100.0, 100.0]];
        let model = [[9.0, 9.0], [10.5, -20.0], [-5.0, 5.0], [0.0, 0.0]];
        let e = relative_force_error(&model, &reference, 1..=2);
        assert!((e[0] - 0.05).abs() < 1e-15);
        assert!((e[1] - 0.05).abs() < 1e-15);
    }

    #[test]
    fn compared_range_is_the_last_full_cycle() {
        let case = Case {
            set: "default",
            params: HisParams::default(),
            mode: Mode::Roll,
            amplitude_m: 0.002,
            frequency_hz: 2.0,
        };
        assert_eq!(case.compared_range(), 1000..=1500);
        let slow = Case {
            frequency_hz: 0.1,
            ..case
        };
        assert_eq!(slow.compared_range(), 10000..=20000);
    }
}
