//! A detector over a recorded log: its alarm episodes, raw intervals and,
//! if asked for, every sample's trace (what the `detect` command and
//! Python's `Detector.run` report).

use super::{RunEpisode, Trace};
use crate::detection::{Detector, DetectorFile};
use crate::detection::{EpisodeTracker, IntervalTracker};
use crate::fields::FieldError;
use crate::files::FileError;
use crate::logs::Log;
use crate::observer::Measurement;
use std::path::Path;

/// A detector file run over a CSV log.
#[derive(Debug, Clone)]
pub struct LogDetection {
    /// The detector file.
    pub file: DetectorFile,
    /// The log as read.
    pub log: Log,
    /// What the detector raised on it.
    pub run: LogRun,
}

/// Run the detector file at `detector` over the CSV log at `csv` (columns
/// t, y1..yl, u1..um as the detector reads them); `keep_trace` keeps every
/// sample for a figure. Errors name the file and, for non-finite
/// residuals, the CSV line.
///
/// ```no_run
/// use std::path::Path;
/// let d = uio_fdi::evaluate::detect_csv(
///     Path::new("designs/detectors/paper.detector.yaml"),
///     Path::new("faulty.csv"),
///     false,
/// )?;
/// for e in &d.run.episodes {
///     println!("alarm from sample {}", e.episode.start);
/// }
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn detect_csv(
    detector: &Path,
    csv: &Path,
    keep_trace: bool,
) -> Result<LogDetection, FileError> {
    let file = DetectorFile::load(detector)?;
    let invalid = |e: FieldError| FileError::invalid(detector, e);
    file.runs_on_recorded_data().map_err(invalid)?;
    let mut det = file.detector().map_err(invalid)?;
    let log = Log::read(csv, file.sensors, file.inputs, file.dt)?;
    let run = run_log(&mut det, &log, &file.rule.threshold, keep_trace).map_err(|e| {
        let line = format!("line {}", e.sample + 2);
        FileError::invalid(
            csv,
            FieldError::new(line, "the residuals are not finite at this sample"),
        )
    })?;
    Ok(LogDetection { file, log, run })
}

/// A detector's alarms over a log.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LogRun {
    /// The alarm episodes: consecutive alarms merged, with their diagnosis.
    pub episodes: Vec<RunEpisode>,
    /// The raw alarm intervals of each residual.
    pub intervals: Vec<super::AlarmInterval>,
    /// Residuals, statistics and alarms per sample, if asked for.
    pub trace: Option<Trace>,
}

/// A log's residuals are not finite at `sample` (0-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the residuals are not finite at sample {sample}")]
pub struct NonFinite {
    /// The sample.
    pub sample: usize,
}

/// Run `det` over `log` from its current state; `keep_trace` keeps every
/// sample's residuals, statistics and alarms (with `threshold` as the
/// trace's thresholds).
///
/// ```
/// use uio_fdi::{detection::DetectorFile, logs::Log, scenario};
/// let sc = scenario::Scenario::load("designs/scenarios/paper.yaml".as_ref())?;
/// let run = scenario::simulate(&sc, 0)?; // sensor faults from 15 s on
/// let y = run.samples.iter().flat_map(|s| s.y.to_vec()).collect();
/// let u = run.samples.iter().flat_map(|s| s.u.to_vec()).collect();
/// let log = Log::from_samples(0.0, sc.plant.dt, y, u, 4, 2)?;
/// let file = DetectorFile::load("designs/detectors/paper.detector.yaml".as_ref())?;
/// let out = uio_fdi::evaluate::run_log(&mut file.detector()?, &log, &file.rule.threshold, false)?;
/// let first = &out.episodes[0].episode;
/// assert_eq!(first.sensor, Some(0)); // f1, on q1
/// assert!(first.start as f64 * sc.plant.dt >= 15.0);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn run_log(
    det: &mut Detector,
    log: &Log,
    threshold: &[f64],
    keep_trace: bool,
) -> Result<LogRun, NonFinite> {
    let mut tracker = IntervalTracker::new(det.core().channels());
    let mut episodes = EpisodeTracker::new();
    let mut trace = keep_trace.then(|| Trace {
        threshold: threshold.to_vec(),
        ..Default::default()
    });
    for k in 0..log.len() {
        let m = Measurement {
            y: log.y(k),
            u: log.u(k),
            truth: None,
        };
        let alarms = det.step(&m);
        tracker.observe(alarms);
        episodes.observe(alarms);
        let alarm = trace.is_some().then(|| alarms.alarm.clone());
        let r = det.residuals();
        if r.iter().any(|v| !v.is_finite()) {
            return Err(NonFinite { sample: k });
        }
        if let (Some(tr), Some(alarm)) = (&mut trace, alarm) {
            tr.t.push(log.t0 + k as f64 * log.dt);
            tr.r.push(r.to_vec());
            tr.statistic.push(det.statistic().to_vec());
            tr.alarm.push(alarm);
        }
    }
    let intervals = tracker
        .done
        .iter()
        .map(|&interval| super::AlarmInterval { run: 0, interval });
    let episodes = episodes
        .done
        .into_iter()
        .map(|episode| RunEpisode { run: 0, episode });
    Ok(LogRun {
        intervals: intervals.collect(),
        episodes: episodes.collect(),
        trace,
    })
}
