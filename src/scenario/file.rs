//! Scenario files (`designs/scenarios/*.yaml`): which plant, how long, what
//! noise, which faults and disturbances, and how the controller sees them.

use super::family::{ChangeSpec, FamilySpec, TruthScale};
use crate::fields::FieldError;
use crate::fields::{check_finite, check_non_negative, num};
use crate::files;
use crate::files::{FileError, Result};
use crate::limits::{MAX_SAMPLES_PER_RUN, MAX_STEPS_PER_RUN, MAX_SUBSTEPS};
use crate::model::{Arm, Dynamics, Plant, PlantModel, ReferenceSpec};
use crate::spec::DesignSpec;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Default number of RK4 substeps per sampling period; chosen by the
/// convergence test `substeps_default_is_converged` in `tests/simulate.rs`.
pub const DEFAULT_SUBSTEPS: usize = 10;

/// The raw scenario file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioFile {
    /// Path of the design spec, relative to the scenario file.
    pub spec: PathBuf,
    /// Length of the run (s).
    pub duration: f64,
    /// Seed of the measurement noise.
    pub seed: u64,
    /// Variance of the zero-mean Gaussian noise of each sensor.
    pub noise_variance: Vec<f64>,
    /// Sensor faults.
    #[serde(default)]
    pub faults: Vec<FaultSpec>,
    /// Disturbances.
    #[serde(default)]
    pub disturbances: Vec<DisturbanceSpec>,
    /// Whether the controller acts on the faulty measurements (as a real
    /// sensor fault would) or on fault-free ones.
    #[serde(default = "default_true")]
    pub faults_in_loop: bool,
    /// RK4 substeps per sampling period for the true robot.
    #[serde(default = "default_substeps")]
    pub substeps: usize,
    /// How the integration meets a disturbance's edges.
    #[serde(default)]
    pub edges: Edges,
    /// Initial state of the true plant ([q1, q2, dq1, dq2] on the paper's
    /// arm); all zero when left out.
    #[serde(default)]
    pub initial_state: Vec<f64>,
    /// What plays the robot: the nonlinear arm (default) or the spec's own
    /// discrete linear model, eq. (10).
    #[serde(default)]
    pub truth: Truth,
    /// The true robot's parameters as factors on the spec's (a payload, a
    /// friction error). Only the simulated robot changes: observers and the
    /// EKF keep the spec's model, which is the point.
    #[serde(default)]
    pub truth_scale: TruthScale,
    /// Another reference trajectory than the spec's (for instance one the
    /// detectors were not calibrated on).
    #[serde(default)]
    pub reference: Option<ReferenceSpec>,
    /// What the scenario is unsure of: ranges drawn afresh for every run
    /// (the robot's parameters, a payload, the noise, the disturbances).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub family: Option<FamilySpec>,
    /// Changes of the true robot during a run (a payload picked up).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub changes: Vec<ChangeSpec>,
}

/// How the true robot's RK4 meets the disturbances' edges (their onsets and
/// ends, where the forcing jumps).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Edges {
    /// A substep is split at every edge strictly inside it, and each piece
    /// takes the disturbances' value on its open interval: the forcing is
    /// constant on every step, and RK4 keeps its order (exact edges).
    #[default]
    Split,
    /// The disturbances are sampled at each RK4 stage's time, so an edge at
    /// a step's end point enters that step's last stage: first-order there.
    /// The 2-DOF study's scenarios keep it, so that their published numbers
    /// stay as they were.
    Sampled,
}

/// What plays the true robot in a scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Truth {
    /// The nonlinear arm with exact Coulomb friction, RK4.
    #[default]
    Nonlinear,
    /// x(k+1) = A x + B u + B_f f + B_d d, y = C x + D_f f + D_d d with the
    /// spec's linear model and structure: fault k is column k of B_f / D_f
    /// (the scenario's `sensor: k`), disturbance c is column c of B_d / D_d
    /// (`entry: torque` enters through B instead). For testing observers on
    /// the model they were designed for.
    Linear,
}

fn default_true() -> bool {
    true
}
fn default_substeps() -> usize {
    DEFAULT_SUBSTEPS
}

/// Time profile of a fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Shape {
    /// Jumps to `magnitude` at `start`.
    #[default]
    Step,
    /// Rises linearly to `magnitude` (at `rate`, or over `rise_time`), then holds.
    Ramp,
    /// Switches between `magnitude` and 0: on for `duty · period` of every `period`.
    Intermittent,
    /// Grows linearly without bound (at `rate`, or reaching `magnitude` after
    /// `rise_time`), like a drifting sensor bias.
    Drift,
}

/// One sensor fault as written in the file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    /// Faulty sensor, 1..=4 (y1 = q1, y2 = q2, y3 = dq1, y4 = dq2).
    pub sensor: usize,
    /// Size of the fault (rad or rad/s, the sensor's unit).
    pub magnitude: f64,
    /// Onset time (s).
    pub start: f64,
    /// End time (s); absent means until the end of the run.
    #[serde(default)]
    pub end: Option<f64>,
    /// Time profile.
    #[serde(default)]
    pub shape: Shape,
    /// Slope (unit/s, its sign taken from `magnitude`) for `ramp` and `drift`.
    #[serde(default)]
    pub rate: Option<f64>,
    /// Time to reach `magnitude` (s) for `ramp` and `drift`.
    #[serde(default)]
    pub rise_time: Option<f64>,
    /// Period (s) of an `intermittent` fault.
    #[serde(default)]
    pub period: Option<f64>,
    /// Fraction of each period an `intermittent` fault is on, in (0, 1].
    #[serde(default)]
    pub duty: Option<f64>,
}

/// Where a disturbance enters the true robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Entry {
    /// As B_d of eq. (30) does: an extra rate d_i on joint angle i, dq_i/dt += d_i.
    #[default]
    State,
    /// A load torque d_i (N m) on joint i.
    Torque,
}

/// One disturbance as written in the file.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceSpec {
    /// Joint, 1 or 2.
    pub channel: usize,
    /// Size (rad/s for `state`, N m for `torque`).
    pub magnitude: f64,
    /// Onset (s).
    pub start: f64,
    /// End (s); absent means until the end of the run.
    #[serde(default)]
    pub end: Option<f64>,
    /// Entry point.
    #[serde(default)]
    pub entry: Entry,
}

/// A validated fault profile.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    /// Sensor index, 0-based.
    pub sensor: usize,
    /// Magnitude.
    pub magnitude: f64,
    /// Onset (s).
    pub start: f64,
    /// End (s), `f64::INFINITY` when it lasts to the end.
    pub end: f64,
    /// Profile.
    pub profile: Profile,
}

/// The validated time profile of a fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Profile {
    /// Constant.
    Step,
    /// Linear rise with `slope` (signed), saturating at the magnitude.
    Ramp {
        /// unit/s, same sign as the magnitude.
        slope: f64,
    },
    /// On for `on` seconds of every `period`.
    Intermittent {
        /// Period (s).
        period: f64,
        /// On-time per period (s).
        on: f64,
    },
    /// Linear growth with `slope`, unbounded.
    Drift {
        /// unit/s.
        slope: f64,
    },
}

impl Fault {
    /// Whether the fault is active (inside [start, end)) at t.
    #[inline]
    pub fn active(&self, t: f64) -> bool {
        t >= self.start && t < self.end
    }

    /// The fault's value at time t.
    #[inline]
    pub fn value(&self, t: f64) -> f64 {
        if !self.active(t) {
            return 0.0;
        }
        let tau = t - self.start;
        match self.profile {
            Profile::Step => self.magnitude,
            Profile::Ramp { slope } => {
                let v = slope * tau;
                if v.abs() >= self.magnitude.abs() {
                    self.magnitude
                } else {
                    v
                }
            }
            Profile::Intermittent { period, on } => {
                if tau % period < on {
                    self.magnitude
                } else {
                    0.0
                }
            }
            Profile::Drift { slope } => slope * tau,
        }
    }
}

/// A validated disturbance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disturbance {
    /// Joint, 0-based.
    pub channel: usize,
    /// Magnitude.
    pub magnitude: f64,
    /// Onset (s).
    pub start: f64,
    /// End (s), `f64::INFINITY` for none.
    pub end: f64,
    /// Entry point.
    pub entry: Entry,
}

impl Disturbance {
    /// Whether it acts at t.
    #[inline]
    pub fn active(&self, t: f64) -> bool {
        t >= self.start && t < self.end
    }
    /// Its value at t.
    #[inline]
    pub fn value(&self, t: f64) -> f64 {
        if self.active(t) { self.magnitude } else { 0.0 }
    }
}

/// A validated scenario together with the plant it runs on.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Where the scenario came from (for messages and reports).
    pub path: PathBuf,
    /// Path of the design spec as resolved.
    pub spec_path: PathBuf,
    /// The plant: the spec, with the scenario's reference if it has one.
    pub plant: Plant,
    /// The arm the simulated robot is: the spec's, scaled by `truth_scale`
    /// (`None` on a plant that is not a robot).
    pub truth_arm: Option<Arm>,
    /// Duration (s).
    pub duration: f64,
    /// Noise seed.
    pub seed: u64,
    /// Noise standard deviation per sensor.
    pub noise_std: Vec<f64>,
    /// Faults.
    pub faults: Vec<Fault>,
    /// Disturbances.
    pub disturbances: Vec<Disturbance>,
    /// Whether the controller sees the faults.
    pub faults_in_loop: bool,
    /// RK4 substeps per sample.
    pub substeps: usize,
    /// How the integration meets the disturbances' edges.
    pub edges: Edges,
    /// Initial state.
    pub initial_state: Vec<f64>,
    /// What plays the robot.
    pub truth: Truth,
    /// The discrete linear model, for `truth: linear`.
    pub linear: Option<crate::model::DiscreteModel>,
    /// The family its runs are drawn from ([`Scenario::member`]); none on
    /// a member itself.
    pub family: Option<FamilySpec>,
    /// Changes of the true robot during a run.
    pub changes: Vec<ChangeSpec>,
    /// On a member: the true robot from each change's time on.
    pub changed: Vec<(f64, Arm)>,
}

impl Scenario {
    /// The first disturbance edge (onset or end) strictly inside (a, b),
    /// edges within 1e-9 (b − a) of either end counting as on it.
    #[inline]
    pub fn next_edge(&self, a: f64, b: f64) -> Option<f64> {
        let tol = 1e-9 * (b - a);
        self.disturbances
            .iter()
            .flat_map(|d| [d.start, d.end])
            .filter(|&e| e > a + tol && e < b - tol)
            .min_by(f64::total_cmp)
    }

    /// Read a scenario file and the design spec it names.
    pub fn load(path: &Path) -> Result<Scenario> {
        let text = files::read_to_string(path)?;
        let file: ScenarioFile = files::parse_yaml(&text, path)?;
        let spec_path = match path.parent() {
            Some(dir) => dir.join(&file.spec),
            None => file.spec.clone(),
        };
        let plant = DesignSpec::load(&spec_path)?.plant;
        file.validate(plant, path, spec_path)
            .map_err(|source| FileError::Invalid {
                path: path.to_path_buf(),
                source,
            })
    }

    /// Number of samples of a run: t = k Δt for k = 0 ..= duration / Δt
    /// (at most [`MAX_SAMPLES_PER_RUN`], checked when the file is read).
    pub fn n_samples(&self) -> usize {
        (self.duration / self.plant.dt + 1e-9).floor() as usize + 1
    }

    /// The noise variance of each sensor (an EKF's R).
    pub fn noise_variances(&self) -> Vec<f64> {
        self.noise_std.iter().map(|v| v * v).collect()
    }

    /// How many faults and disturbances a [`super::Sample`] of this
    /// scenario holds: per sensor on a robot, per column of D_f on a linear
    /// truth; per joint on a robot, per column of B_d on a linear plant.
    pub fn sample_dims(&self) -> (usize, usize) {
        let p = &self.plant;
        let nf = if self.linear.is_some() {
            p.structure.n_faults()
        } else {
            p.n_outputs()
        };
        let nd = match p.arm() {
            Some(a) => a.joints(),
            None => p.structure.n_disturbances(),
        };
        (nf, nd)
    }

    /// The label of fault `i` in tables, files and figures: `f<sensor>`,
    /// or `f<sensor>@<onset>s` when the scenario has several (necessarily
    /// successive) faults on that sensor.
    pub fn fault_label(&self, i: usize) -> String {
        let f = &self.faults[i];
        let shared = self.faults.iter().filter(|g| g.sensor == f.sensor).count() > 1;
        if shared {
            format!("f{}@{}s", f.sensor + 1, f.start)
        } else {
            format!("f{}", f.sensor + 1)
        }
    }
}

fn check_interval(field: &str, start: f64, end: Option<f64>) -> Result<f64, FieldError> {
    check_non_negative(&format!("{field}.start"), &[start])?;
    match end {
        None => Ok(f64::INFINITY),
        Some(e) => {
            check_finite(&format!("{field}.end"), &[e])?;
            if e <= start {
                Err(FieldError::new(
                    format!("{field}.end"),
                    format!("must be after start ({start} s), got {e} s"),
                ))
            } else {
                Ok(e)
            }
        }
    }
}

fn positive(field: String, v: f64) -> Result<f64, FieldError> {
    check_finite(&field, &[v])?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(FieldError::new(field, format!("must be positive, got {v}")))
    }
}

impl FaultSpec {
    /// Check it against `plant`'s sensors.
    fn validate(&self, field: &str, plant: &Plant) -> Result<Fault, FieldError> {
        let l = plant.n_outputs();
        if !(1..=l).contains(&self.sensor) {
            let meaning = (0..l.min(4))
                .map(|i| format!("y{} = {}", i + 1, plant.sensor_meaning(i)))
                .collect::<Vec<_>>()
                .join(", ");
            let more = if l > 4 { ", …" } else { "" };
            return Err(FieldError::new(
                format!("{field}.sensor"),
                format!(
                    "must be a sensor from 1 to {l} ({meaning}{more}), got {}",
                    self.sensor
                ),
            ));
        }
        check_finite(&format!("{field}.magnitude"), &[self.magnitude])?;
        let end = check_interval(field, self.start, self.end)?;
        let unused = |name: &str, present: bool| {
            if present {
                Err(FieldError::new(
                    format!("{field}.{name}"),
                    format!("is not used by shape {:?}", self.shape).to_lowercase(),
                ))
            } else {
                Ok(())
            }
        };
        let slope = || -> Result<f64, FieldError> {
            match (self.rate, self.rise_time) {
                (Some(r), None) => {
                    Ok(positive(format!("{field}.rate"), r)?.copysign(self.magnitude))
                }
                (None, Some(t)) => Ok(self.magnitude / positive(format!("{field}.rise_time"), t)?),
                _ => Err(FieldError::new(
                    field,
                    "a ramp or drift fault needs exactly one of `rate` (unit/s) or `rise_time` (s)",
                )),
            }
        };
        let profile = match self.shape {
            Shape::Step => {
                unused("rate", self.rate.is_some())?;
                unused("rise_time", self.rise_time.is_some())?;
                unused("period", self.period.is_some())?;
                unused("duty", self.duty.is_some())?;
                Profile::Step
            }
            Shape::Ramp | Shape::Drift => {
                unused("period", self.period.is_some())?;
                unused("duty", self.duty.is_some())?;
                let slope = slope()?;
                if self.shape == Shape::Ramp {
                    Profile::Ramp { slope }
                } else {
                    Profile::Drift { slope }
                }
            }
            Shape::Intermittent => {
                unused("rate", self.rate.is_some())?;
                unused("rise_time", self.rise_time.is_some())?;
                let (Some(period), Some(duty)) = (self.period, self.duty) else {
                    return Err(FieldError::new(
                        field,
                        "an intermittent fault needs `period` (s) and `duty` (fraction of the period it is on)",
                    ));
                };
                let period = positive(format!("{field}.period"), period)?;
                let duty = positive(format!("{field}.duty"), duty)?;
                if duty > 1.0 {
                    return Err(FieldError::new(
                        format!("{field}.duty"),
                        format!("is a fraction of the period and must be in (0, 1], got {duty}"),
                    ));
                }
                Profile::Intermittent {
                    period,
                    on: duty * period,
                }
            }
        };
        Ok(Fault {
            sensor: self.sensor - 1,
            magnitude: self.magnitude,
            start: self.start,
            end,
            profile,
        })
    }
}

impl ScenarioFile {
    /// Check every number against the plant and build the [`Scenario`].
    pub fn validate(
        &self,
        plant: Plant,
        path: &Path,
        spec_path: PathBuf,
    ) -> Result<Scenario, FieldError> {
        let samples = self.samples(&plant)?;
        let initial_state = self.initial_state(&plant)?;
        self.check_steps(samples)?;
        let linear = self.linear_truth(&plant)?;
        let faults = self.faults(&plant)?;
        let disturbances = self.disturbances(&plant)?;
        if linear.is_some() && self.truth_scale != TruthScale::default() {
            return Err(FieldError::new(
                "truth_scale",
                "scales the nonlinear arm's parameters and has no meaning with `truth: linear` or on a linear plant",
            ));
        }
        let truth_arm = plant.arm().map(|a| self.truth_scale.apply(a)).transpose()?;
        let mut plant = plant;
        if let Some(r) = self.reference {
            r.validate()?;
            match &mut plant.control {
                Some(c) => c.reference = r,
                None => {
                    return Err(FieldError::new(
                        "reference",
                        format!(
                            "{} has no joint reference; its input is the spec's `input:`",
                            plant.kind
                        ),
                    ));
                }
            }
        }
        let sc = Scenario {
            path: path.to_path_buf(),
            spec_path,
            truth_arm,
            plant,
            duration: self.duration,
            seed: self.seed,
            noise_std: self.noise_variance.iter().map(|v| v.sqrt()).collect(),
            faults,
            disturbances,
            faults_in_loop: self.faults_in_loop,
            substeps: self.substeps,
            edges: self.edges,
            initial_state,
            truth: self.truth,
            linear,
            family: self.family.clone(),
            changes: self.changes.clone(),
            changed: vec![],
        };
        check_changes(&sc)?;
        Ok(sc)
    }

    /// Samples per run: the duration must cover one sampling period, and
    /// the count stay within the limit.
    fn samples(&self, plant: &Plant) -> Result<f64, FieldError> {
        check_finite("duration", &[self.duration])?;
        if self.duration < plant.dt {
            return Err(FieldError::new(
                "duration",
                format!(
                    "{} s is shorter than the sampling period dt = {} s of the spec",
                    num(self.duration),
                    num(plant.dt)
                ),
            ));
        }
        // The sample count is computed in floating point first, so that a
        // huge duration or tiny dt cannot wrap it to 0.
        let samples = (self.duration / plant.dt + 1e-9).floor() + 1.0;
        if !(samples.is_finite() && samples <= MAX_SAMPLES_PER_RUN as f64) {
            return Err(FieldError::new(
                "duration",
                format!(
                    "{} s at dt = {} s is {} samples per run; at most {MAX_SAMPLES_PER_RUN} are allowed",
                    num(self.duration),
                    num(plant.dt),
                    num(samples)
                ),
            ));
        }
        Ok(samples)
    }

    /// The initial state (default rest), after the sensors' noise; a
    /// robot must come with its controller.
    fn initial_state(&self, plant: &Plant) -> Result<Vec<f64>, FieldError> {
        let (n, l) = (plant.n_states(), plant.n_outputs());
        if self.noise_variance.len() != l {
            return Err(FieldError::new(
                "noise_variance",
                format!(
                    "has {} entries; the plant ({}) has {l} sensors",
                    self.noise_variance.len(),
                    plant.kind
                ),
            ));
        }
        check_non_negative("noise_variance", &self.noise_variance)?;
        let initial_state = if self.initial_state.is_empty() {
            vec![0.0; n]
        } else if self.initial_state.len() != n {
            return Err(FieldError::new(
                "initial_state",
                format!(
                    "has {} entries; the plant ({}) has {n} states",
                    self.initial_state.len(),
                    plant.kind
                ),
            ));
        } else {
            self.initial_state.clone()
        };
        check_finite("initial_state", &initial_state)?;
        if plant.arm().is_some() && plant.control.is_none() {
            return Err(FieldError::new(
                "spec",
                format!(
                    "{} has no `controller:` and `reference:`; a scenario on a robot runs it under its joint PID",
                    plant.kind
                ),
            ));
        }
        Ok(initial_state)
    }

    /// Substeps within their limit, and the integration steps of a run.
    fn check_steps(&self, samples: f64) -> Result<(), FieldError> {
        if self.substeps == 0 || self.substeps > MAX_SUBSTEPS {
            return Err(FieldError::new(
                "substeps",
                format!(
                    "must be between 1 and {MAX_SUBSTEPS}, got {}",
                    self.substeps
                ),
            ));
        }
        let steps = samples as u64 * self.substeps as u64;
        if steps > MAX_STEPS_PER_RUN {
            return Err(FieldError::new(
                "substeps",
                format!(
                    "{} substeps × {samples} samples = {steps} integration steps per run; at most {MAX_STEPS_PER_RUN} are allowed",
                    self.substeps
                ),
            ));
        }
        Ok(())
    }

    /// The discrete model a linear truth runs on (none for the nonlinear
    /// arm), after checking that the faults and disturbances are its
    /// columns.
    fn linear_truth(
        &self,
        plant: &Plant,
    ) -> Result<Option<crate::model::DiscreteModel>, FieldError> {
        let is_linear_plant = matches!(plant.model, PlantModel::Linear(_));
        let linear = match self.truth {
            Truth::Nonlinear if !is_linear_plant => None,
            // A plant known by its linear model has no other truth.
            _ => {
                let r = plant.structure.n_faults();
                let j = plant.structure.n_disturbances();
                if let Some((i, f)) = self.faults.iter().enumerate().find(|(_, f)| f.sensor > r) {
                    return Err(FieldError::new(
                        format!("faults[{i}].sensor"),
                        format!(
                            "with a linear truth (`truth: linear`, or a plant given by its linear model), fault k is column k of Bf/Df; the spec has {r} faults, got {}",
                            f.sensor
                        ),
                    ));
                }
                if let Some((i, d)) = self
                    .disturbances
                    .iter()
                    .enumerate()
                    .find(|(_, d)| d.entry == Entry::State && d.channel > j)
                {
                    return Err(FieldError::new(
                        format!("disturbances[{i}].channel"),
                        format!(
                            "with a linear truth (`truth: linear`, or a plant given by its linear model), channel c is column c of Bd/Dd; the spec has {j}, got {}",
                            d.channel
                        ),
                    ));
                }
                let disc = crate::model::discrete_model(plant)
                    .map_err(|e| FieldError::new("truth", e.to_string()))?;
                Some(disc)
            }
        };
        Ok(linear)
    }

    /// The faults, each checked, in the run and not overlapping another on
    /// the same sensor.
    fn faults(&self, plant: &Plant) -> Result<Vec<Fault>, FieldError> {
        let faults = self
            .faults
            .iter()
            .enumerate()
            .map(|(i, f)| f.validate(&format!("faults[{i}]"), plant))
            .collect::<Result<Vec<_>, _>>()?;
        for (i, f) in faults.iter().enumerate() {
            if f.start >= self.duration {
                return Err(FieldError::new(
                    format!("faults[{i}].start"),
                    format!(
                        "{} s is not before the end of the run (duration {} s): the fault would never act",
                        num(f.start),
                        num(self.duration)
                    ),
                ));
            }
            // Faults on one sensor add up; two at once could not be scored
            // apart (whose alarm is it?), so they must not overlap.
            if let Some(k) = (0..i).find(|&k| {
                let g = &faults[k];
                g.sensor == f.sensor && g.start < f.end && f.start < g.end
            }) {
                return Err(FieldError::new(
                    format!("faults[{i}]"),
                    format!(
                        "overlaps faults[{k}] on the same sensor {} ([{}, {}) s and [{}, {}) s): faults on one sensor must not overlap",
                        f.sensor + 1,
                        faults[k].start,
                        faults[k].end,
                        f.start,
                        f.end
                    ),
                ));
            }
        }
        Ok(faults)
    }

    /// The disturbances, each on a channel the plant has, in the run.
    fn disturbances(&self, plant: &Plant) -> Result<Vec<Disturbance>, FieldError> {
        let mut disturbances = Vec::with_capacity(self.disturbances.len());
        for (i, d) in self.disturbances.iter().enumerate() {
            let field = format!("disturbances[{i}]");
            match plant.arm() {
                Some(a) if !(1..=a.joints()).contains(&d.channel) => {
                    return Err(FieldError::new(
                        format!("{field}.channel"),
                        format!(
                            "must be a joint from 1 to {}, got {}",
                            a.joints(),
                            d.channel
                        ),
                    ));
                }
                Some(_) => {}
                None if d.entry == Entry::Torque => {
                    return Err(FieldError::new(
                        format!("{field}.entry"),
                        "a plant given by its linear model has no joint torques: its disturbances enter through the columns of B_d and D_d (entry: state)",
                    ));
                }
                None => {
                    let j = plant.structure.n_disturbances();
                    if !(1..=j).contains(&d.channel) {
                        return Err(FieldError::new(
                            format!("{field}.channel"),
                            format!("must be a column of B_d, from 1 to {j}, got {}", d.channel),
                        ));
                    }
                }
            }
            check_finite(&format!("{field}.magnitude"), &[d.magnitude])?;
            let end = check_interval(&field, d.start, d.end)?;
            if d.start >= self.duration {
                return Err(FieldError::new(
                    format!("{field}.start"),
                    format!(
                        "{} s is not before the end of the run (duration {} s)",
                        num(d.start),
                        num(self.duration)
                    ),
                ));
            }
            disturbances.push(Disturbance {
                channel: d.channel - 1,
                magnitude: d.magnitude,
                start: d.start,
                end,
                entry: d.entry,
            });
        }
        Ok(disturbances)
    }
}

/// The family, the changes (in time order, on a robot) and the sizes a
/// simulation can hold.
fn check_changes(sc: &Scenario) -> Result<(), FieldError> {
    if let Some(f) = &sc.family {
        let ends: Vec<f64> = sc.disturbances.iter().map(|d| d.end).collect();
        f.validate(sc.truth_arm.as_ref(), &ends, sc.duration)?;
    }
    let mut last = 0.0;
    for (i, c) in sc.changes.iter().enumerate() {
        let field = format!("changes[{i}]");
        c.validate(&field, sc.truth_arm.as_ref(), sc.duration)?;
        if c.at <= last {
            return Err(FieldError::new(
                format!("{field}.at"),
                format!(
                    "changes must come in time order, got {} s after {} s",
                    num(c.at),
                    num(last)
                ),
            ));
        }
        last = c.at;
    }
    if sc.linear.is_some() && !sc.changes.is_empty() {
        return Err(FieldError::new(
            "changes",
            "change the true robot; a linear truth has no robot to change",
        ));
    }
    let (nf, nd) = sc.sample_dims();
    let m = sc.plant.n_inputs();
    if nf.max(nd).max(m) > super::CAPACITY {
        return Err(FieldError::new(
            "spec",
            format!(
                "has {nf} faults, {nd} disturbances and {m} inputs; a simulation takes at most {} of each",
                super::CAPACITY
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plant() -> Plant {
        DesignSpec::load(Path::new("designs/manipulator-2dof.yaml"))
            .unwrap()
            .plant
    }

    fn fault(shape: Shape) -> FaultSpec {
        FaultSpec {
            sensor: 1,
            magnitude: -0.4,
            start: 1.0,
            end: Some(9.0),
            shape,
            rate: None,
            rise_time: None,
            period: None,
            duty: None,
        }
    }

    #[test]
    fn profiles_have_their_shape() {
        let step = fault(Shape::Step).validate("f", &plant()).unwrap();
        assert_eq!(step.value(0.99), 0.0);
        assert_eq!(step.value(1.0), -0.4);
        assert_eq!(step.value(9.0), 0.0);

        let ramp = FaultSpec {
            rise_time: Some(2.0),
            ..fault(Shape::Ramp)
        }
        .validate("f", &plant())
        .unwrap();
        assert!((ramp.value(2.0) + 0.2).abs() < 1e-15);
        assert_eq!(ramp.value(5.0), -0.4);

        let drift = FaultSpec {
            rate: Some(0.1),
            ..fault(Shape::Drift)
        }
        .validate("f", &plant())
        .unwrap();
        assert!(
            (drift.value(6.0) + 0.5).abs() < 1e-15,
            "unbounded, sign of magnitude"
        );

        let int = FaultSpec {
            period: Some(2.0),
            duty: Some(0.25),
            ..fault(Shape::Intermittent)
        }
        .validate("f", &plant())
        .unwrap();
        assert_eq!(int.value(1.4), -0.4);
        assert_eq!(int.value(1.6), 0.0);
        assert_eq!(int.value(3.2), -0.4);
    }

    #[test]
    fn shape_parameters_are_checked() {
        let e = fault(Shape::Ramp)
            .validate("faults[0]", &plant())
            .unwrap_err();
        assert!(e.message.contains("rate"), "{e}");
        let e = FaultSpec {
            period: Some(1.0),
            ..fault(Shape::Step)
        }
        .validate("faults[0]", &plant())
        .unwrap_err();
        assert_eq!(e.field, "faults[0].period");
        let e = FaultSpec {
            period: Some(1.0),
            duty: Some(1.5),
            ..fault(Shape::Intermittent)
        }
        .validate("faults[0]", &plant())
        .unwrap_err();
        assert_eq!(e.field, "faults[0].duty");
        let e = FaultSpec {
            end: Some(0.5),
            ..fault(Shape::Step)
        }
        .validate("faults[0]", &plant())
        .unwrap_err();
        assert_eq!(e.field, "faults[0].end");
    }
}
