//! The study's index page (`README.md` of the report), from [`StudyResults`].

use super::figures::generators;
use super::{BUDGETS, ResultRow, StudyResults};
use crate::conditions::{Condition, MATRIX_CONDITIONS};
use crate::detection::TestKind;
use crate::detection::budget::MeasuredRate;
use std::fmt::Write as _;

pub(super) fn opt_s(v: Option<f64>) -> String {
    v.map_or("–".into(), |x| format!("{x:.2} s"))
}

/// detection rate / mean delay / 95th-percentile delay / isolation rate.
fn fault_cell(f: &crate::metrics::FaultSummary) -> String {
    format!(
        "{:.2} / {} / {} / {:.2}",
        f.detection_rate,
        opt_s(f.mean_delay_s),
        opt_s(f.p95_delay_s),
        f.isolation_rate
    )
}

/// Every fault's cell with its label, `; `-separated.
fn fault_cells(s: &crate::metrics::Summary) -> String {
    let cells: Vec<String> = s
        .faults
        .iter()
        .map(|f| format!("{} {}", f.label, fault_cell(f)))
        .collect();
    cells.join("; ")
}

fn rate(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v < 0.01 {
        format!("{v:.1e}")
    } else {
        format!("{v:.2}")
    }
}

fn row<'a>(
    r: &'a StudyResults,
    generator: &str,
    test: TestKind,
    budget: f64,
    scenario: &str,
) -> Option<&'a ResultRow> {
    let name = format!("{generator}/{test}");
    r.results
        .iter()
        .find(|x| x.detector == name && x.rate_per_hour == Some(budget) && x.scenario == scenario)
}

pub(super) fn held(x: &ResultRow) -> String {
    match x.held_out {
        Some(h) => format!(
            "{} [≤ {}]",
            rate(h.false_alarms.per_hour),
            rate(h.false_alarms.upper_95_per_hour)
        ),
        None => "–".into(),
    }
}

/// A scenario's own false-alarm rate with its 95 % Poisson upper bound.
fn scenario_rate(s: &crate::metrics::Summary) -> String {
    let m = MeasuredRate::new(s.false_alarms, s.fault_free_time_s * s.runs as f64);
    format!("{} [≤ {}]", rate(m.per_hour), rate(m.upper_95_per_hour))
}

fn budget_name(b: f64) -> String {
    if b == 60.0 {
        "1 per minute".into()
    } else if b == 1.0 {
        "1 per hour".into()
    } else {
        format!("{b} per hour")
    }
}

/// The page; `figures` are (file, caption) in order.
pub fn page(r: &StudyResults, figures: &[(String, String)]) -> String {
    let mut o = String::new();
    settings_section(&mut o, r);
    analysis_section(&mut o, r);
    designs_section(&mut o, r);
    budget_tables(&mut o, r);
    every_scenario(&mut o, r);
    shipped_section(&mut o, r);
    robustness(&mut o, r);
    claims_section(&mut o, r);
    whiteness_section(&mut o, r);
    let _ = writeln!(o, "\n## Figures\n");
    for (f, c) in figures {
        let _ = writeln!(o, "- [{f}]({f}): {c}.");
    }
    o
}

/// The report's section: Settings: the run's command line, budgets, tests, isolation and groups.
fn settings_section(o: &mut String, r: &StudyResults) {
    let s = &r.settings;
    let ev = &r.evaluation;
    let cal = &r.evaluation.calibration;
    let _ = writeln!(o, "# uio-fdi report\n");
    let _ = writeln!(
        o,
        "Written by `uio-fdi report{}{}`; every number and figure below comes from that run. Regenerate with `cargo run --release -- report`.\n",
        if s.quick { " --quick" } else { "" },
        if s.runs != if s.quick { 8 } else { 100 } {
            format!(" --runs {}", s.runs)
        } else {
            String::new()
        },
    );
    let _ = writeln!(o, "## Settings\n");
    let _ = writeln!(
        o,
        "- {} Monte Carlo runs per scenario; horizon {} s, settling time {} s.",
        ev.runs, ev.horizon, ev.settle
    );
    let _ = writeln!(
        o,
        "- Budgets: {} false alarms per hour. Thresholds are fitted on {} h of fault-free runs (or at least {} runs) per calibration, aiming at {} × the budget; {} statistics runs; {} signature runs per sensor (a step of {} × the sensor noise); the held-out runs are {}.",
        cal.false_alarm_rates
            .iter()
            .map(|v| v.to_string())
            .collect::<Vec<_>>()
            .join(" and "),
        cal.threshold_hours(),
        cal.min_runs,
        cal.safety,
        cal.stats_runs,
        cal.signature_runs,
        cal.signature_size,
        match cal.held_out_hours {
            Some(h) => format!("{h} h long"),
            None => "as long as the threshold runs".into(),
        }
    );
    for t in &r.tests {
        let detail = match t.kind {
            TestKind::Cusum => format!("drift {}, release {}", t.cusum.drift, t.cusum.release),
            TestKind::Glr => format!(
                "reference {}, {} reference samples, post-jump lengths up to {}, release {}",
                t.glr.reference, t.glr.reference_length, t.glr.max_length, t.glr.release
            ),
            _ => format!(
                "window {}, ξ {}, {:?} spread, debounce {}",
                t.band.window, t.band.xi, t.band.spread, t.band.debounce
            ),
        };
        let pre = if t.kind.is_band() {
            String::new()
        } else {
            format!("; prewhitening AR({})", t.standardize.ar_order)
        };
        let _ = writeln!(o, "- Test `{}`: {detail}{pre}.", t.kind);
    }
    let iso = &r.isolation;
    let _ = writeln!(
        o,
        "- Isolation: {:?} hypotheses fitted {} samples after the alarm, onsets up to {} samples before it, {} reference of {} samples, accommodation {}.",
        iso.hypotheses,
        iso.window,
        iso.max_onset_lag,
        iso.reference,
        iso.reference_length,
        if iso.accommodate { "on" } else { "off" }
    );
    for (i, g) in r.groups.iter().enumerate() {
        let tests = if i == 0 { &r.tests } else { &r.other_tests };
        let _ = writeln!(
            o,
            "- Detectors ({}) calibrated on {} (faults removed, disturbances kept) are evaluated on {}.",
            tests
                .iter()
                .map(|t| t.kind.to_string())
                .collect::<Vec<_>>()
                .join(", "),
            g.calibrated_on,
            g.scenarios.join(", ")
        );
    }
    for l in &r.left_out {
        let _ = writeln!(o, "- Left out: {l}.");
    }
    let _ = writeln!(o);
}

/// The report's section: What any UIO can achieve.
fn analysis_section(o: &mut String, r: &StudyResults) {
    let a = &r.analysis;
    let _ = writeln!(o, "## What any UIO can achieve (`uio-fdi analyze`)\n");
    let det: Vec<String> = a
        .detectable
        .iter()
        .enumerate()
        .map(|(i, d)| {
            format!(
                "f{} {} (margin {:.1e})",
                i + 1,
                if *d { "yes" } else { "no" },
                a.detectable_margin[i]
            )
        })
        .collect();
    let _ = writeln!(
        o,
        "- Detectable under exact disturbance decoupling: {}.",
        det.join(", ")
    );
    let mut pairs = Vec::new();
    for i in 0..a.isolable.len() {
        for k in i + 1..a.isolable.len() {
            if a.isolable[i][k] {
                pairs.push(format!("(f{}, f{})", i + 1, k + 1));
            }
        }
    }
    let _ = writeln!(
        o,
        "- Isolable pairs: {}.",
        if pairs.is_empty() {
            "none".into()
        } else {
            pairs.join(", ")
        }
    );
    let _ = writeln!(
        o,
        "- Normal rank {} → {} with all faults: at most {} faults told apart at once.",
        a.base_rank,
        a.rank_with_all_faults,
        a.rank_with_all_faults - a.base_rank
    );
    let _ = writeln!(o, "- `hard: feasible`: {}.\n", r.feasible_note);
}

/// The report's section: Designs and their conditions.
fn designs_section(o: &mut String, r: &StudyResults) {
    let _ = writeln!(o, "## Designs and their conditions (`uio-fdi check`)\n");
    let _ = writeln!(
        o,
        "| design | method | fitness (24) | (16) ρ(F) | (17) | (18) | (19) | (20) | (21) | (22) | (23) | fault gains | disturbance gains |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let g = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:.2e}"))
            .collect::<Vec<_>>()
            .join(" / ")
    };
    for d in &r.designs {
        let res = &d.check.residuals;
        let c = |k: Condition| format!("{:.2e}", res.get(k.key()).copied().unwrap_or(f64::NAN));
        let [c17, c18, c19, c20, c21, c22, c23] = MATRIX_CONDITIONS.map(c);
        let _ = writeln!(
            o,
            "| {} | {} | {:.4} | {:.3} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            d.name,
            d.method,
            d.check.fitness.total,
            d.check.spectral_radius,
            c17,
            c18,
            c19,
            c20,
            c21,
            c22,
            c23,
            g(&d.check.gains.fault),
            g(&d.check.gains.disturbance)
        );
    }
    let _ = writeln!(
        o,
        "\nGains are the column norms of the transfers from faults and disturbances to the residual at z = {:.4}. The designed observers are in `observers/`.\n",
        r.designs.first().map_or(0.0, |d| d.check.gains.z)
    );
}

/// The report's section: Detection on the paper scenario, one table per budget.
fn budget_tables(o: &mut String, r: &StudyResults) {
    let gens = generators(r);
    for &budget in &BUDGETS {
        let _ = writeln!(
            o,
            "## Detection on {} at {} false alarm\n",
            r.paper,
            budget_name(budget)
        );
        let _ = writeln!(
            o,
            "Held-out FA/h: false alarms per hour measured on the held-out fault-free runs [one-sided 95 % Poisson upper bound]. Dist./min: alarms per minute while a disturbance acts (held-out runs). Per fault: detection rate / mean delay / 95th-percentile delay / isolation rate (the diagnosis names the fault's sensor).\n"
        );
        let labels: Vec<String> = row(r, &gens[0], TestKind::Glr, budget, &r.paper)
            .map(|x| x.summary.faults.iter().map(|f| f.label.clone()).collect())
            .unwrap_or_default();
        let _ = writeln!(
            o,
            "| generator | test | held-out FA/h | dist./min | {} |",
            labels.join(" | ")
        );
        let _ = writeln!(o, "|---|---|---|---|{}", "---|".repeat(labels.len()));
        for gname in &gens {
            for t in TestKind::ALL {
                let Some(x) = row(r, gname, t, budget, &r.paper) else {
                    continue;
                };
                let cells: Vec<String> = x.summary.faults.iter().map(fault_cell).collect();
                let _ = writeln!(
                    o,
                    "| {} | {} | {} | {} | {} |",
                    gname,
                    x.test,
                    held(x),
                    x.held_out.map_or("–".into(), |h| format!(
                        "{:.2}",
                        h.disturbance_alarms_per_min
                    )),
                    cells.join(" | ")
                );
            }
        }
        let _ = writeln!(o);
    }
}

/// The report's section: Every scenario at the smallest budget of its group.
fn every_scenario(o: &mut String, r: &StudyResults) {
    let ev = &r.evaluation;
    let _ = writeln!(
        o,
        "## Every scenario at the smallest budget of its group\n\nThe paper scenario's group is compared at {}, the others at {} (a 1-per-hour calibration takes 10 h of fault-free runs per group; `uio-fdi evaluate --false-alarm-rate 1` gives it for any scenario).\n",
        budget_name(BUDGETS[0]),
        budget_name(super::OTHER_BUDGET)
    );
    let _ = writeln!(
        o,
        "FA/h: false alarms per hour in the scenario's own fault- and disturbance-free time (over its {} runs) [one-sided 95 % Poisson upper bound]; dist./min: alarms per minute during its disturbances. Per fault: detection rate / mean delay / isolation rate.\n",
        ev.runs
    );
    let _ = writeln!(
        o,
        "| detector | budget/h | scenario | FA/h | dist./min | faults |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|");
    for x in r
        .results
        .iter()
        .filter(|x| x.rate_per_hour == Some(BUDGETS[0]))
    {
        let cells: Vec<String> = x
            .summary
            .faults
            .iter()
            .map(|f| {
                format!(
                    "{} {:.2} / {} / {:.2}",
                    f.label,
                    f.detection_rate,
                    opt_s(f.mean_delay_s),
                    f.isolation_rate
                )
            })
            .collect();
        let _ = writeln!(
            o,
            "| {} | {} | {} | {} | {:.2} | {} |",
            x.detector,
            x.rate_per_hour.map_or("–".into(), |v| v.to_string()),
            x.scenario,
            scenario_rate(&x.summary),
            x.summary.disturbance_alarms_per_min,
            if cells.is_empty() {
                "–".into()
            } else {
                cells.join("; ")
            }
        );
    }
    let _ = writeln!(o);
}

/// The report's section: The shipped detectors, rebuilt.
fn shipped_section(o: &mut String, r: &StudyResults) {
    if !r.shipped.is_empty() {
        let _ = writeln!(o, "## The shipped detectors\n");
        let _ = writeln!(
            o,
            "Each `designs/detectors/NAME.detector.yaml` rebuilt: recalibrated on `scenarios/NAME.yaml` (faults removed, disturbances kept) from its own generators, tests and isolation settings with the defaults of `uio-fdi calibrate` over the calibration hours the file records, written to `detectors/`, and evaluated on that scenario ({} runs; `uio-fdi evaluate --detector` runs it on any other). Budget in false alarms per hour; held-out FA/h on the held-out fault-free runs [one-sided 95 % upper bound]; per fault: detection rate / mean delay / 95th-percentile delay / isolation rate.\n",
            r.settings.runs
        );
        let _ = writeln!(
            o,
            "| detector | generators | tests | budget | scenario | held-out FA/h | dist./min | faults | rebuild |"
        );
        let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|");
        for d in &r.shipped {
            for x in &d.results {
                let _ = writeln!(
                    o,
                    "| {} | {} | {} | {} | {} | {} | {:.2} | {} | {} |",
                    d.name,
                    d.generators.join(" + "),
                    d.test,
                    x.rate_per_hour.map_or("–".into(), rate),
                    x.scenario,
                    held(x),
                    x.summary.disturbance_alarms_per_min,
                    fault_cells(&x.summary),
                    match d.same_as_shipped {
                        Some(true) => "the shipped file, byte for byte",
                        Some(false) => "differs from the shipped file",
                        None => "not compared (quick)",
                    }
                );
            }
        }
        let _ = writeln!(o);
    }
}

/// The report's section: What this says about the paper's claims.
fn claims_section(o: &mut String, r: &StudyResults) {
    let _ = writeln!(o, "## What this says about the paper's claims\n");
    for line in claims(r) {
        let _ = writeln!(o, "- {line}");
    }
    let _ = writeln!(o);
}

/// The report's section: Residual whiteness, the held-out budget checks and the calibration notes.
fn whiteness_section(o: &mut String, r: &StudyResults) {
    let _ = writeln!(o, "## Residual whiteness\n");
    let _ = writeln!(
        o,
        "Lag-1 autocorrelation of each residual before and after the AR prewhitening of the {} test (calibration runs):\n",
        TestKind::Glr
    );
    let _ = writeln!(o, "| generator | calibrated on | before | after |");
    let _ = writeln!(o, "|---|---|---|---|");
    for d in r.detectors.iter().filter(|d| d.detector.ends_with("/glr")) {
        let f = |v: &[f64]| {
            v.iter()
                .zip(&d.zero_by_design)
                .map(|(x, z)| if *z { "zero".into() } else { format!("{x:.2}") })
                .collect::<Vec<_>>()
                .join(" / ")
        };
        let _ = writeln!(
            o,
            "| {} | {} | {} | {} |",
            d.generator,
            d.calibrated_on,
            f(&d.lag1_before),
            f(&d.lag1_after)
        );
    }
    let broken: Vec<String> = r
        .detectors
        .iter()
        .flat_map(|d| {
            d.budgets
                .iter()
                .filter(|b| b.budget_held == Some(false))
                .map(move |b| {
                    let h = b.held_out.map(|h| h.false_alarms);
                    format!(
                        "`{}` on {} at {} per hour ({})",
                        d.detector,
                        d.calibrated_on,
                        b.rate_per_hour.unwrap_or(f64::NAN),
                        h.map_or_else(String::new, |h| format!(
                            "{} alarms in {:.2} h held out",
                            h.alarms, h.hours
                        ))
                    )
                })
        })
        .collect();
    let _ = writeln!(
        o,
        "\nBudgets checked on the held-out runs (a count significantly above budget x hours, Poisson at 5 %, breaks it): {}.",
        if broken.is_empty() {
            "every detector of the study kept its budgets".to_string()
        } else {
            format!("broken by {}", broken.join("; "))
        }
    );
    let notes: Vec<String> = r
        .detectors
        .iter()
        .flat_map(|d| {
            d.notes
                .iter()
                .map(move |n| format!("`{}` on {}: {n}", d.detector, d.calibrated_on))
        })
        .collect();
    if !notes.is_empty() {
        let mut uniq: Vec<&String> = Vec::new();
        for n in &notes {
            if !uniq.contains(&n) {
                uniq.push(n);
            }
        }
        let _ = writeln!(o, "\nCalibration notes:");
        for n in uniq {
            let _ = writeln!(o, "- {n}");
        }
    }
}

/// The paper's claims against the measured numbers at the first budget.
/// A best rate with the detector that reached it; a best of zero names none,
/// since every detector ties there.
fn named((rate, detector): &(f64, String)) -> String {
    if *rate > 0.0 {
        format!("{rate:.2} ({detector})")
    } else {
        "0 (none)".to_string()
    }
}

fn claims(r: &StudyResults) -> Vec<String> {
    let b = BUDGETS[0];
    let rows: Vec<&ResultRow> = r
        .results
        .iter()
        // The paper's kinds, one generator each: the shipped detectors,
        // which combine generators, have their own section.
        .filter(|x| {
            x.rate_per_hour == Some(b) && x.scenario == r.paper && !x.generator.contains('+')
        })
        .collect();
    let mut out = Vec::new();
    let Some(first) = rows.first() else {
        return out;
    };
    let labels: Vec<String> = first
        .summary
        .faults
        .iter()
        .map(|f| f.label.clone())
        .collect();
    let is_ekf = |x: &&&ResultRow| x.generator == "ekf";
    // Best detection per fault among UIOs, and the EKF's.
    let best = |ekf: bool, key: &dyn Fn(&ResultRow) -> f64| -> Option<(f64, String)> {
        rows.iter()
            .filter(|x| is_ekf(x) == ekf)
            .map(|x| (key(x), x.detector.clone()))
            .max_by(|a, c| a.0.total_cmp(&c.0))
    };
    let mut det = Vec::new();
    let mut iso = Vec::new();
    for (f, l) in labels.iter().enumerate() {
        let d = |x: &ResultRow| x.summary.faults[f].detection_rate;
        let i = |x: &ResultRow| x.summary.faults[f].isolation_rate;
        if let (Some(u), Some(e)) = (best(false, &d), best(true, &d)) {
            det.push(format!(
                "{l}: UIO best {}, EKF best {}",
                named(&u),
                named(&e)
            ));
        }
        if let (Some(u), Some(e)) = (best(false, &i), best(true, &i)) {
            iso.push(format!(
                "{l}: UIO best {}, EKF best {}",
                named(&u),
                named(&e)
            ));
        }
    }
    out.push(format!(
        "**\"Every fault is detected\"** — at {} false alarm per hour on {}, the best detection rates per fault are {}. A UIO decoupled from the paper's B_d cannot see f1 or f2 (`analyze`: not detectable); what a UIO detects there comes through the states it leaks.",
        b,
        r.paper,
        det.join("; ")
    ));
    out.push(format!(
        "**\"Each residual is sensitive only to its own fault\"** (isolation, here by fitting each sensor's fault hypothesis to all residuals): best isolation rates {}.",
        iso.join("; ")
    ));
    let fa: Vec<f64> = rows
        .iter()
        .filter_map(|x| x.held_out.map(|h| h.false_alarms.per_hour))
        .collect();
    let top = fa.iter().copied().fold(0.0, f64::max);
    let over: Vec<String> = rows
        .iter()
        .filter(|x| {
            x.held_out
                .is_some_and(|h| h.false_alarms.per_hour > 2.0 * b)
        })
        .map(|x| x.detector.clone())
        .collect();
    out.push(format!(
        "**\"No false alarms\"** — no detector is free of them; the budget sets how many. Held out, the detectors calibrated for {b} per hour raise between {:.2} and {:.2} per hour{}.",
        fa.iter().copied().fold(f64::INFINITY, f64::min),
        top,
        if over.is_empty() {
            String::new()
        } else {
            format!(" (above twice the budget: {})", over.join(", "))
        }
    ));
    let dist = |ekf: bool| -> Option<(f64, f64)> {
        let v: Vec<f64> = rows
            .iter()
            .filter(|x| is_ekf(x) == ekf)
            .filter_map(|x| x.held_out.map(|h| h.disturbance_alarms_per_min))
            .collect();
        (!v.is_empty()).then(|| {
            (
                v.iter().copied().fold(f64::INFINITY, f64::min),
                v.iter().copied().fold(0.0, f64::max),
            )
        })
    };
    if let (Some(u), Some(e)) = (dist(false), dist(true)) {
        out.push(format!(
            "**\"Disturbances are not taken for faults\"** — calibrated with the disturbances present, the UIO detectors raise {:.2} to {:.2} alarms per minute while they act, the EKF's {:.2} to {:.2}.",
            u.0, u.1, e.0, e.1
        ));
    }
    out
}

/// The robustness section: detectors calibrated on a family against the
/// nominal ones, whole-run scoring.
fn robustness(o: &mut String, r: &StudyResults) {
    if r.settings.quick {
        let _ = writeln!(
            o,
            "## Robustness: families of true robots\n\nLeft out of a quick study: the detectors calibrated on families (`designs/scenarios/robust/`) are rebuilt and compared by `uio-fdi report`.\n"
        );
        return;
    }
    if r.robustness.plants.is_empty() {
        return;
    }
    let _ = writeln!(o, "## Robustness: families of true robots\n");
    let _ = writeln!(
        o,
        "Each detector calibrated on a family (`scenarios/robust/NAME.yaml`: the true robot, the noise and the disturbances drawn afresh per run) against the shipped detectors of the same plant calibrated on one nominal scenario, on the nominal scenario, on every robust scenario of that plant and, on the closed-form arm, on the nominal scenario with a model error of size e (inertia × (1 + e), friction × (1 + {}e); the detectors keep the spec's model). {} runs each. Every alarm is scored: all FA/h counts the false alarm episodes over the whole run outside the fault windows and disturbances [95 % upper bound]; dist./min the false episodes per minute of disturbance; a/fault the episodes per detected fault; per fault: detection rate / mean delay / 95th-percentile delay / isolation rate. The settings of the robust detectors were tuned on `scenarios/training/robust/`, never on these scenarios.\n",
        super::robust::FRICTION_PER_ERROR,
        r.settings.runs
    );
    let _ = writeln!(
        o,
        "| detector | scenario | all FA/h | dist./min | a/fault | wrong diagnoses (runs) | faults |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|");
    for p in &r.robustness.plants {
        for x in &p.rows {
            let s = &x.summary;
            let w = &s.whole_run;
            let _ = writeln!(
                o,
                "| {} | {} | {} [≤ {}] | {:.2} | {} | {:.2} | {} |",
                x.detector,
                x.scenario,
                rate(w.false_alarms.per_hour),
                rate(w.false_alarms.upper_95_per_hour),
                w.disturbance_alarms_per_min,
                w.alarms_per_detected_fault
                    .map_or("–".into(), |v| format!("{v:.2}")),
                w.wrong_diagnosis_run_fraction,
                fault_cells(s)
            );
        }
    }
    let _ = writeln!(o);
}
