//! A detector on a live stream (`detect --follow`): CSV rows fed one at a
//! time, each change of an alarm episode written the moment it happens, in
//! constant memory.
//!
//! An episode is written as a row of [`write_episodes_csv`]'s form when it
//! is raised (no end, no diagnosis yet), and again whenever its diagnosis,
//! end or channels change; a reader keys the rows by their `start`. The
//! last row of an episode is the row the batch `detect` writes for it.
//!
//! [`write_episodes_csv`]: super::write_episodes_csv

use super::monte_carlo::{EPISODES_HEADER, write_episode_row};
use crate::detection::{Detector, DetectorFile, EpisodeTracker};
use crate::fields::FieldError;
use crate::logs::{LineError, RowReader, read_bounded_line};
use crate::observer::Measurement;

/// A detector fed a CSV stream row by row.
///
/// ```
/// use uio_fdi::detection::DetectorFile;
/// use uio_fdi::evaluate::Follower;
/// let file = DetectorFile::load("designs/detectors/paper.detector.yaml".as_ref())?;
/// let mut f = Follower::new(&file, "t,y1,y2,y3,y4,u1,u2")?;
/// let mut out = Vec::new();
/// for k in 0..300 {
///     let t = k as f64 * file.dt;
///     // A 0.5 rad step on sensor 1 from 2 s.
///     let y1 = if t >= 2.0 { 0.5 } else { 0.0 };
///     f.feed(&format!("{t},{y1},0,0,0,0,0"), k + 2, &mut out)?;
/// }
/// let text = String::from_utf8(out)?;
/// // Raised at 2.01 s (no end, no diagnosis yet), then ended, then named:
/// // sensor 1, about 0.5.
/// let rows: Vec<Vec<&str>> = text.lines().map(|l| l.split(',').collect()).collect();
/// assert_eq!((rows[0][0], rows[0][1], rows[0][4]), ("2.01", "", ""));
/// let last = rows.last().unwrap();
/// assert_eq!((last[0], last[2], last[4]), ("2.01", "1", "sensor"));
/// assert!((last[3].parse::<f64>()? - 0.5).abs() < 0.01);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct Follower {
    det: Detector,
    rows: RowReader,
    episodes: EpisodeTracker,
    dt: f64,
    /// Per episode kept, by its start: what was last written of it
    /// (diagnosed, end, channels).
    written: Vec<(usize, bool, Option<usize>, usize)>,
}

/// Episodes kept for a late diagnosis; older ones are dropped (they were
/// written when raised), so that memory stays bounded.
const KEPT: usize = 64;

impl Follower {
    /// A follower of `file`'s detector over a stream whose first line is
    /// `header` (the columns of `detect --csv`). Refuses a detector that
    /// cannot run on recorded data (one needing the true state).
    pub fn new(file: &DetectorFile, header: &str) -> Result<Self, FieldError> {
        file.runs_on_recorded_data()?;
        Ok(Self {
            det: file.detector()?,
            rows: RowReader::new(header, file.sensors, file.inputs, file.dt)?,
            episodes: EpisodeTracker::new(),
            dt: file.dt,
            written: Vec::new(),
        })
    }

    /// Follow `file`'s detector over `input` (a CSV stream, header first)
    /// until it closes, writing the episodes' header, then each episode's
    /// rows as [`Follower::feed`] does. Returns the samples read. A line is
    /// read as soon as it is complete, so a pipe's rows are answered as
    /// they arrive.
    pub fn run(
        file: &DetectorFile,
        input: &mut dyn std::io::BufRead,
        out: &mut dyn std::io::Write,
    ) -> Result<usize, FieldError> {
        let mut line = String::new();
        let mut read = |line: &mut String, row: usize| -> Result<bool, FieldError> {
            read_bounded_line(&mut *input, line, row).map_err(|e| match e {
                LineError::Io(e) => FieldError::new("input", format!("cannot be read: {e}")),
                LineError::Long(e) => e,
            })
        };
        if !read(&mut line, 1)? {
            return Err(FieldError::new(
                "header",
                "the input closed before its header",
            ));
        }
        let mut f = Follower::new(file, &line)?;
        writeln!(out, "{EPISODES_HEADER}")
            .and_then(|_| out.flush())
            .map_err(|e| FieldError::new("output", format!("cannot be written: {e}")))?;
        let mut row = 1;
        while read(&mut line, row + 1)? {
            row += 1;
            f.feed(&line, row, out)?;
        }
        Ok(f.samples())
    }

    /// Samples fed so far.
    pub fn samples(&self) -> usize {
        self.rows.samples()
    }

    /// Feed line number `row` of the stream (the header is line 1); write
    /// the rows of the episodes it raised, diagnosed or ended to `out`.
    pub fn feed(
        &mut self,
        line: &str,
        row: usize,
        out: &mut dyn std::io::Write,
    ) -> Result<(), FieldError> {
        if self.rows.row(line, row)?.is_none() {
            return Ok(());
        }
        let t0 = self.rows.t0().expect("a row was read");
        let m = Measurement {
            y: &self.rows.y,
            u: &self.rows.u,
            truth: None,
        };
        let alarms = self.det.step(&m);
        self.episodes.observe(alarms);
        if self.det.residuals().iter().any(|v| !v.is_finite()) {
            return Err(FieldError::new(
                format!("line {row}"),
                "the residuals are not finite at this sample",
            ));
        }
        let write_error =
            |e: std::io::Error| FieldError::new("output", format!("cannot be written: {e}"));
        let mut wrote = false;
        for e in &self.episodes.done {
            let now = (e.start, e.diagnosed, e.end, e.channels.len());
            match self.written.iter_mut().find(|w| w.0 == e.start) {
                Some(w) if *w == now => continue,
                Some(w) => *w = now,
                None => self.written.push(now),
            }
            write_episode_row(out, e, self.dt, t0).map_err(write_error)?;
            wrote = true;
        }
        if wrote {
            out.flush().map_err(write_error)?;
        }
        self.prune();
        Ok(())
    }

    /// Keep the newest episode and those that may still change (not yet
    /// diagnosed, or not ended), at most [`KEPT`].
    fn prune(&mut self) {
        let done = &mut self.episodes.done;
        let last = done.last().map(|e| e.start);
        done.retain(|e| Some(e.start) == last || !(e.diagnosed && e.end.is_some()));
        if done.len() > KEPT {
            done.drain(..done.len() - KEPT);
        }
        self.written.retain(|w| done.iter().any(|e| e.start == w.0));
    }
}
