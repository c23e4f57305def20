//! Decoded messages onto the detector's sampling grid (the policy is in
//! the module doc of `bag`).

use super::storage::Raw;
use super::{BagLog, BagSettings, FLOAT64_MULTI_ARRAY, JOINT_STATE, Stamps, cdr};
use crate::fields::FieldError;
use crate::logs::{Log, MAX_LOG_SAMPLES};
use std::path::PathBuf;

/// Samples missing between two segments.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gap {
    /// Time of the last sample before it (s after the bag's start).
    pub after: f64,
    /// Grid points without a sample.
    pub missing: usize,
}

/// One topic's decoded samples: time and values, row-major.
#[derive(Default)]
struct Series {
    t: Vec<i64>,
    values: Vec<f64>,
    /// The joint indices of the last message's names (reused while the
    /// names repeat, as they do).
    names: Vec<String>,
    index: Vec<usize>,
}

/// Collects a bag's messages, then aligns them.
pub struct Collector<'a> {
    s: &'a BagSettings,
    states: Series,
    commands: Series,
}

/// A decoded message: its time (ns), its row, and the field of each block
/// of one value per joint in the row.
type Decoded = (i64, Vec<f64>, &'static [&'static str]);

fn cdr_error(m: &Raw, t: i64, first: Option<i64>, e: cdr::CdrError) -> FieldError {
    FieldError::new(
        format!("{}, field {}", at(m.topic, t, first), e.field),
        format!("cannot be decoded: {}", e.message),
    )
}

/// `topic` at time `t` (ns), for messages.
fn at(topic: &str, t: i64, first: Option<i64>) -> String {
    let t0 = first.unwrap_or(t);
    format!("{topic} at {:.6} s (time {t} ns)", seconds(t - t0))
}

fn seconds(ns: i64) -> f64 {
    ns as f64 * 1e-9
}

impl<'a> Collector<'a> {
    pub fn new(s: &'a BagSettings) -> Self {
        Collector {
            s,
            states: Series::default(),
            commands: Series::default(),
        }
    }

    /// Decode and keep one stored message.
    pub fn message(&mut self, m: Raw) -> Result<(), FieldError> {
        let command = m.topic != self.s.topic;
        let wanted = match command {
            false => &[JOINT_STATE][..],
            true => &[JOINT_STATE, FLOAT64_MULTI_ARRAY][..],
        };
        if !wanted.contains(&m.kind) {
            return Err(FieldError::new(
                m.topic,
                format!("is of type `{}`, not {}", m.kind, wanted.join(" or ")),
            ));
        }
        let first = self.states.t.first().copied();
        let (t, row, labels) = match m.kind == FLOAT64_MULTI_ARRAY {
            true => self.float_array(&m, first)?,
            false => self.joint_state(&m, command, first)?,
        };
        let joints = &self.s.joints;
        let series = match command {
            true => &mut self.commands,
            false => &mut self.states,
        };
        push(series, m.topic, t, first, &row, joints, labels)
    }

    /// A Float64MultiArray command: its log time and data.
    fn float_array(&self, m: &Raw, first: Option<i64>) -> Result<Decoded, FieldError> {
        let t = m.log_time_ns;
        let data = cdr::float64_multi_array(m.data).map_err(|e| cdr_error(m, t, first, e))?;
        let n = self.s.joints.len();
        if data.len() != n {
            return Err(FieldError::new(
                format!("{}, field data", at(m.topic, t, first)),
                format!("has {} values; the {n} joints need one each", data.len()),
            ));
        }
        Ok((t, data, &["data"]))
    }

    /// A JointState: its time and the joints' fields this topic gives
    /// (positions and rates, and efforts unless a command topic does).
    fn joint_state(
        &mut self,
        m: &Raw,
        command: bool,
        first: Option<i64>,
    ) -> Result<Decoded, FieldError> {
        let js = cdr::joint_state(m.data).map_err(|e| cdr_error(m, m.log_time_ns, first, e))?;
        let t = match self.s.stamps {
            Stamps::Header => js.stamp_ns,
            Stamps::Log => m.log_time_ns,
        };
        let here = |field: &str| format!("{}, field {field}", at(m.topic, t, first));
        let joints = &self.s.joints;
        let with_effort = command || self.s.command_topic.is_none();
        let series = match command {
            true => &mut self.commands,
            false => &mut self.states,
        };
        if series.names != js.name {
            series.index =
                joint_index(&js.name, joints).map_err(|e| FieldError::new(here("name"), e))?;
            series.names = js.name.clone();
        }
        let labels: &'static [&'static str] = match (command, with_effort) {
            (true, _) => &["effort"],
            (false, true) => &["position", "velocity", "effort"],
            (false, false) => &["position", "velocity"],
        };
        let mut row = Vec::with_capacity(labels.len() * joints.len());
        for &field in labels {
            let v = match field {
                "position" => &js.position,
                "velocity" => &js.velocity,
                _ => &js.effort,
            };
            if v.len() != js.name.len() {
                let message = match (field, command, v.is_empty()) {
                    ("effort", false, true) => "is empty: the inputs are the joints' efforts (or a command topic's, if the settings name one)".to_string(),
                    _ => format!("has {} values for {} names", v.len(), js.name.len()),
                };
                return Err(FieldError::new(here(field), message));
            }
            row.extend(series.index.iter().map(|&i| v[i]));
        }
        Ok((t, row, labels))
    }

    /// The samples on the grid of period `dt`, cut at gaps.
    pub fn finish(self, dt: f64) -> Result<BagLog, FieldError> {
        let n = self.s.joints.len();
        let Some(&t0) = self.states.t.first() else {
            return Err(FieldError::new(
                &self.s.topic,
                "has no message in the bag (is the topic's name right?)",
            ));
        };
        if let (Some(topic), true) = (&self.s.command_topic, self.commands.t.is_empty()) {
            return Err(FieldError::new(
                topic,
                "has no message in the bag (is the topic's name right?)",
            ));
        }
        let width = match self.s.command_topic {
            Some(_) => 2 * n,
            None => 3 * n,
        };
        let period = dt * 1e9;
        let tol = self.s.tolerance * period;
        let phase = phase(&self.states.t, period);
        let mut out = Grid::new(n, dt);
        let mut cmd = 0usize;
        for (i, &t) in self.states.t.iter().enumerate() {
            let rel = (t - t0) as f64 - phase;
            let k = (rel / period).round();
            let off = rel - k * period;
            let here = || format!("{}, field time", at(&self.s.topic, t, Some(t0)));
            out.max_jitter = out.max_jitter.max(off.abs() * 1e-9);
            if off.abs() > tol {
                return Err(FieldError::new(
                    here(),
                    format!(
                        "is {:.3} ms from the {dt} s grid, beyond the tolerance of {:.3} ms",
                        off * 1e-6,
                        tol * 1e-6
                    ),
                ));
            }
            let row = &self.states.values[i * width..(i + 1) * width];
            let u = match self.s.command_topic {
                None => Some(&row[2 * n..]),
                Some(_) => held(&self.commands, &mut cmd, t, period + tol, tol, n),
            };
            out.push(k as u64, &row[..2 * n], u)
                .map_err(|m| FieldError::new(here(), m))?;
        }
        out.finish(
            &self.s.topic,
            t0 + phase.round() as i64,
            self.states.t.len(),
        )
    }
}

/// Where the grid lies relative to the first sample (ns): the mean
/// offset of the first 100 samples from a grid through the first, so
/// that the first sample's own jitter does not shift the grid for all.
fn phase(t: &[i64], period: f64) -> f64 {
    let first = &t[..t.len().min(100)];
    let offset = |&ti: &i64| {
        let rel = (ti - t[0]) as f64;
        rel - (rel / period).round() * period
    };
    first.iter().map(offset).sum::<f64>() / first.len() as f64
}

/// The newest command stamped at most `tol` after `t` and less than
/// `max_age` before it; `next` walks forward through the commands.
fn held<'v>(
    c: &'v Series,
    next: &mut usize,
    t: i64,
    max_age: f64,
    tol: f64,
    n: usize,
) -> Option<&'v [f64]> {
    while *next < c.t.len() && (c.t[*next] - t) as f64 <= tol {
        *next += 1;
    }
    let i = next.checked_sub(1)?;
    (((t - c.t[i]) as f64) < max_age).then(|| &c.values[i * n..(i + 1) * n])
}

/// Where each of `joints` is among a message's `names`.
fn joint_index(names: &[String], joints: &[String]) -> Result<Vec<usize>, String> {
    joints
        .iter()
        .map(|j| {
            names
                .iter()
                .position(|x| x == j)
                .ok_or_else(|| format!("has no joint `{j}` (it names {})", names.join(", ")))
        })
        .collect()
}

/// Append a decoded row (`labels[b]` names its b-th block of one value
/// per joint): time must go forward, values be finite.
fn push(
    s: &mut Series,
    topic: &str,
    t: i64,
    first: Option<i64>,
    row: &[f64],
    joints: &[String],
    labels: &[&str],
) -> Result<(), FieldError> {
    if let Some(&last) = s.t.last()
        && t <= last
    {
        return Err(FieldError::new(
            format!("{}, field time", at(topic, t, first)),
            match t == last {
                true => "is the same as the message before's: header stamps that do not advance are not filled in by the publisher; place messages at their log times instead".to_string(),
                false => format!(
                    "does not come after the message before ({} ms earlier)",
                    (last - t) as f64 * 1e-6
                ),
            },
        ));
    }
    if let Some(i) = row.iter().position(|v| !v.is_finite()) {
        let n = joints.len();
        return Err(FieldError::new(
            format!("{}, field {}", at(topic, t, first), labels[i / n]),
            format!("is {} for joint `{}`", row[i], joints[i % n]),
        ));
    }
    if s.t.len() >= MAX_LOG_SAMPLES {
        return Err(FieldError::new(
            topic,
            format!("has more than {MAX_LOG_SAMPLES} messages: refused"),
        ));
    }
    s.t.push(t);
    s.values.extend_from_slice(row);
    Ok(())
}

/// Samples placed on the grid, in segments.
struct Grid {
    n: usize,
    dt: f64,
    segments: Vec<Log>,
    gaps: Vec<super::Gap>,
    start: u64,
    /// The last grid point with a sample, and with a message.
    last: Option<u64>,
    seen: Option<u64>,
    y: Vec<f64>,
    u: Vec<f64>,
    max_jitter: f64,
}

impl Grid {
    fn new(n: usize, dt: f64) -> Self {
        Grid {
            n,
            dt,
            segments: Vec::new(),
            gaps: Vec::new(),
            start: 0,
            last: None,
            seen: None,
            y: Vec::new(),
            u: Vec::new(),
            max_jitter: 0.0,
        }
    }

    /// Sample `k`; without inputs it is missing (a gap).
    fn push(&mut self, k: u64, y: &[f64], u: Option<&[f64]>) -> Result<(), String> {
        if self.seen == Some(k) {
            return Err("is a second message for one grid point (two within one period)".into());
        }
        self.seen = Some(k);
        let Some(u) = u else {
            return Ok(());
        };
        if self.last.is_none_or(|last| k != last + 1) {
            if let Some(last) = self.last {
                self.cut();
                self.gaps.push(super::Gap {
                    after: last as f64 * self.dt,
                    missing: (k - last - 1) as usize,
                });
            }
            self.start = k;
        }
        self.y.extend_from_slice(y);
        self.u.extend_from_slice(u);
        self.last = Some(k);
        Ok(())
    }

    fn cut(&mut self) {
        if self.y.is_empty() {
            return;
        }
        let (y, u) = (std::mem::take(&mut self.y), std::mem::take(&mut self.u));
        let t0 = self.start as f64 * self.dt;
        let log = Log::from_samples(t0, self.dt, y, u, 2 * self.n, self.n)
            .expect("finite, whole samples");
        self.segments.push(log);
    }

    fn finish(mut self, topic: &str, start_ns: i64, messages: usize) -> Result<BagLog, FieldError> {
        self.cut();
        if self.segments.is_empty() {
            return Err(FieldError::new(
                topic,
                "has no sample with a command: every joint state is more than a period from the newest command",
            ));
        }
        Ok(BagLog {
            path: PathBuf::new(),
            start_ns,
            segments: self.segments,
            gaps: self.gaps,
            messages,
            max_jitter: self.max_jitter,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: i64 = 10_000_000;

    /// Joint states of joints a and b at `stamps` (ns), sample i's values i.
    fn collect(s: &BagSettings, stamps: &[i64]) -> Result<BagLog, FieldError> {
        let mut c = Collector::new(s);
        for (i, &t) in stamps.iter().enumerate() {
            let v = i as f64;
            let m = cdr::JointState {
                stamp_ns: t,
                name: vec!["b".into(), "a".into()],
                position: vec![-v, v],
                velocity: vec![0.5, 0.25],
                effort: vec![2.0, 1.0],
            };
            let data = cdr::encode_joint_state(&m, "base");
            c.message(Raw {
                topic: "/joint_states",
                kind: JOINT_STATE,
                log_time_ns: t,
                data: &data,
            })?;
        }
        c.finish(0.01)
    }

    #[test]
    fn samples_land_on_the_grid_and_gaps_cut_segments() {
        let s = BagSettings::for_joints(&["a", "b"]);
        // Grid points 0, 1, 2, then 6, 7: jittered by up to 2 ms.
        let stamps = [
            0,
            DT + 2_000_000,
            2 * DT - 1_000_000,
            6 * DT,
            7 * DT + 500_000,
        ];
        let bag = collect(&s, &stamps).unwrap();
        assert_eq!(bag.segments.len(), 2);
        assert_eq!(
            bag.gaps,
            [Gap {
                after: 0.02,
                missing: 3
            }]
        );
        let (first, second) = (&bag.segments[0], &bag.segments[1]);
        assert_eq!((first.len(), second.len(), second.t0), (3, 2, 0.06));
        // y = [q_a, q_b, dq_a, dq_b], u = [τ_a, τ_b], matched by name.
        assert_eq!(first.y(1), [1.0, -1.0, 0.25, 0.5]);
        assert_eq!(second.u(0), [1.0, 2.0]);
        // The grid lies at the mean offset of the first samples, 0.3 ms:
        // the largest distance from it is 2 - 0.3 ms.
        assert!(
            (bag.max_jitter - 1.7e-3).abs() < 1e-12,
            "{}",
            bag.max_jitter
        );
    }

    #[test]
    fn a_command_topic_is_held_and_its_fields_named() {
        let s = BagSettings {
            command_topic: Some("/cmd".into()),
            ..BagSettings::for_joints(&["a", "b"])
        };
        let state = |t: i64| cdr::JointState {
            stamp_ns: t,
            name: vec!["a".into(), "b".into()],
            position: vec![0.0, 0.0],
            velocity: vec![0.0, 0.0],
            effort: vec![],
        };
        let command = |t: i64, effort: Vec<f64>| cdr::JointState {
            stamp_ns: t,
            name: vec!["b".into(), "a".into()],
            position: vec![],
            velocity: vec![],
            effort,
        };
        let feed = |msgs: &[(&str, cdr::JointState)]| {
            let mut c = Collector::new(&s);
            for (topic, m) in msgs {
                let data = cdr::encode_joint_state(m, "");
                c.message(Raw {
                    topic,
                    kind: JOINT_STATE,
                    log_time_ns: m.stamp_ns,
                    data: &data,
                })?;
            }
            c.finish(0.01)
        };
        // Commands at 0 and 1.5 periods: sample 1 holds the first, sample 2
        // takes the second; sample 3 has none younger than a period and
        // a quarter (a gap), sample 4 a new one.
        let bag = feed(&[
            ("/cmd", command(0, vec![2.0, 1.0])),
            ("/joint_states", state(0)),
            ("/joint_states", state(DT)),
            ("/cmd", command(DT + DT / 2, vec![4.0, 3.0])),
            ("/joint_states", state(2 * DT)),
            ("/joint_states", state(3 * DT)),
            ("/cmd", command(4 * DT, vec![6.0, 5.0])),
            ("/joint_states", state(4 * DT)),
        ])
        .unwrap();
        let u: Vec<&[f64]> = (0..3).map(|k| bag.segments[0].u(k)).collect();
        assert_eq!(u, [[1.0, 2.0], [1.0, 2.0], [3.0, 4.0]]);
        assert_eq!(
            bag.gaps,
            [Gap {
                after: 0.02,
                missing: 1
            }]
        );
        assert_eq!(bag.segments[1].u(0), [5.0, 6.0]);
        let e = feed(&[("/cmd", command(0, vec![f64::NAN, 1.0]))]).unwrap_err();
        assert!(
            e.field.ends_with("field effort") && e.message.contains("`b`"),
            "{e}"
        );
    }

    #[test]
    fn off_grid_repeated_and_backward_stamps_are_refused() {
        let s = BagSettings::for_joints(&["a", "b"]);
        // Ten samples on the grid, then the one that breaks a rule.
        let with = |tail: &[i64]| -> Vec<i64> {
            (0..10)
                .map(|k| k * DT)
                .chain(tail.iter().copied())
                .collect()
        };
        let cases: [(Vec<i64>, &str); 4] = [
            (with(&[10 * DT + 3_000_000]), "beyond the tolerance"),
            (with(&[9 * DT]), "header stamps that do not advance"),
            (with(&[9 * DT - 1]), "does not come after"),
            // Both within the tolerance of grid point 10, and 4 ms apart.
            (
                with(&[10 * DT - 2_000_000, 10 * DT + 2_000_000]),
                "a second message for one grid point",
            ),
        ];
        for (stamps, needle) in cases {
            let e = collect(&s, &stamps).unwrap_err();
            assert!(e.message.contains(needle), "{needle}: {e}");
            assert!(e.field.starts_with("/joint_states at 0."), "{e}");
        }
        let wide = BagSettings {
            tolerance: 0.4,
            ..s
        };
        assert!(collect(&wide, &with(&[10 * DT + 3_000_000])).is_ok());
    }
}
