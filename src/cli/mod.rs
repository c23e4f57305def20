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
use uio_fdi::scenario::{Scenario, simulate_to_csv};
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

// Every subcommand accepts negative numbers as values (`--t-beta -1`), so
// that the range check names the problem instead of clap's "unexpected
// argument".
#[derive(Debug, Subcommand)]
enum Command {
    /// Linearise the plant of a design spec at rest and discretise it (eq. 5-9); prints YAML.
    #[command(allow_negative_numbers = true)]
    Linearize {
        /// Design spec file (e.g. designs/manipulator-2dof.yaml).
        spec: PathBuf,
    },
    /// Simulate a scenario on the true nonlinear robot and write the run as CSV.
    #[command(allow_negative_numbers = true)]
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
    #[command(allow_negative_numbers = true)]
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
        /// GA population (default: the spec's design.ga.population, else 32).
        #[arg(long)]
        population: Option<usize>,
        /// GA generation budget (default: the spec's design.ga.generations, else 60).
        #[arg(long)]
        generations: Option<usize>,
        /// Stop after this many generations without improvement (default: the spec's design.ga.stall_generations, else 20).
        #[arg(long)]
        stall_generations: Option<usize>,
        /// No progress bar and no summary line.
        #[arg(long, short)]
        quiet: bool,
    },
    /// Evaluate conditions (16)-(23), the fitness (24) and the transfer gains of an observer file.
    #[command(allow_negative_numbers = true)]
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
    #[command(allow_negative_numbers = true)]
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
        /// Run observers on scenarios whose plant (dt, dimensions, structure, model) differs from the one they were designed for.
        #[arg(long)]
        allow_spec_mismatch: bool,
        /// No progress bar.
        #[arg(long, short)]
        quiet: bool,
    },
    /// The whole study: design with each method, evaluate every design and the EKF on every shipped scenario, draw figures, write an index.
    #[command(allow_negative_numbers = true)]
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
        /// Print nothing but errors (no progress bar, stage lines or summary).
        #[arg(long, short)]
        quiet: bool,
    },
    /// What any UIO can achieve for the spec's structure: detectability, isolability, feasible conditions.
    #[command(allow_negative_numbers = true)]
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
            let err = simulate_to_csv(&sc, run, &csv)?;
            let [e1, e2] = err.rms();
            eprintln!(
                "wrote {} samples ({} s, seed {}, run {run}) to {}",
                err.samples(),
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
            population,
            generations,
            stall_generations,
            quiet,
        } => run_design(
            &spec,
            &output,
            DesignOverrides {
                method,
                hard,
                seed,
                population,
                generations,
                stall_generations,
            },
            quiet,
        ),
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
            allow_spec_mismatch,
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
                &EvaluateInputs {
                    scenarios: &scenarios,
                    observers: &observers,
                    ekf,
                    allow_spec_mismatch,
                },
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
                return Err(command_line("--runs", "must be at least 1"));
            }
            let settings = study::StudySettings::new(designs, out, runs, quick);
            let terminal = std::io::stderr().is_terminal();
            let bar = if quiet || !terminal {
                ProgressBar::hidden()
            } else {
                let b = ProgressBar::new(study::STAGES.len() as u64);
                b.set_style(
                    ProgressStyle::with_template("report [{bar:20}] {pos}/{len} {msg} ({elapsed})")
                        .expect("valid template")
                        .progress_chars("=> "),
                );
                b
            };
            let start = std::time::Instant::now();
            // Without a terminal (CI logs, pipes) one line per stage, and
            // within the evaluation stage one per tenth of the runs.
            let lines = !quiet && !terminal;
            let outcome = study::run(&settings, &|p| match p {
                study::Progress::Stage(stage) => {
                    bar.set_position(
                        study::STAGES.iter().position(|s| *s == stage).unwrap_or(0) as u64
                    );
                    bar.set_message(stage.to_string());
                    if lines {
                        say(&format!(
                            "report: {stage} ({:.1} s)",
                            start.elapsed().as_secs_f64()
                        ));
                    }
                }
                study::Progress::Runs { done, total } => {
                    bar.set_message(format!("evaluation: run {done}/{total}"));
                    if lines && (done * 10 / total.max(1) != (done - 1) * 10 / total.max(1)) {
                        say(&format!("report: evaluation: run {done}/{total}"));
                    }
                }
            })?;
            bar.finish_and_clear();
            if !quiet {
                say(&format!(
                    "wrote {} figures and {} in {:.1} s",
                    outcome.figures.len(),
                    outcome.index.display(),
                    start.elapsed().as_secs_f64()
                ));
            }
            Ok(())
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

/// What `evaluate` runs.
struct EvaluateInputs<'a> {
    scenarios: &'a [PathBuf],
    observers: &'a [PathBuf],
    ekf: bool,
    allow_spec_mismatch: bool,
}

/// Load every scenario and observer and check every (observer, scenario)
/// pair and the settings, before any run: a bad input found late would
/// otherwise waste the runs before it (and, without staging, leave some
/// outputs behind).
fn plan_evaluation(
    inputs: &EvaluateInputs<'_>,
    settings: &EvaluationSettings,
) -> Result<Vec<(Scenario, Vec<GeneratorSpec>)>> {
    if inputs.observers.is_empty() && !inputs.ekf {
        return Err(command_line(
            "--observer / --ekf",
            "nothing to evaluate: give at least one --observer or --ekf",
        ));
    }
    let loaded: Vec<Scenario> = inputs
        .scenarios
        .iter()
        .map(|p| Scenario::load(p))
        .collect::<Result<_>>()?;
    let files: Vec<(PathBuf, ObserverFile)> = inputs
        .observers
        .iter()
        .map(|p| Ok((p.clone(), ObserverFile::load(p)?)))
        .collect::<Result<_>>()?;
    let mut plan = Vec::new();
    for sc in loaded {
        let sys = system_of(&sc.plant)?;
        let mut gens = Vec::new();
        for (path, file) in &files {
            let params = file
                .generator_params(path, &sc.plant, &sys, inputs.allow_spec_mismatch)
                .map_err(|e| match e {
                    Error::Invalid { path, source } => Error::Invalid {
                        path,
                        source: uio_fdi::error::SpecError::new(
                            source.field.clone(),
                            format!("{} (scenario {})", source.message, sc.path.display()),
                        ),
                    },
                    other => other,
                })?;
            gens.push(GeneratorSpec::Uio {
                name: observer_name(path),
                params,
            });
        }
        if inputs.ekf {
            gens.push(GeneratorSpec::Ekf {
                name: "ekf".into(),
                settings: sc.plant.ekf,
            });
        }
        evaluate::check_inputs(&sc, &gens, settings)?;
        plan.push((sc, gens));
    }
    Ok(plan)
}

fn run_evaluate(
    inputs: &EvaluateInputs<'_>,
    settings: &EvaluationSettings,
    format: Format,
    output: Option<&Path>,
    csv_dir: Option<&Path>,
    quiet: bool,
) -> Result<()> {
    let plan = plan_evaluation(inputs, settings)?;
    let bar = if quiet || !std::io::stderr().is_terminal() {
        ProgressBar::hidden()
    } else {
        let b = ProgressBar::new((settings.runs * plan.len()) as u64);
        b.set_style(
            ProgressStyle::with_template(
                "evaluate [{bar:30}] run {pos}/{len} ({elapsed}, eta {eta})",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        b
    };
    // Every output file lands at the end, together: a failure on a later
    // scenario leaves the previous outputs as they were.
    let mut out = files::OutputSet::new();
    let mut results = Vec::new();
    for (sc, gens) in &plan {
        let pairs = evaluate::evaluate_scenario(sc, gens, settings, &|| bar.inc(1))?;
        if let Some(dir) = csv_dir {
            for p in &pairs {
                if let Some(tr) = &p.trace {
                    let path = dir.join(format!("{}__{}.csv", p.generator, p.scenario));
                    out.add(&path, |w| tr.write_csv_to(w))?;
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
        Some(path) => {
            out.add_bytes(path, text.as_bytes())?;
            out.commit()
        }
        None => {
            out.commit()?;
            print_stdout(&text)
        }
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

/// Command-line settings laid over the spec's `design:` section.
struct DesignOverrides {
    method: Option<MethodArg>,
    hard: Option<HardSpec>,
    seed: Option<u64>,
    population: Option<usize>,
    generations: Option<usize>,
    stall_generations: Option<usize>,
}

fn command_line(field: &str, message: impl Into<String>) -> Error {
    Error::Invalid {
        path: PathBuf::from("<command line>"),
        source: uio_fdi::error::SpecError::new(field, message),
    }
}

fn run_design(spec: &Path, output: &Path, o: DesignOverrides, quiet: bool) -> Result<()> {
    let plant = DesignSpec::load(spec)?;
    let mut settings = plant.design.clone();
    if let Some(m) = o.method {
        settings.method = m.into();
    }
    if let Some(h) = o.hard {
        if settings.method == Method::Analytic {
            return Err(command_line(
                "--hard",
                "does not apply to --method analytic: the Chen–Patton construction satisfies (17)-(21) by design",
            ));
        }
        settings.hard = h;
    }
    if let Some(s) = o.seed {
        settings.seed = s;
    }
    if let Some(p) = o.population {
        settings.ga.population = p;
    }
    if let Some(g) = o.generations {
        settings.ga.generations = g;
    }
    if let Some(g) = o.stall_generations {
        settings.ga.stall_generations = g;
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
    let file = d.to_file(Some(files::relative_path(spec, &out_dir)));
    file.save(output)?;
    if !quiet {
        say(&format!(
            "{}: method {}, hard {:?}, fitness {:.6e}, spectral radius {:.4}, {} evaluations, {:.2} s\n  {}",
            output.display(),
            d.record.method,
            d.record.hard,
            d.fitness.total,
            d.conditions.spectral_radius,
            d.record.evaluations,
            d.record.wall_time_s,
            d.record.hard_note
        ));
    }
    Ok(())
}

/// One line (or several) to stderr. A closed stderr is not worth a panic.
pub fn say(text: &str) {
    let _ = writeln!(std::io::stderr().lock(), "{text}");
}

/// Write to stdout. A reader that has gone away (`uio-fdi … | head -1`)
/// ends the output quietly, as other Unix tools do.
fn print_stdout(text: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => r.map_err(|source| Error::Write {
            path: PathBuf::from("<stdout>"),
            source,
        }),
    }
}
