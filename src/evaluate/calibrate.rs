//! Calibration of detectors on fault-free data: statistics, thresholds
//! from the budgets, signatures, held-out false-alarm rates.

use super::drive::{
    BudgetRule, Calibrated, Data, drive_log, drive_scenario, gather, non_finite, offsets, residuals,
};
use super::{
    CalibrationSettings, DetectorPlan, EvalError, EvaluationSettings, RunId, fault_free,
    in_run_order, scenario_name, settle_samples, threshold_runs,
};
use crate::detection::bands::{BandCalibSettings, Calibrator as BandCalibrator, RunCalibrator};
use crate::detection::budget::{AD_CRITICAL_5, LR_CRITICAL_5, Tail, ThresholdSource};
use crate::detection::{
    AlarmRule, GeneratorSet, ResidualStats, ResidualTest, Signatures, Standardizer,
    TestCalibration, TestKind, TestSettings,
};
use crate::logs::Log;
use crate::observer::{GeneratorConfig, Measurement};
use crate::scenario::{Fault, Profile, Scenario};

/// Runs that fit the momentum observers' bounds, if any has one.
fn bound_fit_runs(gens: &[GeneratorConfig], s: &EvaluationSettings) -> usize {
    if gens.iter().any(super::bound_fit::bounded) {
        s.calibration.stats_runs
    } else {
        0
    }
}

/// The runs [`calibrate`] simulates for `gens` on `sc` (the `total` its
/// progress reports).
pub fn calibration_runs(sc: &Scenario, gens: &[GeneratorConfig], s: &EvaluationSettings) -> usize {
    bound_fit_runs(gens, s)
        + s.calibration.stats_runs
        + threshold_runs(sc, s)
        + super::held_out_runs(sc, s)
        + s.calibration.signature_runs
}

/// Calibrate every plan on the fault-free version of `sc` (faults removed,
/// disturbances kept), including held-out runs. `progress(done, total)`
/// counts runs.
pub fn calibrate(
    sc: &Scenario,
    gens: &[GeneratorConfig],
    plans: &[DetectorPlan],
    s: &EvaluationSettings,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<Calibrated>, EvalError> {
    super::check_inputs(sc, gens, plans, s)?;
    let clean = fault_free(&super::seeded(sc, s));
    let data = Data::Scenario(&clean);
    let stats_runs = s.calibration.stats_runs;
    let thr_runs = threshold_runs(sc, s);
    let held = super::held_out_runs(sc, s);
    let fit_runs = bound_fit_runs(gens, s);
    let total = calibration_runs(sc, gens, s);
    let done = std::sync::atomic::AtomicUsize::new(0);
    let tick = || {
        progress(
            done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1,
            total,
        )
    };
    let per_run = (sc.duration - s.settle).max(sc.plant.dt);
    let settle = settle_samples(s, sc.plant.dt);
    let gens = &super::bound_fit::fit_bounds(&data, gens, fit_runs, settle, &tick)?;
    let mut cal = calibrate_data(&data, gens, plans, s, stats_runs, thr_runs, per_run, &tick)?;
    let noise: Vec<f64> = sc.noise_std.to_vec();
    signatures_from_scenario(&clean, gens, plans, s, &noise, &mut cal, &tick)?;
    super::drive::held_out(&clean, &mut cal, s, held, &tick)?;
    Ok(cal)
}

/// Calibrate every plan on recorded fault-free logs (each log one block
/// of statistics and thresholds). There are no held-out runs; signatures
/// are injected into the logs (open loop: the plant does not react).
pub fn calibrate_on_logs(
    logs: &[Log],
    gens: &[GeneratorConfig],
    plans: &[DetectorPlan],
    s: &EvaluationSettings,
) -> Result<Vec<Calibrated>, EvalError> {
    if logs.is_empty() {
        return Err(EvalError::Settings("no log to calibrate on".into()));
    }
    s.calibration.validate().map_err(EvalError::Settings)?;
    for p in plans {
        if p.test.kind == TestKind::Adaptive {
            return Err(EvalError::Settings(format!(
                "{}: the adaptive band is indexed by the time since a run's start; it needs simulated runs of a scenario, not logs",
                p.name
            )));
        }
        p.test.validate(usize::MAX).map_err(EvalError::Settings)?;
        let channels = p
            .generators
            .iter()
            .filter_map(|&g| gens.get(g))
            .map(GeneratorConfig::n_residuals)
            .sum();
        p.test
            .validate_channels(channels)
            .map_err(EvalError::Settings)?;
        p.isolation.validate().map_err(EvalError::Settings)?;
    }
    // Logs are cut into blocks for the maxima; each log is one "run".
    let dt = logs[0].dt;
    let block_s = s.calibration.block_seconds;
    if block_s <= dt {
        return Err(EvalError::Settings(format!(
            "block_seconds must be longer than the logs' dt = {dt} s, got {block_s}"
        )));
    }
    let block = ((block_s / dt).round() as usize).max(1);
    let data = Data::Logs(logs);
    let settle = settle_samples(s, dt);
    let gens = &super::bound_fit::fit_bounds(&data, gens, logs.len(), settle, &|| {})?;
    let mut cal = calibrate_data_blocks(
        &data,
        gens,
        plans,
        s,
        logs.len(),
        logs.len(),
        block,
        dt,
        &|| {},
    )?;
    signatures_from_logs(logs, gens, plans, s, &mut cal)?;
    let hours = logs.iter().map(Log::duration).sum::<f64>() / 3600.0;
    let want = s.calibration.budget_hours();
    for c in &mut cal {
        c.hours = hours;
        c.extrapolated = hours < want;
        c.source = format!(
            "{} recorded log(s): {}",
            logs.len(),
            logs.iter()
                .map(|l| l.path.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
        if c.extrapolated {
            c.notes.push(format!(
                "the logs hold {hours:.3} h of fault-free data, less than the {want:.3} h (10 / budget) the thresholds should be fitted on: they extrapolate the Gumbel law of the {block_s} s block maxima"
            ));
        }
        c.notes.push(
            "signatures injected into the logs in open loop (the plant does not react to the fault)".into(),
        );
        c.notes
            .push("no held-out runs: the false-alarm rate is not measured".into());
    }
    Ok(cal)
}

#[allow(clippy::too_many_arguments)]
fn calibrate_data(
    data: &Data<'_>,
    gens: &[GeneratorConfig],
    plans: &[DetectorPlan],
    s: &EvaluationSettings,
    stats_runs: usize,
    thr_runs: usize,
    per_run_s: f64,
    tick: &(dyn Fn() + Sync),
) -> Result<Vec<Calibrated>, EvalError> {
    let Data::Scenario(sc) = data else {
        unreachable!("scenario data");
    };
    let dt = sc.plant.dt;
    // One block per run: the samples after the settling time.
    let block = sc.n_samples().saturating_sub(settle_samples(s, dt)).max(1);
    let mut cal =
        calibrate_data_blocks(data, gens, plans, s, stats_runs, thr_runs, block, dt, tick)?;
    let hours = thr_runs as f64 * per_run_s / 3600.0;
    // Against 10 / budget, not against the hours asked for: fewer asked
    // for still extrapolates the fitted tail.
    let want = s.calibration.budget_hours();
    for c in &mut cal {
        c.hours = hours;
        c.extrapolated = hours < want * (1.0 - 1e-9);
        c.source = format!(
            "scenario {} (faults removed, disturbances kept{})",
            sc.path.display(),
            if sc.is_family() {
                "; a member of its family per run"
            } else {
                ""
            }
        );
        c.family = sc.family.clone();
        c.changes = sc.changes.clone();
        if c.extrapolated {
            c.notes.push(format!(
                "calibrated on {hours:.3} h of fault-free runs, less than the {want:.3} h (10 / budget) the thresholds should be fitted on: they extrapolate the Gumbel law of the per-run maxima"
            ));
        }
    }
    Ok(cal)
}

/// What the two passes over the calibration data share.
struct Blocks<'a> {
    data: &'a Data<'a>,
    gens: &'a [GeneratorConfig],
    plans: &'a [DetectorPlan],
    s: &'a EvaluationSettings,
    /// Each generator's (first channel, channels) in the concatenation.
    offs: &'a [(usize, usize)],
    settle: usize,
    dt: f64,
    tick: &'a (dyn Fn() + Sync),
    /// The longest run's samples.
    n_samples: usize,
    inputs: usize,
    /// Lags of the residual statistics (at least the largest AR order).
    lags: usize,
}

/// What pass 1 measures: statistics per generator, bands per band plan,
/// and the steepest slopes per slope window.
struct Pass1 {
    stats: Vec<ResidualStats>,
    bands: Vec<Option<BandCalibrator>>,
    slope_windows: Vec<usize>,
    slopes: Vec<Vec<f64>>,
}

/// What pass 2 measures: per plan and channel the block maxima of the
/// test statistic and the lag-1 sums of the whitened residual.
struct Pass2 {
    maxima: Vec<Vec<Vec<f64>>>,
    lag: Vec<Vec<(f64, f64)>>,
    lag_owner: Vec<usize>,
    tests_wanted: Vec<bool>,
}

/// Statistics, standardisers and bands (pass 1), then test maxima per
/// block of `block` samples after the settling time and thresholds (pass 2).
#[allow(clippy::too_many_arguments)]
fn calibrate_data_blocks(
    data: &Data<'_>,
    gens: &[GeneratorConfig],
    plans: &[DetectorPlan],
    s: &EvaluationSettings,
    stats_runs: usize,
    thr_runs: usize,
    block: usize,
    dt: f64,
    tick: &(dyn Fn() + Sync),
) -> Result<Vec<Calibrated>, EvalError> {
    let offs = offsets(gens);
    let b = Blocks {
        data,
        gens,
        plans,
        s,
        offs: &offs,
        settle: settle_samples(s, dt),
        dt,
        tick,
        n_samples: match data {
            Data::Scenario(sc) => sc.n_samples(),
            Data::Logs(l) => l.iter().map(Log::len).max().unwrap_or(0),
        },
        inputs: match data {
            Data::Scenario(sc) => sc.plant.n_inputs(),
            Data::Logs(l) => l.first().map_or(0, |l| l.inputs),
        },
        lags: plans
            .iter()
            .map(|p| p.test.standardize.ar_order)
            .max()
            .unwrap_or(0)
            .max(1),
    };
    let p1 = pass1(&b, stats_runs)?;
    let mut cal = calibrated_from(&b, p1);
    let p2 = pass2(&b, &cal, thr_runs, block)?;
    set_block_thresholds(&b, &mut cal, &p2, block);
    Ok(cal)
}

/// Pass 1 over `stats_runs` calibration runs.
fn pass1(b: &Blocks<'_>, stats_runs: usize) -> Result<Pass1, EvalError> {
    let Blocks {
        data,
        gens,
        plans,
        offs,
        settle,
        dt,
        tick,
        n_samples,
        lags,
        ..
    } = *b;
    // Pass 1: statistics per generator, bands per band plan.
    let band_templates: Vec<Option<BandCalibrator>> = plans
        .iter()
        .map(|p| {
            p.test.kind.is_band().then(|| {
                let c: usize = p.generators.iter().map(|&g| offs[g].1).sum();
                BandCalibrator::new(
                    BandCalibSettings {
                        kind: p.test.kind,
                        band: p.test.band,
                    },
                    c,
                    n_samples,
                    settle,
                )
            })
        })
        .collect();
    let mut stats: Vec<ResidualStats> = gens
        .iter()
        .map(|g| ResidualStats::new(g.n_residuals(), lags))
        .collect();
    let mut bands = band_templates.clone();
    // The drift bounds to measure: the slope windows (samples) asked for.
    let slope_windows = auto_drift_windows(plans, dt);
    let total_channels: usize = gens.iter().map(GeneratorConfig::n_residuals).sum();
    let mut slopes: Vec<Vec<f64>> = vec![vec![0.0; total_channels]; slope_windows.len()];
    in_run_order(
        stats_runs as u64,
        |i| {
            let mut st: Vec<ResidualStats> = gens
                .iter()
                .map(|g| ResidualStats::new(g.n_residuals(), lags))
                .collect();
            let mut sl: Vec<SlopeTracker> = slope_windows
                .iter()
                .map(|&w| SlopeTracker::new(w, total_channels))
                .collect();
            let mut runs: Vec<Option<RunCalibrator>> = band_templates
                .iter()
                .map(|b| b.as_ref().map(BandCalibrator::run))
                .collect();
            let mut buf = Vec::new();
            residuals(data, gens, RunId::Calibration(i), |f, r| {
                if f.k >= settle {
                    for (g, acc) in st.iter_mut().enumerate() {
                        let (at, n) = offs[g];
                        acc.push(&r[at..at + n]);
                    }
                    for t in &mut sl {
                        t.push(r);
                    }
                }
                for (p, rc) in plans.iter().zip(runs.iter_mut()) {
                    if let Some(rc) = rc {
                        gather(r, offs, &p.generators, &mut buf);
                        rc.push(&buf);
                    }
                }
            })?;
            tick();
            Ok((
                st,
                runs.into_iter()
                    .map(|r| r.map(RunCalibrator::finish))
                    .collect::<Vec<_>>(),
                sl.into_iter().map(|t| t.max).collect::<Vec<_>>(),
            ))
        },
        |(st, rs, sl)| {
            for (a, b) in stats.iter_mut().zip(&st) {
                a.merge(b);
            }
            for (a, b) in slopes.iter_mut().zip(sl) {
                for (x, y) in a.iter_mut().zip(b) {
                    *x = x.max(y);
                }
            }
            for (b, r) in bands.iter_mut().zip(rs) {
                if let (Some(b), Some(r)) = (b, r) {
                    b.add(r);
                }
            }
        },
    )?;
    Ok(Pass1 {
        stats,
        bands,
        slope_windows,
        slopes,
    })
}

/// Each plan's detector from pass 1: standardiser, band calibration and
/// drift bound; thresholds still to come.
fn calibrated_from(b: &Blocks<'_>, p1: Pass1) -> Vec<Calibrated> {
    let Pass1 {
        stats,
        bands,
        slope_windows,
        slopes,
    } = p1;
    let Blocks {
        gens,
        plans,
        s,
        offs,
        settle,
        dt,
        inputs,
        ..
    } = *b;
    let mut cal: Vec<Calibrated> = Vec::with_capacity(plans.len());
    for (p, band) in plans.iter().zip(bands) {
        let parts: Vec<&ResidualStats> = p.generators.iter().map(|&g| &stats[g]).collect();
        let standardizer = ResidualStats::concat(&parts).standardizer(&p.test.standardize);
        let calibration = match band {
            Some(b) => TestCalibration::Band(std::sync::Arc::new(b.finish())),
            None => TestCalibration::Standardized(standardizer.clone()),
        };
        let c = standardizer.len();
        let sensors = gens[p.generators[0]].n_outputs();
        let mut notes = vec![];
        let test = resolve_auto_drift(p, offs, &slope_windows, &slopes, dt, &mut notes);
        cal.push(Calibrated {
            name: p.name.clone(),
            generators: p.generators.iter().map(|&g| gens[g].clone()).collect(),
            test,
            isolation: p.isolation,
            calibration,
            standardizer,
            signatures: None,
            settle,
            dt,
            sensors,
            inputs,
            fits: vec![None; c],
            tail_checks: vec![None; c],
            budget_held: vec![],
            rules: vec![],
            roc: vec![],
            held_out: vec![],
            roc_held_out: vec![],
            source: String::new(),
            hours: 0.0,
            safety: s.calibration.safety,
            extrapolated: false,
            lag1_after: vec![0.0; c],
            family: None,
            changes: vec![],
            notes,
        });
    }

    cal
}

/// One threshold run of pass 2: per plan and channel, the block maxima
/// and the lag-1 sums.
#[allow(clippy::type_complexity)]
fn pass2_run(
    b: &Blocks<'_>,
    cal: &[Calibrated],
    (lag_owner, tests_wanted): (&[usize], &[bool]),
    i: u64,
    block: usize,
) -> Result<(Vec<Vec<Vec<f64>>>, Vec<Vec<(f64, f64)>>), EvalError> {
    let Blocks {
        data,
        gens,
        plans,
        offs,
        settle,
        ..
    } = *b;
    let mut tests: Vec<Box<dyn ResidualTest>> = cal
        .iter()
        .map(|c| crate::detection::build_test(&c.test, &c.calibration))
        .collect();
    let mut whiten: Vec<Standardizer> = cal.iter().map(|c| c.standardizer.clone()).collect();
    let mut stat: Vec<Vec<f64>> = cal
        .iter()
        .map(|c| vec![0.0; c.standardizer.len()])
        .collect();
    let mut z: Vec<Vec<f64>> = stat.clone();
    let mut zprev: Vec<Vec<f64>> = stat.clone();
    let mut block_max: Vec<Vec<f64>> = stat
        .iter()
        .map(|v| vec![f64::NEG_INFINITY; v.len()])
        .collect();
    let mut out: Vec<Vec<Vec<f64>>> = stat.iter().map(|v| vec![vec![]; v.len()]).collect();
    let mut lags: Vec<Vec<(f64, f64)>> = stat.iter().map(|v| vec![(0.0, 0.0); v.len()]).collect();
    let mut buf = Vec::new();
    let mut in_block = 0usize;
    residuals(data, gens, RunId::Threshold(i), |f, r| {
        for (j, p) in plans.iter().enumerate() {
            gather(r, offs, &p.generators, &mut buf);
            if tests_wanted[j] {
                tests[j].step(f.k, &buf, &mut stat[j]);
            }
            let owner = lag_owner[j] == j;
            if owner {
                // The whitened residual: the test's own where it
                // computes one.
                match tests[j].whitened().filter(|_| tests_wanted[j]) {
                    Some(w) => z[j].copy_from_slice(w),
                    None => whiten[j].whiten(&buf, &mut z[j]),
                }
            }
            if f.k >= settle {
                for c in 0..stat[j].len() {
                    if owner {
                        if f.k > settle {
                            lags[j][c].0 += z[j][c] * zprev[j][c];
                        }
                        lags[j][c].1 += z[j][c] * z[j][c];
                    }
                    block_max[j][c] = block_max[j][c].max(stat[j][c]);
                }
            }
            if owner {
                zprev[j].copy_from_slice(&z[j]);
            }
        }
        if f.k >= settle {
            in_block += 1;
            if in_block == block {
                for (o, b) in out.iter_mut().zip(block_max.iter_mut()) {
                    for (oc, bc) in o.iter_mut().zip(b.iter_mut()) {
                        oc.push(*bc);
                        *bc = f64::NEG_INFINITY;
                    }
                }
                in_block = 0;
            }
        }
    })?;
    // A partial block at the end of a log counts if it is at least half full.
    if in_block * 2 >= block && in_block > 0 {
        for (o, b) in out.iter_mut().zip(&block_max) {
            for (oc, bc) in o.iter_mut().zip(b) {
                oc.push(*bc);
            }
        }
    }
    Ok((out, lags))
}

/// Pass 2 over `thr_runs` threshold runs: each test's statistic without
/// alarms, its maxima per block of `block` samples.
fn pass2(
    b: &Blocks<'_>,
    cal: &[Calibrated],
    thr_runs: usize,
    block: usize,
) -> Result<Pass2, EvalError> {
    let Blocks { plans, s, tick, .. } = *b;
    // Pass 2: each test's statistic without alarms; maxima per block.
    // The lag-1 autocorrelation after whitening belongs to the residuals and
    // the standardisation, not to the test: computed once per such pair,
    // by the first plan that has it.
    let lag_owner: Vec<usize> = plans
        .iter()
        .map(|p| {
            plans
                .iter()
                .position(|q| {
                    q.generators == p.generators && q.test.standardize == p.test.standardize
                })
                .unwrap_or(0)
        })
        .collect();
    let tests_wanted: Vec<bool> = plans
        .iter()
        .map(|p| {
            !(p.test.kind.is_band()
                && s.calibration.t_beta.is_some()
                && s.calibration.false_alarm_rates.is_empty())
        })
        .collect();
    let mut maxima: Vec<Vec<Vec<f64>>> = cal
        .iter()
        .map(|c| vec![vec![]; c.standardizer.len()])
        .collect();
    let mut lag: Vec<Vec<(f64, f64)>> = cal
        .iter()
        .map(|c| vec![(0.0, 0.0); c.standardizer.len()])
        .collect();
    in_run_order(
        thr_runs as u64,
        |i| {
            let run = pass2_run(b, cal, (&lag_owner, &tests_wanted), i, block)?;
            tick();
            Ok(run)
        },
        |(out, lags)| {
            for (m, o) in maxima.iter_mut().zip(out) {
                for (mc, oc) in m.iter_mut().zip(o) {
                    mc.extend(oc);
                }
            }
            for (a, b) in lag.iter_mut().zip(lags) {
                for (x, y) in a.iter_mut().zip(b) {
                    x.0 += y.0;
                    x.1 += y.1;
                }
            }
        },
    )?;
    Ok(Pass2 {
        maxima,
        lag,
        lag_owner,
        tests_wanted,
    })
}

/// Thresholds from pass 2's block maxima, and the lag-1 autocorrelation
/// after whitening.
fn set_block_thresholds(b: &Blocks<'_>, cal: &mut [Calibrated], p2: &Pass2, block: usize) {
    let Pass2 {
        maxima,
        lag,
        lag_owner,
        tests_wanted,
    } = p2;
    let Blocks { plans, s, dt, .. } = *b;
    let block_s = block as f64 * dt;
    for (j, c) in cal.iter_mut().enumerate() {
        c.lag1_after = lag[lag_owner[j]]
            .iter()
            .map(|(a, b)| if *b > 0.0 { a / b } else { 0.0 })
            .collect();
        let rates = plans[j]
            .rates
            .as_ref()
            .unwrap_or(&s.calibration.false_alarm_rates);
        set_thresholds(
            c,
            &maxima[j],
            block_s,
            &s.calibration,
            rates,
            tests_wanted[j],
        );
    }
}

/// The slope windows (samples at `dt`) of every automatic drift bound the
/// plans ask for, each once.
fn auto_drift_windows(plans: &[DetectorPlan], dt: f64) -> Vec<usize> {
    let mut w: Vec<usize> = plans
        .iter()
        .flat_map(|p| {
            std::iter::once(&p.test.glr)
                .filter(|_| p.test.kind == TestKind::Glr)
                .chain(
                    p.test
                        .channels
                        .iter()
                        .filter(|t| t.kind == TestKind::Glr)
                        .map(|t| &t.glr),
                )
                .filter_map(|g| g.auto_drift)
                .map(|a| ((a.window_s / dt).round() as usize).max(3))
        })
        .collect();
    w.sort_unstable();
    w.dedup();
    w
}

/// The largest least-squares slope over a sliding window of `w` samples,
/// per channel, in O(1) per sample: Σ r and Σ j r over the window slide.
struct SlopeTracker {
    w: usize,
    ring: Vec<f64>,
    s0: Vec<f64>,
    s1: Vec<f64>,
    k: usize,
    max: Vec<f64>,
}

impl SlopeTracker {
    fn new(w: usize, channels: usize) -> Self {
        Self {
            w,
            ring: vec![0.0; w * channels],
            s0: vec![0.0; channels],
            s1: vec![0.0; channels],
            k: 0,
            max: vec![0.0; channels],
        }
    }

    fn push(&mut self, r: &[f64]) {
        let (w, c) = (self.w, self.s0.len());
        let slot = (self.k % w) * c;
        let k = self.k as f64;
        for (ch, &v) in r.iter().enumerate().take(c) {
            if self.k >= w {
                let old = self.ring[slot + ch];
                self.s0[ch] -= old;
                self.s1[ch] -= (k - w as f64) * old;
            }
            self.ring[slot + ch] = v;
            self.s0[ch] += v;
            self.s1[ch] += k * v;
        }
        self.k += 1;
        if self.k >= w {
            let wf = w as f64;
            let centre = k - (wf - 1.0) / 2.0;
            let sxx = wf * (wf * wf - 1.0) / 12.0;
            for ch in 0..c {
                let slope = (self.s1[ch] - centre * self.s0[ch]) / sxx;
                self.max[ch] = self.max[ch].max(slope.abs());
            }
        }
    }
}

/// `p`'s test with every automatic drift bound resolved from the largest
/// slopes measured (per slope window, per channel of all generators), and
/// a note of each in `notes`.
fn resolve_auto_drift(
    p: &DetectorPlan,
    offs: &[(usize, usize)],
    windows: &[usize],
    slopes: &[Vec<f64>],
    dt: f64,
    notes: &mut Vec<String>,
) -> TestSettings {
    let mut test = p.test.clone();
    // The plan's channel c is generator channel `global[c]`.
    let global: Vec<usize> = p
        .generators
        .iter()
        .flat_map(|&g| offs[g].0..offs[g].0 + offs[g].1)
        .collect();
    let owner = test.channel_owner(global.len());
    let mut resolve = |g: &mut crate::detection::GlrSettings, of: Option<usize>, label: String| {
        let Some(a) = g.auto_drift.as_mut() else {
            return;
        };
        let w = ((a.window_s / dt).round() as usize).max(3);
        let Some(at) = windows.iter().position(|&x| x == w) else {
            return;
        };
        let steepest = (0..global.len())
            .filter(|&c| owner[c] == of)
            .map(|c| slopes[at][global[c]])
            .fold(0.0, f64::max);
        a.measured = Some(steepest);
        g.max_drift = steepest * a.margin;
        notes.push(format!(
            "{label}: drift bound from the calibration runs: their steepest slope over {} s windows is {steepest:.3e} per sample ({:.3e} per s), so max_drift = {:.3e} per sample (x {} margin); a faster disturbance is taken for a sensor step",
            a.window_s,
            steepest / dt,
            g.max_drift,
            a.margin
        ));
    };
    if test.kind == TestKind::Glr {
        resolve(&mut test.glr, None, "glr".into());
    }
    for (i, t) in test.channels.iter_mut().enumerate() {
        if t.kind == TestKind::Glr {
            let chans: Vec<String> = t.channels.iter().map(|c| format!("r{c}")).collect();
            resolve(&mut t.glr, Some(i), format!("glr on {}", chans.join(", ")));
        }
    }
    test
}

/// Fit the tail of each channel's block `maxima` (blocks `block_s` long)
/// and set `c`'s thresholds for each budget of `rates` (and its ROC
/// levels), or the bands' t_β. Where the Gumbel law does not fit a
/// channel's maxima, its threshold is the most conservative of the
/// Gumbel, GEV and empirical ones ([`Tail::threshold`]), and a note says so.
fn set_thresholds(
    c: &mut Calibrated,
    maxima: &[Vec<f64>],
    block_s: f64,
    cs: &CalibrationSettings,
    rates: &[f64],
    fitted: bool,
) {
    let zero = c.standardizer.zero_by_design();
    let active = zero.iter().filter(|z| !**z).count().max(1);
    let tails: Vec<Option<Tail>> = maxima
        .iter()
        .zip(&zero)
        .map(|(m, z)| {
            if *z || !fitted {
                None
            } else {
                Tail::fit(m, block_s)
            }
        })
        .collect();
    if fitted {
        c.fits = tails.iter().map(|t| t.as_ref().map(|t| t.gumbel)).collect();
        c.tail_checks = tails.iter().map(|t| t.as_ref().map(|t| t.check)).collect();
    }
    let mut sources = vec![ThresholdSource::Gumbel; zero.len()];
    // What set each channel's threshold at the budgets (not the ROC levels).
    let mut level = |rate_per_hour: f64, record: bool| -> Vec<f64> {
        let per_channel = cs.safety * rate_per_hour / 3600.0 / active as f64;
        (0..zero.len())
            .map(|ch| {
                if zero[ch] {
                    return f64::INFINITY;
                }
                match &tails[ch] {
                    Some(t) => {
                        let (h, src) = t.threshold(per_channel);
                        if record && src != ThresholdSource::Gumbel {
                            sources[ch] = src;
                        }
                        h
                    }
                    // No spread in the maxima (a noise-free run, say):
                    // twice the largest statistic seen.
                    None => {
                        let top = maxima[ch].iter().copied().fold(0.0, f64::max);
                        2.0 * top + 1e-12
                    }
                }
            })
            .collect()
    };
    let rule = |threshold: Vec<f64>| AlarmRule {
        threshold,
        release: c.test.release(),
        debounce: c.test.debounce(),
    };
    if c.test.kind.is_band()
        && let Some(t) = cs.t_beta
    {
        let th = zero
            .iter()
            .map(|z| if *z { f64::INFINITY } else { t })
            .collect();
        c.rules.push(BudgetRule {
            rate: None,
            t_beta: Some(t),
            rule: rule(th),
        });
    } else {
        for &r in rates {
            let th = level(r, true);
            c.rules.push(BudgetRule {
                rate: Some(r),
                t_beta: None,
                rule: rule(th),
            });
        }
    }
    if fitted {
        c.roc = cs
            .roc_rates
            .iter()
            .map(|&r| (r, rule(level(r, false))))
            .collect();
    }
    if fitted && tails.iter().zip(&zero).any(|(t, z)| t.is_none() && !z) {
        c.notes.push(
            "a channel's maxima had no spread (noise-free data?): its threshold is twice the largest statistic seen".into(),
        );
    }
    for (ch, t) in tails.iter().enumerate() {
        let Some(t) = t.as_ref().filter(|t| !t.check.gumbel_holds) else {
            continue;
        };
        let k = &t.check;
        c.notes.push(format!(
            "warning: the Gumbel law does not fit r{}'s {} block maxima (likelihood ratio against a GEV of shape {:.3}: {:.2}, limit {LR_CRITICAL_5}; Anderson-Darling {:.3}, limit {AD_CRITICAL_5}); its threshold is the highest of the Gumbel, GEV and empirical ones: {}",
            ch + 1,
            k.blocks,
            k.shape,
            k.likelihood_ratio,
            k.anderson_darling,
            match sources[ch] {
                ThresholdSource::Gumbel => "the Gumbel one",
                ThresholdSource::Gev => "the GEV's",
                ThresholdSource::Empirical => "the empirical one",
            }
        ));
    }
}

/// The lags, in samples, of the signature injections.
fn signature_length(plans: &[DetectorPlan]) -> usize {
    plans
        .iter()
        .map(|p| p.isolation.signature_length())
        .max()
        .unwrap_or(1)
}

/// Per generator and sensor: the mean response (per unit fault) of its
/// residuals, `length × channels`, from injections `diff(j, sensor)`.
fn assign_signatures(
    cal: &mut [Calibrated],
    plans: &[DetectorPlan],
    gens: &[GeneratorConfig],
    per_gen: &[Vec<Vec<f64>>],
    length: usize,
    dt: f64,
    source: String,
) {
    let offs = offsets(gens);
    for (c, p) in cal.iter_mut().zip(plans) {
        let ch: usize = p.generators.iter().map(|&g| offs[g].1).sum();
        let sensors = per_gen.first().map_or(0, Vec::len);
        let mut step = vec![vec![0.0; length * ch]; sensors];
        for (i, row) in step.iter_mut().enumerate() {
            let mut col = 0;
            for &g in &p.generators {
                let n = offs[g].1;
                for tau in 0..length {
                    for q in 0..n {
                        let std = &c.standardizer.channels[col + q];
                        let v = per_gen[g][i][tau * n + q];
                        row[tau * ch + col + q] = if std.zero || std.std <= 0.0 {
                            0.0
                        } else {
                            v / std.std
                        };
                    }
                }
                col += n;
            }
        }
        c.signatures = Some(Signatures {
            length,
            channels: ch,
            dt,
            step,
            source: source.clone(),
        });
    }
}

fn signatures_from_scenario(
    clean: &Scenario,
    gens: &[GeneratorConfig],
    plans: &[DetectorPlan],
    s: &EvaluationSettings,
    noise_std: &[f64],
    cal: &mut [Calibrated],
    tick: &(dyn Fn() + Sync),
) -> Result<(), EvalError> {
    let length = signature_length(plans);
    let dt = clean.plant.dt;
    let sensors = gens.first().map_or(0, GeneratorConfig::n_outputs);
    let runs = s.calibration.signature_runs;
    // Onsets spread over 4 s after the settling time and the references
    // (the shipped reference has a period of 3.6 s), each run at one.
    let refs = plans
        .iter()
        .map(|p| {
            p.isolation
                .reference_length
                .max(p.test.glr.reference_length)
        })
        .max()
        .unwrap_or(0);
    let first = settle_samples(s, dt) + refs + 1;
    let spread = (4.0 / dt) as usize;
    let n = clean.n_samples();
    let sizes: Vec<f64> = (0..sensors)
        .map(|i| {
            let sd = noise_std.get(i).copied().unwrap_or(0.0);
            if sd > 0.0 {
                s.calibration.signature_size * sd
            } else {
                1e-3
            }
        })
        .collect();
    let offs = offsets(gens);
    let total: Vec<usize> = gens.iter().map(GeneratorConfig::n_residuals).collect();
    let mut sum: Vec<Vec<Vec<f64>>> = total
        .iter()
        .map(|&c| vec![vec![0.0; length * c]; sensors])
        .collect();
    in_run_order(
        runs as u64,
        |j| {
            let onset = first + (j as usize * spread) / runs.max(1);
            if onset + length > n {
                return Err(EvalError::Calibration {
                    name: "signatures".into(),
                    message: format!(
                        "the runs ({n} samples) are too short for a fault at sample {onset} and a {length}-sample signature"
                    ),
                });
            }
            let collect = |sc: &Scenario| -> Result<Vec<Vec<f64>>, EvalError> {
                let mut set = GeneratorSet::new(gens);
                let mut out = Vec::with_capacity(length);
                let name = scenario_name(sc);
                drive_scenario(sc, RunId::Signature(j), Some(onset + length), |f| {
                    let r = set.step(&Measurement {
                        y: f.y,
                        u: f.u,
                        truth: f.truth,
                    });
                    if r.iter().any(|v| !v.is_finite()) {
                        return Err(non_finite(gens, &offs, r, &name, f.t));
                    }
                    if f.k >= onset {
                        out.push(r.to_vec());
                    }
                    Ok(())
                })?;
                Ok(out)
            };
            let base = collect(clean)?;
            let mut per: Vec<Vec<Vec<f64>>> = vec![vec![]; sensors];
            for (i, row) in per.iter_mut().enumerate() {
                let mut faulty = clean.clone();
                faulty.faults = vec![Fault {
                    sensor: i,
                    magnitude: sizes[i],
                    start: onset as f64 * dt - 0.5 * dt,
                    end: f64::INFINITY,
                    profile: Profile::Step,
                }];
                let f = collect(&faulty)?;
                *row = f
                    .iter()
                    .zip(&base)
                    .map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y) / sizes[i]).collect())
                    .collect();
            }
            tick();
            Ok(per)
        },
        |per| {
            for (i, rows) in per.iter().enumerate() {
                for (tau, r) in rows.iter().enumerate() {
                    for (g, &(at, c)) in offs.iter().enumerate() {
                        for q in 0..c {
                            sum[g][i][tau * c + q] += r[at + q] / runs as f64;
                        }
                    }
                }
            }
        },
    )?;
    assign_signatures(
        cal,
        plans,
        gens,
        &sum,
        length,
        dt,
        format!(
            "closed-loop injection: a step of {} × the sensor's noise std on each sensor in {runs} runs of the fault-free scenario, against the same runs without it",
            s.calibration.signature_size
        ),
    );
    Ok(())
}

fn signatures_from_logs(
    logs: &[Log],
    gens: &[GeneratorConfig],
    plans: &[DetectorPlan],
    s: &EvaluationSettings,
    cal: &mut [Calibrated],
) -> Result<(), EvalError> {
    let length = signature_length(plans);
    let dt = logs[0].dt;
    let sensors = logs[0].sensors;
    let runs = s.calibration.signature_runs;
    let offs = offsets(gens);
    // Noise per sensor from the first differences: std(Δy) / √2.
    let sizes: Vec<f64> = (0..sensors)
        .map(|i| {
            let log = &logs[0];
            let n = log.len();
            let d: Vec<f64> = (1..n).map(|k| log.y(k)[i] - log.y(k - 1)[i]).collect();
            let m = d.iter().sum::<f64>() / d.len().max(1) as f64;
            let v = d.iter().map(|x| (x - m).powi(2)).sum::<f64>() / d.len().max(1) as f64;
            let sd = (v / 2.0).sqrt();
            if sd > 0.0 {
                s.calibration.signature_size * sd
            } else {
                1e-3
            }
        })
        .collect();
    let settle = settle_samples(s, dt);
    let refs = plans
        .iter()
        .map(|p| {
            p.isolation
                .reference_length
                .max(p.test.glr.reference_length)
        })
        .max()
        .unwrap_or(0);
    let mut sum: Vec<Vec<Vec<f64>>> = gens
        .iter()
        .map(|g| vec![vec![0.0; length * g.n_residuals()]; sensors])
        .collect();
    let mut used = 0;
    for j in 0..runs {
        let log = &logs[j % logs.len()];
        let room = log.len().saturating_sub(settle + refs + 1 + length);
        if room == 0 {
            continue;
        }
        let onset = settle + refs + 1 + (j * room) / runs.max(1);
        let run = |add: Option<(usize, usize, f64)>| -> Result<Vec<Vec<f64>>, EvalError> {
            let mut set = GeneratorSet::new(gens);
            let mut out = Vec::with_capacity(length);
            drive_log(log, Some(onset + length), add, |f| {
                let r = set.step(&Measurement {
                    y: f.y,
                    u: f.u,
                    truth: None,
                });
                if f.k >= onset {
                    out.push(r.to_vec());
                }
                Ok(())
            })?;
            Ok(out)
        };
        let base = run(None)?;
        for i in 0..sensors {
            let f = run(Some((i, onset, sizes[i])))?;
            for (tau, (a, b)) in f.iter().zip(&base).enumerate() {
                for (g, &(at, c)) in offs.iter().enumerate() {
                    for q in 0..c {
                        sum[g][i][tau * c + q] += (a[at + q] - b[at + q]) / sizes[i];
                    }
                }
            }
        }
        used += 1;
    }
    if used == 0 {
        return Err(EvalError::Calibration {
            name: "signatures".into(),
            message: format!(
                "every log is too short for the settling time, references and a {length}-sample signature"
            ),
        });
    }
    for g in &mut sum {
        for row in g {
            for v in row {
                *v /= used as f64;
            }
        }
    }
    assign_signatures(
        cal,
        plans,
        gens,
        &sum,
        length,
        dt,
        format!("open-loop injection into {used} recorded log segment(s)"),
    );
    Ok(())
}
