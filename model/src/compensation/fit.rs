//! The least-squares solve of the adaptive compensator's inverse actuator model
//! u = a0 x + a1 x' + a2 x'', from a window's normal-equation sums.
//!
//! A single sine cannot tell a0 from a2 (its x'' is -w^2 x), and a rig test is
//! often a single sine, so the a2 direction carries a small ridge towards a
//! prior (the pure-delay value a0 tau^2 / 2 of the present estimate): where the
//! data determine a2 they win, where they cannot the prior fills in and a0 stays
//! physical. The ridge acts on column-normalised regressors, so it means the
//! same at every amplitude and frequency.

use nalgebra::{Matrix3, Vector3};

use super::window::Sums;

/// Ridge on the normalised a2 coefficient: small against the ~0.2 curvature a
/// 0.5-8 Hz broadband window gives that direction, large against the ~1e-3
/// that measurement noise gives it on a pure sine.
const A2_RIDGE: f64 = 1e-2;

/// Smallest determinant of the normalised (unit-diagonal) regularised matrix
/// accepted. With a unit diagonal the largest eigenvalue is at most about 3,
/// so this bounds the condition number near 1e5. A pure sine gives
/// [`A2_RIDGE`] here; collinear x and x' (no oscillation) give ~0.
const MIN_DETERMINANT: f64 = 1e-4;

/// Solves for (a0, a1, a2); `None` when the window cannot determine them
/// (a zero regressor, ill-conditioned, or a result that is not finite).
pub(crate) fn solve(sums: &Sums, a2_prior: f64) -> Option<Vector3<f64>> {
    let d = sums.phi_phi.diagonal();
    if !d.iter().all(|&v| v.is_finite() && v > 0.0) {
        return None;
    }
    // a = s .* b with s_i = 1 / sqrt(M_ii): b's normal matrix has a unit diagonal.
    let s = d.map(|v| 1.0 / v.sqrt());
    let scale = Matrix3::from_diagonal(&s);
    let mut m = scale * sums.phi_phi * scale;
    let mut r = scale * sums.phi_u;
    m[(2, 2)] += A2_RIDGE;
    r[2] += A2_RIDGE * a2_prior / s[2];
    let det = m.determinant();
    if det.is_nan() || det < MIN_DETERMINANT {
        return None;
    }
    let b = m.cholesky()?.solve(&r);
    let a = s.component_mul(&b);
    a.iter().all(|v| v.is_finite()).then_some(a)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sums_of(rows: impl Iterator<Item = ([f64; 3], f64)>) -> Sums {
        let mut s = Sums {
            phi_phi: Matrix3::zeros(),
            phi_u: Vector3::zeros(),
            x_m: 0.0,
            x2_m2: 0.0,
            n: 0,
        };
        for (phi, u) in rows {
            let phi = Vector3::from(phi);
            s.phi_phi += phi * phi.transpose();
            s.phi_u += phi * u;
            s.n += 1;
        }
        s
    }

    #[test]
    fn two_sines_give_the_coefficients_back() {
        let a = [1.1, 0.012, 8e-5];
        let rows = (0..2000).map(|k| {
            let t = k as f64 * 1e-3;
            let (w1, w2) = (std::f64::consts::TAU, std::f64::consts::TAU * 6.0);
            let x = (w1 * t).sin() + 0.3 * (w2 * t).sin();
            let xd = w1 * (w1 * t).cos() + 0.3 * w2 * (w2 * t).cos();
            let xdd = -w1 * w1 * (w1 * t).sin() - 0.3 * w2 * w2 * (w2 * t).sin();
            ([x, xd, xdd], a[0] * x + a[1] * xd + a[2] * xdd)
        });
        let got = solve(&sums_of(rows), 0.0).unwrap();
        for i in 0..3 {
            assert!((got[i] - a[i]).abs() < 0.02 * a[i], "{got}");
        }
    }

    #[test]
    fn a_single_sine_takes_a2_from_the_prior() {
        let w = std::f64::consts::TAU * 5.0;
        let a = [1.0, 0.011, 6e-5];
        let rows = (0..1000).map(|k| {
            let t = k as f64 * 1e-3;
            let (x, xd, xdd) = ((w * t).sin(), w * (w * t).cos(), -w * w * (w * t).sin());
            ([x, xd, xdd], a[0] * x + a[1] * xd + a[2] * xdd)
        });
        let got = solve(&sums_of(rows), 6e-5).unwrap();
        assert!(
            (got[0] - 1.0).abs() < 1e-6 && (got[1] - 0.011).abs() < 1e-8,
            "{got}"
        );
        assert!((got[2] - 6e-5).abs() < 1e-9, "{got}");
    }

    #[test]
    fn degenerate_windows_are_refused() {
        let zero = sums_of((0..100).map(|_| ([0.0; 3], 0.0)));
        assert!(solve(&zero, 0.0).is_none());
        // x' proportional to x (an exponential): no delay information.
        let rows = (0..100).map(|k| {
            let x = (k as f64 * 1e-3).exp();
            ([x, 2.0 * x, (k as f64).sin()], x)
        });
        assert!(solve(&sums_of(rows), 0.0).is_none());
    }
}
