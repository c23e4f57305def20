//! Drawing a family's members: run `stream`'s true robot, noise and
//! disturbances, from the scenario's seed mixed with [`FAMILY_SALT`].

use super::family::{FAMILY_SALT, FamilySpec, Range, TruthScale, add_payload};
use super::file::Scenario;
use crate::model::Arm;
use crate::model::spatial::RigidInertia;
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};

impl FamilySpec {
    /// Draw run `stream`'s member into `m` (a copy of the scenario).
    fn draw(&self, m: &mut Scenario, stream: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(m.seed ^ FAMILY_SALT);
        rng.set_stream(stream);
        let mut u = |r: Range| -> f64 {
            let x: f64 = rng.random();
            r[0] + (r[1] - r[0]) * x
        };
        if let Some(s) = &self.truth_scale
            && let Some(Arm::TwoLink(a)) = &m.truth_arm
        {
            let scale = TruthScale {
                p: s.p.map_or(1.0, &mut u),
                fd: s.fd.map_or(1.0, &mut u),
                fs: s.fs.map_or(1.0, &mut u),
            };
            m.truth_arm = Some(Arm::TwoLink(scale.on(a)));
        }
        if let Some(Arm::Serial(arm)) = &mut m.truth_arm {
            if let Some(r) = self.link_mass_scale {
                for b in &mut arm.bodies {
                    let k = u(r);
                    b.inertia = RigidInertia {
                        m: b.inertia.m * k,
                        h: b.inertia.h * k,
                        Ibar: b.inertia.Ibar * k,
                    };
                }
            }
            if let Some(p) = &self.payload {
                let mass = u(p.mass);
                add_payload(arm, mass, &p.offset);
            }
        }
        if let Some(r) = self.noise_scale {
            let k = u(r).sqrt();
            for s in &mut m.noise_std {
                *s *= k;
            }
        }
        for (r, d) in self.disturbances.iter().zip(m.disturbances.iter_mut()) {
            if let Some(mr) = r.magnitude {
                d.magnitude = u(mr);
            }
            if r.either_sign && u([0.0, 1.0]) < 0.5 {
                d.magnitude = -d.magnitude;
            }
            let length = d.end - d.start;
            if let Some(s) = r.start {
                d.start = u(s);
            }
            match r.duration {
                Some(l) => d.end = d.start + u(l),
                None => d.end = d.start + length,
            }
        }
    }
}

impl Scenario {
    /// Whether runs of this scenario differ by more than their noise: a
    /// family to draw from, or changes of the robot.
    pub fn is_family(&self) -> bool {
        self.family.is_some() || !self.changes.is_empty()
    }

    /// The scenario run on noise stream `stream` plays: its family's member
    /// for that stream (the scenario itself when it declares none), with
    /// the changed robots of its `changes` resolved.
    pub fn member(&self, stream: u64) -> std::borrow::Cow<'_, Scenario> {
        if !self.is_family() {
            return std::borrow::Cow::Borrowed(self);
        }
        let mut m = self.clone();
        if let Some(f) = &self.family {
            f.draw(&mut m, stream);
        }
        m.family = None;
        m.changed = match &m.truth_arm {
            Some(arm) => {
                let mut now = arm.clone();
                self.changes
                    .iter()
                    .map(|c| {
                        now = c.apply(&now);
                        (c.at, now.clone())
                    })
                    .collect()
            }
            None => vec![],
        };
        std::borrow::Cow::Owned(m)
    }

    /// The samples at which the true robot changes, and their labels with
    /// the times (s).
    pub fn change_samples(&self) -> Vec<usize> {
        let dt = self.plant.dt;
        self.changes
            .iter()
            .map(|c| ((c.at / dt) - 1e-9).ceil().max(0.0) as usize)
            .collect()
    }

    /// Labels and times of the changes, for the metrics.
    pub fn change_labels(&self) -> Vec<(String, f64)> {
        self.changes.iter().map(|c| (c.label(), c.at)).collect()
    }
}
