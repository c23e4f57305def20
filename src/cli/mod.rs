//! Argument parsing and output formatting of the `uio-fdi` binary.

#![allow(non_snake_case)]

mod bag;
mod detect;

use clap::{Args, Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use uio_fdi::design::predict::{PredictionSettings, StructureReport};
use uio_fdi::design::{self, DesignJob, DesignOverrides};
use uio_fdi::error::{Error, Result};
use uio_fdi::files::{self, FileError};
use uio_fdi::model::{ChainSelection, Linearization};
use uio_fdi::observer::Compensation;
use uio_fdi::scenario::{Scenario, simulate_to_csv};
use uio_fdi::settings::{HardConditions, Method, Objective};
use uio_fdi::spec::init::{self, InitSettings};
use uio_fdi::spec::{DesignSpec, DisturbanceShorthand, FaultShorthand};
use uio_fdi::study;
use uio_fdi::tables;

/// Output format of the reporting commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum Format {
    /// Aligned text for people.
    Table,
    /// YAML for programs.
    Yaml,
}

/// A library setting's value as a flag takes it: its file name, with `-`
/// for `_` (`fault-to-noise`, `step-and-ramp`). An unknown value is refused
/// with the list of known ones.
pub(crate) fn named<T: serde::de::DeserializeOwned>(v: &str) -> std::result::Result<T, String> {
    uio_fdi::fields::named(v).map_err(|e| e.replace('_', "-"))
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
    /// Write a design spec and a scenario for a URDF arm: the chain from the base to the tip, joints off it locked, PID gains for a bandwidth, faults and disturbances by shorthand.
    #[command(allow_negative_numbers = true)]
    Init(InitArgs),
    /// Linearise the plant of a design spec at rest and discretise it (eq. 5-9); prints YAML.
    #[command(allow_negative_numbers = true)]
    Linearize(LinearizeArgs),
    /// Simulate a scenario on the true nonlinear robot and write the run as CSV.
    #[command(allow_negative_numbers = true)]
    Simulate(SimulateArgs),
    /// Design an observer (eq. 11) for a spec and write it as YAML.
    #[command(allow_negative_numbers = true)]
    Design(DesignArgs),
    /// Evaluate conditions (16)-(23), the fitness (24) and the transfer gains of an observer file.
    #[command(allow_negative_numbers = true)]
    Check(CheckArgs),
    /// Evaluate detectors (observers and the EKF under each test, or calibrated detector files) on scenarios at a false-alarm budget: held-out false alarms, detection, delays, isolation.
    #[command(allow_negative_numbers = true)]
    Evaluate(detect::EvaluateArgs),
    /// Calibrate a detector (residual generators and a test) on a scenario's fault-free runs or on recorded logs, and write it as a detector file.
    #[command(allow_negative_numbers = true)]
    Calibrate(detect::CalibrateArgs),
    /// Run a detector file on a recorded log: alarm intervals with the declared sensor and size, and a figure.
    #[command(allow_negative_numbers = true)]
    Detect(detect::DetectArgs),
    /// The whole study: design with each method, evaluate every design and the EKF on every shipped scenario, draw figures, write an index.
    #[command(allow_negative_numbers = true)]
    Report(ReportArgs),
    /// What any UIO can achieve for the spec's structure: detectability, isolability, feasible conditions.
    #[command(allow_negative_numbers = true)]
    Analyze(AnalyzeArgs),
    /// Export a detector file as dependency-free C99 (NAME.h and NAME.c: no heap, no global state, libm only) for a controller's loop.
    #[command(allow_negative_numbers = true)]
    Export(ExportArgs),
}

/// Languages `export` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub(crate) enum Lang {
    /// C99: NAME.h and NAME.c.
    C,
}

// `export`'s arguments.
#[derive(Debug, Args)]
pub(crate) struct ExportArgs {
    /// Detector file (e.g. designs/detectors/torque-paper.detector.yaml).
    detector: PathBuf,
    /// The language.
    #[arg(long, value_enum, default_value = "c")]
    lang: Lang,
    /// Output folder (created if missing); NAME.h and NAME.c land together.
    #[arg(short, long)]
    output: PathBuf,
    /// The files' stem and the identifiers' prefix (default: the detector's name as a C identifier).
    #[arg(long)]
    name: Option<String>,
}

// `init`'s arguments.
#[derive(Debug, Args)]
pub(crate) struct InitArgs {
    /// The arm's URDF file.
    #[arg(long)]
    urdf: PathBuf,
    /// Output design spec; the scenario goes next to it as NAME.scenario.yaml.
    #[arg(short, long)]
    output: PathBuf,
    /// The link the arm is mounted on (default: the URDF's root).
    #[arg(long)]
    base: Option<String>,
    /// The arm's last link (default: where the moving joints stop branching).
    #[arg(long)]
    tip: Option<String>,
    /// Lock a joint off the chain at a position, JOINT=VALUE (repeatable; default 0, or its nearest limit).
    #[arg(long, value_parser = parse_lock)]
    lock: Vec<(String, f64)>,
    /// The rest pose, one value per joint, comma-separated (default zeros).
    #[arg(long, value_delimiter = ',')]
    rest: Option<Vec<f64>>,
    /// Each joint's closed-loop bandwidth, rad/s (default 30; at most 0.5 / dt).
    #[arg(long)]
    bandwidth: Option<f64>,
    /// Sampling period, s (default 0.01).
    #[arg(long)]
    dt: Option<f64>,
    /// Which sensors can fail: sensors, joint-positions or joint-rates (default sensors).
    #[arg(long, value_parser = named::<FaultShorthand>)]
    faults: Option<FaultShorthand>,
    /// Where disturbances enter: joint-torques or joint-positions (default joint-torques).
    #[arg(long, value_parser = named::<DisturbanceShorthand>)]
    disturbances: Option<DisturbanceShorthand>,
}

// `linearize`'s arguments.
#[derive(Debug, Args)]
pub(crate) struct LinearizeArgs {
    /// Design spec file (e.g. designs/manipulator-2dof.yaml).
    spec: PathBuf,
}

// `simulate`'s arguments.
#[derive(Debug, Args)]
pub(crate) struct SimulateArgs {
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
}

// `design`'s arguments.
#[derive(Debug, Args)]
pub(crate) struct DesignArgs {
    /// Design spec file.
    spec: PathBuf,
    /// Output observer file.
    #[arg(short, long)]
    output: PathBuf,
    /// Method: hybrid, ga, qp, analytic, bank or kinematic (default: the spec's design.method, else hybrid).
    #[arg(long, value_parser = named::<Method>)]
    method: Option<Method>,
    /// Hard conditions: feasible, none, or a list such as 17,20,21.
    #[arg(long)]
    hard: Option<HardConditions>,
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
    /// Compensation of the written observer: none (default) or nonlinear (eq. 11 plus T φ(y, u), the one-step model error of the linearisation); the design itself is the same.
    #[arg(long, value_parser = named::<Compensation>)]
    compensation: Option<Compensation>,
    /// Objective of hybrid's search over F: fitness24 (the paper's (24)) or fault-to-noise (1 / the worst fault-to-noise ratio over the band) (default: the spec's design.objective, else fitness24).
    #[arg(long, value_parser = named::<Objective>)]
    objective: Option<Objective>,
    /// Band for fault-to-noise, rad/s, as LOW,HIGH (default: the spec's design.band, else DC).
    #[arg(long, value_parser = parse_band)]
    band: Option<[f64; 2]>,
    /// Poles of the analytic design, comma-separated (default: the spec's design.poles, else ρ* each).
    #[arg(long, value_delimiter = ',')]
    poles: Option<Vec<f64>>,
    /// No progress bar and no summary line.
    #[arg(long, short)]
    quiet: bool,
}

// `check`'s arguments.
#[derive(Debug, Args)]
pub(crate) struct CheckArgs {
    /// Observer file.
    observer: PathBuf,
    /// Design spec (default: the `spec:` named in the observer file).
    #[arg(long)]
    spec: Option<PathBuf>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Table)]
    format: Format,
}

// `report`'s arguments.
#[derive(Debug, Args, Clone)]
pub(crate) struct ReportArgs {
    /// Output folder (default reports).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Folder with the spec, the published observer and scenarios/ (default designs).
    #[arg(long)]
    designs: Option<PathBuf>,
    /// Monte Carlo runs per scenario (default 100, 8 with --quick).
    #[arg(long)]
    runs: Option<usize>,
    /// Fewer runs and generations (tests, CI).
    #[arg(long)]
    quick: bool,
    /// Print nothing but errors (no progress bar, stage lines or summary).
    #[arg(long, short)]
    quiet: bool,
    /// `table` writes the figures and index; `yaml` prints the numbers and writes nothing.
    #[arg(long, value_enum, default_value_t = Format::Table)]
    format: Format,
}

// `analyze`'s arguments.
#[derive(Debug, Args)]
pub(crate) struct AnalyzeArgs {
    /// Design spec file.
    spec: PathBuf,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Table)]
    format: Format,
    /// Budget of the detectability prediction, false alarms per hour (default 1).
    #[arg(long)]
    false_alarm_rate: Option<f64>,
    /// Delay of the detectability prediction, s (default 0.2).
    #[arg(long)]
    within: Option<f64>,
}

/// Run the parsed command.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Init(a) => run_init(&a),
        Command::Linearize(a) => {
            let plant = DesignSpec::load(&a.spec)?.plant;
            print_stdout(to_yaml(&Linearization::of(&plant)?))
        }
        Command::Simulate(a) => run_simulate(&a),
        Command::Design(a) => run_design(&a),
        Command::Check(a) => {
            let (spec_path, report) = design::check_file(&a.observer, a.spec.as_deref())?;
            match a.format {
                Format::Yaml => print_stdout(to_yaml(&report)),
                Format::Table => print_stdout(tables::check(&a.observer, &spec_path, &report)),
            }
        }
        Command::Evaluate(a) => detect::run_evaluate(&a),
        Command::Calibrate(a) => detect::run_calibrate(&a),
        Command::Detect(a) => detect::run_detect(&a),
        Command::Report(a) => run_report(&a),
        Command::Analyze(a) => run_analyze(&a),
        Command::Export(a) => run_export(&a),
    }
}

/// `export`: a detector file as C.
fn run_export(a: &ExportArgs) -> Result<()> {
    let Lang::C = a.lang;
    let file = uio_fdi::detection::DetectorFile::load(&a.detector)?;
    let settings = uio_fdi::export::ExportSettings {
        name: a.name.clone(),
    };
    let c = uio_fdi::export::to_c(&file, &settings).map_err(|e| match e.field.as_str() {
        "name" => command_line("--name", e.message),
        _ => FileError::invalid(&a.detector, e).into(),
    })?;
    c.write(&a.output)?;
    let [h, src] = c.paths(&a.output);
    say(&format!(
        "wrote {} and {} ({}: {} measurements, {} inputs, {} residuals)",
        h.display(),
        src.display(),
        file.name,
        file.sensors,
        file.inputs,
        file.standardizer.len()
    ));
    Ok(())
}

/// `simulate`: one run of a scenario as CSV.
fn run_simulate(a: &SimulateArgs) -> Result<()> {
    let mut sc = Scenario::load(&a.scenario)?;
    sc.seed = a.seed.unwrap_or(sc.seed);
    let err = simulate_to_csv(&sc, a.run, &a.csv)?;
    say(&format!(
        "wrote {} samples ({} s, seed {}, run {}) to {}",
        err.samples(),
        sc.duration,
        sc.seed,
        a.run,
        a.csv.display()
    ));
    let rms = err.rms();
    if !rms.is_empty() {
        let joints: Vec<String> = rms
            .iter()
            .enumerate()
            .map(|(j, e)| format!("joint {} {e:.6} rad", j + 1))
            .collect();
        say(&format!(
            "RMS tracking error q - q_d: {}",
            joints.join(", ")
        ));
    }
    Ok(())
}

/// `init`: a spec and a scenario for a URDF arm.
fn run_init(a: &InitArgs) -> Result<()> {
    let d = InitSettings::default();
    let s = InitSettings {
        selection: ChainSelection {
            base: a.base.clone(),
            tip: a.tip.clone(),
            lock: a.lock.iter().cloned().collect(),
        },
        rest: a.rest.clone(),
        bandwidth: a.bandwidth.unwrap_or(d.bandwidth),
        dt: a.dt.unwrap_or(d.dt),
        faults: a.faults.unwrap_or(d.faults),
        disturbances: a.disturbances.unwrap_or(d.disturbances),
        ..d
    };
    let files = init::init(&a.urdf, &a.output, &s).map_err(|e| match e {
        FileError::Invalid { path, source } if path == Path::new(init::SETTINGS) => command_line(
            &format!("--{}", source.field.replace('_', "-")),
            source.message,
        ),
        FileError::Invalid { source, .. } if ChainSelection::names(&source.field) => {
            command_line(&selection_flag(&source.field), source.message)
        }
        FileError::Invalid { path, mut source } => {
            source.message = replaced(&source.message, &INIT_FLAGS);
            FileError::Invalid { path, source }.into()
        }
        e => e.into(),
    })?;
    files::check_output(&files.spec.0, false)?;
    files::check_output(&files.scenario.0, false)?;
    files.write()?;
    let arm = &files.arm;
    say(&format!(
        "wrote {} ({}: {} joints, {} to {}) and {}",
        files.spec.0.display(),
        arm.name,
        arm.dof(),
        arm.bodies[0].joint,
        arm.bodies[arm.dof() - 1].joint,
        files.scenario.0.display()
    ));
    for (j, v) in &arm.locked {
        say(&format!("  locked {j} at {v}"));
    }
    Ok(())
}

fn selection_flag(field: &str) -> String {
    match field.split_once('.') {
        Some((_, joint)) => format!("--lock {joint}"),
        None => format!("--{field}"),
    }
}

/// `--lock JOINT=VALUE`.
fn parse_lock(v: &str) -> std::result::Result<(String, f64), String> {
    let (j, x) = v
        .split_once('=')
        .ok_or_else(|| format!("`{v}`: takes JOINT=VALUE"))?;
    let x = x.trim().parse::<f64>().map_err(|e| format!("`{v}`: {e}"))?;
    Ok((j.trim().to_string(), x))
}

/// `report`: the whole study, written to `out`.
fn run_report(a: &ReportArgs) -> Result<()> {
    let ReportArgs {
        out,
        designs,
        runs,
        quick,
        quiet,
        format,
    } = a.clone();
    if runs == Some(0) {
        return Err(command_line("--runs", "must be at least 1"));
    }
    let defaults = study::StudySettings::default();
    if format != Format::Yaml {
        files::check_output(out.as_deref().unwrap_or(&defaults.out), true)?;
    }
    let settings = study::StudySettings::new(
        designs.unwrap_or(defaults.designs),
        out.unwrap_or(defaults.out),
        runs,
        quick,
    );
    let terminal = std::io::stderr().is_terminal();
    let template = "report [{bar:20}] {pos}/{len} {msg} ({elapsed})";
    let bar = progress_bar(quiet, study::STAGES.len() as u64, template);
    let start = std::time::Instant::now();
    // Without a terminal (CI logs, pipes) one line per stage, and
    // within the evaluation stage one per tenth of the runs.
    let lines = !quiet && !terminal;
    // Runs are counted within calibration and within evaluation:
    // say which.
    let current = std::sync::Mutex::new(String::new());
    let progress = |p: study::Progress<'_>| match p {
        study::Progress::Stage(stage) => {
            if let Ok(mut c) = current.lock() {
                *c = stage.to_string();
            }
            bar.set_position(study::STAGES.iter().position(|s| *s == stage).unwrap_or(0) as u64);
            bar.set_message(stage.to_string());
            if lines {
                say(&format!(
                    "report: {stage} ({:.1} s)",
                    start.elapsed().as_secs_f64()
                ));
            }
        }
        study::Progress::Runs { done, total } => {
            let stage = current.lock().map(|c| c.clone()).unwrap_or_default();
            bar.set_message(format!("{stage}: run {done}/{total}"));
            if lines && (done * 10 / total.max(1) != (done - 1) * 10 / total.max(1)) {
                say(&format!("report: {stage}: run {done}/{total}"));
            }
        }
    };
    let results = study::run(&settings, &progress)?;
    if format == Format::Yaml {
        bar.finish_and_clear();
        return print_stdout(to_yaml(&results));
    }
    let outcome = study::write(&results, &progress)?;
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

/// `analyze`: what any UIO can achieve for the spec's structure.
fn run_analyze(a: &AnalyzeArgs) -> Result<()> {
    let loaded = DesignSpec::load(&a.spec)?;
    let defaults = PredictionSettings::default();
    let ps = PredictionSettings {
        false_alarm_rate: a.false_alarm_rate.unwrap_or(defaults.false_alarm_rate),
        within_s: a.within.unwrap_or(defaults.within_s),
    };
    ps.validate(loaded.plant.dt).map_err(|e| {
        let flag = match e.field.as_str() {
            "false_alarm_rate" => "--false-alarm-rate",
            _ => "--within",
        };
        command_line(flag, e.message)
    })?;
    let r = StructureReport::of(&loaded, ps)?;
    match a.format {
        Format::Yaml => print_stdout(to_yaml(&r)),
        Format::Table => print_stdout(tables::structure(&a.spec, &r)),
    }
}

pub(crate) fn to_yaml<T: Serialize>(v: &T) -> String {
    files::to_yaml(v).expect("plain data serialises")
}

pub(crate) fn command_line(field: &str, message: impl Into<String>) -> Error {
    FileError::invalid(
        Path::new("<command line>"),
        uio_fdi::fields::FieldError::new(field, message),
    )
    .into()
}

/// `--band LOW,HIGH`.
fn parse_band(v: &str) -> std::result::Result<[f64; 2], String> {
    let b: Vec<f64> = v
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|e| format!("`{v}`: {e}"))?;
    match b[..] {
        [lo, hi] => Ok([lo, hi]),
        _ => Err(format!(
            "takes LOW,HIGH (two numbers, rad/s), got {} values",
            b.len()
        )),
    }
}

/// The flag that sets a design setting, and the spec's key: the value
/// refused is the flag's, or the spec's where no flag was given.
fn design_flag(setting: &str) -> String {
    let flag = setting.strip_prefix("design.").unwrap_or(setting);
    let flag = format!(
        "--{}",
        flag.strip_prefix("ga.").unwrap_or(flag).replace('_', "-")
    );
    match setting {
        "design.hard" => flag, // refused only when the flag gives it
        _ => format!("{flag} (or the spec's {setting})"),
    }
}

fn run_design(a: &DesignArgs) -> Result<()> {
    let o = DesignOverrides {
        method: a.method,
        hard: a.hard.clone(),
        seed: a.seed,
        population: a.population,
        generations: a.generations,
        stall_generations: a.stall_generations,
        objective: a.objective,
        band: a.band,
        poles: a.poles.clone(),
    };
    let (spec, output, quiet) = (&a.spec, &a.output, a.quiet);
    let mut job = DesignJob::load(spec)?;
    job.settings = o
        .apply(&job.spec.design, job.system.n())
        .map_err(|e| command_line(&design_flag(&e.field), e.message))?;
    let s = &job.settings;
    let uses_ga = matches!(s.method, Method::Hybrid | Method::Ga);
    let template = format!(
        "design {} [{{bar:30}}] gen {{pos}}/{{len}} best {{msg}} ({{elapsed}})",
        s.method
    );
    let bar = progress_bar(quiet || !uses_ga, s.ga.generations as u64 + 1, &template);
    let d = job.run(&|g, best| {
        bar.set_position(g as u64 + 1);
        bar.set_message(format!("{best:.4e}"));
    })?;
    bar.finish_and_clear();
    job.write(&d, output, a.compensation.unwrap_or_default())?;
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

/// The library's messages name its settings (`allow_mismatch`,
/// `momentum.bound`); the command line names the flags that set them.
const SETTING_FLAGS: [(&str, &str); 5] = [
    // A phrase, not the bare name: serde lists `spec` among the known
    // fields of an observer file.
    ("path as `spec`", "path with `--spec SPEC`"),
    ("`calibration.false_alarm_rates`", "`--false-alarm-rate`"),
    ("`allow_mismatch`", "`--allow-spec-mismatch`"),
    ("`momentum.bound`", "`--momentum-bound`"),
    ("`design.poles`", "`--poles`"),
];

/// The URDF loader names a spec's keys; for `init`, flags set them.
const INIT_FLAGS: [(&str, &str); 2] = [
    ("(a spec's robot.tip)", "(--tip)"),
    ("(robot.lock)", "(--lock JOINT=VALUE)"),
];

/// `text` with the library's setting names replaced by the flags.
pub fn in_flags(text: &str) -> String {
    replaced(text, &SETTING_FLAGS)
}

/// `text` with each `(from, to)` of `table` replaced.
fn replaced(text: &str, table: &[(&str, &str)]) -> String {
    table
        .iter()
        .fold(text.to_string(), |t, (from, to)| t.replace(from, to))
}

/// A progress bar on stderr with `template` (indicatif's), hidden when
/// `quiet` or when stderr is no terminal.
pub(crate) fn progress_bar(quiet: bool, len: u64, template: &str) -> ProgressBar {
    if quiet || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let style = ProgressStyle::with_template(template).expect("valid template");
    ProgressBar::new(len).with_style(style.progress_chars("=> "))
}

/// One line (or several) to stderr. A closed stderr is not worth a panic.
pub fn say(text: &str) {
    let _ = writeln!(std::io::stderr().lock(), "{text}");
}

/// Write to stdout. A reader that has gone away (`uio-fdi … | head -1`)
/// ends the output quietly, as other Unix tools do.
pub(crate) fn print_stdout(text: impl AsRef<[u8]>) -> Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_ref()).and_then(|_| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => r.map_err(|source| {
            FileError::Write {
                path: PathBuf::from("<stdout>"),
                source,
            }
            .into()
        }),
    }
}
