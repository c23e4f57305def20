//! The study's figures, drawn from [`StudyResults`] alone.

use super::{ROC_RATES, StudyResults};
use crate::conditions::Condition;
use crate::detection::TestKind;
use crate::evaluate::DetectorResult;
use crate::metrics::quantile;
use crate::report::{
    self, BarGroups, BoxStats, Curve, FigureError, Heatmap, Image, LinePanel, Panel, Scale,
};

/// A figure: file name, PNG bytes, caption.
pub type Figure = (String, Vec<u8>, String);

/// The test whose detectors the per-generator figures show.
pub const SHOWN_TEST: TestKind = TestKind::Glr;

const UNITS: [&str; 4] = ["rad", "rad", "rad/s", "rad/s"];

fn find<'a>(
    r: &'a StudyResults,
    generator: &str,
    test: TestKind,
    rate: f64,
    scenario: &str,
) -> Option<&'a DetectorResult> {
    let name = format!("{generator}/{test}");
    r.full
        .iter()
        .find(|d| d.detector == name && d.rate == Some(rate) && d.scenario == scenario)
}

/// The generators in study order.
pub fn generators(r: &StudyResults) -> Vec<String> {
    let mut v: Vec<String> = r.designs.iter().map(|d| d.name.clone()).collect();
    v.push("ekf".into());
    v
}

/// Alarm intervals of a boolean series, as (start, end) times.
fn intervals(t: &[f64], on: impl Fn(usize) -> bool) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut start = None;
    for (k, &tk) in t.iter().enumerate() {
        match (on(k), start) {
            (true, None) => start = Some(tk),
            (false, Some(s0)) => {
                out.push((s0, tk));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s0) = start {
        out.push((s0, *t.last().unwrap_or(&s0)));
    }
    out
}

/// Draw every figure; returns the figures made and those that failed.
pub fn all(r: &StudyResults) -> (Vec<Figure>, Vec<(String, String)>) {
    let mut drawn = Vec::new();
    let mut emit = |file: String, caption: String, img: Result<Image, FigureError>| {
        drawn.push((file, caption, img))
    };
    let budget = super::BUDGETS[0];
    emit(
        "faults_disturbances.png".into(),
        format!(
            "the sensor faults and disturbances of {}, run 0 (the paper's Table 4 faults; the disturbances are assumed, Table 5 is missing)",
            r.paper
        ),
        truth(r),
    );
    for g in generators(r) {
        if let Some(d) = find(r, &g, SHOWN_TEST, budget, &r.paper) {
            emit(
                format!("residuals_{g}.png"),
                format!(
                    "the residuals of {g} on {}, run 0, with the alarms of its {} detector at {budget} false alarm per hour shaded and the fault onsets marked",
                    r.paper, d.test
                ),
                residuals(r, d),
            );
            emit(
                format!("confusion_{g}.png"),
                format!(
                    "which sensor the {} detector of {g} declared for each fault of {} over {} runs (columns: sensors, then none: missed or no hypothesis fitted)",
                    d.test, r.paper, d.summary.runs
                ),
                confusion(d),
            );
        }
    }
    for t in TestKind::ALL {
        let shown: Vec<&DetectorResult> = generators(r)
            .iter()
            .filter_map(|g| find(r, g, t, budget, &r.paper))
            .collect();
        if shown.is_empty() {
            continue;
        }
        emit(
            format!("statistics_{t}.png"),
            format!(
                "the {t} test's statistic over its threshold per residual (log scale; 0 = at the threshold) for each generator on {}, run 0, at {budget} false alarm per hour",
                r.paper
            ),
            statistics(r, t, &shown),
        );
        emit(
            format!("roc_{t}.png"),
            format!(
                "the {t} test: mean detection rate and mean delay over the faults of {} against the false-alarm rate measured on held-out runs, thresholds set for {} to {} false alarms per hour (a measured 0 is drawn at the axis' 0.1 per hour)",
                r.paper,
                ROC_RATES[0],
                ROC_RATES[ROC_RATES.len() - 1]
            ),
            roc(r, t, &shown),
        );
    }
    emit(
        "delays.png".into(),
        format!(
            "detection delays of the {SHOWN_TEST} detectors at {budget} false alarm per hour on {} (detected runs only; whiskers min-max)",
            r.paper
        ),
        delays(r, budget),
    );
    emit(
        "false_alarms.png".into(),
        format!(
            "false alarms per hour measured on held-out fault-free runs, every generator and test at the budget of {budget} per hour (log scale; 0 drawn at 0.1)"
        ),
        false_alarms(r, budget),
    );
    emit(
        "sizes.png".into(),
        format!(
            "estimated fault sizes of the correct declarations of the {SHOWN_TEST} detectors at {budget} false alarm per hour on {}, against the true sizes",
            r.paper
        ),
        sizes(r, budget),
    );
    if let Some(img) = robustness(r) {
        emit(
            "robustness.png".into(),
            format!(
                "the shipped detectors of the paper's arm against a model error of size e on {} (true inertia × (1 + e), friction × (1 + {}e); the detectors keep the spec's model): false alarm episodes per hour over the whole run (log; 0 drawn at 0.1), mean detection and isolation rates over the faults",
                r.paper,
                super::robust::FRICTION_PER_ERROR
            ),
            img,
        );
    }
    emit(
        "ga_convergence.png".into(),
        "best and mean fitness (24) per generation of the hybrid, hybrid-none and ga designs (log scale)".into(),
        convergence(r),
    );
    emit(
        "conditions.png".into(),
        "conditions (16)-(23) of each design as grouped bars on a log scale".into(),
        conditions(r),
    );
    encode(drawn)
}

/// Encode and check drawn figures as PNG, side by side (the encoding is
/// most of a figure's time), in their order: the figures, and the ones
/// that failed with why.
pub fn encode(
    drawn: Vec<(String, String, Result<Image, FigureError>)>,
) -> (Vec<Figure>, Vec<(String, String)>) {
    use rayon::prelude::*;
    let done: Vec<(String, String, Result<Vec<u8>, String>)> = drawn
        .into_par_iter()
        .map(|(file, caption, img)| {
            let bytes = img
                .map_err(|e| e.to_string())
                .and_then(|im| im.to_png())
                .and_then(|b| report::verify_png_bytes(&b, &file).map(|_| b));
            (file, caption, bytes)
        })
        .collect();
    let mut ok = Vec::new();
    let mut failed = Vec::new();
    for (file, caption, bytes) in done {
        match bytes {
            Ok(b) => ok.push((file, b, caption)),
            Err(e) => failed.push((file, e)),
        }
    }
    (ok, failed)
}

fn truth(r: &StudyResults) -> Result<Image, FigureError> {
    let (Some(tr), Some(sc)) = (&r.truth, &r.paper_scenario) else {
        return Err(FigureError::Empty {
            figure: "faults_disturbances".into(),
            what: "the ground truth".into(),
        });
    };
    let t: Vec<f64> = tr.samples.iter().map(|s| s.t).collect();
    let faults: Vec<Curve> = (0..4)
        .map(|i| Curve {
            name: format!("f{} (sensor {}, {})", i + 1, i + 1, UNITS[i]),
            x: t.clone(),
            y: tr.samples.iter().map(|s| s.f[i]).collect(),
        })
        .collect();
    let dist: Vec<Curve> = (0..2)
        .map(|i| Curve {
            name: format!("d{} (joint {})", i + 1, i + 1),
            x: t.clone(),
            y: tr.samples.iter().map(|s| s.d[i]).collect(),
        })
        .collect();
    let markers: Vec<(f64, String)> = sc
        .faults
        .iter()
        .enumerate()
        .map(|(i, f)| (f.start, sc.fault_label(i)))
        .collect();
    report::line_panels(
        "faults_disturbances",
        &format!(
            "Faults and disturbances of {} (cf. the paper's Fig. 4)",
            r.paper
        ),
        "time (s)",
        &[
            Panel {
                title: "sensor faults".into(),
                y_label: "fault (rad, rad/s)".into(),
                curves: faults,
                markers: markers.clone(),
                ..Default::default()
            },
            Panel {
                title: "disturbances".into(),
                y_label: "disturbance (rad/s or N m)".into(),
                curves: dist,
                ..Default::default()
            },
        ],
        (1200, 800),
    )
}

fn markers(r: &StudyResults) -> Vec<(f64, String)> {
    r.paper_scenario
        .as_ref()
        .map(|sc| {
            sc.faults
                .iter()
                .enumerate()
                .map(|(i, f)| (f.start, sc.fault_label(i)))
                .collect()
        })
        .unwrap_or_default()
}

fn residuals(r: &StudyResults, d: &DetectorResult) -> Result<Image, FigureError> {
    let figure = format!("residuals_{}", d.generators.join("+"));
    residual_figure(&figure, d, &markers(r), &|i| {
        UNITS.get(i).unwrap_or(&"-").to_string()
    })
}

/// Run 0's residuals of `d`, one panel per channel with its alarms shaded
/// and the fault onsets `markers` marked; `unit(i)` labels channel i's axis.
pub(super) fn residual_figure(
    figure: &str,
    d: &DetectorResult,
    markers: &[(f64, String)],
    unit: &dyn Fn(usize) -> String,
) -> Result<Image, FigureError> {
    let Some(tr) = &d.trace else {
        return Err(FigureError::Empty {
            figure: figure.to_string(),
            what: "run 0's trace".into(),
        });
    };
    let c = tr.r.first().map_or(0, Vec::len);
    let panels: Vec<Panel> = (0..c)
        .map(|i| {
            let title = format!("residual r{}", i + 1);
            if d.zero_by_design.get(i).copied().unwrap_or(false) {
                return Panel {
                    title,
                    note: Some(format!(
                        "r{} is zero by design (its calibration spread is below 1e-9 of the others'): no fault reaches it, and it is not tested",
                        i + 1
                    )),
                    ..Default::default()
                };
            }
            Panel {
                title,
                y_label: format!("r{} ({})", i + 1, unit(i)),
                curves: vec![Curve {
                    name: format!("r{}", i + 1),
                    x: tr.t.clone(),
                    y: tr.r.iter().map(|v| v[i]).collect(),
                }],
                shaded: intervals(&tr.t, |k| tr.alarm[k][i]),
                markers: markers.to_vec(),
                ..Default::default()
            }
        })
        .collect();
    report::line_panels(
        figure,
        &format!(
            "Residuals of {} on {}, run 0; alarms of {} at {} false alarm per hour",
            d.generators.join("+"),
            d.scenario,
            d.test,
            d.rate.unwrap_or(0.0)
        ),
        "time (s)",
        &panels,
        (1300, 1300),
    )
}

fn statistics(
    r: &StudyResults,
    t: TestKind,
    shown: &[&DetectorResult],
) -> Result<Image, FigureError> {
    let figure = format!("statistics_{t}");
    let panels: Vec<Panel> = shown
        .iter()
        .map(|d| {
            let g = d.generators.join("+");
            let Some(tr) = &d.trace else {
                return Panel {
                    title: g,
                    note: Some("no trace".into()),
                    ..Default::default()
                };
            };
            let c = tr.r.first().map_or(0, Vec::len);
            let live: Vec<usize> = (0..c)
                .filter(|&i| !d.zero_by_design.get(i).copied().unwrap_or(false))
                .collect();
            if live.is_empty() {
                return Panel {
                    title: g,
                    note: Some("every residual is zero by design".into()),
                    ..Default::default()
                };
            }
            let mut curves: Vec<Curve> = live
                .iter()
                .map(|&i| Curve {
                    name: format!("r{}", i + 1),
                    x: tr.t.clone(),
                    y: tr
                        .statistic
                        .iter()
                        .map(|s| (s[i] / tr.threshold[i]).max(1e-3).log10())
                        .collect(),
                })
                .collect();
            curves.push(Curve {
                name: "threshold".into(),
                x: vec![tr.t[0], *tr.t.last().unwrap_or(&tr.t[0])],
                y: vec![0.0, 0.0],
            });
            Panel {
                title: format!("{g} ({} false alarms per hour held out)", held(d)),
                y_label: "log10(statistic / threshold)".into(),
                curves,
                shaded: intervals(&tr.t, |k| tr.alarm[k].iter().any(|a| *a)),
                markers: markers(r),
                ..Default::default()
            }
        })
        .collect();
    report::line_panels(
        &figure,
        &format!("{t} statistics over their thresholds on {}, run 0", r.paper),
        "time (s)",
        &panels,
        (1300, 220 * panels.len() as u32 + 80),
    )
}

fn held(d: &DetectorResult) -> String {
    d.held_out
        .map(|h| format!("{:.2}", h.false_alarms.per_hour))
        .unwrap_or_else(|| "–".into())
}

fn confusion(d: &DetectorResult) -> Result<Image, FigureError> {
    let figure = format!("confusion_{}", d.generators.join("+"));
    let sensors = d
        .summary
        .faults
        .first()
        .map_or(0, |f| f.confusion.len().saturating_sub(1));
    let h = Heatmap {
        rows: d.summary.faults.iter().map(|f| f.label.clone()).collect(),
        cols: (1..=sensors)
            .map(|i| format!("sensor {i}"))
            .chain(std::iter::once("none".to_string()))
            .collect(),
        values: d
            .summary
            .faults
            .iter()
            .map(|f| f.confusion.iter().map(|&v| v as f64).collect())
            .collect(),
    };
    report::heatmap(
        &figure,
        &format!(
            "Declared sensor per fault: {} on {}, {} runs",
            d.detector, d.scenario, d.summary.runs
        ),
        ("declared", "true fault"),
        &h,
        (1000, 750),
    )
}

fn roc(r: &StudyResults, t: TestKind, shown: &[&DetectorResult]) -> Result<Image, FigureError> {
    let floor = ROC_RATES[0];
    let xr = (floor, ROC_RATES[ROC_RATES.len() - 1] * 1.2);
    let point_x = |p: &crate::evaluate::RocPoint| {
        p.held_out
            .map_or(p.target_per_hour, |h| h.per_hour)
            .max(floor)
    };
    let det: Vec<Curve> = shown
        .iter()
        .filter(|d| !d.roc.is_empty())
        .map(|d| Curve {
            name: d.generators.join("+"),
            x: d.roc.iter().map(point_x).collect(),
            y: d.roc.iter().map(|p| p.detection_rate).collect(),
        })
        .collect();
    let delay: Vec<Curve> = shown
        .iter()
        .filter(|d| d.roc.iter().any(|p| p.mean_delay_s.is_some()))
        .map(|d| {
            let pts: Vec<(f64, f64)> = d
                .roc
                .iter()
                .filter_map(|p| p.mean_delay_s.map(|v| (point_x(p), v)))
                .collect();
            Curve {
                name: d.generators.join("+"),
                x: pts.iter().map(|p| p.0).collect(),
                y: pts.iter().map(|p| p.1).collect(),
            }
        })
        .collect();
    let mut panels = vec![LinePanel {
        title: "detection rate".into(),
        labels: (
            "false alarms per hour, held out (log)".into(),
            "mean detection rate over the faults (-)".into(),
        ),
        curves: det,
        scale: Scale::LogX,
        x_range: Some(xr),
    }];
    if !delay.is_empty() {
        panels.push(LinePanel {
            title: "mean delay".into(),
            labels: (
                "false alarms per hour, held out (log)".into(),
                "mean delay of the detected faults (s)".into(),
            ),
            curves: delay,
            scale: Scale::LogX,
            x_range: Some(xr),
        });
    }
    let cols = panels.len();
    report::lines_grid(
        &format!("roc_{t}"),
        &format!(
            "{t}: detection against held-out false alarms on {}",
            r.paper
        ),
        &panels,
        (1, cols),
        (1500, 700),
    )
}

fn box_of(hist: &[u64], dt: f64) -> Option<BoxStats> {
    let q = |p: f64| quantile(hist, p).map(|d| d as f64 * dt);
    Some(BoxStats {
        low: q(0.0)?,
        q1: q(0.25)?,
        median: q(0.5)?,
        q3: q(0.75)?,
        high: q(1.0)?,
    })
}

fn delays(r: &StudyResults, budget: f64) -> Result<Image, FigureError> {
    let dt = r.paper_scenario.as_ref().map_or(0.01, |s| s.plant.dt);
    let shown: Vec<&DetectorResult> = generators(r)
        .iter()
        .filter_map(|g| find(r, g, SHOWN_TEST, budget, &r.paper))
        .collect();
    let names: Vec<String> = shown.iter().map(|d| d.generators.join("+")).collect();
    let n_faults = shown.first().map_or(0, |d| d.summary.faults.len());
    let groups: Vec<(String, Vec<Option<BoxStats>>)> = (0..n_faults)
        .map(|f| {
            (
                shown[0].summary.faults[f].label.clone(),
                shown
                    .iter()
                    .map(|d| box_of(&d.aggregate.faults[f].delays, dt))
                    .collect(),
            )
        })
        .collect();
    report::box_plot(
        "delays",
        &format!(
            "Detection delays of the {SHOWN_TEST} detectors at {budget} false alarm per hour on {}",
            r.paper
        ),
        "delay after onset (s)",
        &names,
        &groups,
        (1300, 800),
    )
}

fn false_alarms(r: &StudyResults, budget: f64) -> Result<Image, FigureError> {
    let gens = generators(r);
    let tests: Vec<TestKind> = TestKind::ALL.to_vec();
    let values = tests
        .iter()
        .map(|t| {
            gens.iter()
                .map(|g| {
                    find(r, g, *t, budget, &r.paper)
                        .and_then(|d| d.held_out)
                        .map_or(0.0, |h| h.false_alarms.per_hour)
                })
                .collect()
        })
        .collect();
    report::bars(
        "false_alarms",
        &format!(
            "Held-out false alarms per hour at a budget of {budget} per hour (log; floor 0.1)"
        ),
        ("test", "false alarms (1/h)"),
        &BarGroups {
            groups: tests.iter().map(|t| t.to_string()).collect(),
            series: gens,
            values,
        },
        Some(0.1),
        (1300, 800),
    )
}

fn sizes(r: &StudyResults, budget: f64) -> Result<Image, FigureError> {
    let shown: Vec<&DetectorResult> = generators(r)
        .iter()
        .filter_map(|g| find(r, g, SHOWN_TEST, budget, &r.paper))
        .collect();
    let Some(first) = shown.first() else {
        return Err(FigureError::Empty {
            figure: "sizes".into(),
            what: "the detectors".into(),
        });
    };
    let mut series = vec!["true size".to_string()];
    series.extend(shown.iter().map(|d| d.generators.join("+")));
    let values = first
        .summary
        .faults
        .iter()
        .enumerate()
        .map(|(f, fs)| {
            let mut v = vec![fs.magnitude.abs()];
            v.extend(shown.iter().map(|d| {
                d.summary.faults[f]
                    .mean_estimated_size
                    .map_or(0.0, f64::abs)
            }));
            v
        })
        .collect();
    report::bars(
        "sizes",
        &format!(
            "Estimated fault sizes (correct declarations, mean |size|) of the {SHOWN_TEST} detectors on {}",
            r.paper
        ),
        ("fault", "size (rad or rad/s, log; 0 = none declared)"),
        &BarGroups {
            groups: first
                .summary
                .faults
                .iter()
                .map(|f| f.label.clone())
                .collect(),
            series,
            values,
        },
        Some(1e-3),
        (1300, 800),
    )
}

fn convergence(r: &StudyResults) -> Result<Image, FigureError> {
    let mut curves = Vec::new();
    for d in &r.designs {
        if let Some(h) = &d.history {
            let x: Vec<f64> = (0..h.best.len()).map(|g| g as f64).collect();
            curves.push(Curve {
                name: format!("{} best", d.name),
                x: x.clone(),
                y: h.best.clone(),
            });
            let (xm, ym): (Vec<f64>, Vec<f64>) = x
                .iter()
                .copied()
                .zip(h.mean.iter().copied())
                .filter(|(_, v)| v.is_finite())
                .unzip();
            curves.push(Curve {
                name: format!("{} mean", d.name),
                x: xm,
                y: ym,
            });
        }
    }
    report::lines(
        "ga_convergence",
        "GA convergence: best and mean fitness (24) of the stable members per generation",
        ("generation", "fitness (24) (-)"),
        &curves,
        Scale::LogY,
        (1100, 800),
    )
}

fn conditions(r: &StudyResults) -> Result<Image, FigureError> {
    let conds = Condition::ALL;
    let values = conds
        .iter()
        .map(|&c| {
            r.designs
                .iter()
                .map(|d| {
                    if c == Condition::Stable {
                        d.check.spectral_radius
                    } else {
                        d.check.residuals.get(c.key()).copied().unwrap_or(0.0)
                    }
                })
                .collect()
        })
        .collect();
    report::bars(
        "conditions",
        "Conditions per design: (16) spectral radius, (17)-(23) ||left-hand side||_F (log; floor 1e-16)",
        ("condition", "value (-)"),
        &BarGroups {
            groups: conds.iter().map(|c| format!("({c})")).collect(),
            series: r.designs.iter().map(|d| d.name.clone()).collect(),
            values,
        },
        Some(1e-16),
        (1400, 800),
    )
}

/// The figure of `detect`: per residual, the residual and its statistic
/// over the threshold (log scale), alarms shaded.
pub fn detection_plot(
    name: &str,
    tr: &crate::evaluate::Trace,
    log: &std::path::Path,
) -> Result<Image, FigureError> {
    let c = tr.r.first().map_or(0, Vec::len);
    let mut panels = Vec::new();
    for i in 0..c {
        let shaded = intervals(&tr.t, |k| tr.alarm[k][i]);
        if !tr.threshold[i].is_finite() {
            panels.push(Panel {
                title: format!("residual r{}", i + 1),
                note: Some(format!("r{} is zero by design: not tested", i + 1)),
                ..Default::default()
            });
            continue;
        }
        panels.push(Panel {
            title: format!("residual r{}", i + 1),
            y_label: format!("r{}", i + 1),
            curves: vec![Curve {
                name: format!("r{}", i + 1),
                x: tr.t.clone(),
                y: tr.r.iter().map(|v| v[i]).collect(),
            }],
            shaded: shaded.clone(),
            ..Default::default()
        });
        panels.push(Panel {
            title: format!(
                "statistic of r{} over its threshold {:.3e}",
                i + 1,
                tr.threshold[i]
            ),
            y_label: "log10(statistic / threshold)".into(),
            curves: vec![
                Curve {
                    name: "statistic".into(),
                    x: tr.t.clone(),
                    y: tr
                        .statistic
                        .iter()
                        .map(|s| (s[i] / tr.threshold[i]).max(1e-3).log10())
                        .collect(),
                },
                Curve {
                    name: "threshold".into(),
                    x: vec![tr.t[0], *tr.t.last().unwrap_or(&tr.t[0])],
                    y: vec![0.0, 0.0],
                },
            ],
            shaded,
            ..Default::default()
        });
    }
    let h = (200 * panels.len() as u32 + 80).min(4000);
    report::line_panels(
        "detect",
        &format!("Detector {name} on {}", log.display()),
        "time (s)",
        &panels,
        (1300, h),
    )
}

/// Whole-run false alarms, detection and isolation against the model
/// error, one curve per detector of the sweep (none without a sweep).
fn robustness(r: &StudyResults) -> Option<Result<Image, FigureError>> {
    let plant = r
        .robustness
        .plants
        .iter()
        .find(|p| p.rows.iter().any(|x| x.model_error.is_some()))?;
    let mut names: Vec<&str> = Vec::new();
    for x in &plant.rows {
        if x.model_error.is_some() && !names.contains(&x.detector.as_str()) {
            names.push(&x.detector);
        }
    }
    let mean = |v: Vec<f64>| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let curve = |name: &str, y: &dyn Fn(&crate::metrics::Summary) -> f64| {
        let pts: Vec<(f64, f64)> = plant
            .rows
            .iter()
            .filter(|x| x.detector == name)
            .filter_map(|x| x.model_error.map(|e| (e, y(&x.summary))))
            .collect();
        Curve {
            name: name.to_string(),
            x: pts.iter().map(|p| p.0).collect(),
            y: pts.iter().map(|p| p.1).collect(),
        }
    };
    let panel =
        |title: &str, label: &str, scale, y: &dyn Fn(&crate::metrics::Summary) -> f64| LinePanel {
            title: title.into(),
            labels: ("model error e (-)".into(), label.into()),
            curves: names.iter().map(|n| curve(n, y)).collect(),
            scale,
            x_range: None,
        };
    let panels = [
        panel(
            "false alarms",
            "false alarm episodes per hour, whole run (log)",
            Scale::LogY,
            &|s| s.whole_run.false_alarms.per_hour.max(0.1),
        ),
        panel(
            "detection",
            "mean detection rate (-)",
            Scale::Linear,
            &|s| mean(s.faults.iter().map(|f| f.detection_rate).collect()),
        ),
        panel(
            "isolation",
            "mean isolation rate (-)",
            Scale::Linear,
            &|s| mean(s.faults.iter().map(|f| f.isolation_rate).collect()),
        ),
    ];
    Some(report::lines_grid(
        "robustness",
        &format!("Detectors against model error on {}", r.paper),
        &panels,
        (1, 3),
        (1800, 650),
    ))
}
