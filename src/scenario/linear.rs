//! `truth: linear`: the spec's discrete model (eq. 10) in closed loop.

#![allow(non_snake_case)]

use super::SimError;
use super::simulate::{Pid, Sample, Sensors};
use super::spec::{Entry, Scenario};
use crate::model::State;
use nalgebra::{DVector, Vector2, Vector4};

/// The linear closed loop, one sample per `next`, with the same sensors,
/// noise streams and PID as [`super::ClosedLoop`].
pub struct LinearLoop<'a> {
    scenario: &'a Scenario,
    sensors: Sensors,
    pid: Pid,
    x: DVector<f64>,
    k: usize,
    n: usize,
    failed: bool,
}

impl<'a> LinearLoop<'a> {
    /// Start run `run`; `None` unless the scenario has `truth: linear`.
    pub fn new(scenario: &'a Scenario, run: u64) -> Option<Self> {
        scenario.linear.as_ref()?;
        Some(Self {
            scenario,
            sensors: Sensors::new(scenario, run),
            pid: Pid::new(&scenario.plant),
            x: DVector::from_column_slice(&scenario.initial_state),
            k: 0,
            n: scenario.n_samples(),
            failed: false,
        })
    }
}

impl Iterator for LinearLoop<'_> {
    type Item = Result<Sample, SimError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed || self.k >= self.n {
            return None;
        }
        let sc = self.scenario;
        let model = sc.linear.as_ref()?;
        let st = &sc.plant.structure;
        let t = self.k as f64 * sc.plant.dt;
        // Fault k of the structure is the scenario's sensor k.
        let (f4, noise) = self.sensors.read(sc, t);
        let f = DVector::from_fn(st.n_faults(), |i, _| f4[i]);
        let mut d = DVector::zeros(st.n_disturbances());
        let mut torque = Vector2::<f64>::zeros();
        let mut d2 = Vector2::<f64>::zeros();
        for dist in &sc.disturbances {
            let v = dist.value(t);
            d2[dist.channel] += v;
            match dist.entry {
                Entry::State => d[dist.channel] += v,
                Entry::Torque => torque[dist.channel] += v,
            }
        }
        let clean = &model.C * &self.x + &st.Dd * &d;
        let y_clean = &clean + &st.Df * &f;
        let y = Vector4::from_fn(|i, _| y_clean[i] + noise[i]);
        let seen = if sc.faults_in_loop {
            y
        } else {
            Vector4::from_fn(|i, _| clean[i] + noise[i])
        };
        let u = self.pid.control(sc.plant.reference_at(t), &seen);
        let sample = Sample {
            t,
            x: State::from_fn(|i, _| self.x[i]),
            y,
            u,
            f: Vector4::from_fn(|i, _| f.get(i).copied().unwrap_or(0.0)),
            d: d2,
        };
        let uu = DVector::from_column_slice(&[u.x + torque.x, u.y + torque.y]);
        let next = &model.A * &self.x + &model.B * uu + &st.Bf * &f + &st.Bd * &d;
        if next.iter().any(|v| !v.is_finite()) {
            self.failed = true;
            return Some(Err(SimError::NonFinite {
                time: t + sc.plant.dt,
                state: [next[0], next[1], next[2], next[3]],
            }));
        }
        self.x = next;
        self.k += 1;
        Some(Ok(sample))
    }
}
