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
use uio_fdi::files;
use uio_fdi::model::{linear_models, rows};
use uio_fdi::observer::ObserverFile;
use uio_fdi::scenario::{Scenario, simulate};
use uio_fdi::spec::{DesignSpec, HardSpec, Method};

/// Output format of the reporting commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Format {
    /// Aligned text for people.
    Table,
    /// YAML for programs.
    Yaml,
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
