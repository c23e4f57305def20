//! Robot dynamics (eq. 1-4), their linearisation at rest (eq. 5-6) and
//! discretisation (eq. 7-9).
//!
//! The nonlinear model is behind the [`Dynamics`] trait so that simulators and
//! model-based observers (the EKF) do not depend on the particular arm;
//! [`TwoLinkArm`] is the paper's 2-DOF manipulator.

mod aba;
mod crba;
mod discretize;
mod jacobians;
mod linearize;
mod manipulator;
mod observers;
mod plant;
mod rnea;
mod serial;
mod serial_dynamics;
pub mod spatial;
mod urdf;

pub use aba::AbaWorkspace;
pub use discretize::{DiscreteModel, Discretization, discretize, expm};
pub use linearize::{ContinuousModel, equilibrium, linearize};
pub use manipulator::TwoLinkArm;
pub use observers::{CompensationSettings, EkfResidual, EkfSettings};
pub use plant::{
    Arm, ArmWorkspace, Control, LinearPlant, N_OUTPUTS, N_STATES, PidGains, Plant, PlantModel,
    ReferenceSpec, Structure,
};
pub use serial::{Body, JointKind, MAX_JOINTS, SerialArm};
pub use serial_dynamics::SerialWorkspace;
pub use urdf::ChainSelection;

use nalgebra::{DMatrix, Vector2, Vector4};

/// Failures of the model stage (linearisation, discretisation).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// The requested operating point does not satisfy f(x, 0) = 0.
    #[error("operating point is not an equilibrium: |f(x_e, 0)| = {residual:e}")]
    NotAnEquilibrium {
        /// Euclidean norm of f(x_e, 0).
        residual: f64,
    },
    /// A linear plant given by its discrete model has no continuous one.
    #[error("the plant was given by its discrete model (A, B) only, without A_c and B_c")]
    NoContinuousModel,
    /// A matrix that must be finite is not.
    #[error("{what} has a non-finite entry")]
    NonFinite {
        /// Which matrix.
        what: &'static str,
    },
}

/// State x = [q1, q2, dq1, dq2] (rad, rad/s).
pub type State = Vector4<f64>;
/// Input u = [τ1, τ2] (N m).
pub type Input = Vector2<f64>;

/// How the Coulomb friction term f_s sgn(dq) is evaluated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Coulomb {
    /// The exact sign, sgn(0) = 0: the "true" robot of the simulator.
    Sign,
    /// tanh(dq / eps): a differentiable stand-in for model-based observers.
    Smooth {
        /// Width of the transition (rad/s).
        eps: f64,
    },
    /// No Coulomb friction.
    Off,
}

impl Coulomb {
    /// The friction "sign" σ(v) and its derivative dσ/dv.
    ///
    /// For the exact sign the derivative is zero wherever it exists (v ≠ 0);
    /// at v = 0 the sign jumps and has no derivative, and this returns zero
    /// there too — see [`linearize`] for what that means for the linear model.
    #[inline]
    pub fn eval(self, v: f64) -> (f64, f64) {
        match self {
            Coulomb::Sign => {
                let s = if v > 0.0 {
                    1.0
                } else if v < 0.0 {
                    -1.0
                } else {
                    0.0
                };
                (s, 0.0)
            }
            Coulomb::Smooth { eps } => {
                let th = (v / eps).tanh();
                (th, (1.0 - th * th) / eps)
            }
            Coulomb::Off => (0.0, 0.0),
        }
    }
}

/// A robot whose state x = [q; dq] (2n entries for n joints) follows
/// dx/dt = f(x, u) with joint torques u (eq. 4).
///
/// Evaluating f may need scratch memory (the articulated-body algorithm
/// does); the caller owns it as a [`Dynamics::Workspace`], so that a model
/// can be shared between threads while each simulation integrates it
/// without allocating.
pub trait Dynamics {
    /// Scratch memory of [`Dynamics::derivative`].
    type Workspace: Send;

    /// A workspace for this model.
    fn workspace(&self) -> Self::Workspace;

    /// Number of joints n.
    fn joints(&self) -> usize;

    /// f(x, u) with the given Coulomb model, written into `dx` (2n entries).
    fn derivative(
        &self,
        ws: &mut Self::Workspace,
        x: &[f64],
        u: &[f64],
        coulomb: Coulomb,
        dx: &mut [f64],
    );

    /// The Jacobians ∂f/∂x (2n × 2n) and ∂f/∂u (2n × n) at (x, u); non-finite
    /// entries when the model breaks down there (M(q) not positive definite).
    fn jacobians(&self, x: &[f64], u: &[f64], coulomb: Coulomb) -> (DMatrix<f64>, DMatrix<f64>);

    /// [`Dynamics::jacobians`] into `a` (2n × 2n) and `b` (2n × n); a model
    /// whose Jacobians need no allocation overrides it to allocate nothing.
    fn jacobians_into(
        &self,
        x: &[f64],
        u: &[f64],
        coulomb: Coulomb,
        a: &mut DMatrix<f64>,
        b: &mut DMatrix<f64>,
    ) {
        let (ja, jb) = self.jacobians(x, u, coulomb);
        a.copy_from(&ja);
        b.copy_from(&jb);
    }

    /// Kinetic energy ½ dqᵀ M(q) dq.
    fn kinetic_energy(&self, x: &[f64]) -> f64;

    /// The paper's closed-form arm, if this is it: simulators integrate it
    /// in fixed-size arithmetic (the same bits, faster).
    fn two_link(&self) -> Option<&TwoLinkArm> {
        None
    }
}

/// The scratch vectors of [`Rk4::step`] for one state dimension.
#[derive(Debug, Clone)]
pub struct Rk4 {
    k: [Vec<f64>; 4],
    tmp: Vec<f64>,
}

impl Rk4 {
    /// Room for `n` states.
    pub fn new(n: usize) -> Self {
        Self {
            k: std::array::from_fn(|_| vec![0.0; n]),
            tmp: vec![0.0; n],
        }
    }

    /// One RK4 step of length h of dx/dt = g(t, x) from `x` into `out`,
    /// allocating nothing. `g(t, x, dx)` writes the derivative into `dx`.
    ///
    /// The arithmetic is that of [`rk4_step`] entry by entry, so the two
    /// give the same bits on the same model.
    #[inline]
    pub fn step(
        &mut self,
        x: &[f64],
        t: f64,
        h: f64,
        out: &mut [f64],
        mut g: impl FnMut(f64, &[f64], &mut [f64]),
    ) {
        let [k1, k2, k3, k4] = &mut self.k;
        let tmp = &mut self.tmp;
        g(t, x, k1);
        for i in 0..x.len() {
            tmp[i] = x[i] + k1[i] * (0.5 * h);
        }
        g(t + 0.5 * h, tmp, k2);
        for i in 0..x.len() {
            tmp[i] = x[i] + k2[i] * (0.5 * h);
        }
        g(t + 0.5 * h, tmp, k3);
        for i in 0..x.len() {
            tmp[i] = x[i] + k3[i] * h;
        }
        g(t + h, tmp, k4);
        for i in 0..x.len() {
            out[i] = x[i] + (k1[i] + k2[i] * 2.0 + k3[i] * 2.0 + k4[i]) * (h / 6.0);
        }
    }
}

/// Linearise `plant` at its operating point and discretise it per its spec;
/// a linear plant's own models.
pub fn linear_models(plant: &Plant) -> Result<(ContinuousModel, DiscreteModel), ModelError> {
    match &plant.model {
        PlantModel::Arm(arm) => {
            let cont = arm.linearize(plant.operating_q.as_slice())?;
            let disc = discretize(&cont, plant.dt, plant.discretization)?;
            Ok((cont, disc))
        }
        PlantModel::Linear(l) => match &l.continuous {
            Some(c) => Ok((c.clone(), l.discrete.clone())),
            None => Err(ModelError::NoContinuousModel),
        },
    }
}

/// The discrete model of `plant` (eq. 10): linearised and discretised for a
/// robot, given for a linear plant.
pub fn discrete_model(plant: &Plant) -> Result<DiscreteModel, ModelError> {
    match &plant.model {
        PlantModel::Linear(l) => Ok(l.discrete.clone()),
        PlantModel::Arm(_) => Ok(linear_models(plant)?.1),
    }
}

/// A matrix as a list of rows, the file format of every matrix.
pub fn rows(m: &nalgebra::DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

/// One RK4 step of length h of dx/dt = g(t, x) on the 2-DOF arm's
/// fixed-size state (the EKF and the nonlinear compensation).
#[inline]
pub fn rk4_step(x: &State, t: f64, h: f64, g: impl Fn(f64, &State) -> State) -> State {
    let k1 = g(t, x);
    let k2 = g(t + 0.5 * h, &(x + k1 * (0.5 * h)));
    let k3 = g(t + 0.5 * h, &(x + k2 * (0.5 * h)));
    let k4 = g(t + h, &(x + k3 * h));
    x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
}

/// A plant's linear models as the `linearize` command prints them: the
/// equilibrium and continuous model (eq. 5-6) where there is one, and the
/// discrete model (eq. 7-9).
///
/// ```
/// let plant = uio_fdi::spec::DesignSpec::load("designs/manipulator-2dof.yaml".as_ref())?.plant;
/// let lin = uio_fdi::model::Linearization::of(&plant)?;
/// assert_eq!(lin.A.len(), 4);
/// assert!(lin.equilibrium_input.is_none()); // the paper's arm has no gravity
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[allow(non_snake_case)]
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Linearization {
    /// x_e (absent for a plant given by its discrete model).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub equilibrium: Option<Vec<f64>>,
    /// u_e = g(q_e), the torques that hold a URDF arm at its rest pose
    /// under gravity (the paper's arm has none, so it is left out).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub equilibrium_input: Option<Vec<f64>>,
    /// A_c, rows.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub Ac: Option<Vec<Vec<f64>>>,
    /// B_c, rows.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub Bc: Option<Vec<Vec<f64>>>,
    /// A, rows.
    pub A: Vec<Vec<f64>>,
    /// B, rows.
    pub B: Vec<Vec<f64>>,
    /// C, rows.
    pub C: Vec<Vec<f64>>,
    /// Sampling period (s).
    pub dt: f64,
    /// How A and B were discretised.
    pub discretization: String,
}

impl Linearization {
    /// The linear models of `plant`.
    pub fn of(plant: &Plant) -> Result<Self, ModelError> {
        let (cont, disc) = match &plant.model {
            PlantModel::Linear(l) => (l.continuous.clone(), l.discrete.clone()),
            PlantModel::Arm(_) => {
                let (cont, disc) = linear_models(plant)?;
                (Some(cont), disc)
            }
        };
        // The closed-form arm has no gravity: its u_e is zero, and its
        // output has always left it out.
        let serial = matches!(plant.arm(), Some(Arm::Serial(_)));
        let list = |v: &nalgebra::DVector<f64>| v.iter().copied().collect();
        Ok(Linearization {
            equilibrium: cont.as_ref().map(|c| list(&c.x_e)),
            equilibrium_input: cont.as_ref().filter(|_| serial).map(|c| list(&c.u_e)),
            Ac: cont.as_ref().map(|c| rows(&c.Ac)),
            Bc: cont.as_ref().map(|c| rows(&c.Bc)),
            A: rows(&disc.A),
            B: rows(&disc.B),
            C: rows(&disc.C),
            dt: disc.dt,
            discretization: disc.method.to_string(),
        })
    }
}
