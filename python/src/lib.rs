//! `import uio_fdi`: the toolkit from Python. Every function here calls the
//! same library functions as the `uio-fdi` command, so the numbers are the
//! same to the bit (`tests/test_cli_parity.py`).

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyList};
use std::path::{Path, PathBuf};
use uio_fdi::bag::{self, BagSettings};
use uio_fdi::design::predict::{PredictionSettings, StructureReport};
use uio_fdi::design::{self, DesignJob, DesignOverrides};
use uio_fdi::detection::{self, Alarms, DetectorFile, IsolationSettings, TestKind, TestSettings};
use uio_fdi::error::Error;
use uio_fdi::evaluate::{
    self, Calibrated, Calibration, Comparison, ComparisonError, EvalError, EvaluationOutput,
    EvaluationSettings, GeneratorChoice,
};
use uio_fdi::files;
use uio_fdi::logs::Log;
use uio_fdi::model::Linearization;
use uio_fdi::observer::{Compensation, GeneratorConfig, Measurement, MomentumSettings};
use uio_fdi::scenario::{self, Scenario as RsScenario};
use uio_fdi::settings::Method;
use uio_fdi::spec::DesignSpec;

pyo3::create_exception!(
    uio_fdi,
    InputError,
    PyValueError,
    "Bad input: a file, a field, a shape or a number (the CLI's exit code 2)."
);
pyo3::create_exception!(
    uio_fdi,
    ComputationError,
    PyRuntimeError,
    "A computation that failed on valid input (the CLI's exit code 1)."
);

/// The library's error as the Python exception of its class.
fn py_err(e: impl Into<Error>) -> PyErr {
    let e: Error = e.into();
    if e.exit_code() == 2 {
        InputError::new_err(e.to_string())
    } else {
        ComputationError::new_err(e.to_string())
    }
}

fn input_err(message: impl Into<String>) -> PyErr {
    InputError::new_err(message.into())
}

/// A serialisable value as Python objects (dicts, lists, floats, ...).
fn to_python<'py>(py: Python<'py>, v: &serde_yaml::Value) -> PyResult<Bound<'py, PyAny>> {
    use serde_yaml::Value;
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::Number(n) => match (n.as_i64(), n.as_u64(), n.as_f64()) {
            (Some(i), _, _) => i.into_pyobject(py)?.into_any(),
            (None, Some(u), _) => u.into_pyobject(py)?.into_any(),
            (_, _, f) => f.unwrap_or(f64::NAN).into_pyobject(py)?.into_any(),
        },
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Sequence(items) => {
            let list = PyList::empty(py);
            for item in items {
                list.append(to_python(py, item)?)?;
            }
            list.into_any()
        }
        Value::Mapping(m) => {
            let dict = PyDict::new(py);
            for (k, item) in m {
                dict.set_item(to_python(py, k)?, to_python(py, item)?)?;
            }
            dict.into_any()
        }
        Value::Tagged(t) => to_python(py, &t.value)?,
    })
}

/// A Python value (dicts, lists, numbers, strings, None) as YAML data.
fn from_python(v: &Bound<'_, PyAny>) -> PyResult<serde_yaml::Value> {
    use serde_yaml::Value;
    if v.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(b) = v.cast::<PyBool>() {
        return Ok(Value::Bool(b.is_true()));
    }
    if let Ok(i) = v.extract::<i64>() {
        return Ok(Value::Number(i.into()));
    }
    if let Ok(f) = v.extract::<f64>() {
        return Ok(Value::Number(f.into()));
    }
    if let Ok(t) = v.extract::<String>() {
        return Ok(Value::String(t));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut m = serde_yaml::Mapping::new();
        for (k, item) in d.iter() {
            m.insert(from_python(&k)?, from_python(&item)?);
        }
        return Ok(Value::Mapping(m));
    }
    if let Ok(items) = v.extract::<Vec<Bound<'_, PyAny>>>() {
        return Ok(Value::Sequence(
            items.iter().map(from_python).collect::<PyResult<_>>()?,
        ));
    }
    Err(input_err(format!(
        "cannot read {} as settings",
        v.get_type().name()?
    )))
}

/// `defaults` with a dict of overrides from Python, checked as a file's
/// section would be (unknown keys refused); `what` names it in errors.
fn overridden<T>(defaults: &T, over: Option<&Bound<'_, PyDict>>, what: &str) -> PyResult<T>
where
    T: Clone + serde::Serialize + serde::de::DeserializeOwned,
{
    let Some(over) = over else {
        return Ok(defaults.clone());
    };
    uio_fdi::fields::overlay(defaults, from_python(over.as_any())?)
        .map_err(|e| input_err(format!("{what}: {e}")))
}

fn serialised<'py, T: serde::Serialize>(py: Python<'py>, v: &T) -> PyResult<Bound<'py, PyAny>> {
    let value = serde_yaml::to_value(v).map_err(|e| ComputationError::new_err(e.to_string()))?;
    to_python(py, &value)
}

/// Row-major `flat` (rows of `width` values) as an n × width array.
fn matrix<'py>(
    py: Python<'py>,
    flat: Vec<f64>,
    width: usize,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let n = flat.len().checked_div(width).unwrap_or(0);
    let a = Array2::from_shape_vec((n, width), flat)
        .map_err(|e| ComputationError::new_err(e.to_string()))?;
    Ok(a.into_pyarray(py))
}

/// A scenario: the true robot, its noise, faults and disturbances.
#[pyclass(module = "uio_fdi")]
struct Scenario {
    inner: RsScenario,
}

#[pymethods]
impl Scenario {
    /// Load a scenario file (YAML).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        Ok(Self {
            inner: RsScenario::load(&path).map_err(py_err)?,
        })
    }

    /// The sampling period (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.plant.dt
    }

    /// The duration of a run (s).
    #[getter]
    fn duration(&self) -> f64 {
        self.inner.duration
    }

    /// The noise variances of the sensors.
    #[getter]
    fn noise_variance(&self) -> Vec<f64> {
        self.inner.noise_variances()
    }

    /// Simulate run `run` (its own noise stream): a dict of arrays with one
    /// row per sample, `t`, `x` (true state), `y` (measurements), `u`
    /// (torques), `f` (faults), `d` (disturbances).
    #[pyo3(signature = (run = 0))]
    fn simulate<'py>(&self, py: Python<'py>, run: u64) -> PyResult<Bound<'py, PyDict>> {
        let trace = py
            .detach(|| scenario::simulate(&self.inner, run))
            .map_err(py_err)?;
        let s = &trace.samples;
        let out = PyDict::new(py);
        out.set_item(
            "t",
            s.iter().map(|x| x.t).collect::<Vec<_>>().into_pyarray(py),
        )?;
        let column = |get: fn(&scenario::Sample) -> &[f64]| {
            let width = s.first().map_or(0, |x| get(x).len());
            let flat: Vec<f64> = s.iter().flat_map(|x| get(x).iter().copied()).collect();
            (flat, width)
        };
        for (name, get) in [
            (
                "x",
                (|x: &scenario::Sample| &x.x[..]) as fn(&scenario::Sample) -> &[f64],
            ),
            ("y", |x| &x.y[..]),
            ("u", |x| &x.u[..]),
            ("f", |x| &x.f[..]),
            ("d", |x| &x.d[..]),
        ] {
            let (flat, width) = column(get);
            out.set_item(name, matrix(py, flat, width)?)?;
        }
        Ok(out)
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario({}, dt={} s, duration={} s)",
            self.inner.path.display(),
            self.inner.plant.dt,
            self.inner.duration
        )
    }
}

/// A calibrated detector: residual generators, a test with thresholds,
/// isolation. `step` takes one sample, `run` a whole log. (Its generators
/// and tests are not thread-safe objects: it stays on the thread that made
/// it.)
#[pyclass(module = "uio_fdi", unsendable)]
struct Detector {
    file: DetectorFile,
    runtime: detection::Detector,
    /// Why it cannot run on measurements alone (a generator needs the
    /// true state), if so: `step` and `run` refuse with it.
    needs_truth: Option<String>,
}

impl Detector {
    fn from_file(file: DetectorFile) -> PyResult<Self> {
        let runtime = file.detector().map_err(|e| input_err(e.to_string()))?;
        let needs_truth = file.runs_on_recorded_data().err().map(|e| e.to_string());
        Ok(Self {
            file,
            runtime,
            needs_truth,
        })
    }

    /// Refuse a detector that needs the true state, which measurements
    /// do not carry.
    fn check_measurements_suffice(&self) -> PyResult<()> {
        match &self.needs_truth {
            Some(m) => Err(input_err(m.clone())),
            None => Ok(()),
        }
    }

    fn check_sample(&self, y: &[f64], u: &[f64]) -> PyResult<()> {
        self.check_measurements_suffice()?;
        if y.len() != self.file.sensors || u.len() != self.file.inputs {
            return Err(input_err(format!(
                "the detector reads {} measurements and {} inputs per sample, got {} and {}",
                self.file.sensors,
                self.file.inputs,
                y.len(),
                u.len()
            )));
        }
        Ok(())
    }
}

fn alarms_dict<'py>(
    py: Python<'py>,
    a: &Alarms,
    det: &detection::Detector,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("alarm", a.alarm.clone())?;
    d.set_item("residuals", det.residuals().to_vec().into_pyarray(py))?;
    d.set_item("statistic", det.statistic().to_vec().into_pyarray(py))?;
    Ok(d)
}

#[pymethods]
impl Detector {
    /// Load a detector file (`uio-fdi calibrate`).
    #[staticmethod]
    fn load(path: PathBuf) -> PyResult<Self> {
        Self::from_file(DetectorFile::load(&path).map_err(py_err)?)
    }

    /// Save as a detector file.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        self.file.save(&path).map_err(py_err)
    }

    /// The detector's name.
    #[getter]
    fn name(&self) -> String {
        self.file.name.clone()
    }

    /// The sampling period it runs at (s).
    #[getter]
    fn dt(&self) -> f64 {
        self.file.dt
    }

    /// The thresholds per channel.
    #[getter]
    fn threshold(&self) -> Vec<f64> {
        self.file.rule.threshold.clone()
    }

    /// Back to the state before the first sample.
    fn reset(&mut self) {
        self.runtime.reset();
    }

    /// One sample: measurements `y` and inputs `u`. Returns a dict with
    /// `alarm` (per channel), `residuals` and `statistic`.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        y: PyReadonlyArray1<'py, f64>,
        u: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (y, u) = (y.as_slice()?, u.as_slice()?);
        self.check_sample(y, u)?;
        let m = Measurement { y, u, truth: None };
        let a = self.runtime.step(&m).clone();
        alarms_dict(py, &a, &self.runtime)
    }

    /// A whole log from the detector's current state: `Y` (samples ×
    /// sensors) and `U` (samples × inputs) at the detector's dt, the first
    /// sample at `t0`. Returns a dict: `episodes` (consecutive alarms merged,
    /// with their diagnosis; samples 0-based), `intervals` (the raw alarm
    /// intervals per channel), and the arrays `residuals`, `statistic` and
    /// `alarm` per sample.
    #[pyo3(signature = (Y, U, t0 = 0.0))]
    #[allow(non_snake_case)]
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        Y: PyReadonlyArray2<'py, f64>,
        U: PyReadonlyArray2<'py, f64>,
        t0: f64,
    ) -> PyResult<Bound<'py, PyDict>> {
        self.check_measurements_suffice()?;
        let f = &self.file;
        let log = log_from_arrays(&Y, &U, t0, f.dt, (f.sensors, f.inputs), "the detector")
            .map_err(input_err)?;
        let threshold = self.file.rule.threshold.clone();
        let run = evaluate::run_log(&mut self.runtime, &log, &threshold, true)
            .map_err(|e| ComputationError::new_err(e.to_string()))?;
        let out = PyDict::new(py);
        let episodes: Vec<_> = run.episodes.iter().map(|e| &e.episode).collect();
        out.set_item("episodes", serialised(py, &episodes)?)?;
        let intervals: Vec<_> = run.intervals.iter().map(|i| &i.interval).collect();
        out.set_item("intervals", serialised(py, &intervals)?)?;
        if let Some(tr) = run.trace {
            let c = tr.r.first().map_or(0, Vec::len);
            out.set_item("residuals", matrix(py, tr.r.concat(), c)?)?;
            out.set_item("statistic", matrix(py, tr.statistic.concat(), c)?)?;
            let alarm: Vec<Vec<bool>> = tr.alarm;
            out.set_item("alarm", alarm)?;
        }
        Ok(out)
    }

    /// The detector file's content as a dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        serialised(py, &self.file)
    }

    fn __repr__(&self) -> String {
        format!(
            "Detector({}, {} channel(s), dt={} s)",
            self.file.name,
            self.file.rule.threshold.len(),
            self.file.dt
        )
    }
}

/// The generators of `observers` (paths), the EKF and the momentum observer
/// (an empty choice is refused where it matters: by the calibration or the
/// comparison).
fn choice(observers: Vec<PathBuf>, ekf: bool, momentum: bool) -> PyResult<GeneratorChoice> {
    let mut c = GeneratorChoice::default();
    for p in &observers {
        c = c.observer_file(p).map_err(|e| input_err(e.to_string()))?;
    }
    if ekf {
        c = c.ekf();
    }
    if momentum {
        c = c.momentum(MomentumSettings::default());
    }
    Ok(c)
}

fn test_kind(test: &str) -> PyResult<TestKind> {
    test.parse()
        .map_err(|e: String| input_err(format!("test: {e}")))
}

/// A detector over `gens` named `name`: `test` (a name) with
/// `test_settings` laid over its defaults, `isolation` over the isolation's,
/// at `budget` false alarms per hour, with `settle` (s) if given.
fn calibration(
    name: &str,
    gens: Vec<GeneratorConfig>,
    test: &str,
    test_settings: Option<&Bound<'_, PyDict>>,
    isolation: Option<&Bound<'_, PyDict>>,
    budget: f64,
    settle: Option<f64>,
) -> PyResult<Calibration> {
    let test = overridden(
        &TestSettings::of(test_kind(test)?),
        test_settings,
        "test_settings",
    )?;
    let isolation = overridden(&IsolationSettings::default(), isolation, "isolation")?;
    let mut cal = Calibration::new(name, gens)
        .test(test)
        .isolation(isolation)
        .budget(budget);
    if let Some(s) = settle {
        cal.settings.settle = s;
    }
    Ok(cal)
}

/// Calibrate a detector on `scenario`'s fault-free runs (faults removed,
/// disturbances kept): the residuals of `observers` (observer files), the
/// EKF and the momentum observer, concatenated, under `test`, at `budget`
/// false alarms per hour, checked on held-out runs. `test_settings` and
/// `isolation` are dicts laid over the test's and the isolation's defaults,
/// with the keys of a detector file (e.g. `{"glr": {"reference": "level"}}`,
/// `{"accommodate": True}`).
#[pyfunction]
#[pyo3(signature = (scenario, observers = Vec::new(), *, ekf = false, momentum = false, test = "glr", budget = 1.0, hours = None, held_out_hours = None, settle = None, name = "detector", test_settings = None, isolation = None))]
#[allow(clippy::too_many_arguments)]
fn calibrate(
    py: Python<'_>,
    scenario: PathBuf,
    observers: Vec<PathBuf>,
    ekf: bool,
    momentum: bool,
    test: &str,
    budget: f64,
    hours: Option<f64>,
    held_out_hours: Option<f64>,
    settle: Option<f64>,
    name: &str,
    test_settings: Option<&Bound<'_, PyDict>>,
    isolation: Option<&Bound<'_, PyDict>>,
) -> PyResult<Detector> {
    let sc = RsScenario::load(&scenario).map_err(py_err)?;
    let gens = choice(observers, ekf, momentum)?
        .build_for(&sc.plant, &sc.noise_variances(), Some(&scenario))
        .map_err(|e| input_err(e.to_string()))?;
    let mut cal = calibration(name, gens, test, test_settings, isolation, budget, settle)?;
    cal.settings.calibration.hours = hours;
    cal.settings.calibration.held_out_hours = held_out_hours;
    let c: Calibrated = py.detach(|| cal.on_scenario(&sc, None)).map_err(py_err)?;
    Detector::from_file(c.file(0).map_err(|e| input_err(e.to_string()))?)
}

/// Calibrate a detector on recorded fault-free logs, as `uio-fdi calibrate
/// --csv` does: `logs` is a list of `(Y, U)` or `(Y, U, t0)` with one row
/// per sample (the plant's sensors and inputs, sampled at the spec's dt);
/// the maxima are taken per block of `block_seconds` (default 60). The EKF
/// needs the sensors' `noise_variance`. The other arguments are those of
/// [`calibrate`].
#[pyfunction]
#[pyo3(signature = (spec, logs, observers = Vec::new(), *, ekf = false, noise_variance = None, momentum = false, test = "glr", budget = 1.0, block_seconds = None, settle = None, name = "detector", test_settings = None, isolation = None))]
#[allow(clippy::too_many_arguments)]
fn calibrate_logs(
    py: Python<'_>,
    spec: PathBuf,
    logs: Vec<Bound<'_, PyAny>>,
    observers: Vec<PathBuf>,
    ekf: bool,
    noise_variance: Option<Vec<f64>>,
    momentum: bool,
    test: &str,
    budget: f64,
    block_seconds: Option<f64>,
    settle: Option<f64>,
    name: &str,
    test_settings: Option<&Bound<'_, PyDict>>,
    isolation: Option<&Bound<'_, PyDict>>,
) -> PyResult<Detector> {
    let plant = DesignSpec::load(&spec).map_err(py_err)?.plant;
    let (l, m) = (plant.n_outputs(), plant.n_inputs());
    // The EKF checks its noise variances; the other generators take none.
    let noise = match ekf {
        true => noise_variance.unwrap_or_default(),
        false => vec![0.0; l],
    };
    let gens = choice(observers, ekf, momentum)?
        .build_for(&plant, &noise, Some(&spec))
        .map_err(|e| input_err(e.to_string()))?;
    let logs = logs
        .iter()
        .enumerate()
        .map(|(i, log)| log_of(i, log, plant.dt, l, m))
        .collect::<PyResult<Vec<Log>>>()?;
    let mut cal = calibration(name, gens, test, test_settings, isolation, budget, settle)?;
    if let Some(b) = block_seconds {
        cal.settings.calibration.block_seconds = b;
    }
    let c: Calibrated = py.detach(|| cal.on_logs(&logs)).map_err(py_err)?;
    Detector::from_file(c.file(0).map_err(|e| input_err(e.to_string()))?)
}

/// Log `i` of a list: `(Y, U)` or `(Y, U, t0)`, `l` sensors and `m` inputs.
fn log_of(i: usize, log: &Bound<'_, PyAny>, dt: f64, l: usize, m: usize) -> PyResult<Log> {
    let bad = |what: String| input_err(format!("logs[{i}]: {what}"));
    let (ya, ua, t0): (PyReadonlyArray2<'_, f64>, PyReadonlyArray2<'_, f64>, f64) =
        match log.extract::<(PyReadonlyArray2<'_, f64>, PyReadonlyArray2<'_, f64>)>() {
            Ok((y, u)) => (y, u, 0.0),
            Err(_) => log
                .extract()
                .map_err(|_| bad("expected (Y, U) or (Y, U, t0) with 2-D float arrays".into()))?,
        };
    log_from_arrays(&ya, &ua, t0, dt, (l, m), "the spec's plant").map_err(bad)
}

/// A log from `Y` and `U` (one row per sample) as `reader` reads them:
/// `l` measurements and `m` inputs per sample, `dt` apart from `t0`.
fn log_from_arrays(
    y: &PyReadonlyArray2<'_, f64>,
    u: &PyReadonlyArray2<'_, f64>,
    t0: f64,
    dt: f64,
    (l, m): (usize, usize),
    reader: &str,
) -> Result<Log, String> {
    let (y, u) = (y.as_array(), u.as_array());
    if y.nrows() != u.nrows() {
        return Err(format!(
            "Y has {} samples and U {}: they must have as many",
            y.nrows(),
            u.nrows()
        ));
    }
    if y.ncols() != l || u.ncols() != m {
        return Err(format!(
            "{reader} reads {l} measurements and {m} inputs per sample, Y has {} columns and U {}",
            y.ncols(),
            u.ncols()
        ));
    }
    let (y, u) = (y.iter().copied().collect(), u.iter().copied().collect());
    Log::from_samples(t0, dt, y, u, l, m).map_err(|e| e.to_string())
}

/// Compare detectors on `scenarios`' Monte Carlo runs, as `uio-fdi evaluate`
/// does: the generators of `observers` (observer files), the EKF and the
/// momentum observer, each under every test of `tests` (names; default
/// all), calibrated on each scenario's fault-free runs (or on
/// `calibrate_on`), beside the calibrated `detectors` (detector files).
/// `settings`, `test_settings` and `isolation` are dicts laid over the
/// defaults (e.g. `{"runs": 20, "calibration": {"hours": 1.0}}`). Returns
/// the results as `evaluate --format yaml` writes them: a dict with
/// `settings` and one row per detector in `results`; with `yaml=True`, that
/// YAML text itself.
#[pyfunction(name = "evaluate")]
#[pyo3(signature = (scenarios, observers = Vec::new(), *, ekf = false, momentum = false, tests = None, detectors = Vec::new(), calibrate_on = None, settings = None, test_settings = None, isolation = None, yaml = false))]
#[allow(clippy::too_many_arguments)]
fn compare<'py>(
    py: Python<'py>,
    scenarios: Vec<PathBuf>,
    observers: Vec<PathBuf>,
    ekf: bool,
    momentum: bool,
    tests: Option<Vec<String>>,
    detectors: Vec<PathBuf>,
    calibrate_on: Option<PathBuf>,
    settings: Option<&Bound<'py, PyDict>>,
    test_settings: Option<&Bound<'py, PyDict>>,
    isolation: Option<&Bound<'py, PyDict>>,
    yaml: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let load = |p: &PathBuf| RsScenario::load(p).map_err(py_err);
    let scenarios: Vec<RsScenario> = scenarios.iter().map(load).collect::<PyResult<_>>()?;
    let mut c = Comparison::new(scenarios, choice(observers, ekf, momentum)?);
    c.calibrate_on = calibrate_on.as_ref().map(load).transpose()?;
    if let Some(names) = tests {
        c.tests = names
            .iter()
            .map(|t| {
                overridden(
                    &TestSettings::of(test_kind(t)?),
                    test_settings,
                    "test_settings",
                )
            })
            .collect::<PyResult<_>>()?;
    } else if test_settings.is_some() {
        c.tests = c
            .tests
            .iter()
            .map(|t| overridden(t, test_settings, "test_settings"))
            .collect::<PyResult<_>>()?;
    }
    c.isolation = overridden(&IsolationSettings::default(), isolation, "isolation")?;
    c.settings = overridden(&EvaluationSettings::default(), settings, "settings")?;
    c.detectors = detectors
        .iter()
        .map(|p| {
            let file = DetectorFile::load(p).map_err(py_err)?;
            Calibrated::from_file(&file).map_err(|e| input_err(format!("{}: {e}", p.display())))
        })
        .collect::<PyResult<_>>()?;
    let units = c.prepare().map_err(|e| match e {
        ComparisonError::Generator(g) => input_err(g.to_string()),
        ComparisonError::Eval(e) => py_err(e),
    })?;
    let results = py
        .detach(|| c.run(&units, &|| {}, &mut |_, _| Ok::<(), EvalError>(())))
        .map_err(py_err)?;
    let out = EvaluationOutput::new(&c.settings, &results);
    if yaml {
        // The CLI's YAML writer (flow-style short sequences).
        let text = files::to_yaml(&out).map_err(|e| ComputationError::new_err(e.to_string()))?;
        return Ok(text.into_pyobject(py)?.into_any());
    }
    serialised(py, &out)
}

/// Design an observer for the plant of `spec` (a design spec file) with the
/// spec's `design:` settings, `settings` (a dict with the section's keys)
/// and `method` laid over them, and write it to `output`, with nonlinear
/// compensation if asked for. Returns the design's summary.
#[pyfunction(name = "design")]
#[pyo3(signature = (spec, output, method = None, *, settings = None, compensation = "none"))]
fn design_observer<'py>(
    py: Python<'py>,
    spec: PathBuf,
    output: PathBuf,
    method: Option<&str>,
    settings: Option<&Bound<'py, PyDict>>,
    compensation: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let mut job = DesignJob::load(&spec).map_err(py_err)?;
    let base = overridden(&job.spec.design, settings, "settings")?;
    let overrides = DesignOverrides {
        method: method.map(|m| named::<Method>("method", m)).transpose()?,
        ..DesignOverrides::default()
    };
    job.settings = overrides
        .apply(&base, job.system.n())
        .map_err(|e| input_err(format!("{}: {}", e.field, e.message)))?;
    let compensation = named::<Compensation>("compensation", compensation)?;
    let d = py.detach(|| job.run(&|_, _| {})).map_err(py_err)?;
    job.write(&d, &output, compensation).map_err(py_err)?;
    let out = PyDict::new(py);
    out.set_item("method", d.record.method.to_string())?;
    out.set_item("fitness", d.fitness.total)?;
    out.set_item("spectral_radius", d.conditions.spectral_radius)?;
    out.set_item("output", output)?;
    Ok(out)
}

/// A setting's value by its file name (`fault_to_noise`, `nonlinear`).
fn named<T: serde::de::DeserializeOwned>(what: &str, v: &str) -> PyResult<T> {
    uio_fdi::fields::named(v).map_err(|e| input_err(format!("{what}: {e}")))
}

/// The plant of `spec` linearised and discretised (what `uio-fdi linearize`
/// prints).
#[pyfunction]
fn linearize<'py>(py: Python<'py>, spec: PathBuf) -> PyResult<Bound<'py, PyAny>> {
    let plant = DesignSpec::load(&spec).map_err(py_err)?.plant;
    serialised(py, &Linearization::of(&plant).map_err(py_err)?)
}

/// Conditions (16)-(23), fitness and gains of the observer file `observer`
/// against `spec` or the spec it names (what `uio-fdi check` prints).
#[pyfunction]
#[pyo3(signature = (observer, spec = None))]
fn check<'py>(
    py: Python<'py>,
    observer: PathBuf,
    spec: Option<PathBuf>,
) -> PyResult<Bound<'py, PyAny>> {
    let (_, report) = design::check_file(&observer, spec.as_deref()).map_err(py_err)?;
    serialised(py, &report)
}

/// What any UIO can achieve for the structure of `spec`, and the smallest
/// step detectable `within` seconds at `false_alarm_rate` per hour (what
/// `uio-fdi analyze` prints).
#[pyfunction]
#[pyo3(signature = (spec, *, false_alarm_rate = 1.0, within = 0.2))]
fn analyze<'py>(
    py: Python<'py>,
    spec: PathBuf,
    false_alarm_rate: f64,
    within: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let loaded = DesignSpec::load(&spec).map_err(py_err)?;
    let settings = PredictionSettings {
        false_alarm_rate,
        within_s: within,
    };
    settings
        .validate(loaded.plant.dt)
        .map_err(|e| input_err(format!("{}: {}", e.field, e.message)))?;
    let r = py
        .detach(|| StructureReport::of(&loaded, settings))
        .map_err(py_err)?;
    serialised(py, &r)
}

/// A ROS 2 bag (a rosbag2 folder, `.mcap` or `.db3`) as logs at `dt`, as
/// `uio-fdi calibrate --bag` and `detect --bag` read it: the JointState
/// messages of `topic`, the `joints` matched by name, Y = their positions
/// then rates, U = their efforts (or the torques of `command_topic`),
/// placed on the grid at `stamps` ("header" or "log") within `tolerance`
/// periods. Returns a dict: `segments` (a list of `(Y, U, t0)`, cut at the
/// gaps, ready for `calibrate_logs` and `Detector.run`), `gaps` (`after`
/// in s, `missing` samples), `start_ns` (the grid's origin, ns since the
/// epoch), `messages` and `max_jitter` (s).
#[pyfunction]
#[pyo3(signature = (path, joints, dt, *, topic = "/joint_states", command_topic = None, stamps = "header", tolerance = 0.25))]
#[allow(clippy::too_many_arguments)]
fn read_bag<'py>(
    py: Python<'py>,
    path: PathBuf,
    joints: Vec<String>,
    dt: f64,
    topic: &str,
    command_topic: Option<String>,
    stamps: &str,
    tolerance: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let s = BagSettings {
        topic: topic.to_string(),
        command_topic,
        joints,
        stamps: named("stamps", stamps)?,
        tolerance,
    };
    if !(dt.is_finite() && dt > 0.0) {
        return Err(input_err(format!("dt: must be positive, got {dt}")));
    }
    let n = s.joints.len();
    let bag = py
        .detach(|| bag::read_bag(&path, &s, dt, 2 * n, n))
        .map_err(py_err)?;
    let out = PyDict::new(py);
    let segments = PyList::empty(py);
    for log in &bag.segments {
        let y = matrix(py, log.y.clone(), log.sensors)?;
        let u = matrix(py, log.u.clone(), log.inputs)?;
        segments.append((y, u, log.t0))?;
    }
    out.set_item("segments", segments)?;
    let gaps = PyList::empty(py);
    for g in &bag.gaps {
        let d = PyDict::new(py);
        d.set_item("after", g.after)?;
        d.set_item("missing", g.missing)?;
        gaps.append(d)?;
    }
    out.set_item("gaps", gaps)?;
    out.set_item("start_ns", bag.start_ns)?;
    out.set_item("messages", bag.messages)?;
    out.set_item("max_jitter", bag.max_jitter)?;
    Ok(out)
}

/// The detector file `detector` as dependency-free C99 in the folder
/// `output` (what `uio-fdi export --lang c` writes): `NAME.h` and `NAME.c`,
/// NAME being `name` or the detector's name as a C identifier. Returns a
/// dict: `name`, `header` and `source` (the two paths).
#[pyfunction]
#[pyo3(signature = (detector, output, *, name = None))]
fn export_c<'py>(
    py: Python<'py>,
    detector: PathBuf,
    output: PathBuf,
    name: Option<String>,
) -> PyResult<Bound<'py, PyDict>> {
    let file = DetectorFile::load(&detector).map_err(py_err)?;
    let settings = uio_fdi::export::ExportSettings { name };
    let c = uio_fdi::export::to_c(&file, &settings)
        .map_err(|e| py_err(uio_fdi::files::FileError::invalid(&detector, e)))?;
    c.write(&output).map_err(py_err)?;
    let [h, src] = c.paths(&output);
    let out = PyDict::new(py);
    out.set_item("name", &c.name)?;
    out.set_item("header", h)?;
    out.set_item("source", src)?;
    Ok(out)
}

/// The observer name the library gives the file at `path`.
#[pyfunction]
fn observer_name(path: PathBuf) -> String {
    evaluate::observer_name(Path::new(&path))
}

#[pymodule(name = "uio_fdi")]
fn uio_fdi_py(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("InputError", m.py().get_type::<InputError>())?;
    m.add("ComputationError", m.py().get_type::<ComputationError>())?;
    m.add_class::<Scenario>()?;
    m.add_class::<Detector>()?;
    m.add_function(wrap_pyfunction!(calibrate, m)?)?;
    m.add_function(wrap_pyfunction!(calibrate_logs, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    m.add_function(wrap_pyfunction!(design_observer, m)?)?;
    m.add_function(wrap_pyfunction!(observer_name, m)?)?;
    m.add_function(wrap_pyfunction!(linearize, m)?)?;
    m.add_function(wrap_pyfunction!(check, m)?)?;
    m.add_function(wrap_pyfunction!(analyze, m)?)?;
    m.add_function(wrap_pyfunction!(read_bag, m)?)?;
    m.add_function(wrap_pyfunction!(export_c, m)?)?;
    Ok(())
}
