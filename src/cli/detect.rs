//! `evaluate`, `calibrate` and `detect`: detectors at a false-alarm budget.

use super::bag::{self, BagArgs};
use super::{Format, command_line, named, print_stdout, say, to_yaml};
use clap::Args;
use indicatif::ProgressBar;
use std::path::PathBuf;
use uio_fdi::detection::{
    AutoDrift, ChannelAssignment, Hypotheses, IsolationSettings, Reference, Spread, TestKind,
    TestSettings,
};
use uio_fdi::error::{Error, Result};
use uio_fdi::evaluate::{
    self, Calibrated, Calibration, Comparison, ComparisonError, EkfOverrides, EkfSetting,
    EvaluationSettings, GeneratorChoice, GeneratorError, RunFiles, write_episodes_csv,
    write_intervals_csv,
};
use uio_fdi::files::FileError;
use uio_fdi::files::OutputSet;
use uio_fdi::logs::Log;
use uio_fdi::observer::{GeneratorConfig, MomentumSettings, RlsSettings, StateBound};
use uio_fdi::scenario::Scenario;
use uio_fdi::spec::DesignSpec;
use uio_fdi::tables;

/// Settings of the EKF over the spec's `ekf:` section.
#[derive(Debug, Args)]
pub struct EkfArgs {
    /// With --ekf: the EKF's process-noise variances Q per sample (one per state, comma-separated) instead of the spec's ekf.process_noise.
    #[arg(long = "ekf-process-noise", value_delimiter = ',', requires = "ekf")]
    process_noise: Option<Vec<f64>>,
    /// With --ekf: RK4 substeps of the EKF's prediction instead of the spec's ekf.substeps.
    #[arg(long = "ekf-substeps", requires = "ekf")]
    substeps: Option<usize>,
}

impl EkfArgs {
    /// The flags as the library's overrides of the spec's settings.
    fn overrides(&self) -> EkfOverrides {
        EkfOverrides {
            process_noise: self.process_noise.clone(),
            substeps: self.substeps,
        }
    }
}

/// The generalized momentum observer's flags.
#[derive(Debug, Args)]
pub struct MomentumArgs {
    /// Also the generalized momentum observer on the spec's arm (its residual: the external torque per joint, low-passed at --momentum-gain).
    #[arg(long)]
    momentum: bool,
    /// With --momentum: its gain K (1/s; default 2).
    #[arg(long, requires = "momentum", allow_hyphen_values = true)]
    momentum_gain: Option<f64>,
    /// With --momentum: estimate the arm's base parameters online (recursive least squares with forgetting; the paper's arm).
    #[arg(long, requires = "momentum")]
    momentum_adapt: bool,
    /// With --momentum-adapt: the estimate's memory (s; default 20).
    #[arg(long, requires = "momentum_adapt", allow_hyphen_values = true)]
    rls_memory: Option<f64>,
    /// With --momentum-adapt: the prior standard deviation of each parameter relative to the spec's value (default 0.5).
    #[arg(long, requires = "momentum_adapt", allow_hyphen_values = true)]
    rls_prior: Option<f64>,
    /// With --momentum: divide each joint's residual by a state-dependent bound c + a |q''| + b |q'| (rates low-passed by the observer), fitted on the calibration runs.
    #[arg(long, requires = "momentum")]
    momentum_bound: bool,
    /// With --momentum: the width of the smoothed Coulomb term tanh(rate / eps) of its model (default 0.05).
    #[arg(long, requires = "momentum", allow_hyphen_values = true)]
    momentum_coulomb: Option<f64>,
}

impl MomentumArgs {
    /// The settings, if the observer was asked for.
    fn settings(&self) -> Option<MomentumSettings> {
        let mut s = MomentumSettings::default();
        set(&mut s.gain, self.momentum_gain);
        set(&mut s.coulomb_smoothing, self.momentum_coulomb);
        s.bound = self.momentum_bound.then(StateBound::default);
        s.adapt = self.momentum_adapt.then(|| {
            let mut r = RlsSettings::default();
            set(&mut r.memory_s, self.rls_memory);
            set(&mut r.prior, self.rls_prior);
            r
        });
        self.momentum.then_some(s)
    }
}

/// The residual generators, shared by `evaluate` and `calibrate`.
#[derive(Debug, Args)]
pub struct GeneratorArgs {
    /// Observer files: each becomes a residual generator (`calibrate` concatenates their residuals into one test; `evaluate` tests each by every --test).
    #[arg(long = "observer", num_args = 1..)]
    observers: Vec<PathBuf>,
    /// Also the EKF baseline's residuals.
    #[arg(long)]
    ekf: bool,
    #[command(flatten)]
    ekf_settings: EkfArgs,
    #[command(flatten)]
    momentum: MomentumArgs,
    /// Run observers on scenarios or a plant that differ (dt, dimensions, structure, model) from the one they were designed for.
    #[arg(long)]
    allow_spec_mismatch: bool,
}

impl GeneratorArgs {
    /// Whether any generator was asked for.
    fn any(&self) -> bool {
        !self.observers.is_empty() || self.ekf || self.momentum.momentum
    }

    /// The residual generators the flags ask for.
    fn choice(&self) -> Result<GeneratorChoice> {
        let mut c = GeneratorChoice {
            ekf: self.ekf.then(|| self.ekf_settings.overrides()),
            momentum: self.momentum.settings(),
            allow_mismatch: self.allow_spec_mismatch,
            ..GeneratorChoice::default()
        };
        for p in &self.observers {
            c = c.observer_file(p).map_err(flagged)?;
        }
        Ok(c)
    }
}

/// A `--max-drift` value: a rate, or measured from the calibration data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MaxDrift {
    /// Residual units per sample.
    Rate(f64),
    /// The steepest slope of the calibration runs, with a margin.
    Auto,
}

fn parse_max_drift(v: &str) -> std::result::Result<MaxDrift, String> {
    if v == "auto" {
        return Ok(MaxDrift::Auto);
    }
    v.parse::<f64>()
        .map(MaxDrift::Rate)
        .map_err(|_| format!("`{v}`: expected a number (residual units per sample) or `auto`"))
}

/// Test and isolation settings, each over the library's default.
#[derive(Debug, Clone, Args)]
pub struct TestArgs {
    /// Window of the adaptive and online bands (samples).
    #[arg(long)]
    window: Option<usize>,
    /// Blend weight xi of eq. (29).
    #[arg(long)]
    xi: Option<f64>,
    /// Spread in the bands: std (standard deviation) or variance (as the paper writes it).
    #[arg(long, value_parser = named::<Spread>)]
    spread: Option<Spread>,
    /// Consecutive samples outside a band before an alarm.
    #[arg(long)]
    debounce: Option<usize>,
    /// CUSUM drift nu (standard deviations of the whitened residual).
    #[arg(long)]
    drift: Option<f64>,
    /// GLR reference before a jump: level; trend (a line each side of the jump: a change of slope is not a jump); extrapolated (a line before the jump, extrapolated); drift (a line, and a jump against the line and a drift of at most --max-drift).
    #[arg(long, value_parser = named::<Reference>)]
    reference: Option<Reference>,
    /// GLR reference segment (samples, even).
    #[arg(long)]
    reference_length: Option<usize>,
    /// GLR longest post-jump segment (samples).
    #[arg(long)]
    max_length: Option<usize>,
    /// GLR with the drift reference: the fastest change of slope a disturbance may put on the residual (residual units per sample, e.g. rad/s x dt for the kinematic residual), or `auto`: the steepest slope of the calibration runs' residuals times --drift-margin; a jump must then beat every such drift.
    #[arg(long, value_parser = parse_max_drift, allow_hyphen_values = true)]
    max_drift: Option<MaxDrift>,
    /// With --max-drift auto: the bound is the steepest slope measured times this (default 1.25).
    #[arg(long, allow_hyphen_values = true)]
    drift_margin: Option<f64>,
    /// GLR with the drift reference: kappa >= 1 in min(J, kappa (J - D)), so that beating the best drift needs a kappa-times lower threshold than beating noise.
    #[arg(long)]
    drift_weight: Option<f64>,
    /// Order of the AR prewhitening filter (CUSUM, GLR).
    #[arg(long)]
    ar_order: Option<usize>,
    /// Standardise only the channels whose AR filter would pass less than this fraction of a sustained step (default 1; 0 always whitens).
    #[arg(long)]
    min_step_gain: Option<f64>,
    /// Remove a diagnosed fault from the measurements from then on.
    #[arg(long)]
    accommodate: bool,
    /// With --accommodate: replay the test with the generators and keep a correction only if it explains the alarm (an alarm no correction explains is reported as such, or as a model change when only model-based residuals alarmed).
    #[arg(long, requires = "accommodate")]
    verify: bool,
    /// Samples after an alarm before the hypotheses are fitted.
    #[arg(long)]
    isolation_window: Option<usize>,
    /// Onsets the hypothesis fit tries: up to this many samples before the alarm.
    #[arg(long)]
    max_onset_lag: Option<usize>,
    /// The hypothesis fit's reference before an onset: level, trend or extrapolated.
    #[arg(long, value_parser = named::<Reference>)]
    isolation_reference: Option<Reference>,
    /// Samples before an onset the hypothesis fit's reference is fitted on.
    #[arg(long)]
    isolation_reference_length: Option<usize>,
    /// Hypotheses fitted after an alarm: step or step-and-ramp.
    #[arg(long, value_parser = named::<Hypotheses>)]
    hypotheses: Option<Hypotheses>,
    /// The weight (0-1] of the model-based residuals in the hypothesis fit when some are model-free (default 1): under model error they ring with the arm's real response to a faulty measurement.
    #[arg(long)]
    isolation_model_weight: Option<f64>,
    /// Fit a model change beside the sensor faults (an arbitrary signal on the model-based residuals, none on the model-free ones); where it explains more, the diagnosis is a model change.
    #[arg(long)]
    model_change: bool,
    /// With --model-change: a fault explains the model-based residuals when what it leaves on n terms is below n + z sqrt(2n) (default 3.09).
    #[arg(long, requires = "model_change", allow_hyphen_values = true)]
    model_change_z: Option<f64>,
}

impl TestArgs {
    fn settings(&self, kind: TestKind) -> TestSettings {
        let mut t = TestSettings::of(kind);
        set(&mut t.band.window, self.window);
        set(&mut t.band.xi, self.xi);
        set(&mut t.band.spread, self.spread);
        set(&mut t.band.debounce, self.debounce);
        set(&mut t.cusum.drift, self.drift);
        set(&mut t.glr.reference, self.reference);
        set(&mut t.glr.reference_length, self.reference_length);
        set(&mut t.glr.max_length, self.max_length);
        match self.max_drift {
            Some(MaxDrift::Rate(v)) => t.glr.max_drift = v,
            Some(MaxDrift::Auto) => {
                let mut a = AutoDrift::default();
                set(&mut a.margin, self.drift_margin);
                t.glr.auto_drift = Some(a);
            }
            None => {}
        }
        set(&mut t.glr.drift_weight, self.drift_weight);
        set(&mut t.standardize.ar_order, self.ar_order);
        set(&mut t.standardize.min_step_gain, self.min_step_gain);
        t
    }

    /// The main test (default GLR) with its per-channel tests.
    fn main_test(
        &self,
        kind: Option<TestKind>,
        channel_tests: &[ChannelAssignment],
    ) -> TestSettings {
        let mut test = self.settings(kind.unwrap_or(TestSettings::default().kind));
        test.channels = channel_tests
            .iter()
            .map(|c| c.test(self.settings(c.kind)))
            .collect();
        test
    }

    fn isolation(&self) -> IsolationSettings {
        let mut i = IsolationSettings {
            accommodate: self.accommodate,
            verify: self.verify,
            model_change: self.model_change,
            ..IsolationSettings::default()
        };
        set(&mut i.window, self.isolation_window);
        set(&mut i.max_onset_lag, self.max_onset_lag);
        set(&mut i.reference, self.isolation_reference);
        set(&mut i.reference_length, self.isolation_reference_length);
        set(&mut i.model_weight, self.isolation_model_weight);
        set(&mut i.model_change_z, self.model_change_z);
        set(&mut i.hypotheses, self.hypotheses);
        i
    }
}

/// A flag given overrides the library's default.
fn set<T>(setting: &mut T, flag: Option<T>) {
    if let Some(v) = flag {
        *setting = v;
    }
}

/// Calibration settings, each over the library's default.
#[derive(Debug, Clone, Args)]
pub struct CalibrationArgs {
    /// False-alarm budget(s) in alarms per hour of fault-free time (default 1).
    #[arg(long = "false-alarm-rate", num_args = 1..)]
    rates: Vec<f64>,
    /// The paper's bands with this t_beta instead of a budget.
    #[arg(long)]
    t_beta: Option<f64>,
    /// Fault-free hours the thresholds are fitted on (default 10 / the smallest budget).
    #[arg(long)]
    calibration_hours: Option<f64>,
    /// Held-out fault-free hours (default: as long as the calibration).
    #[arg(long)]
    held_out_hours: Option<f64>,
    /// Runs for the residual statistics and bands.
    #[arg(long)]
    stats_runs: Option<usize>,
    /// At least this many threshold runs (default 20).
    #[arg(long)]
    min_runs: Option<usize>,
    /// Thresholds aim at this fraction of the budget.
    #[arg(long)]
    safety: Option<f64>,
    /// Signature injections per sensor.
    #[arg(long)]
    signature_runs: Option<usize>,
}

impl CalibrationArgs {
    fn apply(&self, s: &mut EvaluationSettings) {
        let c = &mut s.calibration;
        if !self.rates.is_empty() {
            c.false_alarm_rates = self.rates.clone();
        }
        c.t_beta = self.t_beta;
        c.hours = self.calibration_hours;
        c.held_out_hours = self.held_out_hours;
        set(&mut c.stats_runs, self.stats_runs);
        set(&mut c.min_runs, self.min_runs);
        set(&mut c.safety, self.safety);
        set(&mut c.signature_runs, self.signature_runs);
    }
}

/// `evaluate`'s arguments.
#[derive(Debug, Args)]
pub struct EvaluateArgs {
    /// Scenario files (one or more).
    #[arg(long = "scenario", required = true, num_args = 1..)]
    scenarios: Vec<PathBuf>,
    #[command(flatten)]
    generators: GeneratorArgs,
    /// Calibrated detector files (`uio-fdi calibrate`), evaluated as they are.
    #[arg(long = "detector", num_args = 1..)]
    detectors: Vec<PathBuf>,
    /// Tests, comma-separated: fixed, adaptive, online, cusum, glr (default all).
    #[arg(long, value_delimiter = ',')]
    test: Vec<TestKind>,
    /// Calibrate on this scenario's fault-free runs instead of each scenario's own.
    #[arg(long)]
    calibration_scenario: Option<PathBuf>,
    #[command(flatten)]
    calibration: CalibrationArgs,
    #[command(flatten)]
    tests: TestArgs,
    /// Monte Carlo runs per scenario (default 100).
    #[arg(long)]
    runs: Option<usize>,
    /// Override the scenarios' seeds.
    #[arg(long)]
    seed: Option<u64>,
    /// Detection horizon after onset (s; default 5).
    #[arg(long)]
    horizon: Option<f64>,
    /// No alarm in the first seconds of each run (observer start-up; default 2).
    #[arg(long)]
    settle: Option<f64>,
    /// Output format.
    #[arg(long, value_enum, default_value_t = Format::Table)]
    format: Format,
    /// Write the output to this file instead of stdout.
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Write run 0's residuals, statistics and alarms per (detector, scenario) as CSV here.
    #[arg(long)]
    csv_dir: Option<PathBuf>,
    /// Write every run's alarm episodes per (detector, scenario) as CSV here (consecutive alarms merged, with their diagnosis).
    #[arg(long)]
    alarms_dir: Option<PathBuf>,
    /// With --alarms-dir: write the raw alarm intervals of each residual instead of the episodes.
    #[arg(long, requires = "alarms_dir")]
    raw_alarms: bool,
    /// No progress bar.
    #[arg(long, short)]
    quiet: bool,
}

fn bar(quiet: bool, len: u64, label: &str) -> ProgressBar {
    let template = format!("{label} [{{bar:30}}] run {{pos}}/{{len}} ({{elapsed}}, eta {{eta}})");
    super::progress_bar(quiet, len, &template)
}

/// Refuse, before any run, outputs that cannot be written: (path, is a folder).
fn check_outputs(outputs: &[(&Option<PathBuf>, bool)]) -> Result<()> {
    for (path, dir) in outputs {
        if let Some(p) = path {
            uio_fdi::files::check_output(p, *dir)?;
        }
    }
    Ok(())
}

/// A generator error, with the flag that asked for the generator.
fn flagged(e: GeneratorError) -> Error {
    match e {
        GeneratorError::Observer(f) => f.into(),
        GeneratorError::Model(m) => m.into(),
        GeneratorError::DuplicateName(_) => command_line("--observer", e.to_string()),
        GeneratorError::Ekf { setting, message } => {
            let flag = match setting {
                EkfSetting::Plant => "--ekf",
                EkfSetting::ProcessNoise => "--ekf-process-noise",
                EkfSetting::NoiseVariance => "--noise-variance",
                EkfSetting::Settings => "--ekf-process-noise / --ekf-substeps",
            };
            command_line(flag, message)
        }
        GeneratorError::Momentum(s) => {
            command_line("--momentum", format!("{}: {}", s.field, s.message))
        }
        GeneratorError::NotSavable(m) => command_line("--ekf", m),
    }
}

/// A comparison's error, with the flags of its generators.
fn compared(e: ComparisonError) -> Error {
    match e {
        ComparisonError::Generator(g) => flagged(g),
        ComparisonError::Eval(e) => e.into(),
    }
}

pub fn run_evaluate(a: &EvaluateArgs) -> Result<()> {
    if !a.generators.any() && a.detectors.is_empty() {
        return Err(command_line(
            "--observer / --ekf / --momentum / --detector",
            "nothing to evaluate: give at least one --observer, --ekf, --momentum or --detector",
        ));
    }
    let mut s = EvaluationSettings {
        seed: a.seed,
        ..EvaluationSettings::default()
    };
    set(&mut s.runs, a.runs);
    set(&mut s.horizon, a.horizon);
    set(&mut s.settle, a.settle);
    a.calibration.apply(&mut s);
    s.keep_trace = a.csv_dir.is_some();
    s.keep_intervals = a.alarms_dir.is_some();
    let kinds = if a.test.is_empty() {
        TestKind::ALL.to_vec()
    } else {
        a.test.clone()
    };
    let tests: Vec<TestSettings> = kinds.iter().map(|&k| a.tests.settings(k)).collect();
    let iso = a.tests.isolation();
    check_outputs(&[
        (&a.output, false),
        (&a.csv_dir, true),
        (&a.alarms_dir, true),
    ])?;
    // Read and check every input before any run.
    let scenarios: Vec<Scenario> = a
        .scenarios
        .iter()
        .map(|p| Scenario::load(p))
        .collect::<Result<_, FileError>>()?;
    let generators = a.generators.choice()?;
    let mut c = Comparison::new(scenarios, generators);
    c.calibrate_on = a
        .calibration_scenario
        .as_ref()
        .map(|p| Scenario::load(p))
        .transpose()?;
    c.tests = tests;
    c.isolation = iso;
    c.detectors = a
        .detectors
        .iter()
        .map(|p| Calibrated::load(p))
        .collect::<Result<_, FileError>>()?;
    c.settings = s;
    let units = c.prepare().map_err(compared)?;
    let pb = bar(a.quiet, c.total_runs(&units) as u64, "evaluate");
    let mut out = OutputSet::new();
    let files = RunFiles {
        traces: a.csv_dir.clone(),
        alarms: a.alarms_dir.clone(),
        raw_alarms: a.raw_alarms,
    };
    let results = c.run(&units, &|| pb.inc(1), &mut |sc, res| {
        Ok::<_, Error>(files.stage(&mut out, sc.plant.dt, res)?)
    })?;
    let s = &c.settings;
    pb.finish_and_clear();
    let text = match a.format {
        Format::Yaml => to_yaml(&evaluate::EvaluationOutput::new(s, &results)),
        Format::Table => tables::evaluation(s, &results),
    };
    commit(out, a.output.as_deref(), text.as_bytes())
}

/// `calibrate`'s arguments.
#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// Calibrate on this scenario's fault-free runs (faults removed, disturbances kept).
    #[arg(long, conflicts_with = "csv")]
    scenario: Option<PathBuf>,
    /// Or on recorded fault-free logs (columns t, y1..yl, u1..um).
    #[arg(long, num_args = 1.., conflicts_with = "bag")]
    csv: Vec<PathBuf>,
    /// Or on ROS 2 bags of normal operation (rosbag2 folders, .mcap or .db3 files; each gap restarts a log).
    #[arg(long, num_args = 1..)]
    bag: Vec<PathBuf>,
    #[command(flatten)]
    bag_reading: BagArgs,
    /// With --csv or --bag: the design spec (sampling, the arm for --ekf, the joints of a bag).
    #[arg(long)]
    spec: Option<PathBuf>,
    /// With --csv and --ekf: the sensors' noise variances (R), comma-separated.
    #[arg(long, value_delimiter = ',')]
    noise_variance: Vec<f64>,
    /// With --csv: length of the blocks whose maxima are fitted (s; default 60).
    #[arg(long)]
    block_seconds: Option<f64>,
    #[command(flatten)]
    generators: GeneratorArgs,
    /// The test (default glr).
    #[arg(long)]
    test: Option<TestKind>,
    /// Another test on some residual channels, as CHANNELS=TEST[:REFERENCE]: `5,6=cusum`, `5-8=glr:extrapolated` (channels 1-based over the generators' residuals; repeatable; the other flags set its settings).
    #[arg(long = "channel-test", value_parser = str::parse::<ChannelAssignment>)]
    channel_tests: Vec<ChannelAssignment>,
    #[command(flatten)]
    calibration: CalibrationArgs,
    #[command(flatten)]
    tests: TestArgs,
    /// No alarm in the first seconds (observer start-up; default 2).
    #[arg(long)]
    settle: Option<f64>,
    /// The detector's name (default: the output file's name).
    #[arg(long)]
    name: Option<String>,
    /// Output detector file (`*.detector.yaml`).
    #[arg(short, long)]
    output: PathBuf,
    /// No progress bar or summary.
    #[arg(long, short)]
    quiet: bool,
    /// Print the test and isolation settings the flags give (YAML, as a detector file holds them) and stop.
    #[arg(long)]
    print_settings: bool,
}

pub fn run_calibrate(a: &CalibrateArgs) -> Result<()> {
    if !a.generators.any() {
        return Err(command_line(
            "--observer / --ekf / --momentum",
            "a detector needs residuals: give at least one --observer, --ekf or --momentum",
        ));
    }
    if a.print_settings {
        #[derive(serde::Serialize)]
        struct Settings {
            test: TestSettings,
            isolation: IsolationSettings,
        }
        let test = a.tests.main_test(a.test, &a.channel_tests);
        let isolation = a.tests.isolation();
        return print_stdout(to_yaml(&Settings { test, isolation }));
    }
    let mut s = EvaluationSettings::default();
    set(&mut s.settle, a.settle);
    a.calibration.apply(&mut s);
    set(&mut s.calibration.block_seconds, a.block_seconds);
    uio_fdi::files::check_output(&a.output, false)?;
    let choice = a.generators.choice()?;
    let name = a
        .name
        .clone()
        .unwrap_or_else(|| evaluate::detector_name(&a.output));
    let calibration = |gens: Vec<GeneratorConfig>| -> Result<Calibration> {
        evaluate::check_savable(&gens).map_err(flagged)?;
        Ok(Calibration {
            settings: s.clone(),
            ..Calibration::new(name.clone(), gens)
                .test(a.tests.main_test(a.test, &a.channel_tests))
                .isolation(a.tests.isolation())
        })
    };
    let recorded = !(a.csv.is_empty() && a.bag.is_empty());
    let (c, context) = match (&a.scenario, recorded) {
        (Some(path), false) => {
            a.bag_reading.refuse_without_bag(&[])?;
            let sc = Scenario::load(path)?;
            let gens = choice
                .build_for(&sc.plant, &sc.noise_variances(), Some(path))
                .map_err(flagged)?;
            let pb = bar(a.quiet, 0, "calibrate");
            let progress = |_: usize, total: usize| {
                pb.set_length(total as u64);
                pb.inc(1)
            };
            let c = calibration(gens)?.on_scenario(&sc, Some(&progress));
            pb.finish_and_clear();
            (with_notes(c)?, path.display().to_string())
        }
        (None, true) => {
            let Some(spec) = &a.spec else {
                return Err(command_line(
                    "--spec",
                    "calibrating on logs needs the design spec (its sampling period, and the arm for --ekf)",
                ));
            };
            let design = DesignSpec::load(spec)?;
            let logs = recorded_logs(a, &design)?;
            let plant = design.plant;
            // The EKF checks its noise variances; the others take none.
            let noise = match a.generators.ekf {
                true => a.noise_variance.clone(),
                false => vec![0.0; plant.n_outputs()],
            };
            let gens = choice
                .build_for(&plant, &noise, Some(spec))
                .map_err(flagged)?;
            let c = calibration(gens)?.on_logs(&logs);
            (with_notes(c)?, format!("{} log(s)", logs.len()))
        }
        _ => {
            return Err(command_line(
                "--scenario / --csv / --bag",
                "give a scenario or recorded logs (--csv FILE... or --bag BAG...) to calibrate on",
            ));
        }
    };
    // `check_savable` refused what has no file form before calibrating.
    let file = c.file(0).map_err(|e| command_line("--ekf", e.message))?;
    file.save(&a.output)?;
    if !a.quiet {
        say(&format!("{}: {}", a.output.display(), c.summary(&context)));
        for n in &c.notes {
            say(&format!("  note: {n}"));
        }
    }
    Ok(())
}

/// The logs of `--csv` or `--bag`, read at the spec's sampling period.
fn recorded_logs(a: &CalibrateArgs, spec: &uio_fdi::spec::Spec) -> Result<Vec<Log>> {
    let plant = &spec.plant;
    let (l, m, dt) = (plant.n_outputs(), plant.n_inputs(), plant.dt);
    if a.bag.is_empty() {
        a.bag_reading.refuse_without_bag(&[])?;
        return Ok(a
            .csv
            .iter()
            .map(|p| Log::read(p, l, m, dt))
            .collect::<Result<_, FileError>>()?);
    }
    let s = a.bag_reading.settings(Some(spec))?;
    let mut logs = Vec::new();
    for path in &a.bag {
        let bag = uio_fdi::bag::read_bag(path, &s, dt, l, m)?;
        if !a.quiet {
            bag::summary(&bag).iter().for_each(|l| say(l));
        }
        logs.extend(bag.segments);
    }
    Ok(logs)
}

/// A calibration that broke its budget prints its notes before the error.
fn with_notes(c: std::result::Result<Calibrated, evaluate::EvalError>) -> Result<Calibrated> {
    if let Err(evaluate::EvalError::BudgetBroken { notes, .. }) = &c {
        for n in notes {
            say(&format!("  note: {n}"));
        }
    }
    Ok(c?)
}

/// `detect`'s arguments.
#[derive(Debug, Args)]
pub struct DetectArgs {
    /// Detector file (`uio-fdi calibrate`).
    detector: PathBuf,
    /// The log to run on (columns t, y1..yl, u1..um as the detector reads them; others ignored).
    #[arg(long, required_unless_present_any = ["follow", "bag"])]
    csv: Option<PathBuf>,
    /// Or a ROS 2 bag (a rosbag2 folder, .mcap or .db3 file); the detector restarts at each gap, and the output's `run` column counts the restarts.
    #[arg(long, conflicts_with_all = ["csv", "follow", "plot"])]
    bag: Option<PathBuf>,
    #[command(flatten)]
    bag_reading: BagArgs,
    /// With --bag: the design spec whose URDF arm names the joints (else --joints).
    #[arg(long, requires = "bag")]
    spec: Option<PathBuf>,
    /// With --bag: also write the alarm episodes to this MCAP file, as diagnostic_msgs/msg/DiagnosticArray on /uio_fdi/alarms in the bag's time (open it beside the bag in Foxglove).
    #[arg(long, requires = "bag")]
    alarms_mcap: Option<PathBuf>,
    /// Read the log as it arrives, from stdin (the same CSV, header first) or, with --csv, from that file as it grows, and write each episode's row the moment it is raised, diagnosed or ends; a closed input (or --idle-timeout) ends it.
    #[arg(long, conflicts_with_all = ["output", "raw", "plot"])]
    follow: bool,
    /// With --follow --csv: end when the file has not grown for this long (s; default: follow until interrupted).
    #[arg(long, requires = "follow")]
    idle_timeout: Option<f64>,
    /// Write the alarm episodes here (default stdout): consecutive alarms merged into one, with its diagnosis.
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Write the raw alarm intervals of each residual instead of the episodes.
    #[arg(long)]
    raw: bool,
    /// Draw residuals, statistics, thresholds and alarms to this PNG.
    #[arg(long)]
    plot: Option<PathBuf>,
}

pub fn run_detect(a: &DetectArgs) -> Result<()> {
    if let Some(bag) = &a.bag {
        return detect_bag(a, bag);
    }
    let with_bag = [
        ("--spec", a.spec.is_some()),
        ("--alarms-mcap", a.alarms_mcap.is_some()),
    ];
    a.bag_reading.refuse_without_bag(&with_bag)?;
    if a.follow {
        return follow(&a.detector, a.csv.as_deref(), a.idle_timeout);
    }
    if a.idle_timeout.is_some() {
        return Err(command_line(
            "--idle-timeout",
            "follows a file: it needs --follow",
        ));
    }
    let Some(csv) = &a.csv else {
        return Err(command_line("--csv", "give the log to run on"));
    };
    check_outputs(&[(&a.output, false), (&a.plot, false)])?;
    let d = evaluate::detect_csv(&a.detector, csv, a.plot.is_some())?;
    let (run, log) = (&d.run, &d.log);
    let mut out = OutputSet::new();
    let mut text = Vec::new();
    let written = if a.raw {
        write_intervals_csv(&mut text, &run.intervals, log.dt, log.t0, false)
    } else {
        write_episodes_csv(&mut text, &run.episodes, log.dt, log.t0, false)
    };
    written.map_err(|source| FileError::Write {
        path: PathBuf::from("<memory>"),
        source,
    })?;
    if let (Some(p), Some(trace)) = (&a.plot, &run.trace) {
        let img = uio_fdi::study::figures::detection_plot(&d.file.name, trace, csv)
            .map_err(|e| Error::Report(vec![(p.display().to_string(), e.to_string())]))?;
        let bytes = img
            .to_png()
            .map_err(|e| Error::Report(vec![(p.display().to_string(), e)]))?;
        out.add_bytes(p, &bytes)?;
    }
    commit(out, a.output.as_deref(), &text)
}

/// `detect --bag`: the episodes (or intervals) of every run between gaps.
fn detect_bag(a: &DetectArgs, bag: &std::path::Path) -> Result<()> {
    check_outputs(&[(&a.output, false), (&a.alarms_mcap, false)])?;
    let spec = a.spec.as_deref().map(DesignSpec::load).transpose()?;
    let s = a.bag_reading.settings(spec.as_ref())?;
    let d = evaluate::detect_bag(&a.detector, bag, &s)?;
    bag::summary(&d.bag).iter().for_each(|l| say(l));
    let mut text = Vec::new();
    let dt = d.file.dt;
    let written = if a.raw {
        write_intervals_csv(&mut text, &d.run.intervals, dt, 0.0, true)
    } else {
        write_episodes_csv(&mut text, &d.run.episodes, dt, 0.0, true)
    };
    written.map_err(|source| FileError::Write {
        path: PathBuf::from("<memory>"),
        source,
    })?;
    let mut out = OutputSet::new();
    if let Some(path) = &a.alarms_mcap {
        let episodes: Vec<_> = d.run.episodes.iter().map(|e| (e.run, &e.episode)).collect();
        let names = s.sensor_names();
        let bytes = uio_fdi::bag::alarms_mcap(&episodes, d.bag.start_ns, dt, &d.file.name, &names)
            .map_err(|e| Error::Report(vec![(path.display().to_string(), e)]))?;
        out.add_bytes(path, &bytes)?;
    }
    commit(out, a.output.as_deref(), &text)
}

/// `detect --follow`: stdin (or a growing file) to stdout, row by row.
fn follow(
    detector: &std::path::Path,
    csv: Option<&std::path::Path>,
    idle: Option<f64>,
) -> Result<()> {
    let file = uio_fdi::detection::DetectorFile::load(detector)?;
    // The detector's own refusals name its file, before any input is read.
    let invalid = |e| FileError::invalid(detector, e);
    file.runs_on_recorded_data().map_err(invalid)?;
    file.detector().map_err(invalid)?;
    let idle = match idle {
        Some(s) if !(s.is_finite() && s > 0.0 && s <= 1e9) => {
            return Err(command_line(
                "--idle-timeout",
                format!("must be a positive number of seconds, got {s}"),
            ));
        }
        s => s.map(std::time::Duration::from_secs_f64),
    };
    let stdout = std::io::stdout();
    let (name, ran) = match csv {
        None => {
            let stdin = std::io::stdin();
            (
                "<stdin>".into(),
                evaluate::Follower::run(&file, &mut stdin.lock(), &mut stdout.lock()),
            )
        }
        Some(path) => {
            let grow =
                uio_fdi::logs::GrowingFile::open(path, idle).map_err(|source| FileError::Read {
                    path: path.to_path_buf(),
                    source,
                })?;
            let mut input = std::io::BufReader::new(grow);
            (
                path.to_path_buf(),
                evaluate::Follower::run(&file, &mut input, &mut stdout.lock()),
            )
        }
    };
    match ran {
        // A reader that has gone away ends it, as other Unix tools do.
        Err(e) if e.field == "output" => Ok(()),
        r => r
            .map(|_| ())
            .map_err(|e| FileError::invalid(&name, e).into()),
    }
}

/// Write the staged files and `text` to `output` (stdout without one),
/// all or none.
fn commit(mut out: OutputSet, output: Option<&std::path::Path>, text: &[u8]) -> Result<()> {
    match output {
        Some(path) => {
            out.add_bytes(path, text)?;
            Ok(out.commit()?)
        }
        None => {
            out.commit()?;
            print_stdout(text)
        }
    }
}
