//! Natural modes about the static equilibrium: numerical Jacobian of the state
//! derivative, eigenvalues and eigenvectors, and each mode named from the DOF
//! group that holds most of its kinetic energy.

use nalgebra::{Complex, DMatrix, DVector};

use super::geometry::{
    bogie, wheelset, CB_LB, CB_PITCH, CB_ROLL, CB_TORSION, CB_VB, CB_Y, CB_YAW, CB_Z, N_DOF, PITCH,
    ROLL, WS_YAW, Y, YAW, Z,
};
use super::io::CarBodyLoads;
use super::model::{Diag, Excitation, HisForces, Vehicle, N_STATE, WORK};
use crate::his::HisParams;

/// Table 1 of the study: natural frequencies of its reference model at 350 km/h.
pub const REFERENCE_MODES: [(&str, f64); 11] = [
    ("car body lateral sway", 0.65),
    ("car body bounce", 0.89),
    ("car body pitch", 1.04),
    ("car body yaw", 1.13),
    ("car body roll", 1.48),
    ("bogie hunting", 3.57),
    ("bogie bounce", 5.40),
    ("car body flexible diamond", 9.47),
    ("car body flexible torsion", 10.40),
    ("car body first vertical bending", 12.07),
    ("car body first lateral bending", 14.06),
];

/// Reference modes the reduced model cannot have: the diamond (rhombic
/// cross-section) mode needs a deformable cross-section, which a beam does not have.
pub const NOT_MODELLED: [&str; 1] = ["car body flexible diamond"];

/// One oscillatory mode.
#[derive(Debug, Clone, PartialEq)]
pub struct Mode {
    /// Name from the dominant DOF group (see `name_of`).
    pub name: &'static str,
    /// Damped natural frequency |Im lambda| / 2 pi (Hz), as Table 1 appears to list.
    pub freq_hz: f64,
    /// Undamped natural frequency |lambda| / 2 pi (Hz).
    pub undamped_hz: f64,
    /// Damping ratio -Re lambda / |lambda|.
    pub damping_ratio: f64,
    /// Share of the kinetic energy in the dominant group (0-1).
    pub dominant_share: f64,
    /// The eigenvalue (1/s).
    pub eigenvalue: Complex<f64>,
}

impl Mode {
    /// The reference frequency for this mode's name, if Table 1 lists one.
    pub fn reference_hz(&self) -> Option<f64> {
        REFERENCE_MODES
            .iter()
            .find(|(n, _)| *n == self.name)
            .map(|(_, f)| *f)
    }
}

/// DOF groups for naming: (name, DOFs).
fn groups() -> Vec<(&'static str, Vec<usize>)> {
    let both = |off: usize| vec![bogie(0) + off, bogie(1) + off];
    let mut hunting: Vec<usize> = both(Y);
    hunting.extend(both(YAW));
    for j in 0..4 {
        hunting.push(wheelset(j) + Y);
        hunting.push(wheelset(j) + WS_YAW);
    }
    vec![
        ("car body lateral sway", vec![CB_Y]),
        ("car body bounce", vec![CB_Z]),
        ("car body pitch", vec![CB_PITCH]),
        ("car body yaw", vec![CB_YAW]),
        ("car body roll", vec![CB_ROLL]),
        ("car body first vertical bending", vec![CB_VB]),
        ("car body flexible torsion", vec![CB_TORSION]),
        ("car body first lateral bending", vec![CB_LB]),
        ("bogie bounce", both(Z)),
        ("bogie roll", both(ROLL)),
        ("bogie pitch", both(PITCH)),
        (HUNTING_GROUP, hunting),
    ]
}

/// The bogie-and-wheelset lateral group, split further by `lateral_name`.
const HUNTING_GROUP: &str = "bogie hunting";

/// Names a mode dominated by bogie and wheelset lateral/yaw motion. Hunting is the
/// mode in which each bogie moves with its wheelsets (lateral in phase) and carries a
/// fair share of the energy ("wheelset hunting" when the wheelsets dominate); the other
/// members of the group are the bogie moving against its wheelsets on the primary
/// guidance, or the wheelsets' own lateral or yaw motion.
fn lateral_name(vec: &DVector<Complex<f64>>, ke: &[f64]) -> &'static str {
    let sum = |d: &[usize]| d.iter().map(|&i| ke[i]).sum::<f64>();
    let ws_y: Vec<usize> = (0..4).map(|j| wheelset(j) + Y).collect();
    let ws_yaw: Vec<usize> = (0..4).map(|j| wheelset(j) + WS_YAW).collect();
    let (e_by, e_bpsi) = (
        sum(&[bogie(0) + Y, bogie(1) + Y]),
        sum(&[bogie(0) + YAW, bogie(1) + YAW]),
    );
    let (e_wy, e_wpsi) = (sum(&ws_y), sum(&ws_yaw));
    if e_wpsi > e_by.max(e_wy).max(e_bpsi) {
        return "wheelset yaw";
    }
    if e_bpsi > e_by.max(e_wy) {
        return "bogie yaw";
    }
    // Phase between each wheelset's lateral motion and its bogie's.
    let mut dot = 0.0;
    let mut norm = 0.0;
    for j in 0..4 {
        let (w, b) = (vec[wheelset(j) + Y], vec[bogie(j / 2) + Y]);
        dot += (w * b.conj()).re;
        norm += w.norm() * b.norm();
    }
    let in_phase = norm > 0.0 && dot / norm > 0.5;
    if in_phase && e_by >= 0.5 * e_wy {
        "bogie hunting"
    } else if in_phase {
        "wheelset hunting"
    } else if e_by > e_wy {
        "bogie lateral"
    } else {
        "wheelset lateral"
    }
}

/// How HIS units enter the linearisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HisLinearisation {
    /// Left out (as if removed).
    Omit,
    /// Replaced, per side, by the design formulas of `his-model.md`: roll stiffness
    /// 4 gamma p_m A^2 / V_Gm and heave damping A^2 (R_V + K).
    DesignFormulas,
}

/// Eigenvalues of the linearisation (state matrix), all of them.
pub fn state_matrix(vehicle: &Vehicle, his: HisLinearisation) -> DMatrix<f64> {
    let n = N_STATE - 1; // the contact work is an output, not a state of the dynamics
    let forces = his_forces(vehicle, his);
    let ex = Excitation::default();
    let mut a = DMatrix::zeros(n, n);
    let mut fp = [0.0; N_STATE];
    let mut fm = [0.0; N_STATE];
    let mut diag = Diag::default();
    for col in 0..n {
        debug_assert!(col != WORK);
        let h = 1e-7;
        let mut xp = [0.0; N_STATE];
        let mut xm = [0.0; N_STATE];
        xp[col] = h;
        xm[col] = -h;
        vehicle.derivative(&xp, &ex, forces, &mut fp, &mut diag);
        vehicle.derivative(&xm, &ex, forces, &mut fm, &mut diag);
        for row in 0..n {
            a[(row, col)] = (fp[row] - fm[row]) / (2.0 * h);
        }
    }
    a
}

/// The static (quasi-static) response of the linearisation to constant car body
/// loads on perfect track: the state x with A x + b = 0, b the derivative at rest
/// under the loads. `None` if the linearisation is singular.
pub fn static_state(
    vehicle: &Vehicle,
    loads: &CarBodyLoads,
    his: HisLinearisation,
) -> Option<[f64; N_STATE]> {
    let a = state_matrix(vehicle, his);
    let n = a.nrows();
    let ex = Excitation {
        loads: *loads,
        ..Excitation::default()
    };
    let mut b = [0.0; N_STATE];
    let mut diag = Diag::default();
    vehicle.derivative(
        &[0.0; N_STATE],
        &ex,
        his_forces(vehicle, his),
        &mut b,
        &mut diag,
    );
    let rhs = DVector::from_fn(n, |i, _| -b[i]);
    let x = a.lu().solve(&rhs)?;
    let mut out = [0.0; N_STATE];
    out[..n].copy_from_slice(x.as_slice());
    Some(out)
}

fn his_forces(vehicle: &Vehicle, his: HisLinearisation) -> HisForces<'static> {
    let hp: HisParams = vehicle.config().his;
    match his {
        HisLinearisation::Omit => HisForces::Held(&[[0.0; 2]; 4]),
        HisLinearisation::DesignFormulas => HisForces::Linear {
            k_roll_n_per_m: 4.0
                * hp.polytropic_index
                * hp.mean_pressure_pa
                * hp.piston_area_m2.powi(2)
                / hp.gas_volume_at_mean_m3(),
            c_heave_n_s_per_m: hp.piston_area_m2.powi(2) * hp.line_resistance(),
        },
    }
}

/// The oscillatory modes (one per conjugate pair) below `max_hz`, sorted by
/// frequency, each named by its dominant kinetic-energy group.
pub fn modes(vehicle: &Vehicle, his: HisLinearisation, max_hz: f64) -> Vec<Mode> {
    let a = state_matrix(vehicle, his);
    let n = a.nrows();
    let eig = a.clone().complex_eigenvalues();
    let mass = mass_vector(vehicle);
    let ac = a.map(|x| Complex::new(x, 0.0));
    let groups = groups();
    let mut out = Vec::new();
    for lam in eig.iter() {
        if lam.im <= 1e-6 {
            continue;
        }
        let freq_hz = lam.im / std::f64::consts::TAU;
        if freq_hz > max_hz {
            continue;
        }
        let Some(vec) = eigenvector(&ac, *lam, n) else {
            continue;
        };
        let ke: Vec<f64> = (0..N_DOF).map(|i| mass[i] * vec[i].norm_sqr()).collect();
        let total: f64 = ke.iter().sum();
        if total <= 0.0 {
            continue;
        }
        let (mut name, share) = groups
            .iter()
            .map(|(name, dofs)| (*name, dofs.iter().map(|&i| ke[i]).sum::<f64>() / total))
            .fold(
                ("unknown", 0.0),
                |best, g| if g.1 > best.1 { g } else { best },
            );
        if name == HUNTING_GROUP {
            name = lateral_name(&vec, &ke);
        }
        out.push(Mode {
            name,
            freq_hz,
            undamped_hz: lam.norm() / std::f64::consts::TAU,
            damping_ratio: -lam.re / lam.norm(),
            dominant_share: share,
            eigenvalue: *lam,
        });
    }
    out.sort_by(|a, b| a.freq_hz.total_cmp(&b.freq_hz));
    out
}

/// For each Table 1 entry, the model mode of that name closest in frequency.
pub fn match_reference(modes: &[Mode]) -> Vec<(&'static str, f64, Option<&Mode>)> {
    REFERENCE_MODES
        .iter()
        .map(|&(name, f)| {
            let best = modes
                .iter()
                .filter(|m| m.name == name)
                .min_by(|a, b| (a.freq_hz - f).abs().total_cmp(&(b.freq_hz - f).abs()));
            (name, f, best)
        })
        .collect()
}

fn mass_vector(vehicle: &Vehicle) -> [f64; N_DOF] {
    vehicle.mass_diagonal()
}

/// Eigenvector by inverse iteration on (A - mu I), mu just off the eigenvalue.
fn eigenvector(
    a: &DMatrix<Complex<f64>>,
    lam: Complex<f64>,
    n: usize,
) -> Option<DVector<Complex<f64>>> {
    let mu = lam * (1.0 + 1e-10) + Complex::new(1e-10, 1e-10);
    let shifted = a - DMatrix::from_diagonal_element(n, n, mu);
    let lu = shifted.lu();
    let mut v = DVector::from_fn(n, |i, _| Complex::new(1.0 + 0.1 * i as f64, 0.3));
    for _ in 0..3 {
        v = lu.solve(&v)?;
        let norm = v.norm();
        if !(norm.is_finite() && norm > 0.0) {
            return None;
        }
        v /= Complex::new(norm, 0.0);
    }
    Some(v)
}
