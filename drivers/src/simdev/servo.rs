//! One servo-hydraulic actuator: a pure delay line followed by a second-order
//! position servo, x/x_ref = e^(-s tau) wn^2 / (s^2 + 2 zeta wn s + wn^2),
//! discretised exactly for an input held over each internal step.

/// A pure transport delay at a fixed step, as a ring buffer sized once at
/// construction (no allocation afterwards). A delay that is not a whole number of
/// steps is interpolated linearly between the two neighbouring samples.
#[derive(Debug, Clone)]
pub struct DelayLine {
    buf: Vec<f64>,
    head: usize,
    whole_steps: usize,
    fraction: f64,
}

impl DelayLine {
    /// A delay of `delay_s` at step `dt_s`, filled with `initial`.
    pub fn new(delay_s: f64, dt_s: f64, initial: f64) -> DelayLine {
        let steps = (delay_s / dt_s).max(0.0);
        // Round away representation noise (0.005 / 0.0005 is 9.999...), so whole
        // delays are exact and take no interpolation.
        let rounded = steps.round();
        let steps = if (steps - rounded).abs() < 1e-9 {
            rounded
        } else {
            steps
        };
        let whole_steps = steps.floor() as usize;
        DelayLine {
            buf: vec![initial; whole_steps + 2],
            head: 0,
            whole_steps,
            fraction: steps - steps.floor(),
        }
    }

    /// Pushes this step's input and returns the input of `delay` ago.
    pub fn push(&mut self, value: f64) -> f64 {
        let n = self.buf.len();
        self.head = (self.head + 1) % n;
        self.buf[self.head] = value;
        let newer = self.buf[(self.head + n - self.whole_steps) % n];
        if self.fraction == 0.0 {
            return newer;
        }
        let older = self.buf[(self.head + n - self.whole_steps - 1) % n];
        newer + self.fraction * (older - newer)
    }

    /// Sets every stored sample to `value`: the output is `value` from now on.
    pub fn fill(&mut self, value: f64) {
        self.buf.iter_mut().for_each(|x| *x = value);
    }
}

/// The second-order servo after the delay: position and velocity, stepped with the
/// exact zero-order-hold discretisation (unconditionally stable, no substeps).
#[derive(Debug, Clone)]
pub struct Servo {
    // State in scaled form (x, v / wn), which keeps the transition matrix well
    // conditioned: both entries are of the same size.
    x_m: f64,
    w_m: f64,
    wn_rad_s: f64,
    phi: [[f64; 2]; 2],
    gamma: [f64; 2],
}

impl Servo {
    /// A servo at rest at zero with natural frequency `natural_freq_hz`, damping
    /// ratio `damping_ratio`, stepped at `dt_s`.
    pub fn new(natural_freq_hz: f64, damping_ratio: f64, dt_s: f64) -> Servo {
        let wn = 2.0 * std::f64::consts::PI * natural_freq_hz;
        // Augmented system [x, w, u]: x' = wn w, w' = wn (u - x) - 2 zeta wn w, u' = 0.
        let a = [
            [0.0, wn * dt_s, 0.0],
            [-wn * dt_s, -2.0 * damping_ratio * wn * dt_s, wn * dt_s],
            [0.0, 0.0, 0.0],
        ];
        let e = expm3(a);
        Servo {
            x_m: 0.0,
            w_m: 0.0,
            wn_rad_s: wn,
            phi: [[e[0][0], e[0][1]], [e[1][0], e[1][1]]],
            gamma: [e[0][2], e[1][2]],
        }
    }

    /// Advances one step with the (delayed) reference `input_m` held over it.
    pub fn step(&mut self, input_m: f64) {
        let (x, w) = (self.x_m, self.w_m);
        self.x_m = self.phi[0][0] * x + self.phi[0][1] * w + self.gamma[0] * input_m;
        self.w_m = self.phi[1][0] * x + self.phi[1][1] * w + self.gamma[1] * input_m;
    }

    /// Position (m).
    pub fn position_m(&self) -> f64 {
        self.x_m
    }

    /// Velocity (m/s).
    pub fn velocity_m_s(&self) -> f64 {
        self.w_m * self.wn_rad_s
    }

    /// Stops dead at the present position (hydraulic lock): velocity zero.
    pub fn lock(&mut self) {
        self.w_m = 0.0;
    }
}

/// exp(a) of a 3x3 matrix by scaling and squaring of a Taylor series; `a` here has
/// a norm of order one, so a few squarings suffice and the result is accurate to
/// rounding.
fn expm3(a: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let norm = a
        .iter()
        .map(|r| r.iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let mut squarings = 0;
    let mut scale = 1.0;
    while norm * scale > 0.25 && squarings < 60 {
        scale *= 0.5;
        squarings += 1;
    }
    let a = a.map(|r| r.map(|x| x * scale));
    let mut sum = identity3();
    let mut term = identity3();
    for k in 1..=18 {
        term = mul3(term, a).map(|r| r.map(|x| x / k as f64));
        for i in 0..3 {
            for j in 0..3 {
                sum[i][j] += term[i][j];
            }
        }
    }
    for _ in 0..squarings {
        sum = mul3(sum, sum);
    }
    sum
}

fn identity3() -> [[f64; 3]; 3] {
    [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
}

fn mul3(a: [[f64; 3]; 3], b: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delay_line_delays_by_whole_and_fractional_steps() {
        let mut d = DelayLine::new(0.005, 0.0005, 0.0);
        let out: Vec<f64> = (0..15).map(|k| d.push(k as f64)).collect();
        // Ten steps of delay: the output at step k is the input of step k - 10.
        assert_eq!(out[10], 0.0);
        assert_eq!(out[14], 4.0);
        let mut d = DelayLine::new(0.00525, 0.0005, 0.0);
        let out: Vec<f64> = (0..15).map(|k| d.push(k as f64)).collect();
        assert!((out[14] - 3.5).abs() < 1e-12, "{}", out[14]);
        d.fill(2.0);
        assert_eq!(d.push(9.0), 2.0);
    }

    #[test]
    fn servo_matches_the_analytic_step_response() {
        let (fnat, zeta, dt) = (40.0, 0.7, 1.0 / 2000.0);
        let wn = 2.0 * std::f64::consts::PI * fnat;
        let wd = wn * (1.0f64 - zeta * zeta).sqrt();
        let mut s = Servo::new(fnat, zeta, dt);
        for k in 1..400 {
            s.step(1.0);
            let t = k as f64 * dt;
            let x =
                1.0 - (-zeta * wn * t).exp() * ((wd * t).cos() + zeta * wn / wd * (wd * t).sin());
            let v = wn / (1.0f64 - zeta * zeta).sqrt() * (-zeta * wn * t).exp() * (wd * t).sin();
            assert!((s.position_m() - x).abs() < 1e-12, "t = {t}");
            assert!((s.velocity_m_s() - v).abs() < 1e-9, "t = {t}");
        }
    }

    #[test]
    fn servo_is_stable_across_the_allowed_range() {
        for (fnat, zeta, rate) in [
            (30.0, 0.3, 2000.0),
            (60.0, 1.5, 2000.0),
            (60.0, 0.3, 20000.0),
        ] {
            let mut s = Servo::new(fnat, zeta, 1.0 / rate);
            for _ in 0..(rate as usize) {
                s.step(0.01);
            }
            assert!((s.position_m() - 0.01).abs() < 1e-9, "{fnat} {zeta} {rate}");
            assert!(s.velocity_m_s().abs() < 1e-6);
        }
    }
}
