//! Recorded logs: CSV files with a header naming at least `t`, `y1`..`yl`
//! and `u1`..`um` (other columns, such as those of `simulate`, are
//! ignored). Rows must be evenly spaced at the detector's sampling period
//! (within 1 % of it: logging jitter, not missing samples).
//! A log is read into memory once (bounded by [`MAX_LOG_SAMPLES`]) and
//! replayed as often as a calibration needs.

use crate::fields::FieldError;
use crate::files::{FileError, Result};
use std::io::BufRead;
use std::path::{Path, PathBuf};

/// Most samples of one log.
pub const MAX_LOG_SAMPLES: usize = 20_000_000;

/// Longest line accepted (bytes).
const MAX_LINE: usize = 1 << 16;

/// A recorded log: measurements and inputs per sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Log {
    /// Where it came from.
    pub path: PathBuf,
    /// Time of the first sample (s).
    pub t0: f64,
    /// Sampling period (s).
    pub dt: f64,
    /// Sensors l.
    pub sensors: usize,
    /// Inputs m.
    pub inputs: usize,
    /// Row-major l measurements per sample.
    pub y: Vec<f64>,
    /// Row-major m inputs per sample.
    pub u: Vec<f64>,
}

impl Log {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.y.len() / self.sensors.max(1)
    }

    /// Whether it holds no sample.
    pub fn is_empty(&self) -> bool {
        self.y.is_empty()
    }

    /// Measurements of sample k.
    pub fn y(&self, k: usize) -> &[f64] {
        &self.y[k * self.sensors..(k + 1) * self.sensors]
    }

    /// Inputs of sample k.
    pub fn u(&self, k: usize) -> &[f64] {
        &self.u[k * self.inputs..(k + 1) * self.inputs]
    }

    /// Duration covered (s).
    pub fn duration(&self) -> f64 {
        self.len() as f64 * self.dt
    }

    /// A log from samples in memory: `y` row-major with `sensors` values per
    /// sample, `u` with `inputs`, the first sample at `t0`, `dt` apart. The
    /// same checks as [`read`](Self::read): as many samples in both, finite
    /// values, at least one and at most [`MAX_LOG_SAMPLES`] samples.
    ///
    /// ```
    /// use uio_fdi::logs::Log;
    /// // Three samples of two sensors and one input, 0.01 s apart.
    /// let log = Log::from_samples(0.0, 0.01, vec![0.0; 6], vec![1.0; 3], 2, 1)?;
    /// assert_eq!((log.len(), log.y(2), log.u(2)), (3, &[0.0, 0.0][..], &[1.0][..]));
    /// assert!(Log::from_samples(0.0, 0.01, vec![0.0; 5], vec![1.0; 3], 2, 1).is_err());
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn from_samples(
        t0: f64,
        dt: f64,
        y: Vec<f64>,
        u: Vec<f64>,
        sensors: usize,
        inputs: usize,
    ) -> std::result::Result<Log, FieldError> {
        let bad = |field: &str, m: String| Err(FieldError::new(field, m));
        if !(dt.is_finite() && dt > 0.0 && t0.is_finite()) {
            return bad(
                "dt",
                format!("dt must be positive and t0 finite, got {dt} and {t0}"),
            );
        }
        if sensors == 0 || !y.len().is_multiple_of(sensors) || u.len() != y.len() / sensors * inputs
        {
            return bad(
                "samples",
                format!(
                    "{} measurements and {} inputs are not whole samples of {sensors} and {inputs}",
                    y.len(),
                    u.len()
                ),
            );
        }
        let n = y.len() / sensors;
        if n == 0 || n > MAX_LOG_SAMPLES {
            return bad(
                "samples",
                format!("a log has 1 to {MAX_LOG_SAMPLES} samples, got {n}"),
            );
        }
        for (name, v, width) in [("y", &y, sensors), ("u", &u, inputs)] {
            if let Some(i) = v.iter().position(|x| !x.is_finite()) {
                return bad(
                    &format!("{name}[{}, {}]", i / width, i % width),
                    format!("must be finite, got {}", v[i]),
                );
            }
        }
        Ok(Log {
            path: PathBuf::from("<memory>"),
            t0,
            dt,
            sensors,
            inputs,
            y,
            u,
        })
    }

    /// Read a log with `sensors` measurement and `inputs` input columns,
    /// sampled at `dt` (rows must be `dt` apart, within 1 % of `dt`).
    pub fn read(path: &Path, sensors: usize, inputs: usize, dt: f64) -> Result<Log> {
        let invalid = |field: String, message: String| FileError::Invalid {
            path: path.to_path_buf(),
            source: FieldError::new(field, message),
        };
        let file = std::fs::File::open(path).map_err(|source| FileError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let mut lines = std::io::BufReader::new(file);
        let mut line = String::new();
        let mut read_line = |line: &mut String, row: usize| -> Result<bool> {
            read_bounded_line(&mut lines, line, row).map_err(|e| match e {
                LineError::Io(source) => FileError::Read {
                    path: path.to_path_buf(),
                    source,
                },
                LineError::Long(e) => invalid(e.field, e.message),
            })
        };
        if !read_line(&mut line, 1)? {
            return Err(invalid("header".into(), "the file is empty".into()));
        }
        let mut rows =
            RowReader::new(&line, sensors, inputs, dt).map_err(|e| invalid(e.field, e.message))?;
        let mut log = Log {
            path: path.to_path_buf(),
            t0: 0.0,
            dt,
            sensors,
            inputs,
            y: Vec::new(),
            u: Vec::new(),
        };
        let mut row = 1;
        while read_line(&mut line, row + 1)? {
            row += 1;
            if log.len() >= MAX_LOG_SAMPLES && !line.trim().is_empty() {
                return Err(invalid(
                    format!("line {row}"),
                    format!("a log may have at most {MAX_LOG_SAMPLES} samples"),
                ));
            }
            let read = rows
                .row(&line, row)
                .map_err(|e| invalid(e.field, e.message))?;
            if read.is_some() {
                log.y.extend_from_slice(&rows.y);
                log.u.extend_from_slice(&rows.u);
            }
        }
        log.t0 = rows.t0().unwrap_or(0.0);
        if log.is_empty() {
            return Err(invalid("rows".into(), "the log has no sample".into()));
        }
        Ok(log)
    }
}

/// Why a line could not be read.
#[derive(Debug)]
pub(crate) enum LineError {
    /// The reader failed.
    Io(std::io::Error),
    /// The line is longer than [`MAX_LINE`] bytes.
    Long(FieldError),
}

/// Read line number `row` into `line` (cleared first), at most
/// [`MAX_LINE`] bytes of it: false at the end of the input.
pub(crate) fn read_bounded_line(
    input: &mut dyn std::io::BufRead,
    line: &mut String,
    row: usize,
) -> std::result::Result<bool, LineError> {
    line.clear();
    let n = std::io::Read::take(input, MAX_LINE as u64 + 1)
        .read_line(line)
        .map_err(LineError::Io)?;
    if n > MAX_LINE {
        return Err(LineError::Long(FieldError::new(
            format!("line {row}"),
            format!("longer than {MAX_LINE} bytes"),
        )));
    }
    Ok(n > 0)
}

/// A column of a log, named in messages only.
#[derive(Clone, Copy)]
enum Column {
    T,
    Y(usize),
    U(usize),
}

impl std::fmt::Display for Column {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Column::T => write!(f, "t"),
            Column::Y(i) => write!(f, "y{}", i + 1),
            Column::U(i) => write!(f, "u{}", i + 1),
        }
    }
}

/// Rows of a log read one at a time, as a file or a stream delivers them:
/// the header's columns, and the spacing of t checked against `dt`
/// (within 1 % of `dt`; a missing or repeated sample is refused).
#[derive(Debug, Clone)]
pub struct RowReader {
    fields: usize,
    t_col: usize,
    y_cols: Vec<usize>,
    u_cols: Vec<usize>,
    dt: f64,
    t0: Option<f64>,
    k: usize,
    /// The last row's measurements y1..yl.
    pub y: Vec<f64>,
    /// The last row's inputs u1..um.
    pub u: Vec<f64>,
}

impl RowReader {
    /// The reader for the columns `header` (a CSV line) names.
    pub fn new(
        header: &str,
        sensors: usize,
        inputs: usize,
        dt: f64,
    ) -> std::result::Result<Self, FieldError> {
        let header: Vec<String> = header
            .trim()
            .split(',')
            .map(|s| s.trim().to_string())
            .collect();
        let (t_col, y_cols, u_cols) =
            columns(&header, sensors, inputs).map_err(|m| FieldError::new("header", m))?;
        Ok(Self {
            fields: header.len(),
            t_col,
            y_cols,
            u_cols,
            dt,
            t0: None,
            k: 0,
            y: vec![0.0; sensors],
            u: vec![0.0; inputs],
        })
    }

    /// Samples read so far.
    pub fn samples(&self) -> usize {
        self.k
    }

    /// The first sample's time, once there is one.
    pub fn t0(&self) -> Option<f64> {
        self.t0
    }

    /// Read line number `row` (1-based, the header being line 1) into `y`
    /// and `u`: its time t, or None for a blank line.
    pub fn row(&mut self, line: &str, row: usize) -> std::result::Result<Option<f64>, FieldError> {
        let text = line.trim();
        if text.is_empty() {
            return Ok(None);
        }
        let fields: Vec<&str> = text.split(',').collect();
        if fields.len() != self.fields {
            return Err(FieldError::new(
                format!("line {row}"),
                format!("has {} fields, the header {}", fields.len(), self.fields),
            ));
        }
        // The column's name is formatted only for a message: rows are read
        // by the million.
        let num = |c: usize, name: Column| -> std::result::Result<f64, FieldError> {
            let field = || format!("line {row}, column {name}");
            let v: f64 = fields[c].trim().parse().map_err(|_| {
                FieldError::new(field(), format!("`{}` is not a number", fields[c].trim()))
            })?;
            match v.is_finite() {
                true => Ok(v),
                false => Err(FieldError::new(field(), format!("must be finite, got {v}"))),
            }
        };
        let t = num(self.t_col, Column::T)?;
        if let Some(t0) = self.t0 {
            let want = t0 + self.k as f64 * self.dt;
            // Jitter of up to 1 % of dt is tolerated; a missing or
            // repeated sample is not.
            if (t - want).abs() > 0.01 * self.dt {
                return Err(FieldError::new(
                    format!("line {row}, column t"),
                    format!(
                        "t = {t} s, but samples must be dt = {} s apart from t = {t0} s: expected {want} s",
                        self.dt
                    ),
                ));
            }
        } else {
            self.t0 = Some(t);
        }
        for (i, &c) in self.y_cols.iter().enumerate() {
            self.y[i] = num(c, Column::Y(i))?;
        }
        for (i, &c) in self.u_cols.iter().enumerate() {
            self.u[i] = num(c, Column::U(i))?;
        }
        self.k += 1;
        Ok(Some(t))
    }
}

/// The columns of t, y1..y`sensors` and u1..u`inputs` in `header`.
fn columns(
    header: &[String],
    sensors: usize,
    inputs: usize,
) -> std::result::Result<(usize, Vec<usize>, Vec<usize>), String> {
    let col = |name: &str| {
        header.iter().position(|h| h == name).ok_or_else(|| {
            format!(
                "no column `{name}`: a log needs t, y1..y{sensors} and u1..u{inputs} (found {})",
                header.join(",")
            )
        })
    };
    let t = col("t")?;
    let y = (1..=sensors)
        .map(|i| col(&format!("y{i}")))
        .collect::<Result<_, _>>()?;
    let u = (1..=inputs)
        .map(|i| col(&format!("u{i}")))
        .collect::<Result<_, _>>()?;
    Ok((t, y, u))
}

/// A file read as it grows (as `tail -f` does): at its end, a read waits
/// for more, polling every `poll`, and reports the end only when nothing
/// has been appended for `idle` (never, without one). A file that shrinks
/// (truncated or replaced) is an error, not a silent restart.
///
/// ```
/// use std::io::{BufRead, BufReader, Write};
/// use std::time::Duration;
/// let dir = tempfile::tempdir()?;
/// let path = dir.path().join("log.csv");
/// std::fs::write(&path, "t,y1\n")?;
/// let file = uio_fdi::logs::GrowingFile::open(&path, Some(Duration::from_millis(300)))?;
/// let writer = std::thread::spawn({
///     let path = path.clone();
///     move || {
///         std::thread::sleep(Duration::from_millis(50));
///         let mut f = std::fs::OpenOptions::new().append(true).open(path).unwrap();
///         f.write_all(b"0,1\n").unwrap();
///     }
/// });
/// let lines: Vec<String> = BufReader::new(file).lines().collect::<Result<_, _>>()?;
/// writer.join().unwrap();
/// assert_eq!(lines, ["t,y1", "0,1"]); // the appended line, then the end after 300 ms idle
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct GrowingFile {
    file: std::fs::File,
    read: u64,
    idle: Option<std::time::Duration>,
    poll: std::time::Duration,
}

impl GrowingFile {
    /// Open `path` to follow, ending after `idle` without new bytes.
    pub fn open(path: &Path, idle: Option<std::time::Duration>) -> std::io::Result<Self> {
        let file = std::fs::File::open(path)?;
        if file.metadata()?.is_dir() {
            return Err(std::io::Error::other("is a directory, not a file"));
        }
        Ok(GrowingFile {
            file,
            read: 0,
            idle,
            poll: std::time::Duration::from_millis(5),
        })
    }
}

impl std::io::Read for GrowingFile {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let since = std::time::Instant::now();
        loop {
            let n = self.file.read(buf)?;
            if n > 0 {
                self.read += n as u64;
                return Ok(n);
            }
            if self.file.metadata()?.len() < self.read {
                return Err(std::io::Error::other(format!(
                    "the file shrank below the {} bytes already read (truncated or replaced)",
                    self.read
                )));
            }
            if self.idle.is_some_and(|idle| since.elapsed() >= idle) {
                return Ok(0);
            }
            std::thread::sleep(self.poll);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_in_memory_are_checked_as_a_file_is() {
        let ok = Log::from_samples(1.0, 0.01, vec![0.0; 8], vec![0.0; 4], 4, 2).unwrap();
        assert_eq!((ok.len(), ok.y(1).len(), ok.u(1).len()), (2, 4, 2));
        let mut y = vec![0.0; 8];
        y[5] = f64::NAN;
        let e = Log::from_samples(0.0, 0.01, y, vec![0.0; 4], 4, 2).unwrap_err();
        assert_eq!(e.field, "y[1, 1]");
        let e = Log::from_samples(0.0, 0.01, vec![0.0; 7], vec![0.0; 4], 4, 2).unwrap_err();
        assert!(e.message.contains("not whole samples"), "{}", e.message);
        let e = Log::from_samples(0.0, 0.01, vec![], vec![], 4, 2).unwrap_err();
        assert!(e.message.contains("got 0"), "{}", e.message);
        assert!(Log::from_samples(0.0, 0.0, vec![0.0; 4], vec![0.0; 2], 4, 2).is_err());
    }

    #[test]
    fn reads_by_header_and_checks_spacing() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.csv");
        std::fs::write(&p, "t,x,y1,y2,u1\n0,9,1,2,3\n0.1,9,4,5,6\n0.2,9,7,8,9\n").unwrap();
        let log = Log::read(&p, 2, 1, 0.1).unwrap();
        assert_eq!(log.len(), 3);
        assert_eq!(log.y(1), &[4.0, 5.0]);
        assert_eq!(log.u(2), &[9.0]);
        std::fs::write(&p, "t,y1,y2,u1\n0,1,2,3\n0.15,4,5,6\n").unwrap();
        let e = Log::read(&p, 2, 1, 0.1).unwrap_err().to_string();
        assert!(
            e.contains("line 3, column t") && e.contains("0.1 s apart"),
            "{e}"
        );
        std::fs::write(&p, "t,y1,u1\n0,1,2\n").unwrap();
        let e = Log::read(&p, 2, 1, 0.1).unwrap_err().to_string();
        assert!(e.contains("no column `y2`"), "{e}");
        std::fs::write(&p, "t,y1,y2,u1\n0,1,nan,3\n").unwrap();
        let e = Log::read(&p, 2, 1, 0.1).unwrap_err().to_string();
        assert!(e.contains("line 2, column y2"), "{e}");
    }
}
