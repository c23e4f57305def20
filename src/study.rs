//! The whole study behind `uio-fdi report`: design with each method, check
//! and analyse, evaluate every design and the EKF on every shipped scenario,
//! sweep t_β for ROC curves, draw the figures and write the index page.
//! Every number in the index comes from this run.

use crate::analysis::{self, Analysis};
use crate::conditions::System;
use crate::design::{self, CheckReport, system_of};
use crate::error::{Error, Result, SpecError};
use crate::evaluate::{self, EvaluationSettings, GeneratorSpec, PairResult};
use crate::files;
use crate::ga::History;
use crate::metrics::quantile;
use crate::observer::ObserverFile;
use crate::report::{self, BarGroups, BoxStats, Curve, FigureError, Heatmap, Image, Panel};
use crate::scenario::{Scenario, simulate};
use crate::spec::{DesignSpec, HardSpec, Method, Plant};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Settings of the study.
#[derive(Debug, Clone, PartialEq)]
pub struct StudySettings {
    /// Folder with `manipulator-2dof.yaml`, `paper-published.observer.yaml` and `scenarios/`.
    pub designs: PathBuf,
    /// Output folder.
    pub out: PathBuf,
    /// Monte Carlo runs per scenario.
    pub runs: usize,
    /// Fewer runs and generations (tests, CI).
    pub quick: bool,
}

impl StudySettings {
    /// The defaults: `designs/` → `reports/`, 100 runs.
    pub fn new(designs: PathBuf, out: PathBuf, runs: Option<usize>, quick: bool) -> Self {
        Self {
            designs,
            out,
            runs: runs.unwrap_or(if quick { 8 } else { 100 }),
            quick,
        }
    }
    fn calibration_runs(&self) -> usize {
        if self.quick { 4 } else { 20 }
    }
    fn roc_t_betas(&self) -> Vec<f64> {
        if self.quick {
            vec![1.5, 3.0, 5.0]
        } else {
            vec![1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0]
        }
    }
    fn roc_runs(&self) -> usize {
        if self.quick { 4 } else { 20 }
    }
}

/// What the study produced.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyOutcome {
    /// Figures written (file names in the output folder).
    pub figures: Vec<String>,
    /// The index page.
    pub index: PathBuf,
}

/// What [`run`] reports as it goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress<'a> {
    /// A stage starts: designs, analysis, evaluation, roc, figures, index.
    Stage(&'a str),
    /// Within the evaluation stage: Monte Carlo runs finished of all.
    Runs {
        /// Runs finished.
        done: usize,
        /// Runs in the stage.
        total: usize,
    },
}

/// The stages of [`run`], in order.
pub const STAGES: [&str; 6] = [
    "designs",
    "analysis",
    "evaluation",
    "roc",
    "figures",
    "index",
];

struct NamedDesign {
    name: String,
    method: String,
    file: ObserverFile,
    check: CheckReport,
    history: Option<History>,
}

fn invalid(path: &Path, field: &str, message: String) -> Error {
    Error::Invalid {
        path: path.to_path_buf(),
        source: SpecError::new(field, message),
    }
}

/// The shipped scenarios: every `*.yaml` in `designs/scenarios`, sorted, with `paper` first.
pub fn shipped_scenarios(designs: &Path) -> Result<Vec<PathBuf>> {
    let dir = designs.join("scenarios");
    let rd = std::fs::read_dir(&dir).map_err(|source| Error::Read {
        path: dir.clone(),
        source,
    })?;
    let mut v: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "yaml"))
        .collect();
    v.sort_by_key(|p| (p.file_stem().is_none_or(|s| s != "paper"), p.clone()));
    if v.is_empty() {
        return Err(invalid(
            &dir,
            "scenarios",
            "no scenario files (*.yaml) found".into(),
        ));
    }
    Ok(v)
}

/// Run the study; `progress` is told as each stage starts and as runs
/// finish. Every input (spec, published observer, scenarios) is read and
/// checked first, and every output file is staged and lands only at the
/// end: a failure anywhere leaves the previous report as it was.
pub fn run(s: &StudySettings, progress: &(dyn Fn(Progress<'_>) + Sync)) -> Result<StudyOutcome> {
    let stage = |name: &str| progress(Progress::Stage(name));
    let spec_path = s.designs.join("manipulator-2dof.yaml");
    let plant = DesignSpec::load(&spec_path)?;
    let sys = system_of(&plant)?;
    let scenarios: Vec<Scenario> = shipped_scenarios(&s.designs)?
        .iter()
        .map(|p| Scenario::load(p))
        .collect::<Result<_>>()?;
    let published_path = s.designs.join("paper-published.observer.yaml");
    let published = ObserverFile::load(&published_path)?;
    for sc in &scenarios {
        let sc_sys = system_of(&sc.plant)?;
        published.generator_params(&published_path, &sc.plant, &sc_sys, false)?;
    }
    let mut out = files::OutputSet::new();

    stage("designs");
    let designs = make_designs(s, &plant, &sys, &spec_path, published, &mut out)?;

    stage("analysis");
    let analysis = analysis::analyze(&sys)?;
    let feasible = analysis::select_feasible(&sys)?;

    stage("evaluation");
    let mut gens: Vec<GeneratorSpec> = designs
        .iter()
        .map(|d| {
            Ok(GeneratorSpec::Uio {
                name: d.name.clone(),
                params: d
                    .file
                    .params(&sys)
                    .map_err(|e| invalid(&spec_path, &d.name, e.to_string()))?,
            })
        })
        .collect::<Result<_>>()?;
    gens.push(GeneratorSpec::Ekf {
        name: "ekf".into(),
        settings: plant.ekf,
    });
    let base = EvaluationSettings {
        runs: s.runs,
        calibration_runs: s.calibration_runs(),
        ..EvaluationSettings::default()
    };
    for sc in &scenarios {
        evaluate::check_inputs(sc, &gens, &base)?;
    }
    let total = s.runs * scenarios.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let on_run = || {
        let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        progress(Progress::Runs { done: d, total });
    };
    let mut results: Vec<PairResult> = Vec::new();
    for (i, sc) in scenarios.iter().enumerate() {
        let e = EvaluationSettings {
            keep_trace: i == 0,
            ..base
        };
        results.extend(evaluate::evaluate_scenario(sc, &gens, &e, &on_run)?);
    }

    stage("roc");
    let paper = &scenarios[0];
    let mut roc: Vec<Curve> = gens
        .iter()
        .map(|g| Curve {
            name: g.name().to_string(),
            x: vec![],
            y: vec![],
        })
        .collect();
    // The band is centre ± t_β · spread: the paper scenario's calibrations
    // from the evaluation above serve every t_β.
    let paper_name = evaluate::scenario_name(paper);
    let paper_cals: Vec<_> = results
        .iter()
        .filter(|p| p.scenario == paper_name)
        .map(|p| &p.calibration)
        .collect();
    let e = EvaluationSettings {
        runs: s.roc_runs(),
        ..base
    };
    for tb in s.roc_t_betas() {
        let cals = paper_cals.iter().map(|c| c.with_t_beta(tb)).collect();
        for (c, p) in roc.iter_mut().zip(evaluate::evaluate_with_calibration(
            paper,
            &gens,
            &e,
            cals,
            &|| {},
        )?) {
            let det = p
                .summary
                .faults
                .iter()
                .map(|f| f.detection_rate)
                .sum::<f64>()
                / p.summary.faults.len().max(1) as f64;
            // Floor for the log axis: "no false alarm" is drawn at 0.01/min.
            c.x.push(p.summary.false_alarms_per_min.max(0.01));
            c.y.push(det);
        }
    }

    stage("figures");
    let mut figures = Vec::new();
    let mut failed = Vec::new();
    let mut pngs: Vec<(String, Vec<u8>)> = Vec::new();
    let mut emit = |file: String, img: std::result::Result<Image, FigureError>| {
        let r = img
            .map_err(|e| e.to_string())
            .and_then(|im| im.to_png())
            .and_then(|bytes| report::verify_png_bytes(&bytes, &file).map(|_| bytes));
        match r {
            Ok(bytes) => {
                figures.push(file.clone());
                pngs.push((file, bytes));
            }
            Err(e) => failed.push((file, e)),
        }
    };
    let truth = simulate(paper, 0).map_err(Error::from)?;
    emit("faults_disturbances.png".into(), fig_truth(paper, &truth));
    for p in results.iter().filter(|p| p.scenario == paper_name) {
        if let Some(tr) = &p.trace {
            emit(
                format!("residuals_{}.png", p.generator),
                fig_residuals(paper, p, tr),
            );
        }
        emit(format!("signature_{}.png", p.generator), fig_signature(p));
    }
    emit("ga_convergence.png".into(), fig_convergence(&designs));
    emit(
        "delays.png".into(),
        fig_delays(&results, &paper_name, paper.plant.dt),
    );
    emit("false_alarms.png".into(), fig_false_alarms(&results));
    emit(
        "roc.png".into(),
        report::lines(
            "roc",
            &format!("ROC on `{paper_name}`: t_beta from {:?}", s.roc_t_betas()),
            (
                "false alarms per minute of fault-free time (1/min, log; 0.01 = none)",
                "mean detection rate over the faults (-)",
            ),
            &roc,
            report::Scale::LogX,
            (1100, 800),
        ),
    );
    emit("conditions.png".into(), fig_conditions(&designs));

    if !failed.is_empty() {
        return Err(Error::Report(failed));
    }
    for (file, bytes) in &pngs {
        out.add_bytes(&s.out.join(file), bytes)?;
    }

    stage("index");
    let index = s.out.join("README.md");
    let text = index_page(
        s,
        &designs,
        &analysis,
        &feasible.note,
        &results,
        &figures,
        &roc,
    );
    out.add_bytes(&index, text.as_bytes())?;
    out.commit()?;
    Ok(StudyOutcome { figures, index })
}

fn make_designs(
    s: &StudySettings,
    plant: &Plant,
    sys: &System,
    spec_path: &Path,
    published: ObserverFile,
    files_out: &mut files::OutputSet,
) -> Result<Vec<NamedDesign>> {
    let mut out = Vec::new();
    let published_path = s.designs.join("paper-published.observer.yaml");
    let params = published.params(sys).map_err(|source| Error::Invalid {
        path: published_path.clone(),
        source,
    })?;
    out.push(NamedDesign {
        name: "published".into(),
        method: "printed in the paper".into(),
        check: design::check(sys, &params, &plant.design)?,
        file: published,
        history: None,
    });
    let variants: [(&str, Method, HardSpec); 5] = [
        ("hybrid", Method::Hybrid, HardSpec::Feasible),
        ("hybrid-none", Method::Hybrid, HardSpec::None),
        ("qp", Method::Qp, HardSpec::Feasible),
        ("ga", Method::Ga, HardSpec::Feasible),
        ("analytic", Method::Analytic, HardSpec::Feasible),
    ];
    let obs_dir = s.out.join("observers");
    for (name, method, hard) in variants {
        let mut st = plant.design.clone();
        st.method = method;
        st.hard = hard.clone();
        if s.quick {
            st.ga.generations = 10;
        }
        let d = design::design(plant, &st, &|_, _| {})?;
        let file = d.to_file(Some(files::relative_path(spec_path, &obs_dir)));
        let path = obs_dir.join(format!("{name}.observer.yaml"));
        let text = files::to_yaml(&file).map_err(|source| Error::Yaml {
            path: path.clone(),
            source,
        })?;
        files_out.add_bytes(&path, text.as_bytes())?;
        out.push(NamedDesign {
            name: name.into(),
            method: format!(
                "{method}, hard {}",
                match hard {
                    HardSpec::Feasible => "feasible".to_string(),
                    HardSpec::None => "none".to_string(),
                    HardSpec::List(l) => format!("{l:?}"),
                }
            ),
            check: design::check(sys, &d.params, &plant.design)?,
            history: d.history.clone(),
            file,
        });
    }
    Ok(out)
}

fn fig_truth(
    sc: &Scenario,
    tr: &crate::scenario::Trace,
) -> std::result::Result<Image, FigureError> {
    let t: Vec<f64> = tr.samples.iter().map(|s| s.t).collect();
    let unit = ["rad", "rad", "rad/s", "rad/s"];
    let faults: Vec<Curve> = (0..4)
        .map(|i| Curve {
            name: format!("f{} (sensor {}, {})", i + 1, i + 1, unit[i]),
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
            "Faults and disturbances of `{}` (cf. the paper's Fig. 4)",
            evaluate::scenario_name(sc)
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

fn fig_residuals(
    sc: &Scenario,
    p: &PairResult,
    tr: &evaluate::ResidualTrace,
) -> std::result::Result<Image, FigureError> {
    let c = tr.r.first().map_or(0, Vec::len);
    let unit = ["rad", "rad", "rad/s", "rad/s"];
    let panels: Vec<Panel> = (0..c)
        .map(|i| {
            let mut shaded = Vec::new();
            let mut start = None;
            for (k, a) in tr.alarm.iter().enumerate() {
                match (a[i], start) {
                    (true, None) => start = Some(tr.t[k]),
                    (false, Some(s0)) => {
                        shaded.push((s0, tr.t[k]));
                        start = None;
                    }
                    _ => {}
                }
            }
            if let Some(s0) = start {
                shaded.push((s0, *tr.t.last().unwrap_or(&s0)));
            }
            let markers = sc
                .faults
                .iter()
                .enumerate()
                .map(|(i, f)| (f.start, sc.fault_label(i)))
                .collect();
            Panel {
                title: format!("residual r{} (meant for f{})", i + 1, i + 1),
                y_label: format!("r{} ({})", i + 1, unit.get(i).unwrap_or(&"-")),
                curves: vec![Curve {
                    name: format!("r{}", i + 1),
                    x: tr.t.clone(),
                    y: tr.r.iter().map(|r| r[i]).collect(),
                }],
                band: Some((
                    tr.t.clone(),
                    tr.lo.iter().map(|v| v[i]).collect(),
                    tr.hi.iter().map(|v| v[i]).collect(),
                )),
                shaded,
                markers,
            }
        })
        .collect();
    report::line_panels(
        &format!("residuals_{}", p.generator),
        &format!(
            "Residuals of `{}` on `{}`, run 0, {} band (t_beta {})",
            p.generator, p.scenario, p.calibration.settings.kind, p.calibration.settings.t_beta
        ),
        "time (s)",
        &panels,
        (1300, 1300),
    )
}

fn fig_signature(p: &PairResult) -> std::result::Result<Image, FigureError> {
    let h = Heatmap {
        rows: p.summary.faults.iter().map(|f| f.label.clone()).collect(),
        cols: (1..=p.summary.signature.first().map_or(0, Vec::len))
            .map(|i| format!("r{i}"))
            .collect(),
        values: p.summary.signature.clone(),
    };
    report::heatmap(
        &format!("signature_{}", p.generator),
        &format!(
            "Fault signature of `{}` on `{}`: fraction of the fault's active time in alarm",
            p.generator, p.scenario
        ),
        ("residual", "fault"),
        &h,
        (900, 750),
    )
}

fn fig_convergence(designs: &[NamedDesign]) -> std::result::Result<Image, FigureError> {
    let mut curves = Vec::new();
    for d in designs {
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
        report::Scale::LogY,
        (1100, 800),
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

fn fig_delays(
    results: &[PairResult],
    scenario: &str,
    dt: f64,
) -> std::result::Result<Image, FigureError> {
    let pairs: Vec<&PairResult> = results.iter().filter(|p| p.scenario == scenario).collect();
    let names: Vec<String> = pairs.iter().map(|p| p.generator.clone()).collect();
    let n_faults = pairs.first().map_or(0, |p| p.aggregate.faults.len());
    let groups: Vec<(String, Vec<Option<BoxStats>>)> = (0..n_faults)
        .map(|f| {
            let label = pairs[0].summary.faults[f].label.clone();
            (
                label,
                pairs
                    .iter()
                    .map(|p| box_of(&p.aggregate.faults[f].delays, dt))
                    .collect(),
            )
        })
        .collect();
    report::box_plot(
        "delays",
        &format!(
            "Detection delay over the Monte Carlo runs of `{scenario}` (detected runs only; whiskers min-max)"
        ),
        "delay after onset (s)",
        &names,
        &groups,
        (1300, 800),
    )
}

fn fig_false_alarms(results: &[PairResult]) -> std::result::Result<Image, FigureError> {
    let mut gens: Vec<String> = Vec::new();
    let mut scs: Vec<String> = Vec::new();
    for p in results {
        if !gens.contains(&p.generator) {
            gens.push(p.generator.clone());
        }
        if !scs.contains(&p.scenario) {
            scs.push(p.scenario.clone());
        }
    }
    let values = gens
        .iter()
        .map(|g| {
            scs.iter()
                .map(|s| {
                    results
                        .iter()
                        .find(|p| &p.generator == g && &p.scenario == s)
                        .map_or(0.0, |p| p.summary.false_alarms_per_min)
                })
                .collect()
        })
        .collect();
    report::bars(
        "false_alarms",
        "False alarms per minute of fault- and disturbance-free time (log scale; floor 0.01)",
        ("generator", "false alarms (1/min)"),
        &BarGroups {
            groups: gens,
            series: scs,
            values,
        },
        Some(0.01),
        (1300, 800),
    )
}

fn fig_conditions(designs: &[NamedDesign]) -> std::result::Result<Image, FigureError> {
    let conds = ["16", "17", "18", "19", "20", "21", "22", "23"];
    let values = conds
        .iter()
        .map(|c| {
            designs
                .iter()
                .map(|d| {
                    if *c == "16" {
                        d.check.spectral_radius
                    } else {
                        d.check.residuals.get(*c).copied().unwrap_or(0.0)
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
            series: designs.iter().map(|d| d.name.clone()).collect(),
            values,
        },
        Some(1e-16),
        (1400, 800),
    )
}

fn opt(v: Option<f64>) -> String {
    v.map_or("–".into(), |x| format!("{x:.2} s"))
}

#[allow(clippy::too_many_arguments)]
fn index_page(
    s: &StudySettings,
    designs: &[NamedDesign],
    a: &Analysis,
    feasible_note: &str,
    results: &[PairResult],
    figures: &[String],
    roc: &[Curve],
) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "# uio-fdi report\n");
    let _ = writeln!(
        o,
        "Written by `uio-fdi report{}{}`: every number and figure below comes from that run ({} Monte Carlo runs per scenario, {} calibration runs, default thresholds: adaptive band, t_beta 3, window 100, xi 0.8, std spread, no debounce). Regenerate with `cargo run --release -- report`.\n",
        if s.quick { " --quick" } else { "" },
        if s.runs != if s.quick { 8 } else { 100 } {
            format!(" --runs {}", s.runs)
        } else {
            String::new()
        },
        s.runs,
        s.calibration_runs()
    );
    let _ = writeln!(o, "## What any UIO can achieve (`uio-fdi analyze`)\n");
    let det: Vec<String> = a
        .detectable
        .iter()
        .enumerate()
        .map(|(i, d)| format!("f{} {}", i + 1, if *d { "yes" } else { "no" }))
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
    let _ = writeln!(o, "- `hard: feasible`: {feasible_note}.\n");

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
    for d in designs {
        let r = &d.check.residuals;
        let c = |k: &str| format!("{:.2e}", r.get(k).copied().unwrap_or(f64::NAN));
        let _ = writeln!(
            o,
            "| {} | {} | {:.4} | {:.3} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            d.name,
            d.method,
            d.check.fitness.total,
            d.check.spectral_radius,
            c("17"),
            c("18"),
            c("19"),
            c("20"),
            c("21"),
            c("22"),
            c("23"),
            g(&d.check.gains.fault),
            g(&d.check.gains.disturbance)
        );
    }
    let _ = writeln!(
        o,
        "\nGains are the column norms of the transfers from faults and disturbances to the residual at z = {:.4}. The designed observers are in `observers/`.\n",
        designs.first().map_or(0.0, |d| d.check.gains.z)
    );

    let _ = writeln!(o, "## Detection (`uio-fdi evaluate`)\n");
    let _ = writeln!(
        o,
        "Per fault: detection rate / median delay / isolation rate. FA: alarm starts per minute of fault- and disturbance-free time; FA runs: fraction of runs with one; dist.: alarm starts per minute of disturbed, fault-free time.\n"
    );
    let _ = writeln!(
        o,
        "| generator | scenario | FA/min | FA runs | dist./min | f1 | f2 | f3 | f4 |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|");
    for p in results {
        let m = &p.summary;
        let mut cells: Vec<String> = m
            .faults
            .iter()
            .enumerate()
            .map(|(i, f)| {
                // The column is fault i; name it in the cell when it is not
                // simply the fault on sensor i + 1.
                let name = if f.label == format!("f{}", i + 1) {
                    String::new()
                } else {
                    format!("{}: ", f.label)
                };
                format!(
                    "{name}{:.2} / {} / {:.2}",
                    f.detection_rate,
                    opt(f.median_delay_s),
                    f.isolation_rate
                )
            })
            .collect();
        while cells.len() < 4 {
            cells.push("–".into());
        }
        let _ = writeln!(
            o,
            "| {} | {} | {:.2} | {:.2} | {:.2} | {} |",
            p.generator,
            p.scenario,
            m.false_alarms_per_min,
            m.false_alarm_run_fraction,
            m.disturbance_alarms_per_min,
            cells.join(" | ")
        );
    }
    let _ = writeln!(o, "\n## Figures\n");
    let caption = |f: &str| -> String {
        if f == "faults_disturbances.png" {
            "the paper scenario's sensor faults (Table 4) and the assumed disturbances over time"
                .into()
        } else if let Some(g) = f
            .strip_prefix("residuals_")
            .and_then(|x| x.strip_suffix(".png"))
        {
            let pr = results.iter().find(|p| p.generator == g);
            let fa = pr.map_or(String::new(), |p| {
                format!(
                    " ({:.2} false alarms/min over the runs)",
                    p.summary.false_alarms_per_min
                )
            });
            format!(
                "the four residuals of `{g}` on the paper scenario, run 0, with their adaptive bands, alarms shaded and fault onsets marked{fa}"
            )
        } else if let Some(g) = f
            .strip_prefix("signature_")
            .and_then(|x| x.strip_suffix(".png"))
        {
            format!(
                "fault signature of `{g}`: the fraction of each fault's active time in which each residual is in alarm (a diagonal matrix means isolation)"
            )
        } else {
            match f {
                "ga_convergence.png" => "best and mean fitness (24) per generation of the `hybrid`, `hybrid-none` and `ga` designs (log scale)".into(),
                "delays.png" => "distribution of detection delays per fault and generator on the paper scenario (detected runs only)".into(),
                "false_alarms.png" => "false alarms per minute per generator and scenario".into(),
                "roc.png" => {
                    let best = roc.iter().filter_map(|c| c.y.iter().copied().fold(None, |m: Option<f64>, v| Some(m.map_or(v, |x| x.max(v)))).map(|v| (c.name.clone(), v))).collect::<Vec<_>>();
                    let txt: Vec<String> = best.iter().map(|(n, v)| format!("{n} {v:.2}")).collect();
                    format!("mean detection rate against false alarms per minute as t_beta sweeps (highest detection rate reached: {})", txt.join(", "))
                }
                "conditions.png" => "conditions (16)-(23) of each design as grouped bars on a log scale".into(),
                _ => String::new(),
            }
        }
    };
    for f in figures {
        let _ = writeln!(o, "- [{f}]({f}): {}.", caption(f));
    }
    o
}
