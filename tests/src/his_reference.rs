//! Independent tight-tolerance reference solution of the HIS equations (`his-model.md`).
//!
//! Written from the reference note alone, not from the model: the six pressure
//! states (p1 UL, p2 LL, p3 UR, p4 LR, pG1, pG2) are integrated with the explicit
//! Dormand-Prince 8(5,3) method of `ode_solvers` at a tight tolerance, driven by
//! an analytic stroke function. Explicit integration of this stiff system needs
//! steps of 1-20 microseconds, which is slow but honest: no linearisation, no
//! Jacobian, no interpolated stroke; the only approximation is the solver's
//! error control, checked in the tests below.

use hisrig_model::his::{HisParams, DESIGN_STROKE_M};
use hisrig_model::Strokes;
use ode_solvers::{Dop853, OutputType, SVector, System};

/// Relative tolerance of the reference solution.
pub const REFERENCE_RTOL: f64 = 1e-9;

/// Absolute tolerance of the reference solution (Pa), against pressures of ~1e6 Pa.
pub const REFERENCE_ATOL_PA: f64 = 1e-3;

/// Extent of DOP853's stability region along the negative real axis, |h lambda|.
pub const DOP853_REAL_STABILITY_LIMIT: f64 = 6.0;

/// Fraction of the stability limit the reference's steps are capped at.
pub const STABILITY_FRACTION: f64 = 0.6;

/// Six pressures (Pa): p1 UL, p2 LL, p3 UR, p4 LR, pG1, pG2.
pub type State = [f64; 6];

/// A prescribed piston motion: strokes and stroke velocities as functions of time.
pub trait StrokeMotion {
    /// Strokes (m) and velocities (m/s) at time `t_s`, HIS sign convention (up positive).
    fn at(&self, t_s: f64) -> Strokes;
}

impl<F: Fn(f64) -> Strokes> StrokeMotion for F {
    fn at(&self, t_s: f64) -> Strokes {
        self(t_s)
    }
}

/// The two characterisation motions of the reference (paper eq. 23).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Both pistons in phase (phi = 0): the unit acts as a damper.
    Heave,
    /// Pistons in antiphase (phi = pi): the unit acts as a spring.
    Roll,
}

impl Mode {
    /// Phase of the right stroke relative to the left (rad).
    pub fn phase_rad(self) -> f64 {
        match self {
            Mode::Heave => 0.0,
            Mode::Roll => std::f64::consts::PI,
        }
    }

    /// Lower-case name, for tables.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Heave => "heave",
            Mode::Roll => "roll",
        }
    }
}

/// z_L = a sin(2 pi f t), z_R = a sin(2 pi f t + phi), from t = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sinusoid {
    /// Amplitude a (m).
    pub amplitude_m: f64,
    /// Frequency f (Hz).
    pub frequency_hz: f64,
    /// Phase phi of the right stroke (rad).
    pub phase_rad: f64,
}

impl Sinusoid {
    /// The heave or roll motion of the given amplitude and frequency.
    pub fn new(mode: Mode, amplitude_m: f64, frequency_hz: f64) -> Self {
        Sinusoid {
            amplitude_m,
            frequency_hz,
            phase_rad: mode.phase_rad(),
        }
    }
}

impl StrokeMotion for Sinusoid {
    fn at(&self, t_s: f64) -> Strokes {
        let w = 2.0 * std::f64::consts::PI * self.frequency_hz;
        let (a, th) = (self.amplitude_m, w * t_s);
        let (sl, cl) = th.sin_cos();
        // Heave and roll exactly: sin(x + pi) = -sin(x), which sin(x + pi) evaluated
        // in floating point is not.
        let (sr, cr) = if self.phase_rad == 0.0 {
            (sl, cl)
        } else if self.phase_rad == std::f64::consts::PI {
            (-sl, -cl)
        } else {
            (th + self.phase_rad).sin_cos()
        };
        Strokes {
            z_l_m: a * sl,
            z_r_m: a * sr,
            v_l_m_s: a * w * cl,
            v_r_m_s: a * w * cr,
        }
    }
}

/// The constants of the equations, computed here from the parameter table (not
/// with the model's helpers, so a slip in either shows up as a disagreement).
#[derive(Debug, Clone, Copy)]
pub struct ReferenceCoefficients {
    /// Piston annulus area A (m^2).
    pub area: f64,
    /// Chamber volume at centre (m^3).
    pub v0: f64,
    /// Bulk modulus beta (Pa).
    pub beta: f64,
    /// Internal leakage c_i (m^3/(s Pa)).
    pub c_i: f64,
    /// External leakage c_e (m^3/(s Pa)).
    pub c_e: f64,
    /// Line resistance R = R_V + 128 mu L / (pi d^4) (Pa s/m^3).
    pub line_resistance: f64,
    /// c_D A_orif sqrt(2 / rho).
    pub orifice_gain: f64,
    /// Orifice transition pressure dp_t (Pa).
    pub transition: f64,
    /// Polytropic index gamma.
    pub gamma: f64,
    /// Gas precharge pG0 (Pa).
    pub precharge: f64,
    /// Gas volume at precharge V_G0 (m^3).
    pub gas_volume: f64,
    /// Mean pressure p_m (Pa).
    pub mean_pressure: f64,
    /// gamma / (V_G0 pG0^(1/gamma)), so that dpG/dt = -Qa gas_gain pG^((1+gamma)/gamma).
    pub gas_gain: f64,
}

impl ReferenceCoefficients {
    /// The coefficients of one parameter set.
    pub fn new(p: &HisParams) -> Self {
        let mu = p.oil_density_kg_m3 * p.oil_kinematic_viscosity_m2_s;
        let d2 = p.pipe_diameter_m * p.pipe_diameter_m;
        let pipe = 128.0 * mu * p.pipe_length_m / (std::f64::consts::PI * d2 * d2);
        ReferenceCoefficients {
            area: p.piston_area_m2,
            v0: p.chamber_volume_m3,
            beta: p.bulk_modulus_pa,
            c_i: p.internal_leakage_m3_per_s_pa,
            c_e: p.external_leakage_m3_per_s_pa,
            line_resistance: p.valve_resistance_pa_s_per_m3 + pipe,
            orifice_gain: p.discharge_coefficient
                * p.orifice_area_m2
                * (2.0 / p.oil_density_kg_m3).sqrt(),
            transition: p.orifice_transition_pa,
            gamma: p.polytropic_index,
            precharge: p.gas_precharge_pa,
            gas_volume: p.gas_volume_m3,
            mean_pressure: p.mean_pressure_pa,
            gas_gain: p.polytropic_index
                / (p.gas_volume_m3 * p.gas_precharge_pa.powf(1.0 / p.polytropic_index)),
        }
    }

    /// Smoothed signed square-root orifice law, flow (m^3/s) for a drop `dp` (Pa).
    pub fn orifice(&self, dp: f64) -> f64 {
        self.orifice_gain * dp / (dp * dp + self.transition * self.transition).sqrt().sqrt()
    }

    /// Polytropic gas volume (m^3) at gas pressure `p_gas` (Pa).
    pub fn gas_volume_at(&self, p_gas: f64) -> f64 {
        self.gas_volume * (self.precharge / p_gas).powf(1.0 / self.gamma)
    }

    /// Time derivative of the six pressures at state `y` with the pistons at `s`.
    pub fn rhs(&self, s: &Strokes, y: &State) -> State {
        let [p1, p2, p3, p4, pg1, pg2] = *y;
        let a = self.area;
        let q4 = (p1 - p4) / self.line_resistance;
        let q2 = (p3 - p2) / self.line_resistance;
        let qa1 = self.orifice(pg1 - p1);
        let qa2 = self.orifice(pg2 - p3);
        let q1 = qa1 - q4;
        let q3 = qa2 - q2;
        let v_ul = self.v0 - a * s.z_l_m;
        let v_ll = self.v0 + a * s.z_l_m;
        let v_ur = self.v0 - a * s.z_r_m;
        let v_lr = self.v0 + a * s.z_r_m;
        let leak_l = self.c_i * (p1 - p2);
        let leak_r = self.c_i * (p3 - p4);
        let exponent = (1.0 + self.gamma) / self.gamma;
        let gas = |qa: f64, pg: f64| -qa * self.gas_gain * pg.powf(exponent);
        [
            self.beta / v_ul * (q1 - leak_l - self.c_e * p1 + a * s.v_l_m_s),
            self.beta / v_ll * (q2 + leak_l - self.c_e * p2 - a * s.v_l_m_s),
            self.beta / v_ur * (q3 - leak_r - self.c_e * p3 + a * s.v_r_m_s),
            self.beta / v_lr * (q4 + leak_r - self.c_e * p4 - a * s.v_r_m_s),
            gas(qa1, pg1),
            gas(qa2, pg2),
        ]
    }

    /// Estimate of the Jacobian's fastest eigenvalue (1/s): its largest diagonal
    /// term, beta / V_min (slope of the smoothed orifice at zero flow, gain /
    /// sqrt(dp_t), plus the line's 1 / R and the leakages), with V_min the chamber
    /// volume at the design stroke (12 mm, the largest any test drives). For the
    /// default set it is 2.1e5 1/s; the eigenvalue at the centre is 1.9e5 1/s.
    pub fn fastest_rate_per_s(&self) -> f64 {
        let v_min = self.v0 - self.area * DESIGN_STROKE_M;
        let orifice_slope = self.orifice_gain / self.transition.sqrt();
        self.beta / v_min * (orifice_slope + 1.0 / self.line_resistance + self.c_i + self.c_e)
    }

    /// Longest step the reference takes (s): `STABILITY_FRACTION` of the explicit
    /// method's stability limit for the fastest eigenvalue.
    ///
    /// Left to itself, the step-size controller of an explicit method on a stiff
    /// problem rides the stability boundary, where the error estimate chatters and
    /// steps leave errors of the size of the tolerance in the slow gas modes. Over
    /// two million steps that reached 0.2 Pa of line pressure difference, 0.3 % of
    /// a 0.3 N heave force (leaky set, 0.1 Hz, 0.5 mm). Capped about half-way to
    /// the boundary the steps are stable by a margin and that error falls below
    /// 1e-6, for about twice the steps at low frequency (at high frequency the
    /// accuracy demand keeps the steps shorter than the cap anyway).
    pub fn max_step_s(&self) -> f64 {
        STABILITY_FRACTION * DOP853_REAL_STABILITY_LIMIT / self.fastest_rate_per_s()
    }

    /// Rod forces (N) F_L = A (p2 - p1), F_R = A (p4 - p3).
    pub fn forces(&self, y: &State) -> [f64; 2] {
        [self.area * (y[1] - y[0]), self.area * (y[3] - y[2])]
    }
}

type Vector6 = SVector<f64, 6>;

struct Ode<'a, M: StrokeMotion> {
    c: ReferenceCoefficients,
    motion: &'a M,
}

impl<M: StrokeMotion> System<f64, Vector6> for Ode<'_, M> {
    fn system(&self, t: f64, y: &Vector6, dy: &mut Vector6) {
        let s = self.motion.at(t);
        let state: State = (*y).into();
        *dy = Vector6::from(self.c.rhs(&s, &state));
    }
}

/// A reference trajectory sampled at t_k = k dt, k = 0..=n.
#[derive(Debug, Clone)]
pub struct ReferenceSolution {
    /// Sample interval (s).
    pub dt_s: f64,
    /// The coefficients it was computed with.
    pub coefficients: ReferenceCoefficients,
    /// States at the sample instants.
    pub states: Vec<State>,
    /// Accepted solver steps over the whole run.
    pub accepted_steps: u32,
    /// Rejected solver steps over the whole run.
    pub rejected_steps: u32,
}

impl ReferenceSolution {
    /// Rod forces [F_L, F_R] (N) at every sample instant.
    pub fn forces(&self) -> Vec<[f64; 2]> {
        self.states
            .iter()
            .map(|y| self.coefficients.forces(y))
            .collect()
    }

    /// Lowest chamber pressure (Pa) anywhere in the samples.
    pub fn min_chamber_pressure_pa(&self) -> f64 {
        self.states
            .iter()
            .flat_map(|y| y[..4].iter().copied())
            .fold(f64::INFINITY, f64::min)
    }

    /// Lowest gas pressure (Pa) anywhere in the samples: at or below the precharge
    /// the accumulator would be empty, a limit the equations here do not model.
    pub fn min_gas_pressure_pa(&self) -> f64 {
        self.states
            .iter()
            .flat_map(|y| y[4..].iter().copied())
            .fold(f64::INFINITY, f64::min)
    }
}

/// Solver tolerances of a reference run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerance {
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance (Pa).
    pub atol_pa: f64,
}

impl Default for Tolerance {
    fn default() -> Self {
        Tolerance {
            rtol: REFERENCE_RTOL,
            atol_pa: REFERENCE_ATOL_PA,
        }
    }
}

/// Integrates the HIS equations from `initial` at t = 0 under `motion`, and samples
/// the state at t_k = k `dt_s` for k = 0..=`n_samples` (dense output of order 7).
///
/// Step-count and stiffness-detection limits of the solver are lifted: the system is
/// stiff for an explicit method (eigenvalues up to a few 1e5 1/s), which only makes
/// the steps small, never the answer wrong.
pub fn solve<M: StrokeMotion>(
    params: &HisParams,
    motion: &M,
    initial: State,
    dt_s: f64,
    n_samples: usize,
    tol: Tolerance,
) -> Result<ReferenceSolution, String> {
    let c = ReferenceCoefficients::new(params);
    let t_end = dt_s * n_samples as f64;
    // Integrate half a sample beyond the last instant: ode_solvers 0.6.2 pushes an
    // extrapolated "end point" whenever its next output time lies within 1e-9 of
    // x_end, at every step after the last regular output, so x_end must not lie
    // on the output grid.
    let mut solver = Dop853::from_param(
        Ode { c, motion },
        0.0,
        t_end + 0.5 * dt_s,
        dt_s,
        Vector6::from(initial),
        tol.rtol,
        tol.atol_pa,
        0.9,                      // safety factor (default)
        0.0,                      // PI beta (default)
        0.333,                    // fac_min (default)
        6.0,                      // fac_max (default)
        c.max_step_s().min(dt_s), // h_max: inside the stability boundary
        0.0,                      // initial step chosen by the solver
        u32::MAX,                 // no step-count limit
        u32::MAX,                 // no stiffness test
        OutputType::Dense,
    );
    let stats = solver.integrate().map_err(|e| e.to_string())?;
    let (ts, ys) = solver.results().get();
    // The dense output accumulates its sample times; map them back to indices and
    // insist on exactly one sample per instant.
    let mut states = vec![None; n_samples + 1];
    for (t, y) in ts.iter().zip(ys) {
        let k = (t / dt_s).round();
        if (t - k * dt_s).abs() > 1e-9 * dt_s.max(t.abs()) || k < 0.0 {
            return Err(format!("unexpected output time {t} s"));
        }
        if k as usize > n_samples {
            continue;
        }
        let slot = &mut states[k as usize];
        if slot.is_some() {
            return Err(format!("two outputs at sample {k}"));
        }
        *slot = Some((*y).into());
    }
    let states = states
        .into_iter()
        .enumerate()
        .map(|(k, s)| s.ok_or_else(|| format!("no output at sample {k}")))
        .collect::<Result<Vec<State>, String>>()?;
    Ok(ReferenceSolution {
        dt_s,
        coefficients: c,
        states,
        accepted_steps: stats.accepted_steps,
        rejected_steps: stats.rejected_steps,
    })
}

/// Quasi-static equilibrium pressure (Pa) of one line after its two chambers' total
/// volume has changed from 2 V0 to `chamber_volume_sum_m3`, with no leakage.
///
/// With uniform pressure P along the line, the equations conserve
/// (V_a + V_b) e^(P/beta) - int_{p_m}^{P} e^(p/beta) dV_G/dp dp (the oil mass of the
/// chambers plus the accumulator's, for a constant bulk modulus), so the answer
/// solves that implicit equation; the integral is done by Simpson's rule and the
/// root by bisection. Independent of the ODE solver, so it checks the reference.
pub fn quasi_static_line_pressure(c: &ReferenceCoefficients, chamber_volume_sum_m3: f64) -> f64 {
    let pm = c.mean_pressure;
    let dvg_dp = |p: f64| -c.gas_volume_at(p) / (c.gamma * p);
    let integral = |p: f64| {
        let n = 2000;
        let h = (p - pm) / n as f64;
        let f = |x: f64| (x / c.beta).exp() * dvg_dp(x);
        let mut s = f(pm) + f(p);
        for i in 1..n {
            let w = if i % 2 == 1 { 4.0 } else { 2.0 };
            s += w * f(pm + i as f64 * h);
        }
        s * h / 3.0
    };
    let invariant = |p: f64, v: f64| v * (p / c.beta).exp() - integral(p);
    let target = invariant(pm, 2.0 * c.v0);
    // The invariant rises with P: d/dP = e^(P/beta) (V/beta + V_G/(gamma P)) > 0.
    let (mut lo, mut hi) = (c.precharge, 10.0 * pm);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if invariant(mid, chamber_volume_sum_m3) > target {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every volume at the mean pressure with the pistons at rest is an equilibrium
    /// (no external leakage): the reference must keep it to round-off.
    #[test]
    fn equilibrium_stays_put() {
        let params = HisParams {
            external_leakage_m3_per_s_pa: 0.0,
            ..HisParams::default()
        };
        let still = |_t: f64| Strokes::REST;
        let pm = params.mean_pressure_pa;
        let sol = solve(&params, &still, [pm; 6], 1e-3, 200, Tolerance::default()).unwrap();
        for y in &sol.states {
            for p in y {
                assert!((p - pm).abs() < 1e-6, "{p} vs {pm}");
            }
        }
    }

    /// A slow roll ramp to a held stroke, then settling: the final pressures and
    /// forces must match the quasi-static gas law (with the oil's compressibility),
    /// computed without the ODE solver.
    ///
    /// The equations carry volume flows between chambers at different pressures, so
    /// they conserve oil mass only up to the dissipated energy over beta (about 100 Pa
    /// of gas pressure for a 0.5 s ramp, falling as 1 / ramp time; 8 Pa here).
    #[test]
    fn slow_roll_ramp_settles_on_the_polytropic_gas_law() {
        let params = HisParams {
            internal_leakage_m3_per_s_pa: 0.0,
            external_leakage_m3_per_s_pa: 0.0,
            ..HisParams::default()
        };
        let z_hold = 0.008;
        let t_ramp = 5.0;
        // Smooth ramp z = z_hold (3 s^2 - 2 s^3), s = t / t_ramp, then hold.
        let ramp = move |t: f64| {
            let s = (t / t_ramp).clamp(0.0, 1.0);
            let z = z_hold * (3.0 * s * s - 2.0 * s * s * s);
            let v = z_hold * (6.0 * s - 6.0 * s * s) / t_ramp;
            Strokes {
                z_l_m: z,
                z_r_m: -z,
                v_l_m_s: v,
                v_r_m_s: -v,
            }
        };
        let pm = params.mean_pressure_pa;
        let n = 6000; // 1 s of hold: the line's RC time constant is about 30 ms
        let sol = solve(&params, &ramp, [pm; 6], 1e-3, n, Tolerance::default()).unwrap();
        let c = sol.coefficients;
        let a = c.area;
        // Line 1 (UL + LR) loses 2 A z of chamber volume, line 2 (LL + UR) gains it.
        let p_line1 = quasi_static_line_pressure(&c, 2.0 * (c.v0 - a * z_hold));
        let p_line2 = quasi_static_line_pressure(&c, 2.0 * (c.v0 + a * z_hold));
        let y = sol.states[n];
        println!(
            "quasi-static roll {z_hold} m: lines {p_line1:.1} / {p_line2:.1} Pa, reference \
             {:.1} {:.1} {:.1} / {:.1} {:.1} {:.1} Pa",
            y[0], y[3], y[4], y[1], y[2], y[5]
        );
        for (i, expect) in [(0, p_line1), (3, p_line1), (4, p_line1)]
            .into_iter()
            .chain([(1, p_line2), (2, p_line2), (5, p_line2)])
        {
            assert!(
                (y[i] - expect).abs() < 20.0,
                "state {i}: {} vs {expect} Pa",
                y[i]
            );
        }
        // Forces: F_L = A (P2 - P1) resists the upward left stroke, F_R the downward right.
        let f = c.forces(&y);
        let f_expect = a * (p_line2 - p_line1);
        assert!(f_expect < 0.0);
        assert!((f[0] / f_expect - 1.0).abs() < 2e-5, "{f:?} vs {f_expect}");
        assert!((f[1] / -f_expect - 1.0).abs() < 2e-5, "{f:?} vs {f_expect}");
        // Rigid-oil gas law by hand: close (oil compliance is ~1.5 % of the gas's).
        let vgm = c.gas_volume_at(pm);
        let rigid1 = c.precharge * (c.gas_volume / (vgm - 2.0 * a * z_hold)).powf(c.gamma);
        assert!((p_line1 / rigid1 - 1.0).abs() < 0.02);
        assert!(p_line1 < rigid1);
    }

    /// A slow heave pushes oil through the lines only: the unit is a linear damper
    /// F = -A^2 (R_V + K) v (the corrected line resistance; the paper's R_V - K would
    /// be 36 % lower). What is left is a stiffness of about 1 N/m (1e-4 of the
    /// damping force at 0.1 Hz, 5 mm, in phase with the stroke) and the oil's lag.
    #[test]
    fn slow_heave_is_a_linear_damper_with_the_corrected_line_resistance() {
        let params = HisParams {
            internal_leakage_m3_per_s_pa: 0.0,
            ..HisParams::default()
        };
        let motion = Sinusoid::new(Mode::Heave, 0.005, 0.1);
        let pm = params.mean_pressure_pa;
        let n = 5000; // half a cycle
        let sol = solve(&params, &motion, [pm; 6], 1e-3, n, Tolerance::default()).unwrap();
        let mu = 870.0 * 4.6e-5;
        let k = 128.0 * mu * 2.0 / (std::f64::consts::PI * 0.012f64.powi(4));
        let damping = 4.32e-3f64.powi(2) * (7.0e8 + k);
        let peak = damping * motion.at(0.0).v_l_m_s;
        for (i, f) in sol.forces().iter().enumerate().skip(100) {
            let v = motion.at(i as f64 * 1e-3);
            for (side, vel) in [(0, v.v_l_m_s), (1, v.v_r_m_s)] {
                let expect = -damping * vel;
                assert!(
                    (f[side] - expect).abs() < 2e-4 * peak,
                    "t = {} s: {} vs {expect} N",
                    i as f64 * 1e-3,
                    f[side]
                );
            }
        }
    }

    /// The solution does not depend on the tolerance: tightening it a hundredfold
    /// changes the force by under 0.2 % of the 1 % demanded of the model, both
    /// for a fast, large roll and for a slow heave whose force is tiny against the
    /// pressures (the hardest case for an absolute pressure tolerance).
    #[test]
    fn tolerance_is_converged() {
        let params = HisParams::default();
        let pm = params.mean_pressure_pa;
        let tight = Tolerance {
            rtol: 1e-11,
            atol_pa: 1e-5,
        };
        for (motion, n) in [
            (Sinusoid::new(Mode::Roll, 0.004, 10.0), 100),
            (Sinusoid::new(Mode::Heave, 0.0005, 0.1), 5000),
        ] {
            let run = |tol| solve(&params, &motion, [pm; 6], 1e-3, n, tol).unwrap();
            let (fc, ff) = (run(Tolerance::default()).forces(), run(tight).forces());
            for side in 0..2 {
                let peak = ff.iter().map(|f| f[side].abs()).fold(0.0, f64::max);
                let worst = fc
                    .iter()
                    .zip(&ff)
                    .map(|(a, b)| (a[side] - b[side]).abs())
                    .fold(0.0, f64::max);
                println!(
                    "{motion:?} side {side}: tolerance error {:.2e} of peak",
                    worst / peak
                );
                assert!(
                    worst / peak < 2e-5,
                    "{motion:?}: {worst} N against a peak of {peak} N"
                );
            }
        }
    }

    #[test]
    fn sinusoid_is_exact_antiphase_in_roll_and_in_phase_in_heave() {
        let r = Sinusoid::new(Mode::Roll, 0.002, 1.0).at(0.13);
        assert!((r.z_l_m + r.z_r_m).abs() < 1e-18 && (r.v_l_m_s + r.v_r_m_s).abs() < 1e-15);
        let h = Sinusoid::new(Mode::Heave, 0.002, 1.0).at(0.13);
        assert_eq!((h.z_l_m, h.v_l_m_s), (h.z_r_m, h.v_r_m_s));
    }
}
