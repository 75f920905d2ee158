//! Classic fixed-step fourth-order Runge–Kutta (SPEC §6), ode_solvers style:
//! the system is a trait with an out-parameter, the stepper a struct with
//! preallocated stage buffers, so a step allocates nothing. [`Dopri5`] is the
//! adaptive alternative (SPEC §6.7).
//!
//! ```text
//! k1 = f(t, y)
//! k2 = f(t + h/2, y + h/2 k1)
//! k3 = f(t + h/2, y + h/2 k2)
//! k4 = f(t + h,   y + h k3)
//! y ← y + h/6 (k1 + 2 k2 + 2 k3 + k4)
//! ```

mod dopri5;

pub use dopri5::{Dopri5, StepFailure};

/// A first-order system `ẏ = f(t, y)` whose evaluation may fail (e.g. a
/// singular control law at one RK4 stage).
pub trait OdeSystem {
    /// Why an evaluation failed.
    type Error;

    /// `dy = f(t, y)`.
    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), Self::Error>;
}

impl<F, E> OdeSystem for F
where
    F: FnMut(f64, &[f64], &mut [f64]) -> Result<(), E>,
{
    type Error = E;

    fn rhs(&mut self, t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), E> {
        self(t, y, dy)
    }
}

/// The stage buffers of RK4 for a system of fixed dimension.
#[derive(Debug, Clone)]
pub struct Rk4 {
    k1: Vec<f64>,
    k2: Vec<f64>,
    k3: Vec<f64>,
    k4: Vec<f64>,
    stage: Vec<f64>,
}

impl Rk4 {
    /// Buffers for a system of `dim` states.
    pub fn new(dim: usize) -> Self {
        Self {
            k1: vec![0.0; dim],
            k2: vec![0.0; dim],
            k3: vec![0.0; dim],
            k4: vec![0.0; dim],
            stage: vec![0.0; dim],
        }
    }

    /// The system dimension.
    pub fn dim(&self) -> usize {
        self.k1.len()
    }

    /// The first-stage slope `k1`, to be filled by the caller before
    /// [`finish_step`](Self::finish_step) (the simulation evaluates and records
    /// stage 1 itself, SPEC §6).
    pub fn first_stage_mut(&mut self) -> &mut [f64] {
        &mut self.k1
    }

    /// One RK4 step of length `h` from `(t, y)`; `y` is left unchanged if a stage fails.
    pub fn step<S: OdeSystem>(
        &mut self,
        system: &mut S,
        t: f64,
        h: f64,
        y: &mut [f64],
    ) -> Result<(), S::Error> {
        system.rhs(t, y, &mut self.k1)?;
        self.finish_step(system, t, h, y)
    }

    /// Stages 2–4 and the update, with `k1` already in [`first_stage_mut`](Self::first_stage_mut).
    pub fn finish_step<S: OdeSystem>(
        &mut self,
        system: &mut S,
        t: f64,
        h: f64,
        y: &mut [f64],
    ) -> Result<(), S::Error> {
        let half = h / 2.0;
        axpy_into(&mut self.stage, y, half, &self.k1);
        system.rhs(t + half, &self.stage, &mut self.k2)?;
        axpy_into(&mut self.stage, y, half, &self.k2);
        system.rhs(t + half, &self.stage, &mut self.k3)?;
        axpy_into(&mut self.stage, y, h, &self.k3);
        system.rhs(t + h, &self.stage, &mut self.k4)?;
        let sixth = h / 6.0;
        for (i, yi) in y.iter_mut().enumerate() {
            *yi += sixth * (self.k1[i] + 2.0 * self.k2[i] + 2.0 * self.k3[i] + self.k4[i]);
        }
        Ok(())
    }
}

/// `out = y + a k`.
#[inline]
fn axpy_into(out: &mut [f64], y: &[f64], a: f64, k: &[f64]) {
    for ((o, &yi), &ki) in out.iter_mut().zip(y).zip(k) {
        *o = yi + a * ki;
    }
}

/// One RK4 step of `system` from `(t, y)` with step `h`, using `work`'s buffers.
pub fn rk4_step<S: OdeSystem>(
    system: &mut S,
    t: f64,
    h: f64,
    y: &mut [f64],
    work: &mut Rk4,
) -> Result<(), S::Error> {
    work.step(system, t, h, y)
}

/// A test problem both integrators' tests share.
#[cfg(test)]
pub(crate) mod test_problem {
    use std::convert::Infallible;

    /// `ẏ = (y2, −y1) + (0, cos t)`: a forced oscillator with a closed-form solution.
    pub(crate) fn oscillator(t: f64, y: &[f64], dy: &mut [f64]) -> Result<(), Infallible> {
        dy[0] = y[1];
        dy[1] = -y[0] + t.cos();
        Ok(())
    }

    /// y(0) = (1, 0): y1 = cos t + t sin t / 2.
    pub(crate) fn exact(t: f64) -> f64 {
        t.cos() + 0.5 * t * t.sin()
    }

    /// `ẏ = 1` whose `n`-th evaluation fails with `message`.
    pub(crate) fn failing_at(
        n: usize,
        message: &'static str,
    ) -> impl FnMut(f64, &[f64], &mut [f64]) -> Result<(), &'static str> {
        let mut calls = 0;
        move |_t, _y, dy| {
            calls += 1;
            dy.fill(1.0);
            if calls == n {
                Err(message)
            } else {
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::test_problem::{exact, failing_at, oscillator};
    use super::*;

    /// The largest error over t in (0, 4] with step `h`.
    fn error(h: f64) -> f64 {
        let mut work = Rk4::new(2);
        let mut y = [1.0, 0.0];
        let steps = (4.0 / h).round() as usize;
        let mut f = oscillator;
        let mut worst: f64 = 0.0;
        for k in 0..steps {
            rk4_step(&mut f, k as f64 * h, h, &mut y, &mut work).unwrap();
            worst = worst.max((y[0] - exact((k + 1) as f64 * h)).abs());
        }
        worst
    }

    #[test]
    fn fourth_order_convergence() {
        let errors: Vec<f64> = [0.2, 0.1, 0.05, 0.025].iter().map(|&h| error(h)).collect();
        for pair in errors.windows(2) {
            let order = (pair[0] / pair[1]).log2();
            assert!(
                (order - 4.0).abs() < 0.1,
                "observed order {order} from {errors:?}"
            );
        }
    }

    #[test]
    fn a_failing_stage_leaves_the_state_unchanged() {
        let mut failing = failing_at(3, "stage 3");
        let mut y = [1.0, 2.0];
        let result = Rk4::new(2).step(&mut failing, 0.0, 0.1, &mut y);
        assert_eq!(result, Err("stage 3"));
        assert_eq!(y, [1.0, 2.0]);
    }
}
