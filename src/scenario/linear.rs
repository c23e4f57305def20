//! A linear truth: the spec's discrete model (eq. 10) in closed loop
//! (`truth: linear` on a robot), or a plant given by its linear model
//! under its open-loop input.

#![allow(non_snake_case)]

use super::SimError;
use super::file::{Entry, Scenario};
use super::simulate::{Pid, Sample, Sensors};
use super::values::Values;
use crate::model::PlantModel;
use nalgebra::DVector;

/// The linear loop, one sample per `next`, with the same sensors, noise
/// streams and (on a robot) PID as [`super::ClosedLoop`].
pub struct LinearLoop<'a> {
    scenario: std::borrow::Cow<'a, Scenario>,
    sensors: Sensors,
    pid: Option<Pid>,
    x: DVector<f64>,
    k: usize,
    n: usize,
    failed: bool,
}

impl<'a> LinearLoop<'a> {
    /// Start run `run` (of its family's member for that run, if it
    /// declares a family); `None` unless the scenario's truth is linear.
    pub fn new(scenario: &'a Scenario, run: u64) -> Option<Self> {
        scenario.linear.as_ref()?;
        Some(Self::of_member(scenario.member(run), run))
    }

    /// Run a member already drawn on noise stream `run`; its truth must be
    /// linear.
    pub(crate) fn of_member(member: std::borrow::Cow<'a, Scenario>, run: u64) -> Self {
        Self {
            sensors: Sensors::new(&member, run),
            pid: Pid::new(&member.plant),
            x: DVector::from_column_slice(&member.initial_state),
            k: 0,
            n: member.n_samples(),
            failed: false,
            scenario: member,
        }
    }
}

impl Iterator for LinearLoop<'_> {
    type Item = Result<Sample, SimError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed || self.k >= self.n {
            return None;
        }
        let sc: &Scenario = &self.scenario;
        let model = sc.linear.as_ref()?;
        let st = &sc.plant.structure;
        let t = self.k as f64 * sc.plant.dt;
        let (l, m) = (model.C.nrows(), model.B.ncols());
        let (nf, nd) = sc.sample_dims();
        // Fault k of the structure is the scenario's sensor k.
        let mut fs = Values::zeros(nf);
        let mut noise = Values::zeros(l);
        self.sensors.read(sc, t, &mut fs, &mut noise);
        let f = DVector::from_fn(st.n_faults(), |i, _| fs[i]);
        let mut d = DVector::zeros(st.n_disturbances());
        let mut torque = DVector::<f64>::zeros(m);
        let mut dd = Values::zeros(nd);
        for dist in &sc.disturbances {
            let v = dist.value(t);
            dd[dist.channel] += v;
            match dist.entry {
                Entry::State => d[dist.channel] += v,
                Entry::Torque => torque[dist.channel] += v,
            }
        }
        let clean = &model.C * &self.x + &st.Dd * &d;
        let y_clean = &clean + &st.Df * &f;
        let mut y = Values::zeros(l);
        let mut seen = Values::zeros(l);
        for i in 0..l {
            y[i] = y_clean[i] + noise[i];
            seen[i] = if sc.faults_in_loop {
                y[i]
            } else {
                clean[i] + noise[i]
            };
        }
        let mut u = Values::zeros(m);
        match (&mut self.pid, &sc.plant.model) {
            (_, PlantModel::Linear(lp)) => u.fill(lp.input.at(t).0),
            (Some(pid), _) => pid.control(super::simulate::reference(&sc.plant, t), &seen, &mut u),
            (None, _) => {}
        }
        let sample = Sample {
            t,
            x: Values::from_slice(self.x.as_slice()),
            y,
            u,
            f: fs,
            d: dd,
        };
        let uu = DVector::from_fn(m, |i, _| u[i] + torque[i]);
        let next = &model.A * &self.x + &model.B * uu + &st.Bf * &f + &st.Bd * &d;
        if next.iter().any(|v| !v.is_finite()) {
            self.failed = true;
            return Some(Err(SimError::NonFinite {
                time: t + sc.plant.dt,
                state: next.iter().copied().collect(),
            }));
        }
        self.x = next;
        self.k += 1;
        Some(Ok(sample))
    }
}
