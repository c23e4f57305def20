//! # uio-fdi
//!
//! Design and evaluation of unknown input observers (UIO) for sensor fault
//! detection and isolation (FDI) on robot manipulators, after
//! *Fault Detection and Isolation for Manipulator Robot Using Optimal Unknown
//! Input Observer* (the paper in `shared/paper.txt`).
//!
//! ## The pipeline
//!
//! 1. [`spec`]: the plant as a file — the 2-DOF arm's parameters (Table 1),
//!    PID gains (Table 2), the reference q_d(t) = 1.5 sin(1.75 t), sampling
//!    and the fault / disturbance structure (B_f, D_f, B_d, D_d) of eq. (10);
//!    or a plant given by its linear model (`plant: linear`), or a serial
//!    arm from URDF (`robot: {urdf: …}`); each becomes a [`model::Plant`].
//!    Its `design:` section is [`settings`]; every reader reports through
//!    [`fields::FieldError`].
//! 2. [`model`]: the nonlinear dynamics M(q) q̈ + C(q, q̇) = τ (eq. 1-4), the
//!    linear model at rest ẋ = A_c x + B_c u (eq. 5-6) and its discretisation
//!    x(k+1) = A x(k) + B u(k), y = C x (eq. 7-9); serial arms from URDF
//!    with the recursive algorithms (RNEA, CRBA, ABA) and complex-step
//!    Jacobians ([`model::SerialArm`]).
//! 3. [`scenario`]: the true robot in closed loop with faults
//!    y = x + f + noise and disturbances, integrated with RK4.
//!
//! 4. [`conditions`]: for the observer z(k+1) = F z + G y + J u,
//!    r = L1 z + L2 y (eq. 11), the conditions (16)-(23) and the fitness (24);
//!    [`analysis`]: what any UIO can achieve for a structure (normal rank).
//! 5. [`qp`] (clarabel) solves the convex stages for fixed F / T, [`ga`] the
//!    genetic algorithm, [`design`] orchestrates the methods (hybrid, ga, qp,
//!    Chen–Patton analytic, bank, kinematic) and reads and writes observer
//!    files ([`design::ObserverFile`]).
//! 6. [`observer`] holds the residual generators (the UIO, the EKF
//!    baseline, the generalized momentum observer); [`detection`] the
//!    residual tests (the bands of eq. (26)-(29), CUSUM, GLR), their
//!    thresholds and the streaming detector; [`metrics`] detection, delays,
//!    isolation and false alarms; [`evaluate`] the calibration, the Monte
//!    Carlo runs and runs over logs; [`tables`] their text tables.
//!
//! ## The front door
//!
//! | to | call |
//! |---|---|
//! | read a spec | [`spec::DesignSpec::load`] |
//! | design an observer | [`design::DesignJob`] (or [`design::design`]) |
//! | pick residual generators | [`evaluate::GeneratorChoice`] |
//! | calibrate a detector at a budget | [`evaluate::Calibration`] |
//! | run it, sample by sample or over a log | [`detection::Detector::step`], [`evaluate::run_log`] |
//! | compare generators and tests on scenarios | [`evaluate::Comparison`] |
//!
//! ```
//! use uio_fdi::detection::DetectorFile;
//! use uio_fdi::evaluate::{run_log, Calibration, GeneratorChoice};
//! use uio_fdi::{logs::Log, scenario};
//!
//! let sc = scenario::Scenario::load("designs/scenarios/paper.yaml".as_ref())?;
//! // The EKF's residuals under GLR, at one false alarm a minute (0.1 h of runs).
//! let gens = GeneratorChoice::default().ekf().build(&sc.plant, &sc.noise_variances())?;
//! let mut cal = Calibration::new("ekf", gens).budget(60.0);
//! cal.settings.calibration.hours = Some(0.1);
//! let file: DetectorFile = cal.on_scenario(&sc, None)?.file(0)?;
//! // Its alarms on run 0 of the scenario, as a log.
//! let run = scenario::simulate(&sc, 0)?;
//! let y = run.samples.iter().flat_map(|s| s.y.to_vec()).collect();
//! let u = run.samples.iter().flat_map(|s| s.u.to_vec()).collect();
//! let log = Log::from_samples(0.0, sc.plant.dt, y, u, 4, 2)?;
//! let out = run_log(&mut file.detector()?, &log, &file.rule.threshold, false)?;
//! assert!(!out.episodes.is_empty());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! Optional parts are cargo features, on by default: `report` (figures and
//! the study: plotters, png, a font) and `cli` (the binary: clap,
//! indicatif). `cargo build --no-default-features --lib` builds the core.
//!
//! ## Conventions
//!
//! A robot's state is x = [q1..qn, dq1..dqn] (rad, rad/s; m, m/s for a
//! prismatic joint), its input the joint torques u = [τ1..τn] (N m), and
//! every state is measured (C = I); on the paper's arm n = 2. A linear
//! plant's x, u and y are its own. Matrices in files are lists of rows.

#![warn(missing_docs)]

pub mod analysis;
#[cfg(feature = "bags")]
pub mod bag;
pub mod conditions;
pub mod design;
pub mod detection;
pub mod error;
pub mod evaluate;
pub mod export;
pub mod fault_to_noise;
pub mod fields;
pub mod files;
pub mod ga;
pub mod limits;
pub mod linalg;
pub mod logs;
pub mod metrics;
pub mod model;
pub mod observer;
pub mod qp;
#[cfg(feature = "report")]
pub mod report;
pub mod scenario;
pub mod settings;
pub mod spec;
#[cfg(feature = "report")]
pub mod study;
pub mod tables;

pub use error::{Error, Result};

// The README's Rust example runs as a doctest (from the crate's root, where
// its paths point).
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
