//! Degrees of freedom, flexible mode shapes and the linear kinematics that map
//! them to the displacement of a point of a body along an axis.

use super::params::VehicleParams;

/// Mechanical degrees of freedom.
pub const N_DOF: usize = 26;
/// Track inputs: per wheelset lateral y, vertical z, cross-level roll.
pub const N_TRACK: usize = 12;

/// Car body lateral displacement of the centre of mass (m).
pub const CB_Y: usize = 0;
/// Car body vertical displacement (m).
pub const CB_Z: usize = 1;
/// Car body roll (rad, left side up).
pub const CB_ROLL: usize = 2;
/// Car body pitch (rad, front down).
pub const CB_PITCH: usize = 3;
/// Car body yaw (rad, front to the left).
pub const CB_YAW: usize = 4;
/// First vertical bending modal coordinate (m at the car ends).
pub const CB_VB: usize = 5;
/// First torsion modal coordinate (rad at the front end).
pub const CB_TORSION: usize = 6;
/// First lateral bending modal coordinate (m at the car ends).
pub const CB_LB: usize = 7;
/// First DOF of bogie `i` (0 front): y, z, roll, pitch, yaw.
pub const fn bogie(i: usize) -> usize {
    8 + 5 * i
}
/// First DOF of wheelset `j` (0 leading): y, yaw.
pub const fn wheelset(j: usize) -> usize {
    18 + 2 * j
}
/// Offsets within a rigid body's DOF block.
pub const Y: usize = 0;
/// Vertical offset within a bogie block.
pub const Z: usize = 1;
/// Roll offset within a bogie block.
pub const ROLL: usize = 2;
/// Pitch offset within a bogie block.
pub const PITCH: usize = 3;
/// Yaw offset within a bogie block.
pub const YAW: usize = 4;
/// Yaw offset within a wheelset block.
pub const WS_YAW: usize = 1;

/// Track input index of wheelset `j`'s lateral y, vertical z, roll.
pub const fn track(j: usize) -> usize {
    3 * j
}

/// Direction of a relative displacement.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    /// Longitudinal (forward).
    X,
    /// Lateral (left).
    Y,
    /// Vertical (up).
    Z,
    /// Rotation about x (roll).
    Roll,
}

/// A body of the model: which DOFs carry its motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Body {
    /// The car body (rigid plus flexible modes).
    CarBody,
    /// Bogie 0 (front) or 1 (rear).
    Bogie(usize),
    /// Wheelset 0..4 (0 leading): y and yaw free, z and roll from the track.
    Wheelset(usize),
}

/// A linear map from (DOFs, track inputs) to one scalar displacement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    /// Coefficients on the DOFs.
    pub dof: [f64; N_DOF],
    /// Coefficients on the track inputs.
    pub track: [f64; N_TRACK],
}

impl Row {
    /// All zero.
    pub const ZERO: Row = Row {
        dof: [0.0; N_DOF],
        track: [0.0; N_TRACK],
    };

    /// `self - other`.
    pub fn minus(&self, other: &Row) -> Row {
        let mut r = *self;
        for (a, b) in r.dof.iter_mut().zip(other.dof) {
            *a -= b;
        }
        for (a, b) in r.track.iter_mut().zip(other.track) {
            *a -= b;
        }
        r
    }

    /// The displacement for DOF values `q` and track values `u`.
    #[inline]
    pub fn eval(&self, q: &[f64], u: &[f64; N_TRACK]) -> f64 {
        let mut s = 0.0;
        for (c, x) in self.dof.iter().zip(q) {
            s += c * x;
        }
        for (c, x) in self.track.iter().zip(u) {
            s += c * x;
        }
        s
    }
}

/// First free-free bending shape of a uniform beam of length `l`, at `x` from its
/// centre, normalised to 1 at the ends (Euler-Bernoulli, beta L = 4.7300).
pub fn bending_shape(x_m: f64, l_m: f64) -> f64 {
    const BETA_L: f64 = 4.730_040_745;
    // sigma = (cosh bL - cos bL) / (sinh bL - sin bL)
    let sigma = (BETA_L.cosh() - BETA_L.cos()) / (BETA_L.sinh() - BETA_L.sin());
    let s = BETA_L * (x_m / l_m + 0.5);
    0.5 * (s.cosh() + s.cos() - sigma * (s.sinh() + s.sin()))
}

/// First free-free torsion shape of a uniform bar: twist at `x` from the centre,
/// 1 at the front end, -1 at the rear, zero at the centre. This is the reference's
/// cos(pi x'/L) with x' measured from the rear end; modal inertia Ix/2.
pub fn torsion_shape(x_m: f64, l_m: f64) -> f64 {
    (std::f64::consts::PI * x_m / l_m).sin()
}

/// Where each body is and how heavy: positions along the car, heights.
#[derive(Debug, Clone, Copy)]
pub struct Layout {
    /// Car body length (m).
    pub length_m: f64,
    /// Car body centre-of-mass height (m).
    pub h_car_m: f64,
    /// Bogie centre-of-mass height (m).
    pub h_bogie_m: f64,
    /// Axle height (m).
    pub h_axle_m: f64,
    /// Bogie centres along the car (m, front positive).
    pub x_bogie_m: [f64; 2],
    /// Wheelset positions along the car (m).
    pub x_wheelset_m: [f64; 4],
}

impl Layout {
    /// The layout of a parameter set.
    pub fn new(p: &VehicleParams) -> Layout {
        let a = p.bogie_semi_spacing_m;
        let w = p.semi_wheelbase_m;
        Layout {
            length_m: p.car_body_length_m,
            h_car_m: p.car_body_com_height_m,
            h_bogie_m: p.bogie_com_height_m,
            h_axle_m: p.wheel_radius_m,
            x_bogie_m: [a, -a],
            x_wheelset_m: [a + w, a - w, -a + w, -a - w],
        }
    }

    /// The bogie a wheelset belongs to.
    pub fn bogie_of(j: usize) -> usize {
        j / 2
    }

    /// Displacement along `axis` of the point at (x, y, z) (car frame: x from the
    /// car centre forward, y left, z above rail) attached to `body`, linearised for
    /// small rotations: u = t + theta x r, plus the car body's flexible modes.
    pub fn point(&self, body: Body, axis: Axis, x_m: f64, y_m: f64, z_m: f64) -> Row {
        let mut row = Row::ZERO;
        // (y, z, roll, pitch, yaw) coefficient targets; None where not a DOF.
        let (rx, rz, idx): (f64, f64, [Option<Slot>; 5]) = match body {
            Body::CarBody => (
                x_m,
                z_m - self.h_car_m,
                [
                    Some(Slot::Dof(CB_Y)),
                    Some(Slot::Dof(CB_Z)),
                    Some(Slot::Dof(CB_ROLL)),
                    Some(Slot::Dof(CB_PITCH)),
                    Some(Slot::Dof(CB_YAW)),
                ],
            ),
            Body::Bogie(i) => {
                let b = bogie(i);
                (
                    x_m - self.x_bogie_m[i],
                    z_m - self.h_bogie_m,
                    [
                        Some(Slot::Dof(b + Y)),
                        Some(Slot::Dof(b + Z)),
                        Some(Slot::Dof(b + ROLL)),
                        Some(Slot::Dof(b + PITCH)),
                        Some(Slot::Dof(b + YAW)),
                    ],
                )
            }
            Body::Wheelset(j) => {
                let w = wheelset(j);
                let t = track(j);
                (
                    x_m - self.x_wheelset_m[j],
                    z_m - self.h_axle_m,
                    [
                        Some(Slot::Dof(w + Y)),
                        Some(Slot::Track(t + 1)),
                        Some(Slot::Track(t + 2)),
                        None,
                        Some(Slot::Dof(w + WS_YAW)),
                    ],
                )
            }
        };
        let ry = y_m;
        let [ty, tz, roll, pitch, yaw] = idx;
        let mut add = |slot: Option<Slot>, c: f64| match slot {
            Some(Slot::Dof(i)) => row.dof[i] += c,
            Some(Slot::Track(i)) => row.track[i] += c,
            None => {}
        };
        match axis {
            // u_x = pitch r_z - yaw r_y
            Axis::X => {
                add(pitch, rz);
                add(yaw, -ry);
            }
            // u_y = y + yaw r_x - roll r_z
            Axis::Y => {
                add(ty, 1.0);
                add(yaw, rx);
                add(roll, -rz);
            }
            // u_z = z + roll r_y - pitch r_x
            Axis::Z => {
                add(tz, 1.0);
                add(roll, ry);
                add(pitch, -rx);
            }
            Axis::Roll => add(roll, 1.0),
        }
        if body == Body::CarBody {
            let phi_b = bending_shape(x_m, self.length_m);
            let phi_t = torsion_shape(x_m, self.length_m);
            // Torsion twists the section about the centre-of-mass axis.
            match axis {
                Axis::X => {}
                Axis::Y => {
                    row.dof[CB_LB] += phi_b;
                    row.dof[CB_TORSION] += -phi_t * rz;
                }
                Axis::Z => {
                    row.dof[CB_VB] += phi_b;
                    row.dof[CB_TORSION] += phi_t * ry;
                }
                Axis::Roll => row.dof[CB_TORSION] += phi_t,
            }
        }
        row
    }
}

#[derive(Debug, Clone, Copy)]
enum Slot {
    Dof(usize),
    Track(usize),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bending_shape_matches_the_reference_numbers() {
        let l = 25.0;
        assert!((bending_shape(12.5, l) - 1.0).abs() < 1e-9);
        assert!((bending_shape(-12.5, l) - 1.0).abs() < 1e-9);
        assert!((bending_shape(0.0, l) + 0.608).abs() < 2e-3);
        assert!((bending_shape(8.8, l) - 0.30).abs() < 0.03);
        assert!(bending_shape(6.90, l).abs() < 0.01);
        // Modal mass of a uniform beam with this normalisation: m/4.
        let n = 20000;
        let dx = l / n as f64;
        let int: f64 = (0..n)
            .map(|i| bending_shape(-12.5 + (i as f64 + 0.5) * dx, l).powi(2) * dx)
            .sum();
        assert!((int / l - 0.25).abs() < 1e-4, "{}", int / l);
        // Orthogonal to rigid translation and rotation (a free-free mode).
        let t: f64 = (0..n)
            .map(|i| bending_shape(-12.5 + (i as f64 + 0.5) * dx, l))
            .sum();
        assert!(t.abs() * dx < 1e-6 * l);
    }

    #[test]
    fn rigid_rotations_move_points_the_right_way() {
        let p = VehicleParams::default();
        let lay = Layout::new(&p);
        let u = [0.0; N_TRACK];
        // Roll: the left side (y > 0) goes up.
        let r = lay.point(Body::CarBody, Axis::Z, 0.0, 1.0, p.car_body_com_height_m);
        let mut q = [0.0; N_DOF];
        q[CB_ROLL] = 0.01;
        assert!((r.eval(&q, &u) - 0.01).abs() < 1e-15);
        // Pitch: the front (x > 0) goes down.
        let r = lay.point(Body::CarBody, Axis::Z, 5.0, 0.0, p.car_body_com_height_m);
        q = [0.0; N_DOF];
        q[CB_PITCH] = 0.01;
        assert!((r.eval(&q, &u) + 0.05).abs() < 1e-15);
        // Wheelset vertical and roll come from the track.
        let r = lay.point(Body::Wheelset(1), Axis::Z, lay.x_wheelset_m[1], -1.0, 0.46);
        let mut u = [0.0; N_TRACK];
        u[track(1) + 1] = 0.002;
        u[track(1) + 2] = 0.001;
        assert!((r.eval(&[0.0; N_DOF], &u) - 0.001).abs() < 1e-15);
    }
}
