//! The nonlinear HIS model: six pressure states, strokes in, rod forces out.
//!
//! Equations as in `his-model.md`: compressible chambers, incompressible lines with
//! resistance R = R_V + K, smoothed square-root orifices at the accumulators,
//! polytropic gas. Integrated with RODAS3 (L-stable, order 3) in a fixed number of
//! substeps per call, with the stroke interpolated by a cubic Hermite polynomial
//! through the previous and current (stroke, velocity) samples, so the volume the
//! pistons sweep is consistent with the velocity the chambers see.

use super::output::{Flows, HisOutput, LimitFlags, Pressures};
use super::params::{HisParams, ParamsError, VAPOUR_PRESSURE_PA};
use super::rosenbrock::{self, Matrix, StiffSystem, RODAS3};
use crate::Strokes;

/// Default longest internal substep (s). Four RODAS3 substeps per 1 ms keep the
/// force within the accuracy the tests demand (1 % of peak against an rtol 1e-9
/// reference) over the whole characterisation range, at about a microsecond each.
pub const DEFAULT_MAX_SUBSTEP_S: f64 = 0.25e-3;

/// Fraction of the chamber capacity V0/A beyond which strokes are clamped (and flagged),
/// so that a chamber volume can never reach zero.
const STROKE_CLAMP_FRACTION: f64 = 0.95;

/// Constants derived once from the parameters, in the form the equations use.
#[derive(Debug, Clone, Copy)]
struct Coefficients {
    area: f64,
    v0: f64,
    beta: f64,
    c_i: f64,
    c_e: f64,
    inv_r: f64,
    /// c_D A_orif sqrt(2/rho).
    orifice_gain: f64,
    /// dp_t^2.
    transition_sq: f64,
    /// gamma / (V_G0 pG0^(1/gamma)), so dpG/dt = -Qa * gas_gain * pG^(1 + 1/gamma).
    gas_gain: f64,
    inv_gamma: f64,
    gas_v0: f64,
    precharge: f64,
    stroke_limit: f64,
}

impl Coefficients {
    fn new(p: &HisParams) -> Self {
        let inv_gamma = 1.0 / p.polytropic_index;
        Coefficients {
            area: p.piston_area_m2,
            v0: p.chamber_volume_m3,
            beta: p.bulk_modulus_pa,
            c_i: p.internal_leakage_m3_per_s_pa,
            c_e: p.external_leakage_m3_per_s_pa,
            inv_r: 1.0 / p.line_resistance(),
            orifice_gain: p.discharge_coefficient
                * p.orifice_area_m2
                * (2.0 / p.oil_density_kg_m3).sqrt(),
            transition_sq: p.orifice_transition_pa * p.orifice_transition_pa,
            gas_gain: p.polytropic_index / (p.gas_volume_m3 * p.gas_precharge_pa.powf(inv_gamma)),
            inv_gamma,
            gas_v0: p.gas_volume_m3,
            precharge: p.gas_precharge_pa,
            stroke_limit: STROKE_CLAMP_FRACTION * p.chamber_stroke_capacity_m(),
        }
    }

    /// Smoothed signed square-root orifice: flow and its slope d(flow)/d(dp).
    #[inline]
    fn orifice(&self, dp: f64) -> (f64, f64) {
        let s = dp * dp + self.transition_sq;
        let r = s.sqrt().sqrt(); // s^(1/4)
        let q = self.orifice_gain * dp / r;
        let dq = self.orifice_gain * (0.5 * dp * dp + self.transition_sq) / (s * r);
        (q, dq)
    }

    /// Flow out of an accumulator and its slope, with the bladder bottomed: at or
    /// below precharge the accumulator holds no oil and cannot deliver any.
    #[inline]
    fn accumulator_flow(&self, p_gas: f64, p_chamber: f64) -> (f64, f64) {
        let (q, dq) = self.orifice(p_gas - p_chamber);
        if p_gas <= self.precharge && q > 0.0 {
            (0.0, 0.0)
        } else {
            (q, dq)
        }
    }

    /// gas_gain * pG^(1 + 1/gamma) and its derivative with respect to pG.
    #[inline]
    fn gas_stiffness(&self, p_gas: f64) -> (f64, f64) {
        let g = self.gas_gain * p_gas * p_gas.powf(self.inv_gamma);
        (g, g * (1.0 + self.inv_gamma) / p_gas)
    }

    fn gas_volume(&self, p_gas: f64) -> f64 {
        self.gas_v0 * (self.precharge / p_gas).powf(self.inv_gamma)
    }
}

/// Piston kinematics at one instant: stroke, velocity, acceleration per side.
#[derive(Debug, Clone, Copy)]
struct Kinematics {
    z: [f64; 2],
    v: [f64; 2],
    a: [f64; 2],
}

/// The pressure ODE over one call's interval, with the stroke interpolated by a
/// cubic Hermite polynomial between the start and end samples (time from 0 to dt).
struct Interval<'a> {
    c: &'a Coefficients,
    dt: f64,
    start: Strokes,
    end: Strokes,
}

impl Interval<'_> {
    fn kinematics(&self, t: f64) -> Kinematics {
        let s = t / self.dt;
        let (s2, s3) = (s * s, s * s * s);
        let (h00, h10, h01, h11) = (
            2.0 * s3 - 3.0 * s2 + 1.0,
            s3 - 2.0 * s2 + s,
            -2.0 * s3 + 3.0 * s2,
            s3 - s2,
        );
        let (d00, d10, d01, d11) = (
            6.0 * s2 - 6.0 * s,
            3.0 * s2 - 4.0 * s + 1.0,
            -6.0 * s2 + 6.0 * s,
            3.0 * s2 - 2.0 * s,
        );
        let (e00, e10, e01, e11) = (12.0 * s - 6.0, 6.0 * s - 4.0, 6.0 - 12.0 * s, 6.0 * s - 2.0);
        let dt = self.dt;
        let side = |z0: f64, v0: f64, z1: f64, v1: f64| {
            let z = h00 * z0 + h10 * dt * v0 + h01 * z1 + h11 * dt * v1;
            let v = (d00 * z0 + d10 * dt * v0 + d01 * z1 + d11 * dt * v1) / dt;
            let a = (e00 * z0 + e10 * dt * v0 + e01 * z1 + e11 * dt * v1) / (dt * dt);
            (z, v, a)
        };
        let (zl, vl, al) = side(
            self.start.z_l_m,
            self.start.v_l_m_s,
            self.end.z_l_m,
            self.end.v_l_m_s,
        );
        let (zr, vr, ar) = side(
            self.start.z_r_m,
            self.start.v_r_m_s,
            self.end.z_r_m,
            self.end.v_r_m_s,
        );
        let lim = self.c.stroke_limit;
        Kinematics {
            z: [zl.clamp(-lim, lim), zr.clamp(-lim, lim)],
            v: [vl, vr],
            a: [al, ar],
        }
    }
}

/// Flows and chamber compliances at one state, shared by the right-hand side,
/// the Jacobian and the output.
struct Balance {
    /// Net volume inflow into UL, LL, UR, LR including the piston's sweep (m^3/s).
    net: [f64; 4],
    /// beta / V for UL, LL, UR, LR.
    stiffness: [f64; 4],
    q4: f64,
    q2: f64,
    qa1: f64,
    qa2: f64,
    dqa1: f64,
    dqa2: f64,
    leak_l: f64,
    leak_r: f64,
    leak_ext: [f64; 4],
}

fn balance(c: &Coefficients, y: &[f64; 6], k: &Kinematics) -> Balance {
    let [p1, p2, p3, p4, pg1, pg2] = *y;
    let a = c.area;
    let q4 = (p1 - p4) * c.inv_r;
    let q2 = (p3 - p2) * c.inv_r;
    let (qa1, dqa1) = c.accumulator_flow(pg1, p1);
    let (qa2, dqa2) = c.accumulator_flow(pg2, p3);
    let q1 = qa1 - q4;
    let q3 = qa2 - q2;
    let leak_l = c.c_i * (p1 - p2);
    let leak_r = c.c_i * (p3 - p4);
    let leak_ext = [c.c_e * p1, c.c_e * p2, c.c_e * p3, c.c_e * p4];
    let sweep_l = a * k.v[0];
    let sweep_r = a * k.v[1];
    Balance {
        net: [
            q1 - leak_l - leak_ext[0] + sweep_l,
            q2 + leak_l - leak_ext[1] - sweep_l,
            q3 - leak_r - leak_ext[2] + sweep_r,
            q4 + leak_r - leak_ext[3] - sweep_r,
        ],
        stiffness: [
            c.beta / (c.v0 - a * k.z[0]),
            c.beta / (c.v0 + a * k.z[0]),
            c.beta / (c.v0 - a * k.z[1]),
            c.beta / (c.v0 + a * k.z[1]),
        ],
        q4,
        q2,
        qa1,
        qa2,
        dqa1,
        dqa2,
        leak_l,
        leak_r,
        leak_ext,
    }
}

impl StiffSystem<6> for Interval<'_> {
    fn rhs(&self, t: f64, y: &[f64; 6]) -> [f64; 6] {
        let k = self.kinematics(t);
        let b = balance(self.c, y, &k);
        let (g1, _) = self.c.gas_stiffness(y[4]);
        let (g2, _) = self.c.gas_stiffness(y[5]);
        [
            b.stiffness[0] * b.net[0],
            b.stiffness[1] * b.net[1],
            b.stiffness[2] * b.net[2],
            b.stiffness[3] * b.net[3],
            -b.qa1 * g1,
            -b.qa2 * g2,
        ]
    }

    fn jacobian(&self, t: f64, y: &[f64; 6]) -> (Matrix<6>, [f64; 6]) {
        let c = self.c;
        let k = self.kinematics(t);
        let b = balance(c, y, &k);
        let (g1, dg1) = c.gas_stiffness(y[4]);
        let (g2, dg2) = c.gas_stiffness(y[5]);
        let r = c.inv_r;
        let loss = c.c_i + c.c_e;
        let [s1, s2, s3, s4] = b.stiffness;
        let mut j = [[0.0; 6]; 6];
        // Upper left: Qa1 - Q4 - leakage + sweep.
        j[0][0] = s1 * (-b.dqa1 - r - loss);
        j[0][1] = s1 * c.c_i;
        j[0][3] = s1 * r;
        j[0][4] = s1 * b.dqa1;
        // Lower left: Q2 + leakage - sweep.
        j[1][0] = s2 * c.c_i;
        j[1][1] = s2 * (-r - loss);
        j[1][2] = s2 * r;
        // Upper right: Qa2 - Q2 - leakage + sweep.
        j[2][1] = s3 * r;
        j[2][2] = s3 * (-b.dqa2 - r - loss);
        j[2][3] = s3 * c.c_i;
        j[2][5] = s3 * b.dqa2;
        // Lower right: Q4 + leakage - sweep.
        j[3][0] = s4 * r;
        j[3][2] = s4 * c.c_i;
        j[3][3] = s4 * (-r - loss);
        // Gas: -Qa g(pG).
        j[4][0] = b.dqa1 * g1;
        j[4][4] = -b.dqa1 * g1 - b.qa1 * dg1;
        j[5][2] = b.dqa2 * g2;
        j[5][5] = -b.dqa2 * g2 - b.qa2 * dg2;
        // Explicit time dependence through the volumes (beta/V) and the sweep (A v).
        let a = c.area;
        let inv_beta = 1.0 / c.beta;
        let dfdt = [
            s1 * s1 * inv_beta * a * k.v[0] * b.net[0] + s1 * a * k.a[0],
            -s2 * s2 * inv_beta * a * k.v[0] * b.net[1] - s2 * a * k.a[0],
            s3 * s3 * inv_beta * a * k.v[1] * b.net[2] + s3 * a * k.a[1],
            -s4 * s4 * inv_beta * a * k.v[1] * b.net[3] - s4 * a * k.a[1],
            0.0,
            0.0,
        ];
        (j, dfdt)
    }
}

/// One HIS unit, stepped at a fixed rate by a caller that supplies the strokes.
///
/// `step` does not allocate, lock or log, so it can run inside a real-time loop.
#[derive(Debug, Clone)]
pub struct HisModel {
    params: HisParams,
    coeff: Coefficients,
    y: [f64; 6],
    last_input: Strokes,
    max_substep_s: f64,
    last: HisOutput,
}

impl HisModel {
    /// A validated model at its equilibrium: pistons centred at rest, every volume
    /// at the mean pressure.
    pub fn new(params: &HisParams) -> Result<HisModel, ParamsError> {
        params.validate()?;
        let coeff = Coefficients::new(params);
        let mut model = HisModel {
            params: *params,
            coeff,
            y: [params.mean_pressure_pa; 6],
            last_input: Strokes::REST,
            max_substep_s: DEFAULT_MAX_SUBSTEP_S,
            last: HisOutput::default(),
        };
        model.last = model.output(LimitFlags::NONE);
        Ok(model)
    }

    /// Changes the longest internal substep (s); smaller is more accurate and slower.
    /// Values that are not positive and finite are ignored.
    pub fn with_max_substep(mut self, max_substep_s: f64) -> Self {
        if max_substep_s.is_finite() && max_substep_s > 0.0 {
            self.max_substep_s = max_substep_s;
        }
        self
    }

    /// The parameters the model runs with.
    pub fn params(&self) -> &HisParams {
        &self.params
    }

    /// Back to equilibrium with the pistons at rest at `strokes` (velocities ignored):
    /// every volume at the mean pressure is an equilibrium at any piston position.
    pub fn reset_at(&mut self, strokes: Strokes) {
        self.y = [self.params.mean_pressure_pa; 6];
        self.last_input = Strokes {
            v_l_m_s: 0.0,
            v_r_m_s: 0.0,
            ..strokes
        };
        self.last = self.output(LimitFlags::NONE);
    }

    /// The output of the most recent step (or of the initial state).
    pub fn last_output(&self) -> &HisOutput {
        &self.last
    }

    /// The current state as pressures.
    pub fn pressures(&self) -> Pressures {
        Pressures::from_array(&self.y)
    }

    /// Advances the model by `dt_s` to the instant at which the strokes are `input`,
    /// and returns forces, pressures and flows at that instant.
    ///
    /// The stroke between the previous call's input and this one is interpolated
    /// (cubic Hermite), so the caller supplies only the samples it has. An input or
    /// step that is not finite (or dt_s <= 0) leaves the state unchanged and is
    /// flagged as `LimitFlags::INPUT_REJECTED`.
    pub fn step(&mut self, input: Strokes, dt_s: f64) -> HisOutput {
        let finite = [input.z_l_m, input.z_r_m, input.v_l_m_s, input.v_r_m_s]
            .iter()
            .all(|x| x.is_finite());
        if !finite || !dt_s.is_finite() || dt_s <= 0.0 {
            let mut out = self.last;
            out.limits = LimitFlags::INPUT_REJECTED;
            return out;
        }
        let coeff = self.coeff;
        let interval = Interval {
            c: &coeff,
            dt: dt_s,
            start: self.last_input,
            end: input,
        };
        let n = ((dt_s / self.max_substep_s) - 1e-9).ceil().max(1.0) as usize;
        let h = dt_s / n as f64;
        let mut flags = LimitFlags::NONE;
        for i in 0..n {
            let t = i as f64 * h;
            match rosenbrock::step(&interval, &RODAS3, t, &self.y, h) {
                Some(y) if y.iter().all(|p| p.is_finite()) => self.y = y,
                // Cannot happen for valid parameters (the iteration matrix is an
                // M-matrix); keep the last good state rather than propagate NaN.
                _ => flags |= LimitFlags::INPUT_REJECTED,
            }
            flags |= self.clamp_state();
        }
        let lim = self.coeff.stroke_limit;
        if input.z_l_m.abs() > lim {
            flags |= LimitFlags::STROKE_LEFT;
        }
        if input.z_r_m.abs() > lim {
            flags |= LimitFlags::STROKE_RIGHT;
        }
        self.last_input = input;
        self.last = self.output(flags);
        self.last
    }

    /// Applies the physical limits to the state and reports which were reached.
    fn clamp_state(&mut self) -> LimitFlags {
        let mut flags = LimitFlags::NONE;
        for p in &mut self.y[..4] {
            if *p < VAPOUR_PRESSURE_PA {
                *p = VAPOUR_PRESSURE_PA;
                flags |= LimitFlags::CAVITATION;
            }
        }
        let pre = self.coeff.precharge;
        if self.y[4] < pre {
            self.y[4] = pre;
            flags |= LimitFlags::GAS_1_BOTTOMED;
        }
        if self.y[5] < pre {
            self.y[5] = pre;
            flags |= LimitFlags::GAS_2_BOTTOMED;
        }
        flags
    }

    fn output(&self, limits: LimitFlags) -> HisOutput {
        let c = &self.coeff;
        let lim = c.stroke_limit;
        let k = Kinematics {
            z: [
                self.last_input.z_l_m.clamp(-lim, lim),
                self.last_input.z_r_m.clamp(-lim, lim),
            ],
            v: [self.last_input.v_l_m_s, self.last_input.v_r_m_s],
            a: [0.0; 2],
        };
        let b = balance(c, &self.y, &k);
        let p = Pressures::from_array(&self.y);
        HisOutput {
            f_l_n: c.area * (p.ll_pa - p.ul_pa),
            f_r_n: c.area * (p.lr_pa - p.ur_pa),
            pressures: p,
            flows: Flows {
                line_1_m3_s: b.q4,
                line_2_m3_s: b.q2,
                accumulator_1_m3_s: b.qa1,
                accumulator_2_m3_s: b.qa2,
                leakage_left_m3_s: b.leak_l,
                leakage_right_m3_s: b.leak_r,
                leakage_external_m3_s: b.leak_ext.iter().sum(),
            },
            gas_volume_1_m3: c.gas_volume(p.g1_pa),
            gas_volume_2_m3: c.gas_volume(p.g2_pa),
            limits,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The analytic Jacobian against central differences of the right-hand side,
    /// at a state away from equilibrium and with the pistons moving.
    #[test]
    fn jacobian_matches_finite_differences() {
        let params = HisParams {
            external_leakage_m3_per_s_pa: 1e-13,
            ..HisParams::default()
        };
        let c = Coefficients::new(&params);
        let iv = Interval {
            c: &c,
            dt: 1e-3,
            start: Strokes {
                z_l_m: 0.003,
                z_r_m: -0.002,
                v_l_m_s: 0.1,
                v_r_m_s: -0.05,
            },
            end: Strokes {
                z_l_m: 0.0031,
                z_r_m: -0.00205,
                v_l_m_s: 0.09,
                v_r_m_s: -0.04,
            },
        };
        let y = [7.1e6, 5.9e6, 6.2e6, 6.9e6, 7.0e6, 6.4e6];
        let t = 0.4e-3;
        let (j, dfdt) = iv.jacobian(t, &y);
        for col in 0..6 {
            let h = 1.0; // Pa: tiny against the 1 kPa smoothing and the 1e6 Pa states.
            let mut yp = y;
            let mut ym = y;
            yp[col] += h;
            ym[col] -= h;
            let (fp, fm) = (iv.rhs(t, &yp), iv.rhs(t, &ym));
            for row in 0..6 {
                let fd = (fp[row] - fm[row]) / (2.0 * h);
                let scale = j[row][row].abs().max(1e-30);
                assert!(
                    (fd - j[row][col]).abs() <= 1e-6 * scale,
                    "J[{row},{col}] = {} vs {fd}",
                    j[row][col]
                );
            }
        }
        let ht = 1e-8;
        let (fp, fm) = (iv.rhs(t + ht, &y), iv.rhs(t - ht, &y));
        for row in 0..6 {
            let fd = (fp[row] - fm[row]) / (2.0 * ht);
            assert!(
                (fd - dfdt[row]).abs() <= 1e-5 * dfdt[row].abs().max(1.0),
                "df/dt[{row}] = {} vs {fd}",
                dfdt[row]
            );
        }
    }

    #[test]
    fn hermite_interpolation_reproduces_its_end_samples() {
        let c = Coefficients::new(&HisParams::default());
        let start = Strokes {
            z_l_m: 0.001,
            z_r_m: 0.002,
            v_l_m_s: 0.3,
            v_r_m_s: -0.1,
        };
        let end = Strokes {
            z_l_m: 0.0013,
            z_r_m: 0.0019,
            v_l_m_s: 0.25,
            v_r_m_s: -0.12,
        };
        let iv = Interval {
            c: &c,
            dt: 1e-3,
            start,
            end,
        };
        let k0 = iv.kinematics(0.0);
        let k1 = iv.kinematics(1e-3);
        assert!((k0.z[0] - start.z_l_m).abs() < 1e-15 && (k0.v[1] - start.v_r_m_s).abs() < 1e-12);
        assert!((k1.z[1] - end.z_r_m).abs() < 1e-15 && (k1.v[0] - end.v_l_m_s).abs() < 1e-12);
    }

    #[test]
    fn bad_input_is_rejected_without_touching_the_state() {
        let mut m = HisModel::new(&HisParams::default()).unwrap();
        let before = m.pressures();
        let out = m.step(
            Strokes {
                z_l_m: f64::NAN,
                ..Strokes::REST
            },
            1e-3,
        );
        assert!(out.limits.contains(LimitFlags::INPUT_REJECTED));
        assert_eq!(m.pressures(), before);
        let out = m.step(Strokes::REST, 0.0);
        assert!(out.limits.contains(LimitFlags::INPUT_REJECTED));
    }

    #[test]
    fn invalid_parameters_are_refused() {
        let p = HisParams {
            bulk_modulus_pa: -1.0,
            ..HisParams::default()
        };
        assert!(HisModel::new(&p).is_err());
    }
}
