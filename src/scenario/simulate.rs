//! The true nonlinear robot under PID control, integrated with RK4.

use super::SimError;
use super::file::{Edges, Entry, Scenario};
use super::values::Values;
use crate::files;
use crate::files::Result;
use crate::model::{Arm, Coulomb, Dynamics, Rk4};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::borrow::Cow;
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
    pub x: Values,
    /// Measurement y = x + f + noise (a robot), y = C x + D_f f + D_d d +
    /// noise (a linear truth).
    pub y: Values,
    /// Control input applied over [t, t + Δt).
    pub u: Values,
    /// Fault values: per sensor on a robot, per column of D_f on a linear
    /// truth.
    pub f: Values,
    /// Disturbance values per channel (whatever their entry).
    pub d: Values,
}

impl Sample {
    /// A sample with no entries, to be filled by a loop's `next_into`.
    pub fn empty() -> Self {
        Self {
            t: 0.0,
            x: Values::zeros(0),
            y: Values::zeros(0),
            u: Values::zeros(0),
            f: Values::zeros(0),
            d: Values::zeros(0),
        }
    }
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
/// The true robot is the scenario's arm; [`ClosedLoop::with_truth`] puts
/// any other [`Dynamics`] in its place.
pub struct ClosedLoop<'a, D: Dynamics = Arm> {
    scenario: Cow<'a, Scenario>,
    truth: D,
    /// The changes of the true robot still to come, the next one last.
    changes: Vec<(f64, D)>,
    ws: D::Workspace,
    rk: Rk4,
    sensors: Sensors,
    pid: Pid,
    x: Vec<f64>,
    next: Vec<f64>,
    fine: Vec<f64>,
    seen: Vec<f64>,
    noise: Values,
    u: Vec<f64>,
    rate: Vec<f64>,
    torque: Vec<f64>,
    tau: Vec<f64>,
    k: usize,
    n: usize,
    failed: bool,
}

impl<'a> ClosedLoop<'a> {
    /// Start run number `run` of `scenario`: of its family's member for
    /// that run, if it declares a family ([`Scenario::member`]).
    ///
    /// # Panics
    /// If the scenario's plant is not a robot (see [`super::samples`],
    /// which picks the loop for any plant).
    pub fn new(scenario: &'a Scenario, run: u64) -> Self {
        Self::of_member(scenario.member(run), run)
    }

    /// Run a member already drawn on noise stream `run`, with its changes
    /// of the true robot.
    ///
    /// # Panics
    /// As [`ClosedLoop::new`].
    pub fn of_member(member: Cow<'a, Scenario>, run: u64) -> Self {
        let arm = member
            .truth_arm
            .clone()
            .expect("a closed loop needs a robot: the scenario's plant is linear");
        let mut changes = member.changed.clone();
        changes.reverse();
        let mut l = ClosedLoop::start(member, run, arm);
        l.changes = changes;
        l
    }
}

impl<'a, D: Dynamics> ClosedLoop<'a, D> {
    /// Start run number `run` of `scenario` with `truth` as the robot.
    ///
    /// # Panics
    /// If `truth` has another number of joints than the scenario's plant
    /// has inputs, or the plant has no controller (scenarios on a robot
    /// without one are refused when read).
    pub fn with_truth(scenario: &'a Scenario, run: u64, truth: D) -> Self {
        Self::start(Cow::Borrowed(scenario), run, truth)
    }

    fn start(scenario: Cow<'a, Scenario>, run: u64, truth: D) -> Self {
        let j = truth.joints();
        assert_eq!(
            j,
            scenario.plant.n_inputs(),
            "the truth's joints and the plant's inputs"
        );
        let pid = Pid::new(&scenario.plant).expect("a robot scenario has a controller");
        Self {
            ws: truth.workspace(),
            truth,
            changes: vec![],
            rk: Rk4::new(2 * j),
            sensors: Sensors::new(&scenario, run),
            pid,
            x: scenario.initial_state.clone(),
            next: vec![0.0; 2 * j],
            fine: vec![0.0; 2 * j],
            seen: vec![0.0; 2 * j],
            noise: Values::zeros(2 * j),
            u: vec![0.0; j],
            rate: vec![0.0; j],
            torque: vec![0.0; j],
            tau: vec![0.0; j],
            k: 0,
            n: scenario.n_samples(),
            failed: false,
            scenario,
        }
    }
}

/// The joint PID controllers with their integral state.
#[derive(Debug, Clone)]
pub struct Pid {
    gains: crate::model::PidGains,
    center: Vec<f64>,
    integral: Vec<f64>,
    dt: f64,
}

impl Pid {
    /// A controller for `plant` at rest; `None` if it has no controller.
    pub fn new(plant: &crate::model::Plant) -> Option<Self> {
        let c = plant.control.as_ref()?;
        Some(Self {
            integral: vec![0.0; c.pid.kp.len()],
            gains: c.pid.clone(),
            center: c.center.iter().copied().collect(),
            dt: plant.dt,
        })
    }

    /// u = K_p e + K_d ė + K_i ∫e with e = q_d − y_q, ė = dq_d/dt − y_dq,
    /// per joint, into `u`; `seen` is [y_q; y_dq], `reference` the sinusoid
    /// the joints' centres are added to.
    #[inline]
    pub fn control(&mut self, reference: (f64, f64), seen: &[f64], u: &mut [f64]) {
        let (qd, dqd) = reference;
        let n = self.integral.len();
        let g = &self.gains;
        for j in 0..n {
            let e = self.center[j] + qd - seen[j];
            let de = dqd - seen[n + j];
            self.integral[j] += e * self.dt;
            u[j] = g.kp[j] * e + g.kd[j] * de + g.ki[j] * self.integral[j];
        }
    }
}

/// The sinusoid every joint's reference follows about its centre.
pub(crate) fn reference(plant: &crate::model::Plant, t: f64) -> (f64, f64) {
    plant
        .control
        .as_ref()
        .map_or((0.0, 0.0), |c| c.reference.at(t))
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

    /// Fault values f(t) (indexed by each fault's sensor) into `f`, and one
    /// draw of noise per sensor into `noise`.
    #[inline]
    pub fn read(&mut self, scenario: &Scenario, t: f64, f: &mut [f64], noise: &mut [f64]) {
        f.fill(0.0);
        for fault in &scenario.faults {
            f[fault.sensor] += fault.value(t);
        }
        for (i, std) in scenario.noise_std.iter().enumerate() {
            let z: f64 = StandardNormal.sample(&mut self.rng);
            noise[i] = std * z;
        }
    }
}

/// Disturbances at t split by entry into `rate` (the state-rate part, per
/// channel) and `torque` (the torque part, per joint).
#[inline]
pub fn disturbances(scenario: &Scenario, t: f64, rate: &mut [f64], torque: &mut [f64]) {
    rate.fill(0.0);
    torque.fill(0.0);
    for d in &scenario.disturbances {
        let v = d.value(t);
        match d.entry {
            Entry::State => rate[d.channel] += v,
            Entry::Torque => torque[d.channel] += v,
        }
    }
}

impl<D: Dynamics> Iterator for ClosedLoop<'_, D> {
    type Item = Result<Sample, SimError>;

    fn next(&mut self) -> Option<Self::Item> {
        let mut s = Sample::empty();
        self.next_into(&mut s).map(|r| r.map(|()| s))
    }
}

impl<D: Dynamics> ClosedLoop<'_, D> {
    /// The next sample, written into `out` (no sample is built or moved:
    /// the Monte Carlo runs' loop); `None` at the end of the run.
    pub fn next_into(&mut self, out: &mut Sample) -> Option<Result<(), SimError>> {
        if self.failed || self.k >= self.n {
            return None;
        }
        let dt = self.scenario.plant.dt;
        let t = self.k as f64 * dt;
        // A change of the true robot acts from the first sample at or
        // after its time on.
        while self
            .changes
            .last()
            .is_some_and(|(at, _)| t >= at - 1e-9 * dt)
        {
            if let Some((_, arm)) = self.changes.pop() {
                self.truth = arm;
            }
        }
        let sc: &Scenario = &self.scenario;
        let plant = &sc.plant;
        let nx = self.x.len();
        let joints = self.u.len();

        out.t = t;
        out.f.zero_to(nx);
        self.noise.zero_to(nx);
        self.sensors.read(sc, t, &mut out.f, &mut self.noise);
        out.y.zero_to(nx);
        for i in 0..nx {
            out.y[i] = self.x[i] + out.f[i] + self.noise[i];
            self.seen[i] = if sc.faults_in_loop {
                out.y[i]
            } else {
                self.x[i] + self.noise[i]
            };
        }
        self.pid
            .control(reference(plant, t), &self.seen, &mut self.u);

        disturbances(sc, t, &mut self.rate, &mut self.torque);
        out.d.zero_to(joints);
        for j in 0..joints {
            out.d[j] = self.rate[j] + self.torque[j];
        }
        out.x.assign(&self.x);
        out.u.assign(&self.u);

        let h = dt / sc.substeps as f64;
        if let Some(arm) = self.truth.two_link().copied() {
            let mut x = crate::model::State::from_column_slice(&self.x);
            integrate_two_link(sc, &arm, t, h, [self.u[0], self.u[1]], &mut x);
            self.x.copy_from_slice(x.as_slice());
            return self.finish(t + dt);
        }
        let Self {
            truth,
            ws,
            rk,
            x,
            next,
            fine,
            u,
            rate,
            torque,
            tau,
            ..
        } = self;
        // With split edges the forcing is the disturbances' value on the
        // piece being integrated, read at its midpoint.
        let piece = std::cell::Cell::new(f64::NAN);
        let split = sc.edges == Edges::Split;
        let mut rhs = |time: f64, x: &[f64], dx: &mut [f64]| {
            disturbances(sc, if split { piece.get() } else { time }, rate, torque);
            for j in 0..joints {
                tau[j] = u[j] + torque[j];
            }
            truth.derivative(ws, x, tau, Coulomb::Sign, dx);
            for j in 0..joints {
                dx[j] += rate[j];
            }
        };
        pieces(sc, t, h, |a, hp, mid| {
            piece.set(mid);
            rk.step(x, a, hp, next, &mut rhs);
            // The Coulomb sign jumps where a joint velocity crosses zero,
            // and RK4 across a jump is only first-order accurate. Crossings
            // are rare, so the pieces that contain one are redone on a grid
            // CROSSING_REFINE times finer, which shrinks that error as much
            // at almost no cost.
            let crossed = (0..joints).any(|j| x[joints + j].signum() != next[joints + j].signum());
            if crossed {
                let hf = hp / CROSSING_REFINE as f64;
                for i in 0..CROSSING_REFINE {
                    rk.step(x, a + i as f64 * hf, hf, fine, &mut rhs);
                    x.copy_from_slice(fine);
                }
            } else {
                x.copy_from_slice(next);
            }
        });
        self.finish(t + dt)
    }

    /// After the sample's integration: done, or the failure at `time` if
    /// the state left the finite numbers.
    fn finish(&mut self, time: f64) -> Option<Result<(), SimError>> {
        if self.x.iter().any(|v| !v.is_finite()) {
            self.failed = true;
            return Some(Err(SimError::NonFinite {
                time,
                state: self.x.clone(),
            }));
        }
        self.k += 1;
        Some(Ok(()))
    }
}

/// One sampling period of the paper's closed-form arm from `x` at `t`,
/// torque `u` held, in `substeps` of `h`: the general loop's arithmetic
/// (split or sampled edges, the Coulomb crossings refined) in fixed-size
/// vectors, which gives its bits (tested) without its dispatch.
fn integrate_two_link(
    sc: &Scenario,
    arm: &crate::model::TwoLinkArm,
    t: f64,
    h: f64,
    u: [f64; 2],
    x: &mut crate::model::State,
) {
    use crate::model::{Input, State, rk4_step};
    let split = sc.edges == Edges::Split;
    let rhs = |time: f64, x: &State| -> State {
        // As `disturbances`, on two joints, without slices (a channel is
        // 0 or 1, checked when read: `& 1` spares the bounds check).
        let (mut rate, mut torque) = ([0.0; 2], [0.0; 2]);
        for d in &sc.disturbances {
            let v = d.value(time);
            match d.entry {
                Entry::State => rate[d.channel & 1] += v,
                Entry::Torque => torque[d.channel & 1] += v,
            }
        }
        let tau = Input::new(u[0] + torque[0], u[1] + torque[1]);
        let mut dx = arm.rate(x, &tau, Coulomb::Sign);
        dx[0] += rate[0];
        dx[1] += rate[1];
        dx
    };
    pieces(sc, t, h, |a, hp, mid| {
        // With split edges the forcing is the disturbances' value on the
        // piece, read at its midpoint.
        let g = |time: f64, x: &State| rhs(if split { mid } else { time }, x);
        let next = rk4_step(x, a, hp, g);
        let crossed = (0..2).any(|j| x[2 + j].signum() != next[2 + j].signum());
        if crossed {
            let hf = hp / CROSSING_REFINE as f64;
            for i in 0..CROSSING_REFINE {
                *x = rk4_step(x, a + i as f64 * hf, hf, g);
            }
        } else {
            *x = next;
        }
    });
}

/// The pieces one sampling period from `t` is integrated in: `substeps`
/// of `h`, each split at the disturbances' edges inside it when the
/// scenario splits them. `step(a, hp, mid)` integrates the piece starting
/// at `a` of length `hp` (a whole substep is h itself, not t1 − t0
/// rounded) whose midpoint is `mid`.
fn pieces(sc: &Scenario, t: f64, h: f64, mut step: impl FnMut(f64, f64, f64)) {
    let split = sc.edges == Edges::Split;
    for s in 0..sc.substeps {
        let t0 = t + s as f64 * h;
        let t1 = t0 + h;
        let mut a = t0;
        while a < t1 {
            let b = if split {
                sc.next_edge(a, t1).unwrap_or(t1)
            } else {
                t1
            };
            let hp = if a == t0 && b == t1 { h } else { b - a };
            step(a, hp, 0.5 * (a + b));
            a = b;
        }
    }
}

/// A whole run, kept in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    /// The samples, in time order.
    pub samples: Vec<Sample>,
}

/// Simulate run `run` of `scenario` to the end.
///
/// ```
/// let sc = uio_fdi::scenario::Scenario::load("designs/scenarios/paper.yaml".as_ref())?;
/// let run = uio_fdi::scenario::simulate(&sc, 0)?;
/// assert_eq!(run.samples.len(), sc.n_samples());
/// assert_eq!(run.samples[0].y.len(), 4); // q1, q2, dq1, dq2 with noise
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn simulate(scenario: &Scenario, run: u64) -> Result<Trace, SimError> {
    let mut samples = Vec::with_capacity(scenario.n_samples());
    for s in super::samples(scenario, run) {
        samples.push(s?);
    }
    Ok(Trace { samples })
}

/// Column names of [`Trace::write_csv`] for `scenario`: t, the states
/// (q1..qn, dq1..dqn for a robot, x1..xn otherwise), y1..yl, u1..um, the
/// faults f1.. and the disturbances d1.. as a [`Sample`] holds them. For
/// the paper's arm: `t,q1,q2,dq1,dq2,y1,y2,y3,y4,u1,u2,f1,f2,f3,f4,d1,d2`.
pub fn csv_header(scenario: &Scenario) -> String {
    let p = &scenario.plant;
    let (nf, nd) = scenario.sample_dims();
    let mut cols = vec!["t".to_string()];
    cols.extend((0..p.n_states()).map(|i| p.state_label(i)));
    cols.extend((1..=p.n_outputs()).map(|i| format!("y{i}")));
    cols.extend((1..=p.n_inputs()).map(|i| format!("u{i}")));
    cols.extend((1..=nf).map(|i| format!("f{i}")));
    cols.extend((1..=nd).map(|i| format!("d{i}")));
    cols.join(",")
}

fn write_row(w: &mut dyn Write, s: &Sample) -> std::io::Result<()> {
    write!(w, "{}", s.t)?;
    for v in
        s.x.iter()
            .chain(&*s.y)
            .chain(&*s.u)
            .chain(&*s.f)
            .chain(&*s.d)
    {
        write!(w, ",{v}")?;
    }
    writeln!(w)
}

/// Running RMS of the tracking error q − q_d per joint (true angles); no
/// joints on a plant that is not a robot.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackingError {
    sum: Vec<f64>,
    n: u64,
}

impl TrackingError {
    /// Nothing seen yet, for `scenario`'s joints.
    pub fn new(scenario: &Scenario) -> Self {
        let joints = match scenario.plant.arm() {
            Some(a) => a.joints(),
            None => 0,
        };
        Self {
            sum: vec![0.0; joints],
            n: 0,
        }
    }
    /// Add one sample.
    pub fn add(&mut self, scenario: &Scenario, s: &Sample) {
        for (j, acc) in self.sum.iter_mut().enumerate() {
            let (qd, _) = scenario.plant.reference_at(s.t, j);
            *acc += (s.x[j] - qd).powi(2);
        }
        self.n += 1;
    }
    /// RMS per joint so far.
    pub fn rms(&self) -> Vec<f64> {
        let n = self.n.max(1) as f64;
        self.sum.iter().map(|v| (v / n).sqrt()).collect()
    }
    /// Samples seen.
    pub fn samples(&self) -> u64 {
        self.n
    }
}

impl Trace {
    /// Write the run of `scenario` as CSV ([`csv_header`]), atomically.
    pub fn write_csv(&self, scenario: &Scenario, path: &Path) -> Result<()> {
        files::write_atomic(path, |w| self.write_csv_to(scenario, w))
    }

    /// Write the CSV text to any writer.
    pub fn write_csv_to(&self, scenario: &Scenario, w: &mut dyn Write) -> std::io::Result<()> {
        writeln!(w, "{}", csv_header(scenario))?;
        for s in &self.samples {
            write_row(w, s)?;
        }
        Ok(())
    }

    /// RMS over the run of the tracking error q − q_d per joint (true angles).
    pub fn rms_tracking_error(&self, scenario: &Scenario) -> Vec<f64> {
        let mut e = TrackingError::new(scenario);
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

/// Simulate run `run` of `scenario` straight into a CSV file ([`csv_header`]),
/// sample by sample: memory does not grow with the duration. The file is
/// written atomically; a run that fails (diverges) leaves no file.
pub fn simulate_to_csv(
    scenario: &Scenario,
    run: u64,
    path: &Path,
) -> Result<TrackingError, CsvRunError> {
    let mut failure: Option<SimError> = None;
    let mut err = TrackingError::new(scenario);
    let written = files::write_atomic(path, |w| {
        writeln!(w, "{}", csv_header(scenario))?;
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
