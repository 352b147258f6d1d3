//! Force laws of the suspension elements (scalar: relative displacement and
//! velocity in, force resisting them out) and their stored energies.

/// Bilinear damper: slope `c1` up to `knee`, `c2` beyond, odd in the velocity.
#[inline]
pub fn bilinear_damper(v_m_s: f64, c1: f64, knee_m_s: f64, c2: f64) -> f64 {
    let a = v_m_s.abs();
    let f = if a <= knee_m_s {
        c1 * a
    } else {
        c1 * knee_m_s + c2 * (a - knee_m_s)
    };
    f.copysign(v_m_s)
}

/// Bump stop: free within `gap`, then a force growing with the square of the
/// penetration (`gain` N/m^2), so contact is smooth (C1) and progressive.
#[inline]
pub fn bump_stop(d_m: f64, gap_m: f64, gain_n_per_m2: f64) -> f64 {
    let p = d_m.abs() - gap_m;
    if p <= 0.0 {
        0.0
    } else {
        (gain_n_per_m2 * p * p).copysign(d_m)
    }
}

/// Energy stored in the bump stop at deflection `d_m` (J).
pub fn bump_stop_energy(d_m: f64, gap_m: f64, gain_n_per_m2: f64) -> f64 {
    let p = d_m.abs() - gap_m;
    if p <= 0.0 {
        0.0
    } else {
        gain_n_per_m2 * p * p * p / 3.0
    }
}

/// Velocity of a blow-off damper carrying force `f_n`: the inverse of the curve
/// f = c v up to the blow-off force `fb`, then slope `cb`. Used for the damper of a
/// Maxwell element, whose force is set by its series spring.
#[inline]
pub fn blowoff_velocity(f_n: f64, c: f64, fb_n: f64, cb: f64) -> f64 {
    let a = f_n.abs();
    let v = if a <= fb_n {
        a / c
    } else {
        fb_n / c + (a - fb_n) / cb
    };
    v.copysign(f_n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn damper_curve_is_continuous_odd_and_dissipative() {
        let (c1, knee, c2) = (10e3, 0.1, 3e3);
        assert!((bilinear_damper(0.1, c1, knee, c2) - 1000.0).abs() < 1e-9);
        assert!((bilinear_damper(0.2, c1, knee, c2) - 1300.0).abs() < 1e-9);
        assert_eq!(bilinear_damper(-0.2, c1, knee, c2), -1300.0);
        for v in [-1.0, -0.05, 0.0, 0.03, 0.5] {
            assert!(bilinear_damper(v, c1, knee, c2) * v >= 0.0);
        }
    }

    #[test]
    fn bump_stop_meets_its_reference_point_and_energy_is_its_integral() {
        let gain = 30e3 / 0.025f64.powi(2);
        assert!((bump_stop(0.045, 0.02, gain) - 30e3).abs() < 1e-6);
        assert_eq!(bump_stop(0.019, 0.02, gain), 0.0);
        assert!((bump_stop(-0.045, 0.02, gain) + 30e3).abs() < 1e-6);
        // Trapezoidal integral of the force equals the energy.
        let n = 10000;
        let d_end = 0.04;
        let h = d_end / n as f64;
        let w: f64 = (0..n)
            .map(|i| {
                0.5 * h
                    * (bump_stop(i as f64 * h, 0.02, gain)
                        + bump_stop((i + 1) as f64 * h, 0.02, gain))
            })
            .sum();
        assert!((w / bump_stop_energy(d_end, 0.02, gain) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn blowoff_inverts_the_damper_curve() {
        let (c, fb, cb) = (400e3, 10e3, 20e3);
        assert!((blowoff_velocity(4e3, c, fb, cb) - 0.01).abs() < 1e-12);
        let v = blowoff_velocity(12e3, c, fb, cb);
        assert!((fb + cb * (v - fb / c) - 12e3).abs() < 1e-6);
        assert!(blowoff_velocity(-12e3, c, fb, cb) < 0.0);
    }
}
