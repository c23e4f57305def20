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

/// A detector file run over a ROS 2 bag: one run per segment between gaps.
#[cfg(feature = "bags")]
#[derive(Debug, Clone)]
pub struct BagDetection {
    /// The detector file.
    pub file: DetectorFile,
    /// The bag as read.
    pub bag: crate::bag::BagLog,
    /// What the detector raised: each episode's and interval's `run` is
    /// its segment (the detector restarts at every gap), and its samples
    /// count from the bag's first sample.
    pub run: LogRun,
}

/// Run the detector file at `detector` over the bag at `bag`, read under
/// `settings` at the detector's sampling period; the detector restarts at
/// each gap. Errors name the file and, for a non-finite residual, the time.
///
/// ```
/// use uio_fdi::bag::BagSettings;
/// let s = BagSettings::for_joints(&["joint1", "joint2"]);
/// let d = uio_fdi::evaluate::detect_bag(
///     "designs/detectors/paper.detector.yaml".as_ref(),
///     "tests/fixtures/bags/faulty-mcap".as_ref(),
///     &s,
/// )?;
/// // 5 samples are missing at 5 s: two runs, the q1 step found in the second.
/// assert_eq!((d.bag.segments.len(), d.bag.gaps[0].missing), (2, 5));
/// let first = &d.run.episodes[0];
/// assert_eq!((first.run, first.episode.sensor), (1, Some(0)));
/// # Ok::<(), uio_fdi::files::FileError>(())
/// ```
#[cfg(feature = "bags")]
pub fn detect_bag(
    detector: &Path,
    bag: &Path,
    settings: &crate::bag::BagSettings,
) -> Result<BagDetection, FileError> {
    let file = DetectorFile::load(detector)?;
    let invalid = |e: FieldError| FileError::invalid(detector, e);
    file.runs_on_recorded_data().map_err(invalid)?;
    let mut det = file.detector().map_err(invalid)?;
    let read = crate::bag::read_bag(bag, settings, file.dt, file.sensors, file.inputs)?;
    let mut run = LogRun::default();
    for (i, log) in read.segments.iter().enumerate() {
        // Each segment is a run of its own: the detector starts afresh.
        det.reset();
        let seg = run_log(&mut det, log, &file.rule.threshold, false).map_err(|e| {
            let t = log.t0 + e.sample as f64 * log.dt;
            FileError::invalid(
                bag,
                FieldError::new(
                    format!("{t} s"),
                    "the residuals are not finite at this sample",
                ),
            )
        })?;
        let k0 = (log.t0 / log.dt).round() as usize;
        run.episodes.extend(seg.episodes.into_iter().map(|mut e| {
            e.run = i as u64;
            e.episode.start += k0;
            e.episode.end = e.episode.end.map(|k| k + k0);
            e
        }));
        run.intervals.extend(seg.intervals.into_iter().map(|mut e| {
            e.run = i as u64;
            e.interval.start += k0;
            e.interval.end = e.interval.end.map(|k| k + k0);
            e
        }));
    }
    Ok(BagDetection {
        file,
        bag: read,
        run,
    })
}
