//! The UIO conditions (16)-(23) and the fitness (24).
//!
//! For the plant x(k+1) = A x + B u + B_f f + B_d d, y = C x + D_f f + D_d d
//! (eq. 10) and the observer z(k+1) = F z + G y + J u, r = L1 z + L2 y
//! (eq. 11) with e = z − T x (eq. 12):
//!
//! | cond. | left-hand side      | goal                                 |
//! |-------|---------------------|--------------------------------------|
//! | (16)  | ρ(F)                | < 1 (discrete-time stability)        |
//! | (17)  | J − T B             | = 0: input decoupled                 |
//! | (18)  | G C − T A + F T     | = 0: states decoupled from e         |
//! | (19)  | L2 C + L1 T         | = 0: states decoupled from r         |
//! | (20)  | G D_d − T B_d       | = 0: disturbance decoupled from e    |
//! | (21)  | L2 D_d              | = 0: disturbance decoupled from r    |
//! | (22)  | G D_f − T B_f       | ≠ 0: faults reach e (fitness: = I)   |
//! | (23)  | L2 D_f              | ≠ 0: faults reach r (fitness: = I)   |
//!
//! The paper calls F "Hurwitz", the continuous-time word; in discrete time
//! stability means every eigenvalue inside the unit circle, ρ(F) < 1.

#![allow(non_snake_case)]

use crate::model::{DiscreteModel, ModelError, discrete_model};
use crate::model::{Plant, Structure};
use nalgebra::{Complex, DMatrix, Schur};
use serde::{Deserialize, Serialize};

/// The plant matrices of eq. (10).
#[derive(Debug, Clone, PartialEq)]
pub struct System {
    /// n × n.
    pub A: DMatrix<f64>,
    /// n × m.
    pub B: DMatrix<f64>,
    /// l × n.
    pub C: DMatrix<f64>,
    /// n × r.
    pub Bf: DMatrix<f64>,
    /// l × r.
    pub Df: DMatrix<f64>,
    /// n × j.
    pub Bd: DMatrix<f64>,
    /// l × j.
    pub Dd: DMatrix<f64>,
}

impl System {
    /// The system of a discrete model and a structure.
    pub fn new(model: &DiscreteModel, s: &Structure) -> Self {
        Self {
            A: model.A.clone(),
            B: model.B.clone(),
            C: model.C.clone(),
            Bf: s.Bf.clone(),
            Df: s.Df.clone(),
            Bd: s.Bd.clone(),
            Dd: s.Dd.clone(),
        }
    }

    /// The linear system of a plant (eq. 9, 10): its discretised
    /// linearisation with its fault and disturbance structure.
    pub fn of(plant: &Plant) -> Result<Self, ModelError> {
        Ok(Self::new(&discrete_model(plant)?, &plant.structure))
    }

    /// States n.
    pub fn n(&self) -> usize {
        self.A.nrows()
    }
    /// Inputs m.
    pub fn m(&self) -> usize {
        self.B.ncols()
    }
    /// Outputs l.
    pub fn l(&self) -> usize {
        self.C.nrows()
    }
    /// Faults r (also the number of residuals: residual i is meant for fault i).
    pub fn r(&self) -> usize {
        self.Df.ncols()
    }
    /// Disturbances j.
    pub fn j(&self) -> usize {
        self.Bd.ncols()
    }
}

/// The observer parameters of eq. (11)-(12).
#[derive(Debug, Clone, PartialEq)]
pub struct UioParams {
    /// n × n.
    pub F: DMatrix<f64>,
    /// n × l.
    pub G: DMatrix<f64>,
    /// n × m.
    pub J: DMatrix<f64>,
    /// r × n.
    pub L1: DMatrix<f64>,
    /// r × l.
    pub L2: DMatrix<f64>,
    /// n × n.
    pub T: DMatrix<f64>,
}

/// Why the conditions could not be evaluated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConditionsError {
    /// A parameter has the wrong shape for the system.
    #[error("{name} has shape {got_rows}x{got_cols} but the system needs {want_rows}x{want_cols}")]
    Shape {
        /// Which matrix.
        name: &'static str,
        /// Actual rows.
        got_rows: usize,
        /// Actual columns.
        got_cols: usize,
        /// Required rows.
        want_rows: usize,
        /// Required columns.
        want_cols: usize,
    },
    /// A parameter has a NaN or infinite entry.
    #[error("{0} has a non-finite entry")]
    NonFinite(&'static str),
    /// The Schur decomposition of F did not converge.
    #[error("the eigenvalues of F did not converge (Schur decomposition, {0} iterations)")]
    Eigenvalues(usize),
}

/// Iteration limit of the Schur decomposition used for eigenvalues.
pub const SCHUR_MAX_ITER: usize = 500;

/// Eigenvalues of a square matrix via a Schur decomposition with an
/// iteration limit (an error, not a hang or a panic, if it does not converge).
pub fn eigenvalues(m: &DMatrix<f64>) -> Result<Vec<Complex<f64>>, ConditionsError> {
    if m.iter().any(|v| !v.is_finite()) {
        return Err(ConditionsError::NonFinite("F"));
    }
    let schur = Schur::try_new(m.clone(), f64::EPSILON, SCHUR_MAX_ITER)
        .ok_or(ConditionsError::Eigenvalues(SCHUR_MAX_ITER))?;
    Ok(schur.complex_eigenvalues().iter().copied().collect())
}

/// Spectral radius max |λ_i|.
pub fn spectral_radius(eigs: &[Complex<f64>]) -> f64 {
    eigs.iter().map(|l| l.norm()).fold(0.0, f64::max)
}

impl UioParams {
    /// Check every shape against `sys` and every entry for finiteness.
    pub fn validate(&self, sys: &System) -> Result<(), ConditionsError> {
        // The observer's state z has q entries and the residual ρ: q = n and
        // ρ = r for a single observer of eq. (11), q = k n for a bank of k
        // observers stacked (`design --method bank`).
        let (n, m, l) = (sys.n(), sys.m(), sys.l());
        let (q, rho) = (self.F.nrows().max(1), self.L1.nrows().max(1));
        for (name, mat, want) in [
            ("F", &self.F, (q, q)),
            ("G", &self.G, (q, l)),
            ("J", &self.J, (q, m)),
            ("L1", &self.L1, (rho, q)),
            ("L2", &self.L2, (rho, l)),
            ("T", &self.T, (q, n)),
        ] {
            if mat.shape() != want {
                return Err(ConditionsError::Shape {
                    name,
                    got_rows: mat.nrows(),
                    got_cols: mat.ncols(),
                    want_rows: want.0,
                    want_cols: want.1,
                });
            }
            if mat.iter().any(|v| !v.is_finite()) {
                return Err(ConditionsError::NonFinite(name));
            }
        }
        Ok(())
    }
}

/// A condition of the paper, named in code and numbered as in the paper
/// (and in every file: `hard: [17, 18]`, residuals keyed "17").
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(into = "u8", try_from = "u8")]
pub enum Condition {
    /// (16) ρ(F) < 1.
    Stable = 16,
    /// (17) J − T B = 0: the input is decoupled.
    InputDecoupled = 17,
    /// (18) G C − T A + F T = 0: the states are decoupled from e.
    StatesOutOfE = 18,
    /// (19) L2 C + L1 T = 0: the states are decoupled from r.
    StatesOutOfR = 19,
    /// (20) G D_d − T B_d = 0: the disturbance is decoupled from e.
    DisturbanceOutOfE = 20,
    /// (21) L2 D_d = 0: the disturbance is decoupled from r.
    DisturbanceOutOfR = 21,
    /// (22) G D_f − T B_f ≠ 0: the faults reach e.
    FaultsReachE = 22,
    /// (23) L2 D_f ≠ 0: the faults reach r.
    FaultsReachR = 23,
}

impl Condition {
    /// Every condition, in order.
    pub const ALL: [Condition; 8] = [
        Condition::Stable,
        Condition::InputDecoupled,
        Condition::StatesOutOfE,
        Condition::StatesOutOfR,
        Condition::DisturbanceOutOfE,
        Condition::DisturbanceOutOfR,
        Condition::FaultsReachE,
        Condition::FaultsReachR,
    ];

    /// `ALL[from..from + N]`, for the named runs of conditions below.
    pub const fn run<const N: usize>(from: usize) -> [Condition; N] {
        let mut out = [Condition::Stable; N];
        let mut i = 0;
        while i < N {
            out[i] = Condition::ALL[from + i];
            i += 1;
        }
        out
    }

    /// The paper's equation number.
    pub fn number(self) -> u8 {
        self as u8
    }

    /// The key of the condition in files' maps ("17").
    pub fn key(self) -> &'static str {
        match self {
            Condition::Stable => "16",
            Condition::InputDecoupled => "17",
            Condition::StatesOutOfE => "18",
            Condition::StatesOutOfR => "19",
            Condition::DisturbanceOutOfE => "20",
            Condition::DisturbanceOutOfR => "21",
            Condition::FaultsReachE => "22",
            Condition::FaultsReachR => "23",
        }
    }
}

impl From<Condition> for u8 {
    fn from(c: Condition) -> u8 {
        c.number()
    }
}

impl TryFrom<u8> for Condition {
    type Error = String;
    fn try_from(n: u8) -> Result<Self, String> {
        Condition::ALL
            .into_iter()
            .find(|c| c.number() == n)
            .ok_or_else(|| format!("there is no condition ({n}): the conditions are (16) to (23)"))
    }
}

impl std::fmt::Debug for Condition {
    /// The number too, so that a list debug-prints as the paper writes it
    /// ("[17, 20, 21]").
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        std::fmt::Display::fmt(self, f)
    }
}

impl std::fmt::Display for Condition {
    /// The bare number, as a `u8` would print: messages and notes read
    /// "hard: 17, 20".
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.number())
    }
}

/// The conditions with a matrix left-hand side, (17)-(23), in order.
pub const MATRIX_CONDITIONS: [Condition; 7] = Condition::run(1);

/// Conditions that decouple the residual from inputs, states and
/// disturbance: (17)-(21).
pub const DECOUPLING: [Condition; 5] = Condition::run(1);

/// The left-hand sides of (17)-(23) for one observer.
#[derive(Debug, Clone, PartialEq)]
pub struct ConditionMatrices {
    /// (17) J − T B.
    pub c17: DMatrix<f64>,
    /// (18) G C − T A + F T.
    pub c18: DMatrix<f64>,
    /// (19) L2 C + L1 T.
    pub c19: DMatrix<f64>,
    /// (20) G D_d − T B_d.
    pub c20: DMatrix<f64>,
    /// (21) L2 D_d.
    pub c21: DMatrix<f64>,
    /// (22) G D_f − T B_f.
    pub c22: DMatrix<f64>,
    /// (23) L2 D_f.
    pub c23: DMatrix<f64>,
}

impl ConditionMatrices {
    /// Evaluate the left-hand sides (shapes must already be valid).
    pub fn new(sys: &System, p: &UioParams) -> Self {
        Self {
            c17: &p.J - &p.T * &sys.B,
            c18: &p.G * &sys.C - &p.T * &sys.A + &p.F * &p.T,
            c19: &p.L2 * &sys.C + &p.L1 * &p.T,
            c20: &p.G * &sys.Dd - &p.T * &sys.Bd,
            c21: &p.L2 * &sys.Dd,
            c22: &p.G * &sys.Df - &p.T * &sys.Bf,
            c23: &p.L2 * &sys.Df,
        }
    }

    /// The left-hand side of condition `k` (none for (16), which has none).
    pub fn get(&self, k: Condition) -> Option<&DMatrix<f64>> {
        Some(match k {
            Condition::Stable => return None,
            Condition::InputDecoupled => &self.c17,
            Condition::StatesOutOfE => &self.c18,
            Condition::StatesOutOfR => &self.c19,
            Condition::DisturbanceOutOfE => &self.c20,
            Condition::DisturbanceOutOfR => &self.c21,
            Condition::FaultsReachE => &self.c22,
            Condition::FaultsReachR => &self.c23,
        })
    }
}

/// What `check` reports for an observer: (16) and the norms of (17)-(23).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConditionReport {
    /// ρ(F), condition (16): stable when < 1.
    pub spectral_radius: f64,
    /// Eigenvalues of F as [re, im].
    pub eigenvalues: Vec<[f64; 2]>,
    /// Frobenius norm of each left-hand side, keyed "17" … "23".
    pub residuals: std::collections::BTreeMap<String, f64>,
}

impl ConditionReport {
    /// Evaluate the conditions of `p` on `sys`.
    pub fn evaluate(sys: &System, p: &UioParams) -> Result<Self, ConditionsError> {
        p.validate(sys)?;
        let eigs = eigenvalues(&p.F)?;
        let cm = ConditionMatrices::new(sys, p);
        Ok(Self {
            spectral_radius: spectral_radius(&eigs),
            eigenvalues: eigs.iter().map(|l| [l.re, l.im]).collect(),
            residuals: MATRIX_CONDITIONS
                .iter()
                .map(|&k| (k.key().to_string(), cm.get(k).map_or(0.0, |m| m.norm())))
                .collect(),
        })
    }

    /// The norm of condition `k`'s left-hand side.
    pub fn residual(&self, k: Condition) -> f64 {
        self.residuals.get(k.key()).copied().unwrap_or(f64::NAN)
    }
}

/// Weights w1 … w7 of the fitness (24); each one left out of a file keeps
/// its default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Weights {
    /// Eigenvalue placement Σ(|λ_i| − ρ*)².
    pub w1: f64,
    /// (18) states in e.
    pub w2: f64,
    /// (19) states in r.
    pub w3: f64,
    /// (20) disturbance in e.
    pub w4: f64,
    /// (21) disturbance in r.
    pub w5: f64,
    /// (22) faults in e: ‖G D_f − T B_f − I‖².
    pub w6: f64,
    /// (23) faults in r: ‖L2 D_f − I‖².
    pub w7: f64,
}

impl Default for Weights {
    /// The paper's Table 3 is missing; these follow its stated priority:
    /// stability first (w1 = 100), then the presence of faults in the
    /// residuals (w6 = w7 = 10), then disturbance decoupling (w4 = w5 = 1),
    /// then state decoupling (w2 = w3 = 0.1) — a decade per priority level.
    fn default() -> Self {
        Self {
            w1: 100.0,
            w2: 0.1,
            w3: 0.1,
            w4: 1.0,
            w5: 1.0,
            w6: 10.0,
            w7: 10.0,
        }
    }
}

impl Weights {
    /// As an array [w1, …, w7].
    pub fn to_array(self) -> [f64; 7] {
        [
            self.w1, self.w2, self.w3, self.w4, self.w5, self.w6, self.w7,
        ]
    }
}

/// The fitness (24) and its weighted terms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Fitness {
    /// Σ of the weighted terms.
    pub total: f64,
    /// w_i times term i, i = 1 … 7.
    pub weighted: [f64; 7],
    /// Spectral radius of F.
    pub spectral_radius: f64,
}

/// ‖I_{rows×cols} − X‖² without forming I.
fn sq_dist_to_identity(x: &DMatrix<f64>) -> f64 {
    let mut s = 0.0;
    for j in 0..x.ncols() {
        for i in 0..x.nrows() {
            let d = x[(i, j)] - if i == j { 1.0 } else { 0.0 };
            s += d * d;
        }
    }
    s
}

/// The fitness (24): each (X)ᵀ(X) read as the squared Frobenius norm ‖X‖²,
/// the eigenvalue term as Σ_i (|λ_i| − ρ*)², and the fault terms against the
/// (rectangular) identity, G D_f − T B_f − I and L2 D_f − I.
pub fn fitness(
    sys: &System,
    p: &UioParams,
    w: &Weights,
    rho_star: f64,
) -> Result<Fitness, ConditionsError> {
    p.validate(sys)?;
    let eigs = eigenvalues(&p.F)?;
    let cm = ConditionMatrices::new(sys, p);
    let eig_term: f64 = eigs.iter().map(|l| (l.norm() - rho_star).powi(2)).sum();
    let terms = [
        eig_term,
        cm.c18.norm_squared(),
        cm.c19.norm_squared(),
        cm.c20.norm_squared(),
        cm.c21.norm_squared(),
        sq_dist_to_identity(&cm.c22),
        sq_dist_to_identity(&cm.c23),
    ];
    let ws = w.to_array();
    let weighted = std::array::from_fn(|i| ws[i] * terms[i]);
    Ok(Fitness {
        total: weighted.iter().sum(),
        weighted,
        spectral_radius: spectral_radius(&eigs),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn conditions_are_numbered_and_written_as_the_paper_numbers_them() {
        for (c, n) in Condition::ALL.into_iter().zip(16u8..) {
            assert_eq!(
                (c.number(), c.key(), c.to_string()),
                (n, &*n.to_string(), n.to_string())
            );
            assert_eq!(Condition::try_from(n), Ok(c));
        }
        let numbers = |v: &[Condition]| v.iter().map(|c| c.number()).collect::<Vec<_>>();
        assert_eq!(numbers(&MATRIX_CONDITIONS), (17..=23).collect::<Vec<_>>());
        assert_eq!(numbers(&DECOUPLING), (17..=21).collect::<Vec<_>>());
        for n in [0, 15, 24, 255] {
            let e = Condition::try_from(n).unwrap_err();
            assert!(
                e.contains(&format!("({n})")) && e.contains("(16) to (23)"),
                "{e}"
            );
        }
        // Files keep the numbers: a list reads and writes as [17, 20].
        let v = vec![Condition::InputDecoupled, Condition::DisturbanceOutOfE];
        let yaml = serde_yaml::to_string(&v).unwrap();
        assert_eq!(yaml, "- 17\n- 20\n");
        assert_eq!(
            serde_yaml::from_str::<Vec<Condition>>("[17, 20]").unwrap(),
            v
        );
        assert!(serde_yaml::from_str::<Vec<Condition>>("[17, 24]").is_err());
        assert_eq!(format!("{v:?}"), "[17, 20]");
    }

    fn tiny() -> (System, UioParams) {
        // n = 2, m = 1, l = 2, r = 2, j = 1, all by hand.
        let sys = System {
            A: DMatrix::from_row_slice(2, 2, &[1.0, 0.1, 0.0, 0.9]),
            B: DMatrix::from_row_slice(2, 1, &[0.0, 0.1]),
            C: DMatrix::identity(2, 2),
            Bf: DMatrix::zeros(2, 2),
            Df: DMatrix::identity(2, 2),
            Bd: DMatrix::from_row_slice(2, 1, &[1.0, 0.0]),
            Dd: DMatrix::zeros(2, 1),
        };
        let p = UioParams {
            F: DMatrix::from_row_slice(2, 2, &[0.5, 1.0, 0.0, 0.5]),
            G: DMatrix::identity(2, 2),
            J: DMatrix::from_row_slice(2, 1, &[0.0, 0.0]),
            L1: DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 1.0]),
            L2: DMatrix::identity(2, 2),
            T: DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 2.0]),
        };
        (sys, p)
    }

    #[test]
    fn conditions_match_hand_computation() {
        let (sys, p) = tiny();
        let c = ConditionMatrices::new(&sys, &p);
        // J − TB = −[0.1, 0.2]ᵀ.
        assert_eq!(c.c17, DMatrix::from_row_slice(2, 1, &[-0.1, -0.2]));
        // TA = [[0, 0.9], [0, 1.8]], FT = [[0, 2.5], [0, 1]]: GC − TA + FT = [[1, 1.6], [0, 0.2]].
        let want18 = DMatrix::from_row_slice(2, 2, &[1.0, 1.6, 0.0, 0.2]);
        assert!((&c.c18 - want18).norm() < 1e-15);
        // L2 C + L1 T = I + T = [[1, 1], [0, 3]].
        assert_eq!(c.c19, DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 0.0, 3.0]));
        // G Dd − T Bd = −T e1 = 0.
        assert_eq!(c.c20, DMatrix::zeros(2, 1));
        assert_eq!(c.c22, DMatrix::identity(2, 2));

        let rep = ConditionReport::evaluate(&sys, &p).unwrap();
        assert!((rep.spectral_radius - 0.5).abs() < 1e-12);
        assert!((rep.residual(Condition::StatesOutOfR) - 11f64.sqrt()).abs() < 1e-14);

        let w = Weights {
            w1: 1.0,
            w2: 2.0,
            w3: 3.0,
            w4: 4.0,
            w5: 5.0,
            w6: 6.0,
            w7: 7.0,
        };
        let f = fitness(&sys, &p, &w, 0.5).unwrap();
        // Eigenvalues are 0.5 (twice) → 0; ‖c18‖² = 1 + 2.56 + 0.04 = 3.6; ‖c19‖² = 11;
        // c22 − I = 0, c23 − I = 0.
        assert!((f.total - (2.0 * 3.6 + 3.0 * 11.0)).abs() < 1e-12, "{f:?}");
        let f = fitness(&sys, &p, &w, 0.0).unwrap();
        assert!((f.weighted[0] - 0.5).abs() < 1e-12);
    }

    #[test]
    fn shapes_are_checked() {
        let (sys, mut p) = tiny();
        // z has as many entries as F has rows; L1 must have that many columns.
        p.L1 = DMatrix::zeros(2, 3);
        let e = ConditionReport::evaluate(&sys, &p).unwrap_err();
        assert_eq!(e.to_string(), "L1 has shape 2x3 but the system needs 2x2");
        // A residual of another length is allowed, with L2 to match.
        let (_, mut p) = tiny();
        p.L1 = DMatrix::zeros(3, 2);
        let e = ConditionReport::evaluate(&sys, &p).unwrap_err();
        assert_eq!(e.to_string(), "L2 has shape 2x2 but the system needs 3x2");
    }

    #[test]
    fn complex_eigenvalues_of_rotation() {
        let m = DMatrix::from_row_slice(2, 2, &[0.0, -0.9, 0.9, 0.0]);
        let e = eigenvalues(&m).unwrap();
        assert!((spectral_radius(&e) - 0.9).abs() < 1e-14);
        assert!(e.iter().all(|l| (l.im.abs() - 0.9).abs() < 1e-14));
    }
}

/// The convex structure of the conditions once F (stage 1) or T (stage 2)
/// is fixed: each condition is an affine function of the stacked unknowns.
///
/// Stage 1 unknowns θ₁ = [vec T; vec G] (column-major) enter (18), (20) and
/// the fault term (22) − I; J = T B is set directly, so (17) always holds.
/// Stage 2 unknowns θ₂ = [vec L1; vec L2] enter (19), (21) and (23) − I.
pub mod stages {
    use super::{Condition, System, UioParams};
    use crate::linalg::Affine;
    use nalgebra::DMatrix;

    /// One condition's affine map in a stage.
    #[derive(Debug, Clone, PartialEq)]
    pub struct Term {
        /// The condition, (18) to (23).
        pub condition: Condition,
        /// LHS (minus the target I for 22/23) as M θ + c.
        pub map: Affine,
        /// The linear part of `map` in matrix form.
        pub form: RowForm,
    }

    /// A term's linear part as Θ ↦ Θ R + F Θ S over the stage's unknown
    /// matrix Θ = [T G] (stage 1) or [L1 L2] (stage 2), whose column-major
    /// entries are θ. Only (18) has the F Θ S part; the QP uses the form to
    /// find the hard conditions' null space row by row.
    #[derive(Debug, Clone, PartialEq)]
    pub struct RowForm {
        /// Rows of Θ (n in stage 1, r in stage 2).
        pub rows: usize,
        /// R: (n + l) × (columns of the condition).
        pub R: DMatrix<f64>,
        /// (F, S) of the term F Θ S, if any.
        pub coupling: Option<(DMatrix<f64>, DMatrix<f64>)>,
    }

    /// [top; bottom] stacked.
    fn stack(top: &DMatrix<f64>, bottom: &DMatrix<f64>) -> DMatrix<f64> {
        let mut m = DMatrix::zeros(top.nrows() + bottom.nrows(), top.ncols());
        m.rows_mut(0, top.nrows()).copy_from(top);
        m.rows_mut(top.nrows(), bottom.nrows()).copy_from(bottom);
        m
    }

    fn form(rows: usize, R: DMatrix<f64>) -> RowForm {
        RowForm {
            rows,
            R,
            coupling: None,
        }
    }

    fn rect_identity(r: usize, c: usize) -> DMatrix<f64> {
        DMatrix::from_fn(r, c, |i, j| if i == j { 1.0 } else { 0.0 })
    }

    /// Number of stage-1 unknowns.
    pub fn stage1_len(sys: &System) -> usize {
        sys.n() * sys.n() + sys.n() * sys.l()
    }
    /// Number of stage-2 unknowns.
    pub fn stage2_len(sys: &System) -> usize {
        sys.r() * sys.n() + sys.r() * sys.l()
    }

    /// (T, G) from θ₁.
    pub fn unpack_stage1(sys: &System, theta: &[f64]) -> (DMatrix<f64>, DMatrix<f64>) {
        let (n, l) = (sys.n(), sys.l());
        (
            DMatrix::from_column_slice(n, n, &theta[..n * n]),
            DMatrix::from_column_slice(n, l, &theta[n * n..n * n + n * l]),
        )
    }

    /// (L1, L2) from θ₂.
    pub fn unpack_stage2(sys: &System, theta: &[f64]) -> (DMatrix<f64>, DMatrix<f64>) {
        let (n, l, r) = (sys.n(), sys.l(), sys.r());
        (
            DMatrix::from_column_slice(r, n, &theta[..r * n]),
            DMatrix::from_column_slice(r, l, &theta[r * n..r * n + r * l]),
        )
    }

    /// θ₁ of given T and G.
    pub fn pack_stage1(T: &DMatrix<f64>, G: &DMatrix<f64>) -> Vec<f64> {
        T.iter().chain(G.iter()).copied().collect()
    }
    /// θ₂ of given L1 and L2.
    pub fn pack_stage2(L1: &DMatrix<f64>, L2: &DMatrix<f64>) -> Vec<f64> {
        L1.iter().chain(L2.iter()).copied().collect()
    }

    /// Conditions (18), (20) and (22) − I as affine maps of θ₁ for fixed F.
    #[allow(non_snake_case)]
    pub fn stage1_terms(sys: &System, F: &DMatrix<f64>) -> Vec<Term> {
        let len = stage1_len(sys);
        let n = sys.n();
        let id = rect_identity(n, sys.r());
        let l_rows = DMatrix::zeros(sys.l(), n);
        vec![
            Term {
                condition: Condition::StatesOutOfE,
                map: Affine::probe(len, |t| {
                    let (T, G) = unpack_stage1(sys, t);
                    &G * &sys.C - &T * &sys.A + F * &T
                }),
                form: RowForm {
                    rows: n,
                    R: stack(&-&sys.A, &sys.C),
                    coupling: Some((F.clone(), stack(&DMatrix::identity(n, n), &l_rows))),
                },
            },
            Term {
                condition: Condition::DisturbanceOutOfE,
                map: Affine::probe(len, |t| {
                    let (T, G) = unpack_stage1(sys, t);
                    &G * &sys.Dd - &T * &sys.Bd
                }),
                form: form(n, stack(&-&sys.Bd, &sys.Dd)),
            },
            Term {
                condition: Condition::FaultsReachE,
                map: Affine::probe(len, |t| {
                    let (T, G) = unpack_stage1(sys, t);
                    &G * &sys.Df - &T * &sys.Bf - &id
                }),
                form: form(n, stack(&-&sys.Bf, &sys.Df)),
            },
        ]
    }

    /// Conditions (19), (21) and (23) − I as affine maps of θ₂ for fixed T.
    #[allow(non_snake_case)]
    pub fn stage2_terms(sys: &System, T: &DMatrix<f64>) -> Vec<Term> {
        let len = stage2_len(sys);
        let r = sys.r();
        let id = rect_identity(r, r);
        let n_rows = |cols: usize| DMatrix::zeros(sys.n(), cols);
        vec![
            Term {
                condition: Condition::StatesOutOfR,
                map: Affine::probe(len, |t| {
                    let (L1, L2) = unpack_stage2(sys, t);
                    &L2 * &sys.C + &L1 * T
                }),
                form: form(r, stack(T, &sys.C)),
            },
            Term {
                condition: Condition::DisturbanceOutOfR,
                map: Affine::probe(len, |t| {
                    let (_, L2) = unpack_stage2(sys, t);
                    &L2 * &sys.Dd
                }),
                form: form(r, stack(&n_rows(sys.j()), &sys.Dd)),
            },
            Term {
                condition: Condition::FaultsReachR,
                map: Affine::probe(len, |t| {
                    let (_, L2) = unpack_stage2(sys, t);
                    &L2 * &sys.Df - &id
                }),
                form: form(r, stack(&n_rows(r), &sys.Df)),
            },
        ]
    }

    /// Assemble the observer of stage solutions (J = T B).
    #[allow(non_snake_case)]
    pub fn assemble(sys: &System, F: &DMatrix<f64>, theta1: &[f64], theta2: &[f64]) -> UioParams {
        let (T, G) = unpack_stage1(sys, theta1);
        let (L1, L2) = unpack_stage2(sys, theta2);
        UioParams {
            F: F.clone(),
            G,
            J: &T * &sys.B,
            L1,
            L2,
            T,
        }
    }
}

/// Transfer matrices of a residual generator at a real point z (not an
/// eigenvalue of A or F): from faults, disturbances and inputs to r.
///
/// r = W(z) y + V(z) u with W = L1 (zI − F)⁻¹ G + L2 and V = L1 (zI − F)⁻¹ J,
/// and y = P_u u + P_d d + P_f f from the plant. The conditions (17)-(21) are
/// sufficient for W P_u + V = 0 and W P_d = 0; these transfers measure what
/// any observer actually achieves, conditions or not.
#[derive(Debug, Clone, PartialEq)]
pub struct Transfers {
    /// r × r: faults to residuals.
    pub faults: DMatrix<f64>,
    /// r × j: disturbances to residuals.
    pub disturbances: DMatrix<f64>,
    /// r × m: inputs to residuals.
    pub inputs: DMatrix<f64>,
    /// r × l: measurements to residuals, W(z).
    pub outputs: DMatrix<f64>,
}

impl Transfers {
    /// Evaluate at z; `None` when z is (numerically) a pole.
    pub fn at(sys: &System, p: &UioParams, z: f64) -> Option<Transfers> {
        let resolvent =
            |m: &DMatrix<f64>| (DMatrix::identity(m.nrows(), m.nrows()) * z - m).try_inverse();
        let ra = resolvent(&sys.A)?;
        let rf = resolvent(&p.F)?;
        let w = &p.L1 * &rf * &p.G + &p.L2;
        let v = &p.L1 * &rf * &p.J;
        let pf = &sys.C * &ra * &sys.Bf + &sys.Df;
        let pd = &sys.C * &ra * &sys.Bd + &sys.Dd;
        let pu = &sys.C * &ra * &sys.B;
        Some(Transfers {
            faults: &w * pf,
            disturbances: &w * pd,
            inputs: &w * pu + v,
            outputs: w,
        })
    }
}
