//! Held-out and Monte Carlo runs of calibrated detectors.

use super::drive::{Calibrated, HeldOut, members, run_members, slots, union};
use super::{EvalError, EvaluationSettings, RunId, fault_windows, in_run_order, scenario_name};
use crate::detection::budget::MeasuredRate;
use crate::detection::{Episode, EpisodeTracker, Interval, IntervalTracker};
use crate::metrics::{Aggregate, FaultWindow, RunAccumulator, SampleContext, Summary};
use crate::observer::GeneratorConfig;
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};

/// Run 0's residuals, statistics, thresholds and alarms, for figures and CSV.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trace {
    /// Time (s).
    pub t: Vec<f64>,
    /// Residuals per sample.
    pub r: Vec<Vec<f64>>,
    /// Statistics per sample.
    pub statistic: Vec<Vec<f64>>,
    /// Thresholds per channel.
    pub threshold: Vec<f64>,
    /// Alarms per sample.
    pub alarm: Vec<Vec<bool>>,
    /// Diagnoses made during the run: (time, sensor, size).
    pub diagnoses: Vec<(f64, Option<usize>, f64)>,
}

impl Trace {
    /// Write as CSV: t, r1.., stat1.., alarm1.. (the thresholds are constant
    /// and named in the header as `stat<i>(h=<threshold>)`).
    pub fn write_csv_to(&self, w: &mut dyn std::io::Write) -> std::io::Result<()> {
        let c = self.r.first().map_or(0, Vec::len);
        let mut head = vec!["t".to_string()];
        head.extend((1..=c).map(|i| format!("r{i}")));
        head.extend((1..=c).map(|i| format!("stat{i}")));
        head.extend((1..=c).map(|i| format!("alarm{i}")));
        writeln!(w, "{}", head.join(","))?;
        for k in 0..self.t.len() {
            write!(w, "{}", self.t[k])?;
            for v in self.r[k].iter().chain(&self.statistic[k]) {
                write!(w, ",{v}")?;
            }
            for a in &self.alarm[k] {
                write!(w, ",{}", u8::from(*a))?;
            }
            writeln!(w)?;
        }
        Ok(())
    }
}

/// An alarm interval of one Monte Carlo run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AlarmInterval {
    /// Run index.
    pub run: u64,
    /// The interval.
    pub interval: Interval,
}

/// The time of sample k, rounded to a nanosecond so that 15.79 is not
/// written 15.790000000000001 (t0 + k·dt in floating point).
fn sample_time(t0: f64, k: usize, dt: f64) -> f64 {
    ((t0 + k as f64 * dt) * 1e9).round() / 1e9
}

/// Write alarm intervals as CSV (`run,start,end,residual,sensor,size`;
/// times in s, residual and sensor 1-based, empty where unknown).
pub fn write_intervals_csv(
    w: &mut dyn std::io::Write,
    intervals: &[AlarmInterval],
    dt: f64,
    t0: f64,
    with_run: bool,
) -> std::io::Result<()> {
    if with_run {
        writeln!(w, "run,start,end,residual,sensor,size")?;
    } else {
        writeln!(w, "start,end,residual,sensor,size")?;
    }
    for a in intervals {
        let iv = &a.interval;
        if with_run {
            write!(w, "{},", a.run)?;
        }
        let end = iv
            .end
            .map(|e| format!("{}", sample_time(t0, e, dt)))
            .unwrap_or_default();
        let sensor = iv.sensor.map(|s| (s + 1).to_string()).unwrap_or_default();
        let size = iv.size.map(|s| s.to_string()).unwrap_or_default();
        writeln!(
            w,
            "{},{end},{},{sensor},{size}",
            sample_time(t0, iv.start, dt),
            iv.channel + 1
        )?;
    }
    Ok(())
}

/// An alarm episode of one Monte Carlo run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunEpisode {
    /// Run index.
    pub run: u64,
    /// The episode.
    pub episode: Episode,
}

/// Write alarm episodes as CSV (`run,start,end,sensor,size,diagnosis,channels`;
/// times in s, sensor 1-based; diagnosis `sensor`, `model change`, `none`
/// (no hypothesis explained it) or empty (not diagnosed before the end);
/// channels the residuals that alarmed, `r1 r3`).
pub fn write_episodes_csv(
    w: &mut dyn std::io::Write,
    episodes: &[RunEpisode],
    dt: f64,
    t0: f64,
    with_run: bool,
) -> std::io::Result<()> {
    if with_run {
        write!(w, "run,")?;
    }
    writeln!(w, "{EPISODES_HEADER}")?;
    for e in episodes {
        if with_run {
            write!(w, "{},", e.run)?;
        }
        write_episode_row(w, &e.episode, dt, t0)?;
    }
    Ok(())
}

/// The header of [`write_episodes_csv`] (without its run column).
pub(crate) const EPISODES_HEADER: &str = "start,end,sensor,size,diagnosis,channels";

/// One episode as a row of [`write_episodes_csv`] (without its run).
pub fn write_episode_row(
    w: &mut dyn std::io::Write,
    ep: &Episode,
    dt: f64,
    t0: f64,
) -> std::io::Result<()> {
    let end = ep
        .end
        .map(|k| format!("{}", sample_time(t0, k, dt)))
        .unwrap_or_default();
    let sensor = ep.sensor.map(|s| (s + 1).to_string()).unwrap_or_default();
    let size = ep.size.map(|s| s.to_string()).unwrap_or_default();
    let diagnosis = match (ep.diagnosed, ep.model_change, ep.sensor) {
        (false, _, _) => "",
        (true, true, _) => "model change",
        (true, false, Some(_)) => "sensor",
        (true, false, None) => "none",
    };
    let channels: Vec<String> = ep.channels.iter().map(|c| format!("r{}", c + 1)).collect();
    writeln!(
        w,
        "{},{end},{sensor},{size},{diagnosis},{}",
        sample_time(t0, ep.start, dt),
        channels.join(" ")
    )
}

/// A point of a ROC curve: one threshold level.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RocPoint {
    /// The false-alarm rate the threshold was set for (per hour).
    pub target_per_hour: f64,
    /// The rate measured on held-out runs.
    pub held_out: Option<MeasuredRate>,
    /// Mean detection rate over the scenario's faults.
    pub detection_rate: f64,
    /// Mean delay over the detected faults (s).
    pub mean_delay_s: Option<f64>,
}

/// The result of one detector (at one set of thresholds) on one scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct DetectorResult {
    /// Detector name.
    pub detector: String,
    /// Its generators' names.
    pub generators: Vec<String>,
    /// Their kinds ([`GeneratorConfig::kind`]).
    pub kinds: Vec<String>,
    /// The test's label.
    pub test: String,
    /// The budget (per hour) the thresholds were set for.
    pub rate: Option<f64>,
    /// The t_β used instead.
    pub t_beta: Option<f64>,
    /// Scenario name.
    pub scenario: String,
    /// The scenario's family, when its runs are drawn from one.
    pub family: Option<crate::scenario::FamilySpec>,
    /// The scenario's changes of the true robot.
    pub changes: Vec<crate::scenario::ChangeSpec>,
    /// Metrics on the scenario.
    pub summary: Summary,
    /// The raw counts.
    pub aggregate: Aggregate,
    /// The detector's held-out rates.
    pub held_out: Option<HeldOut>,
    /// Whether they are consistent with its budget (none without held-out
    /// runs or a budget).
    pub budget_held: Option<bool>,
    /// Per channel: how well the Gumbel law fits the calibration's maxima.
    pub tail_checks: Vec<Option<crate::detection::budget::TailCheck>>,
    /// Thresholds per channel.
    pub thresholds: Vec<f64>,
    /// Lag-1 autocorrelation per channel before prewhitening.
    pub lag1_before: Vec<f64>,
    /// And after.
    pub lag1_after: Vec<f64>,
    /// Residual channels zero by design.
    pub zero_by_design: Vec<bool>,
    /// ROC points (rule 0 only).
    pub roc: Vec<RocPoint>,
    /// Run 0's trace, when kept.
    pub trace: Option<Trace>,
    /// Every run's alarm intervals, when kept.
    pub intervals: Vec<AlarmInterval>,
    /// Every run's alarm episodes, when kept.
    pub episodes: Vec<RunEpisode>,
    /// Hours of fault-free data the thresholds were fitted on.
    pub calibration_hours: f64,
    /// Whether that was short of the budget's 10 / R.
    pub extrapolated: bool,
    /// Where the calibration came from.
    pub calibration_source: String,
}

/// What one run gives each member.
struct RunOut {
    main: Aggregate,
    levels: Vec<Aggregate>,
    trace: Option<Trace>,
    intervals: Vec<Interval>,
    episodes: Vec<Episode>,
}

/// What every Monte Carlo run of an evaluation shares.
struct Runs<'a> {
    sc: &'a Scenario,
    cal: &'a [Calibrated],
    /// Each detector's generators in `gens`.
    idx: &'a [Vec<usize>],
    gens: &'a [GeneratorConfig],
    s: &'a EvaluationSettings,
    /// Per slot: (detector, rule, channels, ROC levels).
    info: &'a [(usize, usize, usize, usize)],
    windows: &'a [FaultWindow],
    changes: &'a [usize],
    settle: usize,
    horizon: usize,
    sensors: usize,
}

impl Runs<'_> {
    /// One run: every slot's aggregates, and its trace and alarms if kept.
    fn one(&self, run: u64) -> Result<Vec<RunOut>, EvalError> {
        let Runs {
            sc,
            cal,
            idx,
            gens,
            s,
            info,
            windows,
            changes,
            settle,
            horizon,
            sensors,
        } = *self;
        let mut ms = members(cal, idx, s.track_roc)?;
        let keep = s.keep_trace && run == 0;
        let mut accs: Vec<(RunAccumulator, Vec<RunAccumulator>)> = info
            .iter()
            .map(|&(_, _, c, l)| {
                let acc =
                    || RunAccumulator::new(c, sensors, windows, changes.len(), settle, horizon);
                (acc(), (0..l).map(|_| acc()).collect())
            })
            .collect();
        // Run 0's trace of each detector's first set of thresholds.
        let mut traces: Vec<Option<Trace>> = info
            .iter()
            .map(|&(i, rule, _, _)| {
                (keep && rule == 0).then(|| Trace {
                    threshold: cal[i].rules[rule].rule.threshold.clone(),
                    ..Trace::default()
                })
            })
            .collect();
        let mut trackers: Vec<(IntervalTracker, EpisodeTracker)> = info
            .iter()
            .map(|&(_, _, c, _)| (IntervalTracker::new(c), EpisodeTracker::new()))
            .collect();
        let mut ctx = SampleContext::new(windows, changes, settle, horizon);
        let shared = run_members(
            sc,
            RunId::Evaluation(run),
            gens,
            &mut ms,
            |j, f, a, r, core, first| {
                if j == 0 {
                    ctx.set(f.k, f.disturbed, |i| sc.faults[i].active(f.t));
                }
                let (main, levels) = &mut accs[j];
                main.observe(
                    &ctx,
                    a.starts,
                    a.episode,
                    Some(&a.alarm),
                    a.diagnosis.as_ref(),
                );
                if first && s.track_roc {
                    for (l, acc) in levels.iter_mut().enumerate() {
                        acc.observe(&ctx, core.level_starts(l), false, None, None);
                    }
                }
                if s.keep_intervals {
                    trackers[j].0.observe(a);
                    trackers[j].1.observe(a);
                }
                if let Some(tr) = traces[j].as_mut() {
                    tr.t.push(f.t);
                    tr.r.push(r.to_vec());
                    tr.statistic.push(core.statistic().to_vec());
                    tr.alarm.push(a.alarm.clone());
                    if let Some(d) = a.diagnosis {
                        tr.diagnoses.push((f.t, d.sensor, d.size));
                    }
                }
            },
        )?;
        // Restarts per slot: the member's generators.
        let restarts: Vec<u64> = ms
            .iter()
            .flat_map(|m| std::iter::repeat_n(m.restarts(&shared), m.rules.len()))
            .collect();
        Ok(accs
            .into_iter()
            .zip(traces)
            .zip(trackers)
            .zip(restarts)
            .map(|((((main, levels), trace), tracker), restarts)| RunOut {
                main: Aggregate {
                    restarts,
                    ..main.finish(&ctx)
                },
                levels: levels.into_iter().map(|x| x.finish(&ctx)).collect(),
                trace,
                intervals: tracker.0.done,
                episodes: tracker.1.done,
            })
            .collect())
    }
}

/// Evaluate calibrated detectors on `scenario`'s Monte Carlo runs; `on_run`
/// is called as each run finishes.
pub fn evaluate(
    scenario: &Scenario,
    cal: &[Calibrated],
    s: &EvaluationSettings,
    on_run: &(dyn Fn() + Sync),
) -> Result<Vec<DetectorResult>, EvalError> {
    let sc = super::seeded(scenario, s);
    let name = scenario_name(&sc);
    let (gens, idx) = union(cal);
    super::check_inputs(&sc, &gens, &[], s)?;
    let dt = sc.plant.dt;
    for c in cal {
        super::check_dt(c, dt, &name)?;
    }
    let windows: Vec<FaultWindow> = fault_windows(&sc);
    let labels: Vec<String> = (0..sc.faults.len()).map(|i| sc.fault_label(i)).collect();
    let changes: Vec<usize> = sc.change_samples();
    let change_labels: Vec<(String, f64)> = sc.change_labels();
    let settle = super::settle_samples(s, dt);
    let horizon = (s.horizon / dt).round() as usize;
    let sensors = gens.first().map_or(0, GeneratorConfig::n_outputs);
    let info: Vec<(usize, usize, usize, usize)> = slots(&members(cal, &idx, s.track_roc)?)
        .into_iter()
        .map(|(i, rule)| {
            let l = if rule == 0 && s.track_roc {
                cal[i].roc.len()
            } else {
                0
            };
            (i, rule, cal[i].standardizer.len(), l)
        })
        .collect();
    let runs = Runs {
        sc: &sc,
        cal,
        idx: &idx,
        gens: &gens,
        s,
        info: &info,
        windows: &windows,
        changes: &changes,
        settle,
        horizon,
        sensors,
    };
    let one_run = |run: u64| {
        let out = runs.one(run);
        on_run();
        out
    };
    let mut totals: Vec<Option<RunOut>> = info.iter().map(|_| None).collect();
    let mut intervals: Vec<(Vec<AlarmInterval>, Vec<RunEpisode>)> =
        info.iter().map(|_| (vec![], vec![])).collect();
    in_run_order(
        s.runs as u64,
        |run| one_run(run).map(|o| (run, o)),
        |(run, outs)| {
            for ((t, o), iv) in totals.iter_mut().zip(outs).zip(intervals.iter_mut()) {
                iv.0.extend(
                    o.intervals
                        .iter()
                        .map(|&interval| AlarmInterval { run, interval }),
                );
                iv.1.extend(o.episodes.iter().map(|e| RunEpisode {
                    run,
                    episode: e.clone(),
                }));
                *t = Some(match t.take() {
                    None => o,
                    Some(prev) => prev.merge(o),
                });
            }
        },
    )?;
    let mut out = Vec::with_capacity(info.len());
    for ((&(i, rule, _, _), total), iv) in info.iter().zip(totals).zip(intervals) {
        let Some(total) = total else { continue };
        let c = &cal[i];
        let summary = total.main.summary(dt, &labels, &change_labels);
        let roc = match rule == 0 && s.track_roc {
            true => roc_points(c, &total.levels, dt, &labels, &change_labels),
            false => vec![],
        };
        out.push(result_of(c, rule, &sc, &name, total, iv, summary, roc));
    }
    Ok(out)
}

/// The ROC points of a detector's threshold levels, from their aggregates.
fn roc_points(
    c: &Calibrated,
    levels: &[Aggregate],
    dt: f64,
    labels: &[String],
    change_labels: &[(String, f64)],
) -> Vec<RocPoint> {
    c.roc
        .iter()
        .zip(levels)
        .enumerate()
        .map(|(l, ((rate, _), agg))| {
            let sm = agg.summary(dt, labels, change_labels);
            let nf = sm.faults.len().max(1) as f64;
            let delays: Vec<f64> = sm.faults.iter().filter_map(|f| f.mean_delay_s).collect();
            RocPoint {
                target_per_hour: *rate,
                held_out: c.roc_held_out.get(l).copied(),
                detection_rate: sm.faults.iter().map(|f| f.detection_rate).sum::<f64>() / nf,
                mean_delay_s: (!delays.is_empty())
                    .then(|| delays.iter().sum::<f64>() / delays.len() as f64),
            }
        })
        .collect()
}

/// One row of the results: detector `c` at its rule `rule` on `sc`.
#[allow(clippy::too_many_arguments)]
fn result_of(
    c: &Calibrated,
    rule: usize,
    sc: &Scenario,
    name: &str,
    total: RunOut,
    iv: (Vec<AlarmInterval>, Vec<RunEpisode>),
    summary: Summary,
    roc: Vec<RocPoint>,
) -> DetectorResult {
    let r = &c.rules[rule];
    DetectorResult {
        detector: c.name.clone(),
        generators: c.generators.iter().map(|g| g.name().to_string()).collect(),
        kinds: c.generators.iter().map(GeneratorConfig::kind).collect(),
        test: c.test.label(),
        rate: r.rate,
        t_beta: r.t_beta,
        scenario: name.to_string(),
        family: sc.family.clone(),
        changes: sc.changes.clone(),
        summary,
        aggregate: total.main,
        held_out: c.held_out.get(rule).copied(),
        budget_held: c.budget_held.get(rule).copied().flatten(),
        tail_checks: c.tail_checks.clone(),
        thresholds: r.rule.threshold.clone(),
        lag1_before: c.standardizer.lag1_before(),
        lag1_after: c.lag1_after.clone(),
        zero_by_design: c.standardizer.zero_by_design(),
        roc,
        trace: total.trace,
        intervals: iv.0,
        episodes: iv.1,
        calibration_hours: c.hours,
        extrapolated: c.extrapolated,
        calibration_source: c.source.clone(),
    }
}

impl RunOut {
    /// Two runs' aggregates as one (the trace is the first run's; the
    /// intervals and episodes are gathered apart).
    fn merge(self, o: RunOut) -> RunOut {
        RunOut {
            main: self.main.merge(o.main),
            levels: self
                .levels
                .into_iter()
                .zip(o.levels)
                .map(|(a, b)| a.merge(b))
                .collect(),
            trace: self.trace.or(o.trace),
            intervals: vec![],
            episodes: vec![],
        }
    }
}
