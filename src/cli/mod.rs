//! Argument parsing and output formatting of the `uio-fdi` binary.

#![allow(non_snake_case)]

mod tables;

use clap::{Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use uio_fdi::analysis;
use uio_fdi::design::{self, system_of};
use uio_fdi::error::{Error, Result};
use uio_fdi::evaluate::{self, EvaluationSettings, GeneratorSpec};
use uio_fdi::files;
use uio_fdi::model::{linear_models, rows};
use uio_fdi::observer::ObserverFile;
use uio_fdi::scenario::{Scenario, simulate};
use uio_fdi::spec::{DesignSpec, HardSpec, Method};
use uio_fdi::study;
use uio_fdi::threshold::{Spread, ThresholdSettings};

/// Output format of the reporting commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Format {
    /// Aligned text for people.
    Table,
    /// YAML for programs.
    Yaml,
}

/// Spread of the threshold band.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum SpreadArg {
    Std,
    Variance,
}

/// Design method (overrides the spec's `design.method`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum MethodArg {
    Hybrid,
    Ga,
    Qp,
    Analytic,
}

impl From<MethodArg> for Method {
    fn from(m: MethodArg) -> Method {
        match m {
            MethodArg::Hybrid => Method::Hybrid,
            MethodArg::Ga => Method::Ga,
            MethodArg::Qp => Method::Qp,
            MethodArg::Analytic => Method::Analytic,
        }
    }
}

/// Unknown input observers for sensor fault detection and isolation on robot manipulators.
#[derive(Debug, Parser)]
#[command(name = "uio-fdi", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Linearise the plant of a design spec at rest and discretise it (eq. 5-9); prints YAML.
    Linearize {
        /// Design spec file (e.g. designs/manipulator-2dof.yaml).
        spec: PathBuf,
    },
    /// Simulate a scenario on the true nonlinear robot and write the run as CSV.
    Simulate {
        /// Scenario file (e.g. designs/scenarios/paper.yaml).
        scenario: PathBuf,
        /// Output CSV: t, true state, measurements, inputs, faults, disturbances.
        #[arg(long)]
        csv: PathBuf,
        /// Run index: selects the noise stream derived from the scenario's seed.
        #[arg(long, default_value_t = 0)]
        run: u64,
        /// Override the scenario's seed.
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Design an observer (eq. 11) for a spec and write it as YAML.
    Design {
        /// Design spec file.
        spec: PathBuf,
        /// Output observer file.
        #[arg(short, long)]
        output: PathBuf,
        /// Method (default: the spec's design.method, else hybrid).
        #[arg(long, value_enum)]
        method: Option<MethodArg>,
        /// Hard conditions: feasible, none, or a list such as 17,20,21.
        #[arg(long)]
        hard: Option<HardSpec>,
        /// GA seed (default: the spec's design.seed).
        #[arg(long)]
        seed: Option<u64>,
        /// No progress bar.
        #[arg(long, short)]
        quiet: bool,
    },
    /// Evaluate conditions (16)-(23), the fitness (24) and the transfer gains of an observer file.
    Check {
        /// Observer file.
        observer: PathBuf,
        /// Design spec (default: the `spec:` named in the observer file).
        #[arg(long)]
        spec: Option<PathBuf>,
        /// Output format.
        #[arg(long, value_enum, default_value_t = Format::Table)]
        format: Format,
    },
    /// Evaluate observers and the EKF on scenarios: detection, delays, isolation, false alarms.
    Evaluate {
        /// Scenario files (one or more).
        #[arg(long = "scenario", required = true, num_args = 1..)]
        scenarios: Vec<PathBuf>,
        /// Observer files (zero or more).
        #[arg(long = "observer", num_args = 1..)]
        observers: Vec<PathBuf>,
        /// Also evaluate the EKF baseline.
        #[arg(long)]
        ekf: bool,
        /// Monte Carlo runs per scenario.
        #[arg(long, default_value_t = 100)]
        runs: usize,
        /// Override the scenarios' seeds.
        #[arg(long)]
        seed: Option<u64>,
        /// Threshold kind.
        #[arg(long, default_value = "adaptive")]
        threshold: uio_fdi::threshold::ThresholdKind,
        /// t_beta of the band m ± t_beta s.
        #[arg(long, default_value_t = 3.0)]
        t_beta: f64,
        /// Window of the adaptive/online band (samples).
        #[arg(long, default_value_t = 100)]
        window: usize,
        /// Blend weight xi of eq. (29).
        #[arg(long, default_value_t = 0.8)]
        xi: f64,
        /// Spread in the band: std (default) or variance (as the paper writes it).
        #[arg(long, value_enum, default_value_t = SpreadArg::Std)]
        spread: SpreadArg,
        /// Consecutive samples outside the band before an alarm.
        #[arg(long, default_value_t = 1)]
        debounce: usize,
        /// Detection horizon after onset (s).
        #[arg(long, default_value_t = 5.0)]
        horizon: f64,
        /// Ignore the first seconds of each run (observer start-up).
        #[arg(long, default_value_t = 2.0)]
        settle: f64,
        /// Fault-free calibration runs.
        #[arg(long, default_value_t = 20)]
        calibration_runs: usize,
        /// Output format.
        #[arg(long, value_enum, default_value_t = Format::Table)]
        format: Format,
        /// Write the output to this file instead of stdout.
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Write run 0's residuals, bands and alarms per (generator, scenario) as CSV here.
        #[arg(long)]
        csv_dir: Option<PathBuf>,
        /// No progress bar.
        #[arg(long, short)]
        quiet: bool,
    },
    /// The whole study: design with each method, evaluate every design and the EKF on every shipped scenario, draw figures, write an index.
    Report {
        /// Output folder.
        #[arg(long, default_value = "reports")]
        out: PathBuf,
        /// Folder with the spec, the published observer and scenarios/.
        #[arg(long, default_value = "designs")]
        designs: PathBuf,
        /// Monte Carlo runs per scenario (default 100, 8 with --quick).
        #[arg(long)]
        runs: Option<usize>,
        /// Fewer runs and generations (tests, CI).
        #[arg(long)]
        quick: bool,
        /// No progress bar.
        #[arg(long, short)]
        quiet: bool,
    },
    /// What any UIO can achieve for the spec's structure: detectability, isolability, feasible conditions.
    Analyze {
        /// Design spec file.
        spec: PathBuf,
        /// Output format.
        #[arg(long, value_enum, default_value_t = Format::Table)]
        format: Format,
    },
}

#[derive(Serialize)]
struct LinearizeOutput {
    equilibrium: Vec<f64>,
    Ac: Vec<Vec<f64>>,
    Bc: Vec<Vec<f64>>,
    A: Vec<Vec<f64>>,
    B: Vec<Vec<f64>>,
    C: Vec<Vec<f64>>,
    dt: f64,
    discretization: String,
}

/// Run the parsed command.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Linearize { spec } => {
            let plant = DesignSpec::load(&spec)?;
            let (cont, disc) = linear_models(&plant)?;
            let out = LinearizeOutput {
                equilibrium: cont.x_e.iter().copied().collect(),
                Ac: rows(&cont.Ac),
                Bc: rows(&cont.Bc),
                A: rows(&disc.A),
                B: rows(&disc.B),
                C: rows(&disc.C),
                dt: disc.dt,
                discretization: disc.method.to_string(),
            };
            let text = uio_fdi::files::to_yaml(&out).expect("plain data serialises");
            print_stdout(&text)
        }
        Command::Simulate {
            scenario,
            csv,
            run,
            seed,
        } => {
            let mut sc = Scenario::load(&scenario)?;
            if let Some(seed) = seed {
                sc.seed = seed;
            }
            let trace = simulate(&sc, run)?;
            trace.write_csv(&csv)?;
            let [e1, e2] = trace.rms_tracking_error(&sc);
            eprintln!(
                "wrote {} samples ({} s, seed {}, run {run}) to {}",
                trace.samples.len(),
                sc.duration,
                sc.seed,
                csv.display()
            );
            eprintln!("RMS tracking error q - q_d: joint 1 {e1:.6} rad, joint 2 {e2:.6} rad");
            Ok(())
        }
        Command::Design {
            spec,
            output,
            method,
            hard,
            seed,
            quiet,
        } => run_design(&spec, &output, method, hard, seed, quiet),
        Command::Check {
            observer,
            spec,
            format,
        } => {
            let file = ObserverFile::load(&observer)?;
            let spec_path = match spec.or_else(|| file.spec_path(&observer)) {
                Some(p) => p,
                None => {
                    return Err(Error::Invalid {
                        path: observer.clone(),
                        source: uio_fdi::error::SpecError::new(
                            "spec",
                            "the observer file names no spec: pass --spec SPEC",
                        ),
                    });
                }
            };
            let plant = DesignSpec::load(&spec_path)?;
            let sys = system_of(&plant)?;
            let params = file.params(&sys).map_err(|source| Error::Invalid {
                path: observer.clone(),
                source,
            })?;
            let report = design::check(&sys, &params, &plant.design)?;
            match format {
                Format::Yaml => print_stdout(&to_yaml(&report)),
                Format::Table => print_stdout(&tables::check(&observer, &spec_path, &report)),
            }
        }
        Command::Evaluate {
            scenarios,
            observers,
            ekf,
            runs,
            seed,
            threshold,
            t_beta,
            window,
            xi,
            spread,
            debounce,
            horizon,
            settle,
            calibration_runs,
            format,
            output,
            csv_dir,
            quiet,
        } => {
            let settings = EvaluationSettings {
                runs,
                seed,
                threshold: ThresholdSettings {
                    kind: threshold,
                    t_beta,
                    window,
                    xi,
                    spread: match spread {
                        SpreadArg::Std => Spread::Std,
                        SpreadArg::Variance => Spread::Variance,
                    },
                    debounce,
                    ..ThresholdSettings::default()
                },
                calibration_runs,
                horizon,
                settle,
                keep_trace: csv_dir.is_some(),
            };
            run_evaluate(
                &scenarios,
                &observers,
                ekf,
                &settings,
                format,
                output.as_deref(),
                csv_dir.as_deref(),
                quiet,
            )
        }
        Command::Report {
            out,
            designs,
            runs,
            quick,
            quiet,
        } => {
            if runs == Some(0) {
                return Err(Error::Invalid {
                    path: PathBuf::from("<command line>"),
                    source: uio_fdi::error::SpecError::new("--runs", "must be at least 1"),
                });
            }
            let settings = study::StudySettings::new(designs, out, runs, quick);
            let stages = [
                "designs",
                "analysis",
                "evaluation",
                "roc",
                "figures",
                "index",
            ];
            let bar = if quiet || !std::io::stderr().is_terminal() {
                ProgressBar::hidden()
            } else {
                let b = ProgressBar::new(stages.len() as u64);
                b.set_style(
                    ProgressStyle::with_template("report [{bar:20}] {pos}/{len} {msg} ({elapsed})")
                        .expect("valid template")
                        .progress_chars("=> "),
                );
                b
            };
            let start = std::time::Instant::now();
            let outcome = study::run(&settings, &|stage| {
                bar.set_position(stages.iter().position(|s| *s == stage).unwrap_or(0) as u64);
                bar.set_message(stage.to_string());
            })?;
            bar.finish_and_clear();
            eprintln!(
                "wrote {} figures and {} in {:.1} s",
                outcome.figures.len(),
                outcome.index.display(),
                start.elapsed().as_secs_f64()
            );
            if outcome.failed.is_empty() {
                Ok(())
            } else {
                for (f, e) in &outcome.failed {
                    eprintln!("figure {f} failed: {e}");
                }
                Err(Error::Report(outcome.failed.len()))
            }
        }
        Command::Analyze { spec, format } => {
            let plant = DesignSpec::load(&spec)?;
            let sys = system_of(&plant)?;
            let a = analysis::analyze(&sys)?;
            let sel = analysis::select_feasible(&sys)?;
            #[derive(Serialize)]
            struct Out<'a> {
                #[serde(flatten)]
                analysis: &'a analysis::Analysis,
                feasible: &'a analysis::FeasibleSelection,
            }
            match format {
                Format::Yaml => print_stdout(&to_yaml(&Out {
                    analysis: &a,
                    feasible: &sel,
                })),
                Format::Table => print_stdout(&tables::analysis(&spec, &a, &sel)),
            }
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn run_evaluate(
    scenarios: &[PathBuf],
    observers: &[PathBuf],
    ekf: bool,
    settings: &EvaluationSettings,
    format: Format,
    output: Option<&Path>,
    csv_dir: Option<&Path>,
    quiet: bool,
) -> Result<()> {
    if observers.is_empty() && !ekf {
        return Err(Error::Invalid {
            path: PathBuf::from("<command line>"),
            source: uio_fdi::error::SpecError::new(
                "--observer / --ekf",
                "nothing to evaluate: give at least one --observer or --ekf",
            ),
        });
    }
    let loaded: Vec<Scenario> = scenarios
        .iter()
        .map(|p| Scenario::load(p))
        .collect::<Result<_>>()?;
    let files: Vec<(PathBuf, ObserverFile)> = observers
        .iter()
        .map(|p| Ok((p.clone(), ObserverFile::load(p)?)))
        .collect::<Result<_>>()?;
    let bar = if quiet || !std::io::stderr().is_terminal() {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::new((settings.runs * loaded.len()) as u64);
        b.set_style(
            ProgressStyle::with_template(
                "evaluate [{bar:30}] run {pos}/{len} ({elapsed}, eta {eta})",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        b
    };
    let mut results = Vec::new();
    for sc in &loaded {
        let sys = system_of(&sc.plant)?;
        let mut gens = Vec::new();
        for (path, file) in &files {
            let params = file.params(&sys).map_err(|source| Error::Invalid {
                path: path.clone(),
                source: uio_fdi::error::SpecError::new(
                    source.field.clone(),
                    format!("{} (scenario {})", source.message, sc.path.display()),
                ),
            })?;
            gens.push(GeneratorSpec::Uio {
                name: observer_name(path),
                params,
            });
        }
        if ekf {
            gens.push(GeneratorSpec::Ekf {
                name: "ekf".into(),
                settings: sc.plant.ekf,
            });
        }
        let pairs = evaluate::evaluate_scenario(sc, &gens, settings, &|| bar.inc(1))?;
        if let Some(dir) = csv_dir {
            for p in &pairs {
                if let Some(tr) = &p.trace {
                    tr.write_csv(&dir.join(format!("{}__{}.csv", p.generator, p.scenario)))?;
                }
            }
        }
        results.extend(pairs);
    }
    bar.finish_and_clear();
    let text = match format {
        Format::Yaml => to_yaml(&tables::EvaluationOutput::new(settings, &results)),
        Format::Table => tables::evaluation(settings, &results),
    };
    match output {
        Some(path) => files::write_atomic(path, |w| w.write_all(text.as_bytes())),
        None => print_stdout(&text),
    }
}

/// An observer's name in results: its file name without `.yaml` and `.observer`.
fn observer_name(path: &Path) -> String {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let name = name
        .strip_suffix(".yaml")
        .or_else(|| name.strip_suffix(".yml"))
        .unwrap_or(&name);
    name.strip_suffix(".observer").unwrap_or(name).to_string()
}

fn to_yaml<T: Serialize>(v: &T) -> String {
    files::to_yaml(v).expect("plain data serialises")
}

fn run_design(
    spec: &Path,
    output: &Path,
    method: Option<MethodArg>,
    hard: Option<HardSpec>,
    seed: Option<u64>,
    quiet: bool,
) -> Result<()> {
    let plant = DesignSpec::load(spec)?;
    let mut settings = plant.design.clone();
    if let Some(m) = method {
        settings.method = m.into();
    }
    if let Some(h) = hard {
        settings.hard = h;
    }
    if let Some(s) = seed {
        settings.seed = s;
    }
    settings.validate().map_err(|source| Error::Invalid {
        path: PathBuf::from("<command line>"),
        source,
    })?;
    let uses_ga = matches!(settings.method, Method::Hybrid | Method::Ga);
    let bar = if quiet || !uses_ga || !std::io::stderr().is_terminal() {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::new(settings.ga.generations as u64 + 1);
        b.set_style(
            ProgressStyle::with_template(
                "{prefix} [{bar:30}] gen {pos}/{len} best {msg} ({elapsed})",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        b.set_prefix(format!("design {}", settings.method));
        b
    };
    let d = design::design(&plant, &settings, &|g, best| {
        bar.set_position(g as u64 + 1);
        bar.set_message(format!("{best:.4e}"));
    })?;
    bar.finish_and_clear();
    let out_dir = match output.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    // The folder must exist before the spec path is made relative to it
    // (relative_path canonicalises both).
    std::fs::create_dir_all(&out_dir).map_err(|source| Error::Write {
        path: out_dir.clone(),
        source,
    })?;
    let file = d.to_file(Some(files::relative_path(spec, &out_dir)));
    file.save(output)?;
    if !quiet {
        eprintln!(
            "{}: method {}, hard {:?}, fitness {:.6e}, spectral radius {:.4}, {} evaluations, {:.2} s",
            output.display(),
            d.record.method,
            d.record.hard,
            d.fitness.total,
            d.conditions.spectral_radius,
            d.record.evaluations,
            d.record.wall_time_s
        );
        eprintln!("  {}", d.record.hard_note);
    }
    Ok(())
}

fn print_stdout(text: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|_| out.flush())
        .map_err(|source| Error::Write {
            path: PathBuf::from("<stdout>"),
            source,
        })
}
