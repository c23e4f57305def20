//! The run machinery that calibration and evaluation share: residual
//! generators fed with the runs of a scenario or with recorded logs
//! ([`Data`], [`drive_scenario`]), calibrated detectors ([`Calibrated`]) as
//! detector cores, and the held-out runs that check a budget. Calibration
//! (`calibrate.rs`) fits thresholds on what this drives; evaluation
//! (`monte_carlo.rs`) scores it.

use super::{EvalError, EvaluationSettings, RunId, in_run_order, scenario_name};
use crate::detection::budget::within_budget;
use crate::detection::budget::{Gumbel, MeasuredRate, TailCheck};
use crate::detection::{
    AlarmRule, CoreParts, DetectorCore, DetectorFile, GeneratorSet, IsolationSettings, Provenance,
    Signatures, Standardizer, TestCalibration, TestSettings,
};
use crate::detection::{Alarms, Detector};
use crate::logs::Log;
use crate::metrics::{Aggregate, RunAccumulator, SampleContext};
use crate::observer::{GeneratorConfig, Measurement};
use crate::scenario::{ChangeSpec, FamilySpec, Run, Sample, Scenario};

/// The false-alarm rates a detector showed on held-out fault-free runs.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HeldOut {
    /// Alarm starts in fault- and disturbance-free time.
    pub false_alarms: MeasuredRate,
    /// Alarm starts per minute of disturbed time.
    pub disturbance_alarms_per_min: f64,
    /// Disturbed time observed (h).
    pub disturbance_hours: f64,
}

/// One set of thresholds of a calibrated detector.
#[derive(Debug, Clone, PartialEq)]
pub struct BudgetRule {
    /// The budget (per hour) it was set for, if any.
    pub rate: Option<f64>,
    /// The t_β it uses instead, for a band.
    pub t_beta: Option<f64>,
    /// Thresholds and hysteresis.
    pub rule: AlarmRule,
}

/// A calibrated detector: everything a [`DetectorCore`] needs, for each
/// budget, and what the calibration measured.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibrated {
    /// Name.
    pub name: String,
    /// Its generators, residuals concatenated in this order.
    pub generators: Vec<GeneratorConfig>,
    /// Test settings.
    pub test: TestSettings,
    /// Isolation settings.
    pub isolation: IsolationSettings,
    /// The test's calibration.
    pub calibration: TestCalibration,
    /// Standardisation of the residuals.
    pub standardizer: Standardizer,
    /// Signatures of the hypotheses.
    pub signatures: Option<Signatures>,
    /// Samples without alarms at the start of a run.
    pub settle: usize,
    /// Sampling period (s).
    pub dt: f64,
    /// Sensors read.
    pub sensors: usize,
    /// Inputs read.
    pub inputs: usize,
    /// Per channel: the Gumbel fit of the block maxima.
    pub fits: Vec<Option<Gumbel>>,
    /// Per channel: how well that fit holds.
    pub tail_checks: Vec<Option<TailCheck>>,
    /// Per rule: whether its held-out rate is consistent with its budget
    /// ([`crate::detection::budget::within_budget`]; none without held-out
    /// runs or a budget).
    pub budget_held: Vec<Option<bool>>,
    /// One set of thresholds per budget (or t_β).
    pub rules: Vec<BudgetRule>,
    /// Thresholds of the ROC rates, tracked for detection only.
    pub roc: Vec<(f64, AlarmRule)>,
    /// Per rule: held-out rates (empty when there were no held-out runs).
    pub held_out: Vec<HeldOut>,
    /// Per ROC rate: the held-out false-alarm rate.
    pub roc_held_out: Vec<MeasuredRate>,
    /// Where the calibration data came from.
    pub source: String,
    /// Fault-free time the thresholds were fitted on (h).
    pub hours: f64,
    /// The fraction of the budget the thresholds aimed at.
    pub safety: f64,
    /// Whether that was short of 10 / the smallest budget.
    pub extrapolated: bool,
    /// Per channel: lag-1 autocorrelation after prewhitening.
    pub lag1_after: Vec<f64>,
    /// The family the calibration runs were drawn from.
    pub family: Option<FamilySpec>,
    /// The changes of the true robot in them.
    pub changes: Vec<ChangeSpec>,
    /// Notes on the calibration.
    pub notes: Vec<String>,
}

impl Calibrated {
    /// One line of what was calibrated: test, channels, generators, the
    /// data (`context`: what it was calibrated on) and the held-out false
    /// alarms.
    pub fn summary(&self, context: &str) -> String {
        let held = self
            .held_out
            .first()
            .map(|h| {
                let f = &h.false_alarms;
                format!(
                    "held-out false alarms {:.2} per hour [95 % upper bound {:.2}] over {:.2} h",
                    f.per_hour, f.upper_95_per_hour, f.hours
                )
            })
            .unwrap_or_else(|| "no held-out runs".into());
        let names: Vec<_> = self.generators.iter().map(|g| g.name()).collect();
        format!(
            "{} on {} channel(s) of {}, calibrated on {context} ({:.2} h{}); {held}",
            self.test.label(),
            self.standardizer.len(),
            names.join(" + "),
            self.hours,
            if self.extrapolated {
                ", extrapolated"
            } else {
                ""
            }
        )
    }

    /// The core's parts with the thresholds of `rules` (and, with `roc`,
    /// the ROC levels).
    pub fn parts(&self, rules: &[usize], roc: bool) -> CoreParts {
        CoreParts {
            test: self.test.clone(),
            calibration: self.calibration.clone(),
            standardizer: self.standardizer.clone(),
            rules: rules.iter().map(|&r| self.rules[r].rule.clone()).collect(),
            levels: if roc {
                self.roc.iter().map(|(_, r)| r.clone()).collect()
            } else {
                vec![]
            },
            signatures: self.signatures.clone(),
            isolation: self.isolation,
            settle: self.settle,
            model_channels: crate::detection::detector::model_channels(&self.generators),
        }
    }

    /// The detector file of `rule`; refused for a generator that has no
    /// file form (an EKF on a URDF arm).
    pub fn file(&self, rule: usize) -> Result<DetectorFile, crate::fields::FieldError> {
        let r = &self.rules[rule];
        Ok(DetectorFile {
            name: self.name.clone(),
            dt: self.dt,
            sensors: self.sensors,
            inputs: self.inputs,
            generators: self
                .generators
                .iter()
                .map(GeneratorConfig::record)
                .collect::<Result<_, _>>()?,
            test: self.test.clone(),
            calibration: self.calibration.clone(),
            standardizer: self.standardizer.clone(),
            rule: r.rule.clone(),
            signatures: self.signatures.clone(),
            isolation: self.isolation,
            settle: self.settle,
            provenance: Provenance {
                source: self.source.clone(),
                false_alarm_rate_per_hour: r.rate,
                t_beta: r.t_beta,
                calibration_hours: self.hours,
                // Recorded when not the default, so that a rebuild aims
                // its thresholds where this calibration did.
                safety: (self.safety != super::CalibrationSettings::default().safety)
                    .then_some(self.safety),
                extrapolated: self.extrapolated,
                fits: self.fits.clone(),
                tail_checks: self.tail_checks.clone(),
                budget_held: self.budget_held.get(rule).copied().flatten(),
                held_out: self.held_out.get(rule).map(|h| h.false_alarms),
                lag1_before: self.standardizer.lag1_before(),
                lag1_after: self.lag1_after.clone(),
                family: self.family.clone(),
                changes: self.changes.clone(),
                notes: self.notes.clone(),
            },
        })
    }

    /// Read the detector file at `path` ([`from_file`](Self::from_file)).
    pub fn load(path: &std::path::Path) -> Result<Calibrated, crate::files::FileError> {
        let file = DetectorFile::load(path)?;
        Calibrated::from_file(&file)
            .map_err(|source| crate::files::FileError::invalid(path, source))
    }

    /// A calibrated detector from a detector file's content: one rule,
    /// its recorded held-out rate, no ROC levels.
    pub fn from_file(file: &DetectorFile) -> Result<Calibrated, crate::fields::FieldError> {
        let p = &file.provenance;
        Ok(Calibrated {
            name: file.name.clone(),
            generators: file.generator_configs()?,
            test: file.test.clone(),
            isolation: file.isolation,
            calibration: file.parts().calibration,
            standardizer: file.standardizer.clone().restored(),
            signatures: file.signatures.clone(),
            settle: file.settle,
            dt: file.dt,
            sensors: file.sensors,
            inputs: file.inputs,
            fits: p.fits.clone(),
            tail_checks: p.tail_checks.clone(),
            safety: p
                .safety
                .unwrap_or(super::CalibrationSettings::default().safety),
            budget_held: vec![p.budget_held],
            rules: vec![BudgetRule {
                rate: p.false_alarm_rate_per_hour,
                t_beta: p.t_beta,
                rule: file.rule.clone(),
            }],
            roc: vec![],
            held_out: p
                .held_out
                .map(|h| HeldOut {
                    false_alarms: h,
                    disturbance_alarms_per_min: 0.0,
                    disturbance_hours: 0.0,
                })
                .into_iter()
                .collect(),
            roc_held_out: vec![],
            source: p.source.clone(),
            hours: p.calibration_hours,
            extrapolated: p.extrapolated,
            lag1_after: p.lag1_after.clone(),
            family: p.family.clone(),
            changes: p.changes.clone(),
            notes: p.notes.clone(),
        })
    }
}

/// Where each generator's residuals sit in the concatenation of all.
pub(crate) fn offsets(gens: &[GeneratorConfig]) -> Vec<(usize, usize)> {
    let mut at = 0;
    gens.iter()
        .map(|g| {
            let o = (at, g.n_residuals());
            at += g.n_residuals();
            o
        })
        .collect()
}

/// Copy a plan's residuals out of the concatenation of all generators'.
pub(crate) fn gather(all: &[f64], offs: &[(usize, usize)], which: &[usize], out: &mut Vec<f64>) {
    out.clear();
    for &g in which {
        let (at, n) = offs[g];
        out.extend_from_slice(&all[at..at + n]);
    }
}

/// What one pass sees per sample.
pub(crate) struct Feed<'a> {
    pub k: usize,
    pub t: f64,
    pub y: &'a [f64],
    pub u: &'a [f64],
    pub truth: Option<&'a [f64]>,
    pub disturbed: bool,
}

/// Feed the samples of one scenario run (the first `limit`, if given).
pub(crate) fn drive_scenario(
    sc: &Scenario,
    run: RunId,
    limit: Option<usize>,
    mut f: impl FnMut(&Feed<'_>) -> Result<(), EvalError>,
) -> Result<(), EvalError> {
    let name = scenario_name(sc);
    let n = limit.unwrap_or(usize::MAX);
    // The run's member of the scenario's family: its disturbances are the
    // ones that act.
    let member = sc.member(run.stream());
    let disturbances = member.disturbances.clone();
    let mut source = Run::of(member, run.stream());
    let mut s = Sample::empty();
    for k in 0..n {
        match source.next_into(&mut s) {
            None => break,
            Some(Err(source)) => {
                return Err(EvalError::Simulation {
                    scenario: name.clone(),
                    run,
                    source,
                });
            }
            Some(Ok(())) => {}
        }
        let disturbed = disturbances.iter().any(|d| d.active(s.t));
        f(&Feed {
            k,
            t: s.t,
            y: s.y.as_slice(),
            u: s.u.as_slice(),
            truth: Some(s.x.as_slice()),
            disturbed,
        })?;
    }
    Ok(())
}

/// Feed a recorded log (the first `limit` samples, if given), with `y`
/// shifted by `add` from sample `from` on.
pub(super) fn drive_log(
    log: &Log,
    limit: Option<usize>,
    add: Option<(usize, usize, f64)>,
    mut f: impl FnMut(&Feed<'_>) -> Result<(), EvalError>,
) -> Result<(), EvalError> {
    let n = limit.unwrap_or(usize::MAX).min(log.len());
    let mut y = vec![0.0; log.sensors];
    for k in 0..n {
        y.copy_from_slice(log.y(k));
        if let Some((sensor, from, size)) = add
            && k >= from
        {
            y[sensor] += size;
        }
        f(&Feed {
            k,
            t: log.t0 + k as f64 * log.dt,
            y: &y,
            u: log.u(k),
            truth: None,
            disturbed: false,
        })?;
    }
    Ok(())
}

/// A generator's residual was not finite.
pub(super) fn non_finite(
    gens: &[GeneratorConfig],
    offs: &[(usize, usize)],
    r: &[f64],
    scenario: &str,
    t: f64,
) -> EvalError {
    let g = offs
        .iter()
        .position(|(at, n)| r[*at..at + n].iter().any(|v| !v.is_finite()))
        .unwrap_or(0);
    EvalError::NonFinite {
        name: gens[g].name().to_string(),
        scenario: scenario.to_string(),
        time: t,
    }
}

/// The calibration data.
pub(super) enum Data<'a> {
    Scenario(&'a Scenario),
    Logs(&'a [Log]),
}

impl Data<'_> {
    pub(super) fn name(&self) -> String {
        match self {
            Data::Scenario(sc) => scenario_name(sc),
            Data::Logs(l) => l
                .first()
                .map(|l| l.path.display().to_string())
                .unwrap_or_default(),
        }
    }

    /// Feed run `i` of a pass (a scenario run on that pass's streams, or log i).
    pub(super) fn drive(
        &self,
        run: RunId,
        f: impl FnMut(&Feed<'_>) -> Result<(), EvalError>,
    ) -> Result<(), EvalError> {
        match self {
            Data::Scenario(sc) => drive_scenario(sc, run, None, f),
            Data::Logs(logs) => {
                let i = match run {
                    RunId::Calibration(i) | RunId::Threshold(i) => i as usize,
                    _ => 0,
                };
                drive_log(&logs[i], None, None, f)
            }
        }
    }
}

/// Run the residual generators over one run of `data`, handing every
/// sample's concatenated residuals to `f` (after checking they are finite).
pub(super) fn residuals(
    data: &Data<'_>,
    gens: &[GeneratorConfig],
    run: RunId,
    mut f: impl FnMut(&Feed<'_>, &[f64]),
) -> Result<(), EvalError> {
    let mut set = GeneratorSet::new(gens);
    let offs = offsets(gens);
    let name = data.name();
    data.drive(run, |s| {
        let r = set.step(&Measurement {
            y: s.y,
            u: s.u,
            truth: s.truth,
        });
        if r.iter().any(|v| !v.is_finite()) {
            return Err(non_finite(gens, &offs, r, &name, s.t));
        }
        f(s, r);
        Ok(())
    })
}

/// A detector core of calibrated detector `c`'s `rules`.
pub(crate) fn core_of(
    c: &Calibrated,
    rules: &[usize],
    roc: bool,
) -> Result<DetectorCore, EvalError> {
    DetectorCore::new(c.parts(rules, roc)).map_err(|message| EvalError::Calibration {
        name: c.name.clone(),
        message,
    })
}

/// How a detector is run: on residuals shared with others, or with its own
/// generators (when it accommodates diagnosed faults, its generators see
/// corrected measurements, so each set of thresholds needs its own).
pub(super) enum Engine {
    Shared {
        core: Box<DetectorCore>,
        gens: Vec<usize>,
    },
    Private(Box<Detector>),
}

/// A calibrated detector's sets of thresholds during a run.
pub(super) struct Member {
    /// Which calibrated detector.
    pub(super) det: usize,
    /// Which of its rules, one per decider.
    pub(super) rules: Vec<usize>,
    pub(super) engine: Engine,
    pub(super) buf: Vec<f64>,
}

impl Member {
    pub(super) fn step(&mut self, all: &[f64], offs: &[(usize, usize)], m: &Measurement<'_>) {
        match &mut self.engine {
            Engine::Shared { core, gens } => {
                gather(all, offs, gens, &mut self.buf);
                core.step(&self.buf);
            }
            Engine::Private(d) => {
                d.step(m);
            }
        }
    }

    pub(super) fn core(&self) -> &DetectorCore {
        match &self.engine {
            Engine::Shared { core, .. } => core,
            Engine::Private(d) => d.core(),
        }
    }

    pub(super) fn residuals(&self) -> &[f64] {
        match &self.engine {
            Engine::Shared { .. } => &self.buf,
            Engine::Private(d) => d.residuals(),
        }
    }

    pub(super) fn restarts(&self, shared: &GeneratorSet) -> u64 {
        match &self.engine {
            Engine::Shared { .. } => shared.restarts(),
            Engine::Private(d) => d.restarts(),
        }
    }
}

/// The distinct generators of several detectors, and each detector's
/// indices into them.
pub(super) fn union(cal: &[Calibrated]) -> (Vec<GeneratorConfig>, Vec<Vec<usize>>) {
    let mut all: Vec<GeneratorConfig> = Vec::new();
    let idx = cal
        .iter()
        .map(|c| {
            c.generators
                .iter()
                .map(|g| match all.iter().position(|a| a == g) {
                    Some(i) => i,
                    None => {
                        all.push(g.clone());
                        all.len() - 1
                    }
                })
                .collect()
        })
        .collect();
    (all, idx)
}

/// The members running every (detector, rule): a shared core with one
/// decider per rule, or a private detector per rule when it accommodates.
/// The ROC levels ride on each detector's rule 0.
pub(super) fn members(
    cal: &[Calibrated],
    idx: &[Vec<usize>],
    roc: bool,
) -> Result<Vec<Member>, EvalError> {
    let mut out = Vec::new();
    for (i, c) in cal.iter().enumerate() {
        let all: Vec<usize> = (0..c.rules.len()).collect();
        if c.isolation.accommodate {
            for &rule in &all {
                let core = core_of(c, &[rule], roc && rule == 0)?;
                out.push(Member {
                    det: i,
                    rules: vec![rule],
                    engine: Engine::Private(Box::new(Detector::new(&c.generators, core, c.dt))),
                    buf: Vec::new(),
                });
            }
        } else {
            out.push(Member {
                det: i,
                rules: all.clone(),
                engine: Engine::Shared {
                    core: Box::new(core_of(c, &all, roc)?),
                    gens: idx[i].clone(),
                },
                buf: Vec::new(),
            });
        }
    }
    Ok(out)
}

/// (detector, rule) of each decider of `ms`, in order: the slots results
/// are collected in.
pub(super) fn slots(ms: &[Member]) -> Vec<(usize, usize)> {
    ms.iter()
        .flat_map(|m| m.rules.iter().map(move |&r| (m.det, r)))
        .collect()
}

/// Run one scenario run through every member; `each(slot, feed, alarms,
/// residuals, core, first)` is called per sample and decider, `first`
/// saying whether the decider is its detector's rule 0 (which carries the
/// ROC levels).
pub(super) fn run_members(
    sc: &Scenario,
    run: RunId,
    gens: &[GeneratorConfig],
    ms: &mut [Member],
    mut each: impl FnMut(usize, &Feed<'_>, &Alarms, &[f64], &DetectorCore, bool),
) -> Result<GeneratorSet, EvalError> {
    let mut shared = GeneratorSet::new(gens);
    let offs = offsets(gens);
    let name = scenario_name(sc);
    drive_scenario(sc, run, None, |f| {
        let m = Measurement {
            y: f.y,
            u: f.u,
            truth: f.truth,
        };
        let all = shared.step(&m);
        if all.iter().any(|v| !v.is_finite()) {
            let g = offs
                .iter()
                .position(|(at, n)| all[*at..at + n].iter().any(|v| !v.is_finite()))
                .unwrap_or(0);
            return Err(EvalError::NonFinite {
                name: gens[g].name().to_string(),
                scenario: name.clone(),
                time: f.t,
            });
        }
        let mut slot = 0;
        for member in ms.iter_mut() {
            member.step(all, &offs, &m);
            let member = &*member;
            let r = member.residuals();
            if r.iter().any(|v| !v.is_finite()) {
                return Err(EvalError::NonFinite {
                    name: format!("the generators of detector {}", member.det),
                    scenario: name.clone(),
                    time: f.t,
                });
            }
            let core = member.core();
            for (d, &rule) in member.rules.iter().enumerate() {
                each(slot, f, core.output_of(d), r, core, rule == 0);
                slot += 1;
            }
        }
        Ok(())
    })?;
    Ok(shared)
}

/// Held-out fault-free runs: every detector's false-alarm rate at every
/// rule and ROC level.
pub(crate) fn held_out(
    clean: &Scenario,
    cal: &mut [Calibrated],
    s: &EvaluationSettings,
    runs: usize,
    tick: &(dyn Fn() + Sync),
) -> Result<(), EvalError> {
    let (gens, idx) = union(cal);
    let dt = clean.plant.dt;
    let settle = super::settle_samples(s, dt);
    let horizon = (s.horizon / dt).round() as usize;
    let sensors = gens.first().map_or(0, GeneratorConfig::n_outputs);
    let slots = slots(&members(cal, &idx, true)?);
    let shape: Vec<(usize, usize)> = slots
        .iter()
        .map(|&(i, rule)| {
            let l = if rule == 0 { cal[i].roc.len() } else { 0 };
            (cal[i].standardizer.len(), l)
        })
        .collect();
    let mut total: Vec<Option<(Aggregate, Vec<Aggregate>)>> = slots.iter().map(|_| None).collect();
    in_run_order(
        runs as u64,
        |i| {
            let mut ms = members(cal, &idx, true)?;
            let mut accs: Vec<(RunAccumulator, Vec<RunAccumulator>)> = shape
                .iter()
                .map(|&(c, l)| {
                    let acc = || RunAccumulator::new(c, sensors, &[], 0, settle, horizon);
                    (acc(), (0..l).map(|_| acc()).collect())
                })
                .collect();
            let mut ctx = SampleContext::new(&[], &[], settle, horizon);
            run_members(
                clean,
                RunId::HeldOut(i),
                &gens,
                &mut ms,
                |j, f, a, _, core, first| {
                    if j == 0 {
                        ctx.set(f.k, f.disturbed, |_| false);
                    }
                    let (main, levels) = &mut accs[j];
                    main.observe(&ctx, a.starts, a.episode, None, None);
                    if first {
                        for (l, acc) in levels.iter_mut().enumerate() {
                            acc.observe(&ctx, core.level_starts(l), false, None, None);
                        }
                    }
                },
            )?;
            tick();
            Ok(accs
                .into_iter()
                .map(|(a, l)| {
                    (
                        a.finish(&ctx),
                        l.into_iter().map(|x| x.finish(&ctx)).collect(),
                    )
                })
                .collect::<Vec<(Aggregate, Vec<Aggregate>)>>())
        },
        |run| {
            for (t, (main, levels)) in total.iter_mut().zip(run) {
                *t = Some(match t.take() {
                    None => (main, levels),
                    Some((m0, l0)) => (
                        m0.merge(main),
                        l0.into_iter()
                            .zip(levels)
                            .map(|(a, b)| a.merge(b))
                            .collect(),
                    ),
                });
            }
        },
    )?;
    let rate = |a: &Aggregate| HeldOut {
        false_alarms: MeasuredRate::new(a.ff_starts, a.ff_samples as f64 * dt),
        disturbance_alarms_per_min: if a.dist_samples > 0 {
            a.dist_starts as f64 / (a.dist_samples as f64 * dt / 60.0)
        } else {
            0.0
        },
        disturbance_hours: a.dist_samples as f64 * dt / 3600.0,
    };
    for c in cal.iter_mut() {
        c.held_out = vec![rate(&Aggregate::empty(0)); c.rules.len()];
    }
    for (&(i, rule), t) in slots.iter().zip(&total) {
        let Some((main, levels)) = t else { continue };
        let c = &mut cal[i];
        c.held_out[rule] = rate(main);
        if rule == 0 {
            c.roc_held_out = levels.iter().map(|a| rate(a).false_alarms).collect();
        }
    }
    for c in cal.iter_mut() {
        c.budget_held = c
            .rules
            .iter()
            .zip(&c.held_out)
            .map(|(r, h)| {
                let f = &h.false_alarms;
                r.rate
                    .filter(|_| f.hours > 0.0)
                    .map(|b| within_budget(f.alarms, f.hours, b))
            })
            .collect();
    }
    Ok(())
}
