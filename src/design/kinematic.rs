//! The kinematic observer: each joint angle against the trapezoidal
//! integral of its measured rate.
//!
//! For the arm's states x = (q, q̇), the kinematics q̇ = dq/dt hold whatever
//! the inertia, friction, payload or load torque: a residual built on them
//! alone is decoupled from everything that enters the joint accelerations
//! (the torque structure's B_d = B) on the true arm, not only on a linear
//! model. Per joint i, with pole ρ and w ≈ q − Δt/2 q̇,
//!
//! w(k+1) = ρ w(k) + (1 − ρ) y_q(k) + (1 + ρ) Δt/2 y_q̇(k),
//! r(k) = y_q(k) − Δt/2 y_q̇(k) − w(k),
//!
//! which is the filter q̂(k+1) = ρ q̂(k) + (1 − ρ) y_q(k) + Δt/2 (y_q̇(k) +
//! y_q̇(k+1)) written in the form (11) (z = w, T = [I, −Δt/2 I], G, J = 0,
//! L1 = −I, L2 = [I, −Δt/2 I]). Noise-free, the residual's model error is
//! that of the trapezoidal rule, O(Δt³) per sample (about 5e-6 rad on the
//! paper's trajectory, against 5e-4 for the Euler rule of the spec's
//! discrete model), which a slow pole accumulates by 1/(1 − ρ): the rule
//! is what lets ρ come close to 1, where a q-sensor step stays in the
//! residual long enough to be seen at the paper's noise.
//!
//! The price: on the spec's Euler model the observer is not an exact UIO
//! (the trapezoid is not the Euler step), so (17)-(21) hold only to O(Δt),
//! which `check` reports.

#![allow(non_snake_case)]

use super::DesignError;
use crate::conditions::{System, UioParams};
use nalgebra::DMatrix;

/// The kinematic observer of a system with states (q, q̇) of `n / 2`
/// joints each, every state measured (C = I), sampled at `dt`; `poles` one
/// per joint, in [0, 1).
pub fn observer(sys: &System, dt: f64, poles: &[f64]) -> Result<UioParams, DesignError> {
    let (n, l, m) = (sys.n(), sys.l(), sys.B.ncols());
    let fail = |msg: String| Err(DesignError::Kinematic(msg));
    if n % 2 != 0 || n == 0 {
        return fail(format!("needs states (q, q̇) of the joints, got {n} states"));
    }
    let p = n / 2;
    if l != n || sys.C != DMatrix::identity(n, n) {
        return fail("needs every joint angle and rate measured (C = I)".into());
    }
    if poles.len() != p || poles.iter().any(|x| !(0.0..1.0).contains(x)) {
        return fail(format!(
            "needs one pole per joint ({p}), each in [0, 1), got {poles:?}"
        ));
    }
    if !(dt.is_finite() && dt > 0.0) {
        return fail(format!("needs a positive sampling period, got {dt}"));
    }
    let h = dt / 2.0;
    let mut F = DMatrix::zeros(p, p);
    let mut G = DMatrix::zeros(p, l);
    let mut T = DMatrix::zeros(p, n);
    let mut L2 = DMatrix::zeros(p, l);
    for (i, &rho) in poles.iter().enumerate() {
        F[(i, i)] = rho;
        G[(i, i)] = 1.0 - rho;
        G[(i, p + i)] = (1.0 + rho) * h;
        T[(i, i)] = 1.0;
        T[(i, p + i)] = -h;
        L2[(i, i)] = 1.0;
        L2[(i, p + i)] = -h;
    }
    Ok(UioParams {
        F,
        T,
        G,
        J: DMatrix::zeros(p, m),
        L1: -DMatrix::identity(p, p),
        L2,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arm_system(dt: f64) -> System {
        // The kinematic rows of an Euler model; the acceleration rows are
        // anything (the observer does not read them).
        let mut A = DMatrix::identity(4, 4);
        A[(0, 2)] = dt;
        A[(1, 3)] = dt;
        A[(2, 3)] = 0.01;
        System {
            A,
            B: DMatrix::from_row_slice(4, 2, &[0.0, 0.0, 0.0, 0.0, 0.003, -0.007, -0.007, 0.07]),
            C: DMatrix::identity(4, 4),
            Bf: DMatrix::zeros(4, 4),
            Df: DMatrix::identity(4, 4),
            Bd: DMatrix::from_row_slice(4, 2, &[0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0]),
            Dd: DMatrix::zeros(4, 2),
        }
    }

    /// Run the observer on y(k) and return the residuals.
    fn residuals(p: &UioParams, y: &[[f64; 4]]) -> Vec<Vec<f64>> {
        let mut z = &p.T * nalgebra::DVector::from_row_slice(&y[0]);
        y.iter()
            .map(|yk| {
                let yv = nalgebra::DVector::from_row_slice(yk);
                let r = &p.L1 * &z + &p.L2 * &yv;
                z = &p.F * &z + &p.G * &yv;
                r.iter().copied().collect()
            })
            .collect()
    }

    #[test]
    fn a_smooth_motion_leaves_the_trapezoidal_error_and_a_q_step_stays() {
        let dt = 0.01;
        let p = observer(&arm_system(dt), dt, &[0.998, 0.99]).unwrap();
        // q = sin(3t), q̇ = 3 cos(3t) on joint 1; q = 0.5 t², q̇ = t on joint
        // 2 (the trapezoid is exact for a quadratic).
        let y: Vec<[f64; 4]> = (0..2000)
            .map(|k| {
                let t = k as f64 * dt;
                [(3.0 * t).sin(), 0.5 * t * t, 3.0 * (3.0 * t).cos(), t]
            })
            .collect();
        let r = residuals(&p, &y);
        let worst = |c: usize| r.iter().map(|v| v[c].abs()).fold(0.0, f64::max);
        // The trapezoid's error per sample is Δt³/12 |q'''| ≤ 2.25e-6 here;
        // the filter accumulates it by at most 1/(1 − ρ) = 500.
        assert!(worst(0) < 500.0 * 2.25e-6, "joint 1: {}", worst(0));
        assert!(worst(1) < 1e-12, "joint 2: {}", worst(1));
        // A step of 0.1 on the q1 sensor at k = 1000 enters r1 at once and
        // fades with ρ = 0.998; r2 does not see it.
        let mut yf = y.clone();
        for v in &mut yf[1000..] {
            v[0] += 0.1;
        }
        let rf = residuals(&p, &yf);
        for k in [1000, 1100, 1500] {
            let seen = rf[k][0] - r[k][0];
            let expected = 0.1 * 0.998f64.powi(k as i32 - 1000);
            assert!(
                (seen - expected).abs() < 1e-12,
                "k {k}: {seen} vs {expected}"
            );
            assert!((rf[k][1] - r[k][1]).abs() < 1e-15);
        }
        // A rate-sensor step b is a ramp of b Δt (1 + ρ)/2 per sample at first.
        let mut yr = y.clone();
        for v in &mut yr[1000..] {
            v[3] += 0.2;
        }
        let rr = residuals(&p, &yr);
        let d1 = rr[1001][1] - r[1001][1];
        let d0 = rr[1000][1] - r[1000][1];
        assert!((d0 + 0.2 * dt / 2.0).abs() < 1e-12, "{d0}");
        assert!((d1 - d0 + 0.2 * dt * 1.99 / 2.0).abs() < 1e-12, "{d1}");
    }

    #[test]
    fn plants_it_does_not_fit_are_refused() {
        let dt = 0.01;
        let mut sys = arm_system(dt);
        assert!(observer(&sys, dt, &[0.9]).is_err());
        assert!(observer(&sys, dt, &[0.9, 1.0]).is_err());
        assert!(observer(&sys, 0.0, &[0.9, 0.9]).is_err());
        sys.C[(0, 0)] = 2.0;
        let e = observer(&sys, dt, &[0.9, 0.9]).unwrap_err().to_string();
        assert!(e.contains("C = I"), "{e}");
    }
}
