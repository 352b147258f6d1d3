//! The reduced rail vehicle: 26 mechanical DOF, yaw-damper states, RK4 at a fixed
//! step, with the HIS units co-simulated once per step.
//!
//! Coordinates are measured from the static equilibrium under gravity: the spring
//! preloads balance the weights, so gravity appears only through the geometric
//! (preload) stiffness of roll and pitch, and the zero state is at rest.
//!
//! Left out, as small at this car's proportions: the wheelsets' gravitational
//! stiffness (about W lambda / b0, 15 kN/m against 13 MN/m of lateral guidance), their
//! spin gyroscopics (roll is prescribed), f33 spin creep, and the longitudinal
//! displacement of points off the car body's neutral axis when it bends.

use super::config::{DamperCurve, HisSource, PrimaryVertical, VehicleConfig};
use super::geometry::{
    bogie, track, wheelset, Axis, Body, Layout, Row, CB_LB, CB_PITCH, CB_ROLL, CB_TORSION, CB_VB,
    CB_Y, CB_YAW, CB_Z, N_DOF, N_TRACK, PITCH, ROLL, WS_YAW, Y, YAW, Z,
};
use super::io::{CarBodyLoads, VehicleInput, VehicleOutput};
use super::laws::{bilinear_damper, blowoff_velocity, bump_stop, bump_stop_energy};
use super::params::{VehicleParams, VehicleParamsError, GRAVITY_M_S2};
use crate::his::{HisModel, LimitFlags, ParamsError};
use crate::Strokes;

/// Yaw dampers (Maxwell elements), two per bogie, each with one internal state.
pub const N_YAW_DAMPERS: usize = 4;
/// State length: positions, velocities, yaw damper displacements, contact work.
pub const N_STATE: usize = 2 * N_DOF + N_YAW_DAMPERS + 1;
/// Index of the first yaw damper state.
pub(crate) const YD0: usize = 2 * N_DOF;
/// Index of the accumulated wheel-rail contact work (J), integrated with the
/// mechanics so the energy balance can be checked to integration accuracy.
pub(crate) const WORK: usize = N_STATE - 1;

/// Why a vehicle could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum VehicleError {
    /// The vehicle parameters were refused.
    #[error(transparent)]
    Params(#[from] VehicleParamsError),
    /// The HIS parameters were refused.
    #[error(transparent)]
    His(#[from] ParamsError),
    /// The k1z factor is not usable.
    #[error("k1z_factor = {0}: must be in [0.1, 10]")]
    K1zFactor(f64),
}

/// A sparse copy of a `Row`, for speed inside the derivative.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Sparse {
    n: usize,
    idx: [usize; 16],
    c: [f64; 16],
    nt: usize,
    tidx: [usize; 4],
    tc: [f64; 4],
}

impl Sparse {
    fn new(row: &Row) -> Sparse {
        let mut s = Sparse {
            n: 0,
            idx: [0; 16],
            c: [0.0; 16],
            nt: 0,
            tidx: [0; 4],
            tc: [0.0; 4],
        };
        for (i, &c) in row.dof.iter().enumerate() {
            if c != 0.0 {
                s.idx[s.n] = i;
                s.c[s.n] = c;
                s.n += 1;
            }
        }
        for (i, &c) in row.track.iter().enumerate() {
            if c != 0.0 {
                s.tidx[s.nt] = i;
                s.tc[s.nt] = c;
                s.nt += 1;
            }
        }
        s
    }

    /// Relative displacement (or velocity, given velocities).
    #[inline]
    pub(crate) fn eval(&self, q: &[f64], u: &[f64; N_TRACK]) -> f64 {
        let mut s = 0.0;
        for k in 0..self.n {
            s += self.c[k] * q[self.idx[k]];
        }
        for k in 0..self.nt {
            s += self.tc[k] * u[self.tidx[k]];
        }
        s
    }

    /// Adds the generalised forces of a force `f` resisting this displacement.
    #[inline]
    fn apply(&self, f: f64, gf: &mut [f64; N_DOF]) {
        for k in 0..self.n {
            gf[self.idx[k]] -= self.c[k] * f;
        }
    }
}

/// A force law between two bodies.
#[derive(Debug, Clone, Copy)]
enum Law {
    Spring {
        k: f64,
    },
    SpringDamper {
        k: f64,
        c: f64,
    },
    Bilinear {
        c1: f64,
        knee: f64,
        c2: f64,
    },
    BumpStop {
        gap: f64,
        gain: f64,
    },
    Maxwell {
        ks: f64,
        c: f64,
        fb: f64,
        cb: f64,
        state: usize,
    },
}

#[derive(Debug, Clone, Copy)]
struct Element {
    row: Sparse,
    law: Law,
    /// Wheelset whose lateral primary force H this element contributes to.
    h_of: Option<usize>,
}

/// One of the eight primary vertical positions: spring, optional damper, optional HIS.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PrimarySlot {
    /// Stroke (HIS convention: compression, axle box up relative to the frame).
    pub(crate) stroke: Sparse,
    k: f64,
    /// Damper force factor on the std curve, if there is a damper.
    damper: Option<f64>,
    /// True when an HIS unit acts here.
    his: bool,
}

/// How HIS forces are obtained inside the derivative.
#[derive(Debug, Clone, Copy)]
pub(crate) enum HisForces<'a> {
    /// Held over the step: [F_L, F_R] per wheelset (HIS convention).
    Held(&'a [[f64; 2]; 4]),
    /// Linearised unit: per side roll stiffness and heave damping (modes only).
    Linear {
        k_roll_n_per_m: f64,
        c_heave_n_s_per_m: f64,
    },
}

/// Track input, its rate, and loads at one instant.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Excitation {
    pub(crate) u: [f64; N_TRACK],
    pub(crate) du: [f64; N_TRACK],
    pub(crate) loads: CarBodyLoads,
}

/// By-products of one derivative evaluation.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Diag {
    /// Dynamic downward primary force on each axle box [L, R] (N), preload excluded.
    p_n: [[f64; 2]; 4],
    /// Lateral primary force on each wheelset (N, to the left).
    h_n: [f64; 4],
}

/// The rail vehicle model.
///
/// `step` does not allocate: every buffer is sized at construction.
#[derive(Debug, Clone)]
pub struct Vehicle {
    params: VehicleParams,
    config: VehicleConfig,
    layout: Layout,
    mass: [f64; N_DOF],
    elements: Vec<Element>,
    primary: [[PrimarySlot; 2]; 4],
    /// (DOF, stiffness) of the gravity (preload) terms, negative: destabilising.
    gravity: [(usize, f64); 6],
    /// Modal stiffness and damping of the three flexible modes (VB, torsion, LB).
    flex: [(usize, f64, f64); 3],
    f11: f64,
    f22: f64,
    f23: f64,
    speed_m_s: f64,
    his: [Option<HisModel>; 4],
    his_forces: [[f64; 2]; 4],
    external: [[f64; 2]; 4],
    x: [f64; N_STATE],
    /// Track and load input at the start of the step (the previous step's input).
    u_prev: [f64; N_TRACK],
    du_prev: [f64; N_TRACK],
    loads_prev: CarBodyLoads,
    /// DOF accelerations at the end of the last step.
    acc: [f64; N_DOF],
    /// Track accelerations (z, roll) over the last step, from the rates.
    track_acc: [f64; N_TRACK],
    last: VehicleOutput,
}

fn track_vectors(input: &VehicleInput) -> ([f64; N_TRACK], [f64; N_TRACK]) {
    let mut u = [0.0; N_TRACK];
    let mut du = [0.0; N_TRACK];
    for (j, t) in input.track.iter().enumerate() {
        let i = track(j);
        u[i] = t.y_m;
        u[i + 1] = t.z_m;
        u[i + 2] = t.roll_rad;
        du[i] = t.v_y_m_s;
        du[i + 1] = t.v_z_m_s;
        du[i + 2] = t.roll_rate_rad_s;
    }
    (u, du)
}

fn lerp_loads(a: &CarBodyLoads, b: &CarBodyLoads, s: f64) -> CarBodyLoads {
    let l = |x: f64, y: f64| x + s * (y - x);
    CarBodyLoads {
        fy_n: l(a.fy_n, b.fy_n),
        fz_n: l(a.fz_n, b.fz_n),
        mx_nm: l(a.mx_nm, b.mx_nm),
        my_nm: l(a.my_nm, b.my_nm),
        mz_nm: l(a.mz_nm, b.mz_nm),
    }
}

impl Vehicle {
    /// A validated vehicle at rest in its static equilibrium on perfect track.
    pub fn new(params: &VehicleParams, config: &VehicleConfig) -> Result<Vehicle, VehicleError> {
        params.validate()?;
        if !(config.k1z_factor.is_finite() && (0.1..=10.0).contains(&config.k1z_factor)) {
            return Err(VehicleError::K1zFactor(config.k1z_factor));
        }
        let p = params;
        let lay = Layout::new(p);
        let g = GRAVITY_M_S2;
        let mc = p.car_body_mass_kg;
        let mass = {
            let mut m = [0.0; N_DOF];
            m[CB_Y] = mc;
            m[CB_Z] = mc;
            m[CB_ROLL] = p.car_body_ix_kg_m2;
            m[CB_PITCH] = p.car_body_iy_kg_m2;
            m[CB_YAW] = p.car_body_iz_kg_m2;
            // Uniform free-free beam, shapes 1 at the ends: m/4 in bending, Ix/2 in torsion.
            m[CB_VB] = 0.25 * mc;
            m[CB_TORSION] = 0.5 * p.car_body_ix_kg_m2;
            m[CB_LB] = 0.25 * mc;
            for i in 0..2 {
                let b = bogie(i);
                m[b + Y] = p.bogie_mass_kg;
                m[b + Z] = p.bogie_mass_kg;
                m[b + ROLL] = p.bogie_ix_kg_m2;
                m[b + PITCH] = p.bogie_iy_kg_m2;
                m[b + YAW] = p.bogie_iz_kg_m2;
            }
            for j in 0..4 {
                m[wheelset(j) + Y] = p.wheelset_mass_kg;
                m[wheelset(j) + WS_YAW] = p.wheelset_iz_kg_m2;
            }
            m
        };
        let flex = [
            (CB_VB, p.vertical_bending_hz),
            (CB_TORSION, p.torsion_hz),
            (CB_LB, p.lateral_bending_hz),
        ]
        .map(|(i, f_hz)| {
            let w = std::f64::consts::TAU * f_hz;
            (
                i,
                mass[i] * w * w,
                2.0 * p.flexible_damping_ratio * mass[i] * w,
            )
        });

        let mut elements = Vec::new();
        let mut add = |a: Row, b: Row, law: Law, h_of: Option<usize>| {
            elements.push(Element {
                row: Sparse::new(&a.minus(&b)),
                law,
                h_of,
            })
        };
        // Primary suspension: lateral and longitudinal guidance per axle box.
        let (b1, h0) = (p.primary_semi_spacing_m, lay.h_axle_m);
        let mut primary = [[None; 2]; 4];
        #[allow(clippy::needless_range_loop)] // j names the wheelset in several arrays
        for j in 0..4 {
            let (xw, bi) = (lay.x_wheelset_m[j], Layout::bogie_of(j));
            for (s, y) in [b1, -b1].into_iter().enumerate() {
                let w = |ax| lay.point(Body::Wheelset(j), ax, xw, y, h0);
                let b = |ax| lay.point(Body::Bogie(bi), ax, xw, y, h0);
                add(
                    w(Axis::Y),
                    b(Axis::Y),
                    Law::Spring {
                        k: p.k1y_coil_n_per_m + p.k1y_guidance_n_per_m,
                    },
                    Some(j),
                );
                add(
                    w(Axis::X),
                    b(Axis::X),
                    Law::Spring {
                        k: p.k1x_coil_n_per_m + p.k1x_guidance_n_per_m,
                    },
                    None,
                );
                let (damper, his) = match config.primary[j] {
                    PrimaryVertical::SpringDamper { curve } => (
                        Some(match curve {
                            DamperCurve::Low => p.primary_damper_low_factor,
                            DamperCurve::Std => 1.0,
                            DamperCurve::High => p.primary_damper_high_factor,
                        }),
                        false,
                    ),
                    PrimaryVertical::SpringHis(_) => (None, true),
                };
                primary[j][s] = Some(PrimarySlot {
                    stroke: Sparse::new(&w(Axis::Z).minus(&b(Axis::Z))),
                    k: config.k1z_factor * p.k1z_n_per_m,
                    damper,
                    his,
                });
            }
        }
        let primary = primary.map(|w| w.map(|s| s.expect("every slot is filled above")));
        // Secondary suspension per bogie.
        let (b2, h2) = (p.secondary_semi_spacing_m, p.secondary_height_m);
        let bump_gain = p.bump_stop_reference_force_n
            / (p.bump_stop_reference_deflection_m - p.bump_stop_gap_m).powi(2);
        for i in 0..2 {
            let xb = lay.x_bogie_m[i];
            let c = |ax, y| lay.point(Body::CarBody, ax, xb, y, h2);
            let b = |ax, y| lay.point(Body::Bogie(i), ax, xb, y, h2);
            for y in [b2, -b2] {
                add(
                    c(Axis::Z, y),
                    b(Axis::Z, y),
                    Law::SpringDamper {
                        k: p.k2z_n_per_m,
                        c: p.secondary_vertical_damper_n_s_per_m,
                    },
                    None,
                );
                add(
                    c(Axis::Y, y),
                    b(Axis::Y, y),
                    Law::Spring { k: p.k2y_n_per_m },
                    None,
                );
                add(
                    c(Axis::X, y),
                    b(Axis::X, y),
                    Law::Spring { k: p.k2x_n_per_m },
                    None,
                );
            }
            add(
                c(Axis::Roll, 0.0),
                b(Axis::Roll, 0.0),
                Law::Spring {
                    k: p.anti_roll_n_m_per_rad,
                },
                None,
            );
            add(
                c(Axis::Y, 0.0),
                b(Axis::Y, 0.0),
                Law::Bilinear {
                    c1: p.secondary_lateral_damper_c1_n_s_per_m,
                    knee: p.secondary_lateral_damper_knee_m_s,
                    c2: p.secondary_lateral_damper_c2_n_s_per_m,
                },
                None,
            );
            add(
                c(Axis::Y, 0.0),
                b(Axis::Y, 0.0),
                Law::BumpStop {
                    gap: p.bump_stop_gap_m,
                    gain: bump_gain,
                },
                None,
            );
            let byd = p.yaw_damper_semi_spacing_m;
            for (s, y) in [byd, -byd].into_iter().enumerate() {
                add(
                    c(Axis::X, y),
                    b(Axis::X, y),
                    Law::Maxwell {
                        ks: p.yaw_damper_series_stiffness_n_per_m,
                        c: p.yaw_damper_n_s_per_m,
                        fb: p.yaw_damper_blowoff_n,
                        cb: p.yaw_damper_blowoff_slope_n_s_per_m,
                        state: YD0 + 2 * i + s,
                    },
                    None,
                );
            }
        }
        // Gravity through the preloads: K = sum of F_z r_z over the static vertical
        // forces on a body (r_z from its centre of mass); negative, destabilising.
        let k_car = mc * g * (h2 - lay.h_car_m);
        let k_bogie = (0.5 * mc + p.bogie_mass_kg) * g * (h0 - lay.h_bogie_m)
            - 0.5 * mc * g * (h2 - lay.h_bogie_m);
        let gravity = [
            (CB_ROLL, k_car),
            (CB_PITCH, k_car),
            (bogie(0) + ROLL, k_bogie),
            (bogie(0) + PITCH, k_bogie),
            (bogie(1) + ROLL, k_bogie),
            (bogie(1) + PITCH, k_bogie),
        ];
        let his = config.primary.map(|pv| match pv {
            PrimaryVertical::SpringHis(HisSource::Numerical) => Some(()),
            _ => None,
        });
        let mut units: [Option<HisModel>; 4] = [None, None, None, None];
        for (u, h) in units.iter_mut().zip(his) {
            if h.is_some() {
                *u = Some(HisModel::new(&config.his)?);
            }
        }
        let kf = p.kalker_load_factor();
        let mut v = Vehicle {
            params: *p,
            config: *config,
            layout: lay,
            mass,
            elements,
            primary,
            gravity,
            flex,
            f11: kf * p.kalker_f11_n,
            f22: kf * p.kalker_f22_n,
            f23: kf * p.kalker_f23_n_m,
            speed_m_s: p.speed_m_s(),
            his: units,
            his_forces: [[0.0; 2]; 4],
            external: [[0.0; 2]; 4],
            x: [0.0; N_STATE],
            u_prev: [0.0; N_TRACK],
            du_prev: [0.0; N_TRACK],
            loads_prev: CarBodyLoads::default(),
            acc: [0.0; N_DOF],
            track_acc: [0.0; N_TRACK],
            last: VehicleOutput::default(),
        };
        v.finish_step(
            &CarBodyLoads::default(),
            &[[0.0; 2]; 4],
            [LimitFlags::NONE; 4],
            false,
        );
        Ok(v)
    }

    /// The parameters.
    pub fn params(&self) -> &VehicleParams {
        &self.params
    }

    /// The configuration.
    pub fn config(&self) -> &VehicleConfig {
        &self.config
    }

    /// Geometry: positions of bogies and wheelsets, heights.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Diagonal of the mass matrix (kg, kg m^2; modal masses for the flexible modes).
    pub fn mass_diagonal(&self) -> [f64; N_DOF] {
        self.mass
    }

    /// The full state (positions, velocities, yaw damper states, contact work).
    pub fn state(&self) -> &[f64; N_STATE] {
        &self.x
    }

    /// Sets the state (e.g. a perturbed start); the HIS units are not touched.
    /// Outputs are refreshed for zero input.
    pub fn set_state(&mut self, x: &[f64; N_STATE]) {
        self.x = *x;
        let his_f = self.current_his_forces();
        let loads = self.loads_prev;
        self.finish_step(&loads, &his_f, [LimitFlags::NONE; 4], false);
    }

    /// The output of the most recent step (or of the initial state).
    pub fn last_output(&self) -> &VehicleOutput {
        &self.last
    }

    /// DOF accelerations at the end of the last step.
    pub fn accelerations(&self) -> &[f64; N_DOF] {
        &self.acc
    }

    /// Supplies the forces [F_L, F_R] (N, HIS sign convention, i.e. as
    /// `HisOutput::f_l_n`) of an `External` HIS unit at `wheelset`, held over the
    /// next step (and every later one until replaced).
    ///
    /// Returns false, keeping the previous forces, when the wheelset has no external
    /// unit or a force is not finite, so the loop can treat it as a fault.
    pub fn set_external_his_forces(&mut self, wheelset: usize, forces_n: [f64; 2]) -> bool {
        let external = matches!(
            self.config.primary.get(wheelset),
            Some(PrimaryVertical::SpringHis(HisSource::External))
        );
        let accepted = external && forces_n.iter().all(|f| f.is_finite());
        if accepted {
            self.external[wheelset] = forces_n;
        }
        accepted
    }

    /// The last output of the numerical HIS unit at `wheelset` (`None` where the
    /// wheelset has no numerical unit, or past the fourth).
    pub fn his_output(&self, wheelset: usize) -> Option<&crate::his::HisOutput> {
        self.his.get(wheelset)?.as_ref().map(HisModel::last_output)
    }

    /// The HIS forces [F_L, F_R] at `wheelset` that the next step will apply.
    ///
    /// # Panics
    /// If `wheelset` is not 0..4.
    pub fn his_forces(&self, wheelset: usize) -> [f64; 2] {
        self.current_his_forces()[wheelset]
    }

    fn current_his_forces(&self) -> [[f64; 2]; 4] {
        let mut f = [[0.0; 2]; 4];
        for (j, fj) in f.iter_mut().enumerate() {
            *fj = match self.config.primary[j] {
                PrimaryVertical::SpringHis(HisSource::Numerical) => self.his_forces[j],
                PrimaryVertical::SpringHis(HisSource::External) => self.external[j],
                PrimaryVertical::SpringDamper { .. } => [0.0; 2],
            };
        }
        f
    }

    /// Left and right primary strokes of `wheelset` in the HIS sign convention:
    /// positive in compression (axle box up relative to the bogie frame, which
    /// moves the piston up into the upper chamber), with their rates.
    pub fn primary_strokes(&self, wheelset: usize) -> Strokes {
        self.strokes_at(wheelset.min(3), &self.x, &self.u_prev, &self.du_prev)
    }

    fn strokes_at(
        &self,
        j: usize,
        x: &[f64; N_STATE],
        u: &[f64; N_TRACK],
        du: &[f64; N_TRACK],
    ) -> Strokes {
        let (q, v) = (&x[..N_DOF], &x[N_DOF..2 * N_DOF]);
        let [l, r] = &self.primary[j];
        Strokes {
            z_l_m: l.stroke.eval(q, u),
            z_r_m: r.stroke.eval(q, u),
            v_l_m_s: l.stroke.eval(v, du),
            v_r_m_s: r.stroke.eval(v, du),
        }
    }

    /// The state derivative for track `u`, `du`, loads and HIS forces.
    pub(crate) fn derivative(
        &self,
        x: &[f64; N_STATE],
        ex: &Excitation,
        his: HisForces<'_>,
        dx: &mut [f64; N_STATE],
        diag: &mut Diag,
    ) {
        let (u, du, loads) = (&ex.u, &ex.du, &ex.loads);
        let (q, v) = (&x[..N_DOF], &x[N_DOF..2 * N_DOF]);
        let mut gf = [0.0; N_DOF];
        *diag = Diag::default();
        for e in &self.elements {
            let f = match e.law {
                Law::Spring { k } => k * e.row.eval(q, u),
                Law::SpringDamper { k, c } => k * e.row.eval(q, u) + c * e.row.eval(v, du),
                Law::Bilinear { c1, knee, c2 } => bilinear_damper(e.row.eval(v, du), c1, knee, c2),
                Law::BumpStop { gap, gain } => bump_stop(e.row.eval(q, u), gap, gain),
                Law::Maxwell {
                    ks,
                    c,
                    fb,
                    cb,
                    state,
                } => {
                    let f = ks * (e.row.eval(q, u) - x[state]);
                    dx[state] = blowoff_velocity(f, c, fb, cb);
                    f
                }
            };
            e.row.apply(f, &mut gf);
            if let Some(j) = e.h_of {
                // The element's displacement is wheelset minus bogie: -f acts on the wheelset.
                diag.h_n[j] -= f;
            }
        }
        let p = &self.params;
        for j in 0..4 {
            let s = [0, 1].map(|side| {
                let sl = &self.primary[j][side];
                (sl.stroke.eval(q, u), sl.stroke.eval(v, du))
            });
            let his_f = match his {
                HisForces::Held(f) => f[j],
                HisForces::Linear {
                    k_roll_n_per_m,
                    c_heave_n_s_per_m,
                } => {
                    let roll = 0.5 * (s[0].0 - s[1].0);
                    let heave_rate = 0.5 * (s[0].1 + s[1].1);
                    [
                        -k_roll_n_per_m * roll - c_heave_n_s_per_m * heave_rate,
                        k_roll_n_per_m * roll - c_heave_n_s_per_m * heave_rate,
                    ]
                }
            };
            for side in 0..2 {
                let sl = &self.primary[j][side];
                let (d, dv) = s[side];
                let mut f = sl.k * d;
                if let Some(factor) = sl.damper {
                    f += factor
                        * bilinear_damper(
                            dv,
                            p.primary_damper_c1_n_s_per_m,
                            p.primary_damper_knee_m_s,
                            p.primary_damper_c2_n_s_per_m,
                        );
                }
                if sl.his {
                    // The HIS force opposes a positive stroke when negative.
                    f -= his_f[side];
                }
                sl.stroke.apply(f, &mut gf);
                diag.p_n[j][side] = f;
            }
        }
        for &(i, k) in &self.gravity {
            gf[i] -= k * q[i];
        }
        for &(i, k, c) in &self.flex {
            gf[i] -= k * q[i] + c * v[i];
        }
        gf[CB_Y] += loads.fy_n;
        gf[CB_Z] += loads.fz_n;
        gf[CB_ROLL] += loads.mx_nm;
        gf[CB_PITCH] += loads.my_nm;
        gf[CB_YAW] += loads.mz_nm;
        // Linear creep (Kalker) and conicity, relative to the track.
        let vel = self.speed_m_s;
        let (b0, r0, lam) = (p.contact_semi_spacing_m, p.wheel_radius_m, p.conicity);
        let mut power = 0.0;
        for j in 0..4 {
            let (iy, ipsi) = (wheelset(j) + Y, wheelset(j) + WS_YAW);
            let t = track(j);
            let y_rel = q[iy] - u[t];
            let vy_rel = v[iy] - du[t];
            let (psi, dpsi) = (q[ipsi], v[ipsi]);
            let lateral_creep = vy_rel / vel - psi;
            let fy = -2.0 * self.f22 * lateral_creep - 2.0 * self.f23 * dpsi / vel;
            let mz = -2.0 * self.f11 * b0 * (b0 * dpsi / vel + lam * y_rel / r0)
                + 2.0 * self.f23 * lateral_creep;
            gf[iy] += fy;
            gf[ipsi] += mz;
            power += fy * v[iy] + mz * dpsi;
        }
        dx[..N_DOF].copy_from_slice(v);
        for i in 0..N_DOF {
            dx[N_DOF + i] = gf[i] / self.mass[i];
        }
        dx[WORK] = power;
    }

    /// Advances the vehicle by `dt_s` to the instant at which the track and loads
    /// are `input` (the previous step's input is the start of the interval; both
    /// are interpolated linearly inside it), with the HIS forces held over the step,
    /// then steps the numerical HIS units with the new strokes.
    ///
    /// Explicit RK4: the stiffest eigenvalue of the linearisation is about 234 rad/s
    /// (500 1/s for a yaw damper past blow-off), so 1 ms is well inside its
    /// stability limit (|lambda dt| about 2.8). A non-finite input or dt leaves the
    /// state unchanged and is flagged `input_rejected`.
    pub fn step(&mut self, input: &VehicleInput, dt_s: f64) -> &VehicleOutput {
        let (u1, du1) = track_vectors(input);
        let l = &input.car_body_loads;
        let finite = u1.iter().chain(&du1).all(|x| x.is_finite())
            && [l.fy_n, l.fz_n, l.mx_nm, l.my_nm, l.mz_nm]
                .iter()
                .all(|x| x.is_finite());
        if !finite || !dt_s.is_finite() || dt_s <= 0.0 {
            self.last.input_rejected = true;
            return &self.last;
        }
        let (u0, du0, l0) = (self.u_prev, self.du_prev, self.loads_prev);
        let his_f = self.current_his_forces();
        let held = HisForces::Held(&his_f);
        let mut diag = Diag::default();
        let at = |s: f64| {
            let mut u = [0.0; N_TRACK];
            let mut du = [0.0; N_TRACK];
            for i in 0..N_TRACK {
                u[i] = u0[i] + s * (u1[i] - u0[i]);
                du[i] = du0[i] + s * (du1[i] - du0[i]);
            }
            Excitation {
                u,
                du,
                loads: lerp_loads(&l0, l, s),
            }
        };
        let x0 = self.x;
        let mut k1 = [0.0; N_STATE];
        let mut k2 = [0.0; N_STATE];
        let mut k3 = [0.0; N_STATE];
        let mut k4 = [0.0; N_STATE];
        let mut xs = [0.0; N_STATE];
        self.derivative(&x0, &at(0.0), held, &mut k1, &mut diag);
        let mid = at(0.5);
        for i in 0..N_STATE {
            xs[i] = x0[i] + 0.5 * dt_s * k1[i];
        }
        self.derivative(&xs, &mid, held, &mut k2, &mut diag);
        for i in 0..N_STATE {
            xs[i] = x0[i] + 0.5 * dt_s * k2[i];
        }
        self.derivative(&xs, &mid, held, &mut k3, &mut diag);
        for i in 0..N_STATE {
            xs[i] = x0[i] + dt_s * k3[i];
        }
        let end = Excitation {
            u: u1,
            du: du1,
            loads: *l,
        };
        self.derivative(&xs, &end, held, &mut k4, &mut diag);
        for i in 0..N_STATE {
            self.x[i] = x0[i] + dt_s / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        }
        for i in 0..N_TRACK {
            self.track_acc[i] = (du1[i] - du0[i]) / dt_s;
        }
        self.u_prev = u1;
        self.du_prev = du1;
        self.loads_prev = *l;
        let mut limits = [LimitFlags::NONE; 4];
        for (j, limit) in limits.iter_mut().enumerate() {
            let s = self.strokes_at(j, &self.x, &u1, &du1);
            if let Some(unit) = self.his[j].as_mut() {
                let out = unit.step(s, dt_s);
                self.his_forces[j] = [out.f_l_n, out.f_r_n];
                *limit = out.limits;
            }
        }
        self.finish_step(l, &his_f, limits, false);
        &self.last
    }

    /// Accelerations and outputs at the current state and the latest input.
    /// `his_f` are the HIS forces that acted over the step: the outputs are those of
    /// the state the step produced under them (for `External` units the next
    /// forces are not known yet, so this is the only choice both sources share).
    fn finish_step(
        &mut self,
        loads: &CarBodyLoads,
        his_f: &[[f64; 2]; 4],
        limits: [LimitFlags; 4],
        rejected: bool,
    ) {
        let mut dx = [0.0; N_STATE];
        let mut diag = Diag::default();
        let (u, du) = (self.u_prev, self.du_prev);
        let ex = Excitation {
            u,
            du,
            loads: *loads,
        };
        self.derivative(&self.x, &ex, HisForces::Held(his_f), &mut dx, &mut diag);
        self.acc.copy_from_slice(&dx[N_DOF..2 * N_DOF]);
        let p = &self.params;
        let p0 = p.static_axle_box_load_n();
        let (mw, b0, b1, r0) = (
            p.wheelset_mass_kg,
            p.contact_semi_spacing_m,
            p.primary_semi_spacing_m,
            p.wheel_radius_m,
        );
        let mut q_n = [[0.0; 2]; 4];
        for (j, qj) in q_n.iter_mut().enumerate() {
            let t = track(j);
            let (pl, pr) = (p0 + diag.p_n[j][0], p0 + diag.p_n[j][1]);
            let sum = mw * (GRAVITY_M_S2 + self.track_acc[t + 1]) + pl + pr;
            let diff = ((pl - pr) * b1
                + (diag.h_n[j] - mw * self.acc[wheelset(j) + Y]) * r0
                + p.wheelset_ix_kg_m2 * self.track_acc[t + 2])
                / b0;
            *qj = [0.5 * (sum + diff), 0.5 * (sum - diff)];
        }
        let mut strokes = [Strokes::REST; 4];
        for (j, s) in strokes.iter_mut().enumerate() {
            *s = self.strokes_at(j, &self.x, &u, &du);
        }
        self.last = VehicleOutput {
            wheel_forces_n: q_n,
            car_body_roll_rad: self.x[CB_ROLL],
            strokes,
            his_forces_n: *his_f,
            his_limits: limits,
            input_rejected: rejected,
        };
    }

    /// A floor point of the car body at `x_m` along the car from its centre and
    /// `y_m` across (left positive), on the floor; precomputed for `floor_acceleration`.
    pub fn floor_point(&self, x_m: f64, y_m: f64) -> FloorPoint {
        let h = self.params.floor_height_m;
        let row = |ax| Sparse::new(&self.layout.point(Body::CarBody, ax, x_m, y_m, h));
        FloorPoint {
            x_m,
            y_m,
            rows: [row(Axis::X), row(Axis::Y), row(Axis::Z)],
        }
    }

    /// Floor acceleration [a_x, a_y, a_z] (m/s^2) at the end of the last step, rigid
    /// motion and flexible modes included (a_x from pitch and yaw only: the car has
    /// no longitudinal DOF).
    pub fn floor_acceleration(&self, point: &FloorPoint) -> [f64; 3] {
        let zero = [0.0; N_TRACK];
        point.rows.map(|r| r.eval(&self.acc, &zero))
    }

    /// Mechanical energy (J): kinetic energy plus the energy stored in every spring,
    /// the gravity (preload) terms, the yaw dampers' series springs and the bump
    /// stops. HIS units are not included.
    pub fn mechanical_energy_j(&self) -> f64 {
        let x = &self.x;
        let (q, v) = (&x[..N_DOF], &x[N_DOF..2 * N_DOF]);
        let u = &self.u_prev;
        let mut e = 0.0;
        for (m, vi) in self.mass.iter().zip(v) {
            e += 0.5 * m * vi * vi;
        }
        for el in &self.elements {
            let d = el.row.eval(q, u);
            e += match el.law {
                Law::Spring { k } | Law::SpringDamper { k, .. } => 0.5 * k * d * d,
                Law::Bilinear { .. } => 0.0,
                Law::BumpStop { gap, gain } => bump_stop_energy(d, gap, gain),
                Law::Maxwell { ks, state, .. } => 0.5 * ks * (d - x[state]).powi(2),
            };
        }
        for w in &self.primary {
            for s in w {
                e += 0.5 * s.k * s.stroke.eval(q, u).powi(2);
            }
        }
        for &(i, k) in &self.gravity {
            e += 0.5 * k * q[i] * q[i];
        }
        for &(i, k, _) in &self.flex {
            e += 0.5 * k * q[i] * q[i];
        }
        e
    }

    /// Work done on the vehicle by the wheel-rail contact forces since the start (J).
    pub fn contact_work_j(&self) -> f64 {
        self.x[WORK]
    }
}

/// A precomputed floor location for `Vehicle::floor_acceleration`.
#[derive(Debug, Clone, Copy)]
pub struct FloorPoint {
    /// Along the car from its centre (m, front positive).
    pub x_m: f64,
    /// Across (m, left positive).
    pub y_m: f64,
    rows: [Sparse; 3],
}
