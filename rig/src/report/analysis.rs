//! The characterisation of a recorded run: which cycles to analyse for each motion
//! and frequency, the measured figures, and the HIS model's figures for the same
//! measured motion.

use hisrig_model::characterise::{characterise_cycle, CycleCharacteristics};
use hisrig_model::force_velocity::{fv_point, fv_point_corrected, FvPoint};
use hisrig_model::his::{HisModel, HisParams};
use hisrig_model::sensors::{correct_cycle, SensorResponse};
use hisrig_model::signals::Motion;
use hisrig_model::Strokes;

use crate::programs::sweep::excitation::{Part, Program};
use hisrig_runtime::config::{SensorResponses, SensorsSection, TestKind};
use hisrig_runtime::record::log::{measurement_times, Row, TimeSource};

/// Analysis points per octave of a chirp.
pub const CHIRP_POINTS_PER_OCTAVE: f64 = 3.0;

/// Longest gap between fresh measurements in an analysed cycle, as a fraction of
/// its period. The trapezoidal first harmonic bridges a gap with a straight line;
/// over a tenth of a period (36 degrees) that errs by at most about 5 % locally,
/// under 1 % of the cycle's harmonic.
pub const MAX_GAP_FRACTION: f64 = 0.1;

/// The two cylinders, in the order of the recorded pairs.
pub const CYLINDERS: [&str; 2] = ["left", "right"];

/// One analysed cycle of one motion and frequency.
#[derive(Debug, Clone, PartialEq)]
pub struct Analysed {
    /// Index of the program's part (one amplitude of one motion of one test).
    pub part: usize,
    /// The test it belongs to (a plan's name, or the kind's).
    pub test: String,
    /// What kind of test.
    pub kind: TestKind,
    /// Roll or heave.
    pub motion: Motion,
    /// Frequency (Hz).
    pub freq_hz: f64,
    /// The stroke amplitude the program asked (m, peak; for a chirp its amplitude).
    pub nominal_amplitude_m: f64,
    /// Rows of the analysed cycle (indices into the log's rows).
    pub rows: std::ops::Range<usize>,
    /// Measured, per cylinder `[left, right]` (applied force = minus the rod force),
    /// from the readings as they are (raw).
    pub measured: [Result<CycleCharacteristics, String>; 2],
    /// The same with the channels' known transfer functions (`[sensors]`) undone:
    /// readings corrected for gain and offset, the first harmonic for the
    /// low-passes and delays (`K* = K*_raw H_position / H_force`).
    pub corrected: [Result<CycleCharacteristics, String>; 2],
    /// The HIS model driven by the measured positions, per cylinder.
    pub model: [Result<CycleCharacteristics, String>; 2],
    /// The force-velocity figures of the same cycle (force-velocity tests only).
    pub fv: Option<FvFigures>,
}

/// The force-velocity point of one analysed cycle, per cylinder `[left, right]`.
#[derive(Debug, Clone, PartialEq)]
pub struct FvFigures {
    /// The peak velocity the program aimed at, `2 pi f A` (m/s).
    pub target_velocity_m_s: f64,
    /// From the readings as they are.
    pub measured: [Result<FvPoint, String>; 2],
    /// Gain and offset undone, and the channels' dynamics at the cycle's
    /// frequency (phase lags as time shifts, dynamic gains).
    pub corrected: [Result<FvPoint, String>; 2],
    /// The HIS model driven by the measured positions.
    pub model: [Result<FvPoint, String>; 2],
}

/// A motion and frequency of the program that the recording does not cover.
#[derive(Debug, Clone, PartialEq)]
pub struct Missing {
    /// The test it belongs to.
    pub test: String,
    /// Roll or heave.
    pub motion: Motion,
    /// Frequency (Hz).
    pub freq_hz: f64,
    /// Why.
    pub reason: String,
}

/// The whole characterisation.
#[derive(Debug, Clone, Default)]
pub struct Characterisation {
    /// Analysed cycles, in program order.
    pub cycles: Vec<Analysed>,
    /// What the program had but the recording lacks (a run stopped early).
    pub missing: Vec<Missing>,
    /// Model forces for every row, `[left, right]` rod forces (N; `NaN` before the
    /// first measurement).
    pub model_force_n: Vec<[f64; 2]>,
    /// When each row's feedback was measured on the device, `[left, right]` (loop
    /// time, s), as the analysis and the model used it.
    pub measured_at_s: Vec<[f64; 2]>,
    /// How those times were found, per side.
    pub time_source: [TimeSource; 2],
    /// The channels' transfer functions the corrected figures undo.
    pub sensors: Option<SensorResponses>,
}

/// A window of the program to analyse: rows whose `segment` is `segment` and whose
/// segment time lies in `[from_s, to_s]`.
struct Window {
    part: usize,
    motion: Motion,
    freq_hz: f64,
    amplitude_m: f64,
    segment: u32,
    from_s: f64,
    to_s: f64,
}

fn windows(program: &Program, dt_s: f64) -> Vec<Window> {
    let mut out = Vec::new();
    for (p, part) in program.parts.iter().enumerate() {
        let base = (p * 1000) as u32;
        match part {
            Part::Stepped(s) => {
                for (i, seg) in s.segments().iter().enumerate() {
                    let period = 1.0 / seg.freq_hz;
                    // The last full-amplitude cycle, with a few samples of slack before
                    // it so its exact start can be interpolated from the measurement
                    // times (which trail the loop's by the feedback's age).
                    out.push(Window {
                        part: p,
                        motion: s.motion(),
                        freq_hz: seg.freq_hz,
                        amplitude_m: s.amplitude_m(),
                        segment: base + i as u32,
                        from_s: seg.steady_end_s - period - 3.0 * dt_s,
                        to_s: seg.steady_end_s,
                    });
                }
            }
            // Analysed over whole periods by `report::multisine`.
            Part::Multisine(_) => {}
            Part::Rest(_) => {}
            Part::Chirp(motion, c) => {
                let (f0, f1) = c.freqs_hz();
                let (lo, hi) = (f0.min(f1), f0.max(f1));
                let octaves = (hi / lo).log2();
                let n = (octaves * CHIRP_POINTS_PER_OCTAVE).floor() as usize;
                for k in 0..=n {
                    let f = lo * 2f64.powf(k as f64 / CHIRP_POINTS_PER_OCTAVE);
                    let Some(t) = c.time_at_freq_s(f) else {
                        continue;
                    };
                    let half = 0.5 / f;
                    use hisrig_model::signals::Excitation;
                    // Only cycles entirely at full amplitude.
                    if t - half < c.fade_s() || t + half > c.duration_s() - c.fade_s() {
                        continue;
                    }
                    out.push(Window {
                        part: p,
                        motion: *motion,
                        freq_hz: f,
                        // Not exposed by the chirp; the analysed amplitude is in the rows.
                        amplitude_m: f64::NAN,
                        segment: base,
                        from_s: t - half - 3.0 * dt_s,
                        to_s: t + half,
                    });
                }
            }
        }
    }
    out
}

/// Rows carrying a fresh measurement of `side`: its time of measurement
/// (`times`, per row) advances (a row that reused the previous cycle's feedback
/// adds nothing) and the values are finite.
fn fresh(
    rows: &[Row],
    times: &[[f64; 2]],
    side: usize,
    force: impl Fn(usize) -> f64,
) -> Vec<usize> {
    let mut out = Vec::with_capacity(rows.len());
    let mut last = f64::NEG_INFINITY;
    for (i, r) in rows.iter().enumerate() {
        let t = times[i][side];
        if t.is_finite()
            && t > last
            && r.measured.position_m()[side].is_finite()
            && force(i).is_finite()
        {
            out.push(i);
            last = t;
        }
    }
    out
}

/// Runs the HIS model along the measured positions (at their times of measurement
/// on the device, `times` per row; readings corrected for the position channels'
/// gain and offset, `position`; velocities from central differences), one step per
/// fresh measurement: the model's answer to the motion the unit really made. Rows
/// without a fresh measurement hold the previous force, as the measurement does.
pub fn model_forces(
    params: &HisParams,
    rows: &[Row],
    times: &[[f64; 2]],
    position: &[SensorResponse; 2],
) -> Result<Vec<[f64; 2]>, String> {
    let mut model = HisModel::new(params).map_err(|e| e.to_string())?;
    let mut out = vec![[f64::NAN; 2]; rows.len()];
    let idx = fresh(rows, times, 0, |i| rows[i].measured.position_m()[1]);
    if idx.is_empty() {
        return Ok(out);
    }
    let t = |k: usize| times[idx[k]][0];
    let z =
        |k: usize, side: usize| position[side].true_value(rows[idx[k]].measured.position_m()[side]);
    let strokes_at = |k: usize| -> Strokes {
        // Central difference where both neighbours exist, one-sided at the ends.
        let (a, b) = (k.saturating_sub(1), (k + 1).min(idx.len() - 1));
        let span = t(b) - t(a);
        let v = |side: usize| {
            if span > 0.0 {
                (z(b, side) - z(a, side)) / span
            } else {
                0.0
            }
        };
        Strokes {
            z_l_m: z(k, 0),
            z_r_m: z(k, 1),
            v_l_m_s: v(0),
            v_r_m_s: v(1),
        }
    };
    model.reset_at(Strokes {
        v_l_m_s: 0.0,
        v_r_m_s: 0.0,
        ..strokes_at(0)
    });
    let mut force = {
        let o = model.last_output();
        [o.f_l_n, o.f_r_n]
    };
    let mut next = 0;
    for (i, slot) in out.iter_mut().enumerate().skip(idx[0]) {
        if next < idx.len() && idx[next] == i {
            if next > 0 {
                let o = model.step(strokes_at(next), t(next) - t(next - 1));
                force = [o.f_l_n, o.f_r_n];
            }
            next += 1;
        }
        *slot = force;
    }
    Ok(out)
}

/// Characterises one cycle of one side from its fresh measurements (`times` per
/// row; `time_side`: whose time of measurement to use; `position_m`, `force_n`: the
/// values of a row).
fn characterise(
    rows: &[Row],
    times: &[[f64; 2]],
    position_m: impl Fn(usize) -> f64,
    force_n: impl Fn(usize) -> f64,
    time_side: usize,
    freq_hz: f64,
) -> Result<CycleCharacteristics, String> {
    let idx = fresh(rows, times, time_side, |i| force_n(i) + position_m(i));
    let t: Vec<f64> = idx.iter().map(|&i| times[i][time_side]).collect();
    let z: Vec<f64> = idx.iter().map(|&i| position_m(i)).collect();
    let f: Vec<f64> = idx.iter().map(|&i| -force_n(i)).collect();
    // The analysis takes uneven sampling; a long gap would bias the first harmonic.
    let period_s = 1.0 / freq_hz;
    let gap_s = t.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
    if gap_s > period_s * MAX_GAP_FRACTION {
        return Err(format!(
            "a gap of {:.1} ms in the feedback (more than {} of the {:.1} ms period)",
            gap_s * 1e3,
            MAX_GAP_FRACTION,
            period_s * 1e3
        ));
    }
    characterise_cycle(&t, &z, &f, freq_hz).map_err(|e| e.to_string())
}

/// [`analyse_with`] the default `[sensors]` (the simulated device's as shipped).
pub fn analyse(
    program: &Program,
    params: &HisParams,
    rows: &[Row],
    rate_hz: f64,
) -> Result<Characterisation, String> {
    let sensors = SensorsSection::default()
        .responses()
        .map_err(|e| e.to_string())?;
    analyse_with(program, params, rows, rate_hz, &sensors)
}

/// Characterises every complete motion and frequency of `program` found in `rows`,
/// measured (raw, and corrected by the channels' transfer functions `sensors`) and
/// as the model predicts it for the same measured motion, all at the times the
/// values were measured on the device ([`measurement_times`]).
pub fn analyse_with(
    program: &Program,
    params: &HisParams,
    rows: &[Row],
    rate_hz: f64,
    sensors: &SensorResponses,
) -> Result<Characterisation, String> {
    let times = measurement_times(rows);
    let model_force_n = model_forces(params, rows, &times.t_s, &sensors.position)?;
    let dt = 1.0 / rate_hz;
    let mut out = Characterisation::default();
    for w in windows(program, dt) {
        // Rows of this window, in order (the program's rows are contiguous).
        let sel: Vec<usize> = (0..rows.len())
            .filter(|&i| {
                let r = &rows[i];
                r.state.segment == w.segment
                    && r.state.motion != 0
                    && r.state.segment_t_s >= w.from_s - 1e-9
                    && r.state.segment_t_s <= w.to_s + 1e-9
            })
            .collect();
        let covered = match (sel.first(), sel.last()) {
            (Some(&a), Some(&b)) => {
                rows[a].state.segment_t_s <= w.from_s + dt + 1e-9
                    && rows[b].state.segment_t_s >= w.to_s - dt - 1e-9
                    && b + 1 - a == sel.len()
            }
            _ => false,
        };
        if !covered {
            out.missing.push(Missing {
                test: program.tags[w.part].test.clone(),
                motion: w.motion,
                freq_hz: w.freq_hz,
                reason: if sel.is_empty() {
                    "not reached (the run ended before)".into()
                } else {
                    "cycle not complete in the recording".into()
                },
            });
            continue;
        }
        let range = sel[0]..sel[sel.len() - 1] + 1;
        let cyc = &rows[range.clone()];
        let tt = &times.t_s[range.clone()];
        let mf = &model_force_n[range.clone()];
        let z = |i: usize, s: usize| cyc[i].measured.position_m()[s];
        let f = |i: usize, s: usize| cyc[i].measured.force_n()[s];
        let measured =
            [0, 1].map(|s| characterise(cyc, tt, |i| z(i, s), |i| f(i, s), s, w.freq_hz));
        let corrected = [0, 1].map(|s| {
            let (pos, force) = (&sensors.position[s], &sensors.force[s]);
            characterise(
                cyc,
                tt,
                |i| pos.true_value(z(i, s)),
                |i| force.true_value(f(i, s)),
                s,
                w.freq_hz,
            )
            .map(|c| correct_cycle(&c, pos, force))
        });
        let model = [0, 1].map(|s| {
            let pos = &sensors.position[s];
            characterise(
                cyc,
                tt,
                |i| pos.true_value(z(i, s)),
                |i| mf[i][s],
                0,
                w.freq_hz,
            )
        });
        let tag = &program.tags[w.part];
        let fv = (tag.kind == TestKind::Fv).then(|| {
            // Fresh measurements of one side as (time, stroke, applied force).
            let series =
                |time_side: usize, pos: &dyn Fn(usize) -> f64, force: &dyn Fn(usize) -> f64| {
                    let idx = fresh(cyc, tt, time_side, |i| force(i) + pos(i));
                    let t: Vec<f64> = idx.iter().map(|&i| tt[i][time_side]).collect();
                    let z: Vec<f64> = idx.iter().map(|&i| pos(i)).collect();
                    let f: Vec<f64> = idx.iter().map(|&i| -force(i)).collect();
                    (t, z, f)
                };
            let measured = [0, 1].map(|s| {
                let (t, z, f) = series(s, &|i| z(i, s), &|i| f(i, s));
                fv_point(&t, &z, &f, w.freq_hz, 0.0).map_err(|e| e.to_string())
            });
            let corrected = [0, 1].map(|s| {
                let (pos, force) = (&sensors.position[s], &sensors.force[s]);
                let (t, z, f) = series(s, &|i| pos.true_value(z(i, s)), &|i| {
                    force.true_value(f(i, s))
                });
                fv_point_corrected(&t, &z, &f, w.freq_hz, pos, force).map_err(|e| e.to_string())
            });
            let model = [0, 1].map(|s| {
                let pos = &sensors.position[s];
                let (t, z, f) = series(0, &|i| pos.true_value(z(i, s)), &|i| mf[i][s]);
                fv_point(&t, &z, &f, w.freq_hz, 0.0).map_err(|e| e.to_string())
            });
            FvFigures {
                target_velocity_m_s: std::f64::consts::TAU * w.freq_hz * w.amplitude_m,
                measured,
                corrected,
                model,
            }
        });
        out.cycles.push(Analysed {
            part: w.part,
            test: tag.test.clone(),
            kind: tag.kind,
            motion: w.motion,
            freq_hz: w.freq_hz,
            nominal_amplitude_m: w.amplitude_m,
            rows: range,
            measured,
            corrected,
            model,
            fv,
        });
    }
    out.model_force_n = model_force_n;
    out.measured_at_s = times.t_s;
    out.time_source = times.source;
    out.sensors = Some(*sensors);
    Ok(out)
}
