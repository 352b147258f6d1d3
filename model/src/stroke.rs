//! Strokes and stroke velocities of one wheelset's two primary positions.

/// Left and right primary strokes with their velocities, in the HIS sign convention:
/// positive when the piston moves up, shrinking the upper chamber.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Strokes {
    /// Left stroke z_L (m).
    pub z_l_m: f64,
    /// Right stroke z_R (m).
    pub z_r_m: f64,
    /// Left stroke velocity dz_L/dt (m/s).
    pub v_l_m_s: f64,
    /// Right stroke velocity dz_R/dt (m/s).
    pub v_r_m_s: f64,
}

impl Strokes {
    /// Both pistons centred and at rest.
    pub const REST: Strokes = Strokes {
        z_l_m: 0.0,
        z_r_m: 0.0,
        v_l_m_s: 0.0,
        v_r_m_s: 0.0,
    };
}
