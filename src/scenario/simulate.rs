//! The true nonlinear robot under PID control, integrated with RK4.

use super::SimError;
use super::spec::{Entry, Scenario};
use crate::files;
use crate::files::Result;
use crate::model::{Coulomb, Dynamics, Input, State, TwoLinkArm, rk4_step};
use nalgebra::{Vector2, Vector4};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::io::Write;
use std::path::Path;

/// How much finer the substeps containing a velocity zero crossing are integrated.
pub const CROSSING_REFINE: usize = 8;

/// One sampling instant of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time (s).
    pub t: f64,
    /// True state.
    pub x: State,
    /// Measurement y = x + f + noise.
    pub y: Vector4<f64>,
    /// Control input applied over [t, t + Δt).
    pub u: Input,
    /// Fault values.
    pub f: Vector4<f64>,
    /// Disturbance values per joint (whatever their entry).
    pub d: Vector2<f64>,
}

/// The closed loop of a scenario, one sample per call of `next`.
///
/// At each sample t_k = k Δt the sensors read y = x + f + v with Gaussian v;
/// the PID computes u = K_p e + K_d ė + K_i ∫e from e = q_d − y_q and
/// ė = dq_d/dt − y_dq (from the faulty y when `faults_in_loop`, else from
/// x + v); u is held over [t_k, t_k+1) while the true robot, with the exact
/// Coulomb sign and the scenario's disturbances, is integrated with
/// `substeps` RK4 steps. Nothing is allocated per step.
///
/// The noise of run `run` comes from ChaCha8 seeded with the scenario's seed
/// on stream `run`, so each (seed, run) pair has its own reproducible stream,
/// independent of how runs are spread over threads.
///
/// The true robot is the scenario's closed-form arm; [`ClosedLoop::with_truth`]
/// puts any other [`Dynamics`] in its place.
pub struct ClosedLoop<'a, D: Dynamics = TwoLinkArm> {
    scenario: &'a Scenario,
    truth: D,
    sensors: Sensors,
    pid: Pid,
    x: State,
    k: usize,
    n: usize,
    failed: bool,
}

impl<'a> ClosedLoop<'a> {
    /// Start run number `run` of `scenario`.
    pub fn new(scenario: &'a Scenario, run: u64) -> Self {
        ClosedLoop::with_truth(scenario, run, scenario.truth_arm)
    }
}

impl<'a, D: Dynamics> ClosedLoop<'a, D> {
    /// Start run number `run` of `scenario` with `truth` as the robot.
    pub fn with_truth(scenario: &'a Scenario, run: u64, truth: D) -> Self {
        Self {
            scenario,
            truth,
            sensors: Sensors::new(scenario, run),
            pid: Pid::new(&scenario.plant),
            x: State::from(scenario.initial_state),
            k: 0,
            n: scenario.n_samples(),
            failed: false,
        }
    }
}

/// The joint PID controllers with their integral state.
#[derive(Debug, Clone)]
pub struct Pid {
    gains: crate::model::PidGains,
    integral: Vector2<f64>,
    dt: f64,
}

impl Pid {
    /// A controller for `plant` at rest.
    pub fn new(plant: &crate::model::Plant) -> Self {
        Self {
            gains: plant.pid,
            integral: Vector2::zeros(),
            dt: plant.dt,
        }
    }

    /// u = K_p e + K_d ė + K_i ∫e with e = q_d − y_q, ė = dq_d/dt − y_dq.
    #[inline]
    pub fn control(&mut self, reference: (f64, f64), seen: &Vector4<f64>) -> Input {
        let (qd, dqd) = reference;
        let e = Vector2::new(qd - seen[0], qd - seen[1]);
        let de = Vector2::new(dqd - seen[2], dqd - seen[3]);
        self.integral += e * self.dt;
        let g = &self.gains;
        g.kp.component_mul(&e) + g.kd.component_mul(&de) + g.ki.component_mul(&self.integral)
    }
}

/// Sensor faults and noise of a scenario.
pub struct Sensors {
    rng: ChaCha8Rng,
}

impl Sensors {
    /// The noise stream of run `run` (see [`ClosedLoop`]).
    pub fn new(scenario: &Scenario, run: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(scenario.seed);
        rng.set_stream(run);
        Self { rng }
    }

    /// Fault values f(t) and noise v for one sample.
    #[inline]
    pub fn read(&mut self, scenario: &Scenario, t: f64) -> (Vector4<f64>, Vector4<f64>) {
        let mut f = Vector4::zeros();
        for fault in &scenario.faults {
            f[fault.sensor] += fault.value(t);
        }
        let mut noise = Vector4::zeros();
        for (i, std) in scenario.noise_std.iter().enumerate() {
            let z: f64 = StandardNormal.sample(&mut self.rng);
            noise[i] = std * z;
        }
        (f, noise)
    }
}

/// Disturbances at t split by entry: (state-rate part, torque part).
#[inline]
pub fn disturbances(scenario: &Scenario, t: f64) -> (Vector2<f64>, Vector2<f64>) {
    let mut rate = Vector2::zeros();
    let mut torque = Vector2::zeros();
    for d in &scenario.disturbances {
        let v = d.value(t);
        match d.entry {
            Entry::State => rate[d.channel] += v,
            Entry::Torque => torque[d.channel] += v,
        }
    }
    (rate, torque)
}

impl<D: Dynamics> Iterator for ClosedLoop<'_, D> {
    type Item = Result<Sample, SimError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed || self.k >= self.n {
            return None;
        }
        let sc = self.scenario;
        let plant = &sc.plant;
        let dt = plant.dt;
        let t = self.k as f64 * dt;

        let (f, noise) = self.sensors.read(sc, t);
        let y = self.x + f + noise;
        let seen = if sc.faults_in_loop { y } else { self.x + noise };
        let u = self.pid.control(plant.reference_at(t), &seen);

        let (rate0, torque0) = disturbances(sc, t);
        let sample = Sample {
            t,
            x: self.x,
            y,
            u,
            f,
            d: rate0 + torque0,
        };

        let h = dt / sc.substeps as f64;
        let arm = &self.truth;
        let mut x = self.x;
        let rhs = |tau: f64, x: &State| {
            let (rate, torque) = disturbances(sc, tau);
            let mut dx = arm.derivative(x, &(u + torque), Coulomb::Sign);
            dx[0] += rate.x;
            dx[1] += rate.y;
            dx
        };
        for s in 0..sc.substeps {
            let t0 = t + s as f64 * h;
            let next = rk4_step(&x, t0, h, rhs);
            // The Coulomb sign jumps where a joint velocity crosses zero, and
            // RK4 across a jump is only first-order accurate. Crossings are
            // rare, so the substeps that contain one are redone on a grid
            // CROSSING_REFINE times finer, which shrinks that error as much
            // at almost no cost.
            let crossed = (0..2).any(|j| x[2 + j].signum() != next[2 + j].signum());
            x = if crossed {
                let hf = h / CROSSING_REFINE as f64;
                (0..CROSSING_REFINE).fold(x, |xf, i| rk4_step(&xf, t0 + i as f64 * hf, hf, rhs))
            } else {
                next
            };
        }
        if x.iter().any(|v| !v.is_finite()) {
            self.failed = true;
            return Some(Err(SimError::NonFinite {
                time: t + dt,
                state: [x[0], x[1], x[2], x[3]],
            }));
        }
        self.x = x;
        self.k += 1;
        Some(Ok(sample))
    }
}

/// A whole run, kept in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    /// The samples, in time order.
    pub samples: Vec<Sample>,
}

/// Simulate run `run` of `scenario` to the end.
pub fn simulate(scenario: &Scenario, run: u64) -> Result<Trace, SimError> {
    let mut samples = Vec::with_capacity(scenario.n_samples());
    for s in super::samples(scenario, run) {
        samples.push(s?);
    }
    Ok(Trace { samples })
}

/// Column names of [`Trace::write_csv`].
pub const CSV_HEADER: &str = "t,q1,q2,dq1,dq2,y1,y2,y3,y4,u1,u2,f1,f2,f3,f4,d1,d2";

fn write_row(w: &mut dyn Write, s: &Sample) -> std::io::Result<()> {
    write!(w, "{}", s.t)?;
    for v in s.x.iter().chain(&s.y).chain(&s.u).chain(&s.f).chain(&s.d) {
        write!(w, ",{v}")?;
    }
    writeln!(w)
}

/// Running RMS of the tracking error q − q_d per joint (true angles).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TrackingError {
    sum: [f64; 2],
    n: u64,
}

impl TrackingError {
    /// Add one sample.
    pub fn add(&mut self, scenario: &Scenario, s: &Sample) {
        let (qd, _) = scenario.plant.reference_at(s.t);
        for (j, acc) in self.sum.iter_mut().enumerate() {
            *acc += (s.x[j] - qd).powi(2);
        }
        self.n += 1;
    }
    /// RMS per joint so far.
    pub fn rms(&self) -> [f64; 2] {
        let n = self.n.max(1) as f64;
        self.sum.map(|v| (v / n).sqrt())
    }
    /// Samples seen.
    pub fn samples(&self) -> u64 {
        self.n
    }
}

impl Trace {
    /// Write the run as CSV ([`CSV_HEADER`]), atomically.
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        files::write_atomic(path, |w| self.write_csv_to(w))
    }

    /// Write the CSV text to any writer.
    pub fn write_csv_to(&self, w: &mut dyn Write) -> std::io::Result<()> {
        writeln!(w, "{CSV_HEADER}")?;
        for s in &self.samples {
            write_row(w, s)?;
        }
        Ok(())
    }

    /// RMS over the run of the tracking error q − q_d per joint (true angles).
    pub fn rms_tracking_error(&self, scenario: &Scenario) -> [f64; 2] {
        let mut e = TrackingError::default();
        for s in &self.samples {
            e.add(scenario, s);
        }
        e.rms()
    }
}

/// Why [`simulate_to_csv`] wrote nothing: the run diverged, or the file
/// could not be written.
#[derive(Debug, thiserror::Error)]
pub enum CsvRunError {
    /// The simulation left the finite numbers.
    #[error(transparent)]
    Simulation(SimError),
    /// The CSV file could not be written.
    #[error(transparent)]
    File(crate::files::FileError),
}

/// Simulate run `run` of `scenario` straight into a CSV file ([`CSV_HEADER`]),
/// sample by sample: memory does not grow with the duration. The file is
/// written atomically; a run that fails (diverges) leaves no file.
pub fn simulate_to_csv(
    scenario: &Scenario,
    run: u64,
    path: &Path,
) -> Result<TrackingError, CsvRunError> {
    let mut failure: Option<SimError> = None;
    let mut err = TrackingError::default();
    let written = files::write_atomic(path, |w| {
        writeln!(w, "{CSV_HEADER}")?;
        for s in super::samples(scenario, run) {
            match s {
                Ok(s) => {
                    err.add(scenario, &s);
                    write_row(w, &s)?;
                }
                Err(e) => {
                    failure = Some(e);
                    return Err(std::io::Error::other("the simulation failed"));
                }
            }
        }
        Ok(())
    });
    match (failure, written) {
        (Some(e), _) => Err(CsvRunError::Simulation(e)),
        (None, Err(e)) => Err(CsvRunError::File(e)),
        (None, Ok(())) => Ok(err),
    }
}
