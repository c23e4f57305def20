//! Nonlinear compensation of an observer of eq. (11):
//! z(k+1) = F z + G y + J u + T φ(y, u), with
//! φ(y, u) = x̂⁺(y, u) − (x_e + A (y − x_e) + B u)
//! the one-step prediction of the nonlinear arm from the measured state
//! (RK4 substeps over Δt with u held and the smoothed Coulomb term) minus
//! that of the linear model the observer was designed on.
//!
//! Why T φ: on the nonlinear arm x(k+1) = A x + B u + φ(x, u) (about x_e),
//! so the observer error e = z − T x obeys e(k+1) = F e + T (φ(y, u) − φ(x, u))
//! once (17)-(19) hold. With y = x (C = I, no noise) the model error of the
//! linearisation cancels, and what is left is the prediction's own error and
//! the noise passed through φ. The state must therefore be measured: any
//! output matrix other than the identity is refused.

#![allow(non_snake_case)]

use crate::fields::FieldError;
use crate::model::{CompensationSettings, Coulomb, Input, State, TwoLinkArm, rk4_step};
use nalgebra::{DMatrix, Matrix4, Matrix4x2};
use serde::{Deserialize, Serialize};

/// Whether an observer compensates the nonlinear model error
/// (observer-file key `compensation`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Compensation {
    /// Eq. (11) as it is.
    #[default]
    None,
    /// Eq. (11) plus T φ(y, u).
    Nonlinear,
}

impl Compensation {
    /// Whether this is [`Compensation::None`] (for serde's skip).
    pub fn is_none(&self) -> bool {
        *self == Compensation::None
    }
}

impl std::fmt::Display for Compensation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Compensation::None => "none",
            Compensation::Nonlinear => "nonlinear",
        })
    }
}

/// The one-step model error φ(y, u) of the linear model against the arm.
#[derive(Debug, Clone, PartialEq)]
pub struct NonlinearStep {
    /// The arm the prediction integrates.
    pub arm: TwoLinkArm,
    /// Width ε of the smoothed Coulomb term.
    pub coulomb_smoothing: f64,
    /// Sampling period (s).
    pub dt: f64,
    /// Prediction settings.
    pub settings: CompensationSettings,
    /// The linear model's operating point x_e.
    pub x_e: State,
    /// The discrete A of the linear model.
    pub A: Matrix4<f64>,
    /// The discrete B of the linear model.
    pub B: Matrix4x2<f64>,
}

impl NonlinearStep {
    /// The model error for `arm` against the discrete (A, B) about `x_e`;
    /// `C` must be the identity (the prediction starts from the measured
    /// state). `field` names the compensation in messages.
    #[allow(clippy::too_many_arguments)]
    pub fn try_new(
        field: &str,
        arm: TwoLinkArm,
        coulomb_smoothing: f64,
        dt: f64,
        settings: CompensationSettings,
        x_e: State,
        A: &DMatrix<f64>,
        B: &DMatrix<f64>,
        C: &DMatrix<f64>,
    ) -> Result<Self, FieldError> {
        settings.validate(field)?;
        if C.shape() != (4, 4) || (C - DMatrix::<f64>::identity(4, 4)).amax() > 0.0 {
            return Err(FieldError::new(
                field.to_string(),
                format!(
                    "nonlinear compensation predicts the state from the measurements and needs C = I (4 x 4); this plant's C is {}x{}{}",
                    C.nrows(),
                    C.ncols(),
                    if C.shape() == (4, 4) {
                        " and not the identity"
                    } else {
                        ""
                    }
                ),
            ));
        }
        if A.shape() != (4, 4) || B.shape() != (4, 2) {
            return Err(FieldError::new(
                field.to_string(),
                format!(
                    "needs the 2-DOF arm's A (4 x 4) and B (4 x 2), got {}x{} and {}x{}",
                    A.nrows(),
                    A.ncols(),
                    B.nrows(),
                    B.ncols()
                ),
            ));
        }
        if !(coulomb_smoothing.is_finite() && coulomb_smoothing > 0.0 && dt > 0.0) {
            return Err(FieldError::new(
                field.to_string(),
                format!("needs ε > 0 and Δt > 0, got ε = {coulomb_smoothing}, Δt = {dt}"),
            ));
        }
        Ok(Self {
            arm,
            coulomb_smoothing,
            dt,
            settings,
            x_e,
            A: Matrix4::from_iterator(A.iter().copied()),
            B: Matrix4x2::from_iterator(B.iter().copied()),
        })
    }

    /// The RK4 substep of the prediction.
    pub fn substep(&self) -> f64 {
        self.dt / self.settings.substeps as f64
    }

    /// The nonlinear one-step prediction from state `x` with input `u`.
    pub fn predict(&self, x: &State, u: &Input) -> State {
        let h = self.substep();
        let coulomb = Coulomb::Smooth {
            eps: self.coulomb_smoothing,
        };
        (0..self.settings.substeps).fold(*x, |x, _| {
            rk4_step(&x, 0.0, h, |_, x| self.arm.rate(x, u, coulomb))
        })
    }

    /// φ(y, u): the nonlinear prediction minus the linear one.
    pub fn phi(&self, y: &State, u: &Input) -> State {
        let linear = self.x_e + self.A * (y - self.x_e) + self.B * u;
        self.predict(y, u) - linear
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step() -> NonlinearStep {
        let plant =
            crate::spec::DesignSpec::load(std::path::Path::new("designs/manipulator-2dof.yaml"))
                .unwrap()
                .plant;
        let (cont, disc) = crate::model::linear_models(&plant).unwrap();
        NonlinearStep::try_new(
            "o",
            *plant.two_link().unwrap(),
            plant.coulomb_smoothing,
            plant.dt,
            CompensationSettings::default(),
            State::from_column_slice(cont.x_e.as_slice()),
            &disc.A,
            &disc.B,
            &DMatrix::identity(4, 4),
        )
        .unwrap()
    }

    #[test]
    fn phi_is_the_model_error_over_one_step() {
        let s = step();
        // At the operating point with no input both models stay put.
        assert!(s.phi(&s.x_e, &Input::zeros()).norm() < 1e-15);
        // Elsewhere φ is, to first order in Δt, Δt (f(x, u) − A_c x − B_c u)
        // with A_c = (A − I)/Δt, B_c = B/Δt under Euler: the Coulomb,
        // Coriolis and inertia terms the linearisation lacks.
        let coulomb = Coulomb::Smooth {
            eps: s.coulomb_smoothing,
        };
        for (x, u) in [
            (State::new(0.0, 0.0, 1.0, 1.0), Input::new(0.0, 0.0)),
            (State::new(0.3, -0.2, 1.0, -0.5), Input::new(2.0, -1.0)),
            (State::new(-1.0, 1.2, 0.4, 0.8), Input::new(-3.0, 0.5)),
        ] {
            let f = s.arm.rate(&x, &u, coulomb);
            let lin = (s.A - Matrix4::identity()) * x / s.dt + s.B * u / s.dt;
            let expected = (f - lin) * s.dt;
            let phi = s.phi(&x, &u);
            // The same step integrated 1000 times finer: the 4 substeps
            // are accurate to far below any noise level at speed.
            let fine = NonlinearStep {
                settings: CompensationSettings { substeps: 1000 },
                ..s.clone()
            };
            let exact = fine.phi(&x, &u);
            assert!((phi - exact).amax() < 1e-6, "{phi} against {exact}");
            // The dq rows carry the error, the size of its first-order
            // estimate (within its O(Δt² λ²) neglect, λ up to ~20 /s
            // here); the q rows only its O(Δt²) part.
            for j in 2..4 {
                assert!(
                    (phi[j] - expected[j]).abs() < 0.25 * expected[j].abs() + 1e-4,
                    "row {j}: φ {} against {} at {x:?}",
                    phi[j],
                    expected[j]
                );
            }
            assert!(expected.rows(2, 2).amax() > 1e-3, "no model error at {x:?}");
            assert!(phi.rows(0, 2).amax() < 0.1 * expected.rows(2, 2).amax());
        }
    }

    #[test]
    fn a_measured_state_is_required() {
        let s = step();
        let mut C = DMatrix::identity(4, 4);
        C[(0, 0)] = 2.0;
        let e = NonlinearStep::try_new(
            "o",
            s.arm,
            s.coulomb_smoothing,
            s.dt,
            s.settings,
            s.x_e,
            &DMatrix::identity(4, 4),
            &DMatrix::zeros(4, 2),
            &C,
        )
        .unwrap_err();
        assert!(e.message.contains("C = I"), "{}", e.message);
    }
}
