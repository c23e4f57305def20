//! A quick study of the plants other than the paper's arm: every scenario
//! in `designs/scenarios/plants/` is run on its own spec's plant (the
//! 6-DOF PUMA 560 from URDF, the DC motor given by its linear model). Per
//! scenario: the structural analysis, the designs (`qp` and `hybrid`, both
//! with the conditions that can hold held exactly, and on an arm the
//! model-free `kinematic` one, and the EKF baseline), each under CUSUM and
//! GLR with thresholds for [`OTHER_BUDGET`] false alarms per hour, the
//! Monte Carlo evaluation, and figures of the faults and of run 0's
//! residuals. The page is `plants/README.md` of the report; the 2-DOF
//! study's own page and figures do not depend on it.

use super::figures::{Figure, SHOWN_TEST, residual_figure};
use super::index::{held, opt_s};
use super::{
    DesignSummary, OTHER_BUDGET, Progress, ResultRow, StudySettings, files_in, result_row,
    summarize_design, uio_generators,
};
use crate::analysis::{self, Analysis};
use crate::conditions::System;
use crate::detection::IsolationSettings;
use crate::error::{Error, Result};
use crate::evaluate::plans_for;
use crate::evaluate::{self, DetectorResult, EvaluationSettings};
use crate::report::{self, Curve, FigureError, Image, Panel};
use crate::scenario::{Scenario, Trace, simulate};
use crate::settings::{HardConditions, Method};
use crate::spec::DesignSpec;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// The folder of the report the plants' page, figures and observers go to.
pub const PLANTS_DIR: &str = "plants";

/// What the quick study found on one plant's scenario.
#[derive(Serialize)]
pub struct PlantStudy {
    /// The scenario's name.
    pub scenario: String,
    /// What the plant is.
    pub plant: String,
    /// The spec file's name.
    pub spec: String,
    /// What any UIO can achieve on the spec's structure.
    pub analysis: Analysis,
    /// The designs and what `check` says of them.
    pub designs: Vec<DesignSummary>,
    /// Results per detector.
    pub results: Vec<ResultRow>,
    /// Full results (run 0's traces) for the figures.
    #[serde(skip)]
    pub full: Vec<DetectorResult>,
    /// Run 0: the ground truth.
    #[serde(skip)]
    pub truth: Trace,
    /// The scenario (fault labels, sensors, onsets).
    #[serde(skip)]
    pub scenario_data: Scenario,
}

/// The scenarios of `designs/scenarios/plants/`, sorted; none if the folder
/// is not there.
pub fn plant_scenarios(designs: &Path) -> Result<Vec<std::path::PathBuf>> {
    let dir = designs.join("scenarios").join(PLANTS_DIR);
    if !dir.is_dir() {
        return Ok(Vec::new());
    }
    let mut v = files_in(&dir, |p| p.extension().is_some_and(|x| x == "yaml"))?;
    v.sort();
    Ok(v)
}

/// The evaluation settings of the plants: those of the 2-DOF study's
/// other groups, with run 0's trace kept for the figures.
fn settings(s: &StudySettings) -> EvaluationSettings {
    EvaluationSettings {
        keep_trace: true,
        track_roc: false,
        ..s.other_evaluation()
    }
}

/// Read and check every plant scenario (and the spec each names), so that
/// the study refuses a bad one before any run.
pub fn load(s: &StudySettings) -> Result<Vec<Scenario>> {
    Ok(plant_scenarios(&s.designs)?
        .iter()
        .map(|p| Scenario::load(p))
        .collect::<std::result::Result<_, _>>()?)
}

/// Run the quick study on the plant scenarios [`load`] read; nothing is
/// written.
pub fn run(
    s: &StudySettings,
    scenarios: Vec<Scenario>,
    progress: &(dyn Fn(Progress<'_>) + Sync),
) -> Result<Vec<PlantStudy>> {
    let mut out = Vec::new();
    let ev = settings(s);
    let obs_dir = s.out.join(PLANTS_DIR).join("observers");
    for sc in scenarios {
        let name = evaluate::scenario_name(&sc);
        let spec = DesignSpec::load(&sc.spec_path)?;
        let sys = System::of(&sc.plant)?;
        let analysis = analysis::analyze(&sys)?;
        let mut designs = Vec::new();
        // The kinematic residual needs joint angles and rates: arms only.
        let mut methods = vec![("qp", Method::Qp), ("hybrid", Method::Hybrid)];
        if sc.plant.arm().is_some() {
            methods.push(("kinematic", Method::Kinematic));
        }
        for (dname, method) in methods {
            let mut st = spec.design.clone();
            st.method = method;
            st.hard = HardConditions::Feasible;
            if s.quick {
                st.ga.generations = st.ga.generations.min(5);
            }
            let label = if method == Method::Kinematic {
                "kinematic (model-free: q against the integral of its measured rate)".into()
            } else {
                format!("{method}, hard feasible")
            };
            designs.push(summarize_design(
                &spec,
                &sc.spec_path,
                &sys,
                &st,
                format!("{name}-{dname}"),
                label,
                &obs_dir,
            )?);
        }
        let mut gens = uio_generators(&designs, &sys, &sc.spec_path)?;
        // The EKF baseline on an arm (on a linear plant it has no model);
        // a quick study leaves it out on a URDF arm, whose complex-step
        // Jacobians cost more than the rest of the quick study together.
        let urdf = matches!(sc.plant.arm(), Some(crate::model::Arm::Serial(_)));
        if sc.plant.arm().is_some() && !(s.quick && urdf) {
            gens.push(
                crate::observer::GeneratorConfig::ekf(&sc.plant, &sc.noise_variances())
                    .map_err(|e| crate::files::FileError::invalid(&sc.spec_path, e))?
                    .renamed(&format!("{name}-ekf")),
            );
        }
        let plans = plans_for(&gens, &s.other_tests(), IsolationSettings::default());
        progress(Progress::Stage("plants"));
        let cal = evaluate::calibrate(&sc, &gens, &plans, &ev, &|_, _| {})?;
        let full = evaluate::evaluate(&sc, &cal, &ev, &|| {})?;
        let truth = simulate(&sc, 0).map_err(Error::from)?;
        out.push(PlantStudy {
            scenario: name,
            plant: sc.plant.kind.clone(),
            spec: sc
                .spec_path
                .file_name()
                .map_or_else(String::new, |f| f.to_string_lossy().into_owned()),
            analysis,
            designs,
            results: full.iter().map(result_row).collect(),
            full,
            truth,
            scenario_data: sc,
        });
    }
    Ok(out)
}

/// The fault onsets of a scenario, as figure markers.
fn markers(sc: &Scenario) -> Vec<(f64, String)> {
    sc.faults
        .iter()
        .enumerate()
        .map(|(i, f)| (f.start, sc.fault_label(i)))
        .collect()
}

/// The faults and disturbances of run 0: the channels that have any.
fn truth_figure(p: &PlantStudy) -> std::result::Result<Image, FigureError> {
    let sc = &p.scenario_data;
    let t: Vec<f64> = p.truth.samples.iter().map(|s| s.t).collect();
    let mut sensors: Vec<usize> = sc.faults.iter().map(|f| f.sensor).collect();
    sensors.sort_unstable();
    sensors.dedup();
    let faults = sensors
        .iter()
        .map(|&i| Curve {
            name: format!("f{} (y{} = {})", i + 1, i + 1, sc.plant.sensor_meaning(i)),
            x: t.clone(),
            y: p.truth.samples.iter().map(|s| s.f[i]).collect(),
        })
        .collect();
    let mut channels: Vec<usize> = sc.disturbances.iter().map(|d| d.channel).collect();
    channels.sort_unstable();
    channels.dedup();
    let dist = channels
        .iter()
        .map(|&i| Curve {
            name: format!("d{}", i + 1),
            x: t.clone(),
            y: p.truth.samples.iter().map(|s| s.d[i]).collect(),
        })
        .collect();
    report::line_panels(
        &format!("{}_faults", p.scenario),
        &format!("Faults and disturbances of {} ({})", p.scenario, p.plant),
        "time (s)",
        &[
            Panel {
                title: "sensor faults".into(),
                y_label: "fault (sensor units)".into(),
                curves: faults,
                markers: markers(sc),
                ..Default::default()
            },
            Panel {
                title: "disturbances".into(),
                y_label: "disturbance".into(),
                curves: dist,
                ..Default::default()
            },
        ],
        (1200, 700),
    )
}

/// Figures of every plant: (file in the report, PNG, caption), and the
/// figures that failed (file, why), checked as the study's own are.
pub fn figures(plants: &[PlantStudy]) -> (Vec<Figure>, Vec<(String, String)>) {
    let mut drawn = Vec::new();
    let mut emit = |file: String, caption: String, img: std::result::Result<Image, FigureError>| {
        drawn.push((format!("{PLANTS_DIR}/{file}"), caption, img));
    };
    for p in plants {
        let sc = &p.scenario_data;
        emit(
            format!("{}_faults.png", p.scenario),
            format!(
                "the sensor faults and disturbances of {}, run 0",
                p.scenario
            ),
            truth_figure(p),
        );
        let shown = format!("/{SHOWN_TEST}");
        for d in p.full.iter().filter(|d| d.detector.ends_with(&shown)) {
            let g = d.generators.join("+");
            emit(
                format!("residuals_{g}.png"),
                format!(
                    "the residuals of {g} on {}, run 0, with the alarms of its {} detector at {OTHER_BUDGET} false alarms per hour shaded and the fault onsets marked (axes in the units of the sensor each residual row is meant for)",
                    p.scenario, d.test
                ),
                residual_figure(&format!("residuals_{g}"), d, &markers(sc), &|i| {
                    sc.plant.sensor_meaning(i)
                }),
            );
        }
    }
    super::figures::encode(drawn)
}

/// The page `plants/README.md`; `figures` are (file in the report, caption).
pub fn page(s: &StudySettings, plants: &[PlantStudy], figures: &[(String, String)]) -> String {
    let ev = settings(s);
    let mut o = String::new();
    let _ = writeln!(o, "# Other plants: a quick study\n");
    let _ = writeln!(
        o,
        "Generated by `uio-fdi report{}` from the scenarios in `designs/scenarios/plants/`. Per scenario: what any UIO can achieve on its spec's structure (`uio-fdi analyze`), the designs (`qp`, `hybrid` at the spec's GA settings{}, and on an arm the model-free `kinematic` residual and the EKF baseline with its innovation residual{}), each under CUSUM and GLR with thresholds for {OTHER_BUDGET} false alarms per hour fitted on {} of fault-free runs (the scenario with its faults removed, its disturbances kept) and checked on as many held-out hours, then {} Monte Carlo runs of the scenario. Cells read detection rate / mean delay / isolation rate.\n",
        if s.quick { " --quick" } else { "" },
        if s.quick {
            ", at most 5 generations"
        } else {
            ""
        },
        if s.quick {
            " (left out on a URDF arm by `--quick`)"
        } else {
            ""
        },
        ev.calibration.hours.map_or_else(
            || format!("{:.2} h", 10.0 / OTHER_BUDGET),
            |h| format!("{h} h")
        ),
        ev.runs
    );
    if plants.is_empty() {
        let _ = writeln!(o, "No scenario in `designs/scenarios/plants/`.");
        return o;
    }
    for p in plants {
        let _ = writeln!(o, "## {} — {} (`{}`)\n", p.scenario, p.plant, p.spec);
        let det: Vec<String> = p
            .analysis
            .detectable
            .iter()
            .enumerate()
            .map(|(i, d)| format!("f{} {}", i + 1, if *d { "yes" } else { "**no**" }))
            .collect();
        let _ = writeln!(o, "Detectable by some UIO: {}.\n", det.join(", "));
        let _ = writeln!(
            o,
            "| design | method | spectral radius | fitness (24) |\n|---|---|---|---|"
        );
        for d in &p.designs {
            let _ = writeln!(
                o,
                "| {} | {} | {:.4} | {:.4e} |",
                d.name, d.method, d.check.spectral_radius, d.check.fitness.total
            );
        }
        let faults: Vec<String> = p
            .scenario_data
            .faults
            .iter()
            .enumerate()
            .map(|(i, _)| p.scenario_data.fault_label(i))
            .collect();
        let _ = writeln!(
            o,
            "\n| detector | held-out false alarms per hour [95 % bound] | {} |\n|---|---|{}",
            faults.join(" | "),
            "---|".repeat(faults.len())
        );
        for r in &p.results {
            let held = held(r);
            let cells: Vec<String> = r
                .summary
                .faults
                .iter()
                .map(|f| {
                    format!(
                        "{:.2} / {} / {:.2}",
                        f.detection_rate,
                        opt_s(f.mean_delay_s),
                        f.isolation_rate
                    )
                })
                .collect();
            let _ = writeln!(o, "| {} | {held} | {} |", r.detector, cells.join(" | "));
        }
        o.push('\n');
        let prefix = format!("{PLANTS_DIR}/");
        for (file, caption) in figures {
            let own = file.strip_prefix(&prefix).is_some_and(|f| {
                f.starts_with(&format!("{}_", p.scenario))
                    || f.starts_with(&format!("residuals_{}-", p.scenario))
            });
            if own {
                let local = file.strip_prefix(&prefix).unwrap_or(file);
                let _ = writeln!(o, "![{local}]({local})\n\n*{caption}.*\n");
            }
        }
    }
    o
}
