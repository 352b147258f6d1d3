//! Linearly implicit (Rosenbrock) one-step methods for small stiff systems.
//!
//! The HIS chambers are stiff (time constants of 5-200 us against a 1 ms loop), so an
//! L-stable method with an exact Jacobian takes large steps where an explicit method
//! would need hundreds. Methods are written in the transformed form of Hairer and
//! Wanner (Solving ODEs II, IV.7), which needs one LU factorisation per step and no
//! Jacobian-vector products:
//!
//! ```text
//! (I/(gamma h) - J) k_i = f(t + c_i h, y + sum_j a_ij k_j) + sum_j (C_ij / h) k_j + d_i h df/dt
//! y_new = y + sum_i b_i k_i
//! ```

// Index loops mirror the tableau's a_ij / C_ij notation and the LU algorithm.
#![allow(clippy::needless_range_loop)]

/// A dense N x N matrix, row-major.
pub type Matrix<const N: usize> = [[f64; N]; N];

/// LU factorisation with partial pivoting of a small dense matrix, in place and on
/// the stack. Returns `None` for a (numerically) singular matrix.
fn lu_factor<const N: usize>(mut m: Matrix<N>) -> Option<(Matrix<N>, [usize; N])> {
    let mut perm = [0usize; N];
    for (i, p) in perm.iter_mut().enumerate() {
        *p = i;
    }
    for col in 0..N {
        let pivot = (col..N).max_by(|&a, &b| m[a][col].abs().total_cmp(&m[b][col].abs()))?;
        if m[pivot][col] == 0.0 || !m[pivot][col].is_finite() {
            return None;
        }
        m.swap(col, pivot);
        perm.swap(col, pivot);
        let inv = 1.0 / m[col][col];
        for row in col + 1..N {
            let factor = m[row][col] * inv;
            m[row][col] = factor;
            for k in col + 1..N {
                m[row][k] -= factor * m[col][k];
            }
        }
    }
    Some((m, perm))
}

/// Solves A x = b given `lu_factor(A)`.
fn lu_solve<const N: usize>(lu: &Matrix<N>, perm: &[usize; N], b: &[f64; N]) -> [f64; N] {
    let mut x = [0.0; N];
    for i in 0..N {
        let mut s = b[perm[i]];
        for k in 0..i {
            s -= lu[i][k] * x[k];
        }
        x[i] = s;
    }
    for i in (0..N).rev() {
        let mut s = x[i];
        for k in i + 1..N {
            s -= lu[i][k] * x[k];
        }
        x[i] = s / lu[i][i];
    }
    x
}

fn axpy<const N: usize>(y: &mut [f64; N], a: f64, x: &[f64; N]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += a * xi;
    }
}

/// A stiff ODE dy/dt = f(t, y) with N states and an analytic Jacobian.
pub trait StiffSystem<const N: usize> {
    /// The right-hand side f(t, y).
    fn rhs(&self, t_s: f64, y: &[f64; N]) -> [f64; N];
    /// The Jacobian df/dy and the partial derivative df/dt at (t, y).
    fn jacobian(&self, t_s: f64, y: &[f64; N]) -> (Matrix<N>, [f64; N]);
}

/// Coefficients of an S-stage Rosenbrock method in the transformed form.
#[derive(Debug, Clone, Copy)]
pub struct Tableau<const S: usize> {
    /// Name, for reports.
    pub name: &'static str,
    /// Diagonal coefficient gamma.
    pub gamma: f64,
    /// Stage coupling a_ij (strictly lower triangular).
    pub a: [[f64; S]; S],
    /// Stage coupling C_ij (strictly lower triangular).
    pub c_mat: [[f64; S]; S],
    /// Weights b_i.
    pub b: [f64; S],
    /// Stage times c_i.
    pub c: [f64; S],
    /// Time-derivative weights d_i.
    pub d: [f64; S],
}

/// RODAS3 of Sandu et al. (1997): 4 stages, order 3, L-stable and stiffly accurate,
/// 3 function evaluations per step (stage 2 reuses stage 1's).
pub const RODAS3: Tableau<4> = Tableau {
    name: "RODAS3",
    gamma: 0.5,
    a: [
        [0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0],
        [2.0, 0.0, 0.0, 0.0],
        [2.0, 0.0, 1.0, 0.0],
    ],
    c_mat: [
        [0.0, 0.0, 0.0, 0.0],
        [4.0, 0.0, 0.0, 0.0],
        [1.0, -1.0, 0.0, 0.0],
        [1.0, -1.0, -8.0 / 3.0, 0.0],
    ],
    b: [2.0, 0.0, 1.0, 1.0],
    c: [0.0, 0.0, 1.0, 1.0],
    d: [0.5, 1.5, 0.0, 0.0],
};

/// One Rosenbrock step of size `h_s` from (t, y); returns the new state.
///
/// Allocation-free: everything lives on the stack. Returns `None` if the iteration
/// matrix is singular (it cannot be for the HIS with h > 0, whose Jacobian has a
/// non-positive spectrum, but the caller decides what to do).
pub fn step<const N: usize, const S: usize, Sys: StiffSystem<N>>(
    sys: &Sys,
    tab: &Tableau<S>,
    t_s: f64,
    y: &[f64; N],
    h_s: f64,
) -> Option<[f64; N]> {
    let (jac, dfdt) = sys.jacobian(t_s, y);
    let mut w = jac;
    let diag = 1.0 / (tab.gamma * h_s);
    for (i, row) in w.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = if i == j { diag - *x } else { -*x };
        }
    }
    let (lu, perm) = lu_factor(w)?;
    let mut k = [[0.0; N]; S];
    let mut f = [0.0; N];
    for i in 0..S {
        // Stages with the same argument and time as the previous one (RODAS3's first
        // two) share its evaluation of f.
        let reuse = i > 0 && tab.c[i] == tab.c[i - 1] && tab.a[i] == tab.a[i - 1];
        if !reuse {
            let mut arg = *y;
            for j in 0..i {
                if tab.a[i][j] != 0.0 {
                    axpy(&mut arg, tab.a[i][j], &k[j]);
                }
            }
            f = sys.rhs(t_s + tab.c[i] * h_s, &arg);
        }
        let mut rhs = f;
        axpy(&mut rhs, tab.d[i] * h_s, &dfdt);
        for j in 0..i {
            if tab.c_mat[i][j] != 0.0 {
                axpy(&mut rhs, tab.c_mat[i][j] / h_s, &k[j]);
            }
        }
        k[i] = lu_solve(&lu, &perm, &rhs);
    }
    let mut y1 = *y;
    for i in 0..S {
        if tab.b[i] != 0.0 {
            axpy(&mut y1, tab.b[i], &k[i]);
        }
    }
    Some(y1)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// y' = lambda (y - sin t) + cos t, exact solution sin t for y(0) = 0: stiff for
    /// large negative lambda, and non-autonomous so df/dt matters.
    struct Prothero {
        lambda: f64,
    }

    impl StiffSystem<1> for Prothero {
        fn rhs(&self, t: f64, y: &[f64; 1]) -> [f64; 1] {
            [self.lambda * (y[0] - t.sin()) + t.cos()]
        }
        fn jacobian(&self, t: f64, _y: &[f64; 1]) -> (Matrix<1>, [f64; 1]) {
            ([[self.lambda]], [-self.lambda * t.cos() - t.sin()])
        }
    }

    /// Oscillator y'' = -y as a 2-state system: a non-stiff check of the order.
    struct Oscillator;

    impl StiffSystem<2> for Oscillator {
        fn rhs(&self, _t: f64, y: &[f64; 2]) -> [f64; 2] {
            [y[1], -y[0]]
        }
        fn jacobian(&self, _t: f64, _y: &[f64; 2]) -> (Matrix<2>, [f64; 2]) {
            ([[0.0, 1.0], [-1.0, 0.0]], [0.0, 0.0])
        }
    }

    fn oscillator_error(n: usize) -> f64 {
        let h = 1.0 / n as f64;
        let mut y = [1.0, 0.0];
        for i in 0..n {
            y = step(&Oscillator, &RODAS3, i as f64 * h, &y, h).unwrap();
        }
        ((y[0] - 1f64.cos()).powi(2) + (y[1] + 1f64.sin()).powi(2)).sqrt()
    }

    #[test]
    fn lu_solves_a_system_that_needs_pivoting() {
        let a = [[0.0, 2.0, 1.0], [1.0, 1.0, 0.0], [3.0, 0.0, 1.0]];
        let x_true = [1.0, -2.0, 0.5];
        let mut b = [0.0; 3];
        for i in 0..3 {
            for j in 0..3 {
                b[i] += a[i][j] * x_true[j];
            }
        }
        let (lu, perm) = lu_factor(a).unwrap();
        let x = lu_solve(&lu, &perm, &b);
        for i in 0..3 {
            assert!((x[i] - x_true[i]).abs() < 1e-14);
        }
        assert!(lu_factor([[1.0, 2.0], [2.0, 4.0]]).is_none());
    }

    #[test]
    fn rodas3_converges_with_order_three() {
        let e1 = oscillator_error(20);
        let e2 = oscillator_error(40);
        let order = (e1 / e2).log2();
        assert!((2.8..3.4).contains(&order), "observed order {order}");
    }

    #[test]
    fn rodas3_is_accurate_and_stable_on_a_stiff_nonautonomous_problem() {
        // h * lambda = -1e4: far outside any explicit method's stability region.
        let sys = Prothero { lambda: -1e6 };
        let h = 1e-2;
        let mut y = [0.0];
        for i in 0..200 {
            y = step(&sys, &RODAS3, i as f64 * h, &y, h).unwrap();
        }
        assert!((y[0] - 2f64.sin()).abs() < 1e-6, "y = {}", y[0]);
    }
}
