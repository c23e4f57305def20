//! A calibrated detector as dependency-free C99: `NAME.h` declares a
//! caller-owned state and `NAME_init`, `NAME_reset`, `NAME_step`; `NAME.c`
//! holds every constant of the detector (generators, standardiser, test,
//! thresholds, isolation responses) as `static const` data and a step that
//! does the arithmetic of [`Detector::step`](crate::detection::Detector::step)
//! in the same order. No heap, no global state, libm only.
//!
//! What the C carries: every generator a detector file holds (UIOs of
//! eq. 11 with or without nonlinear compensation; the EKF and the
//! momentum observer, with its online estimate and bound, on the paper's
//! closed-form arm, whose dynamics, Jacobians and RK4 it writes out), a
//! GLR (every reference) or CUSUM test on every channel or per channel
//! group (one GLR's settings and any CUSUMs), fixed thresholds, the
//! hypothesis fit, the model-change test and accommodation with its
//! replay (verified or not). What it does not carry is refused naming the
//! field: an EKF reporting the state error (it needs the true state), band
//! tests (their calibration) and a second GLR with other settings.
//!
//! ```
//! use uio_fdi::detection::DetectorFile;
//! use uio_fdi::export::{to_c, ExportSettings};
//! let file = DetectorFile::load("designs/detectors/torque-paper.detector.yaml".as_ref())?;
//! let c = to_c(&file, &ExportSettings::default())?;
//! assert_eq!(c.name, "torque_paper");
//! assert!(c.header.contains("int torque_paper_step(torque_paper_state *s"));
//! assert!(!c.source.contains("malloc"));
//! // The EKF's detector: its arm's dynamics are written out in C.
//! let ekf = DetectorFile::load("designs/detectors/torque-encoder.detector.yaml".as_ref())?;
//! assert!(to_c(&ekf, &ExportSettings::default())?.source.contains("ekf_step"));
//! // A band test's calibration is not carried: refused, naming the field.
//! let mut band = file.clone();
//! band.test.kind = uio_fdi::detection::TestKind::Adaptive;
//! assert_eq!(to_c(&band, &ExportSettings::default()).unwrap_err().field, "test.kind");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod c;

use crate::detection::DetectorFile;
use crate::fields::FieldError;
use crate::files;
use std::path::{Path, PathBuf};

pub use c::to_c;

/// Settings of the export.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ExportSettings {
    /// The C name: the files' stem and every identifier's prefix (default:
    /// the detector's name, with characters C does not allow in an
    /// identifier replaced by `_`).
    pub name: Option<String>,
}

impl ExportSettings {
    /// The C name for `file`, checked.
    pub fn name_for(&self, file: &DetectorFile) -> Result<String, FieldError> {
        match &self.name {
            Some(n) => {
                let ok = n
                    .chars()
                    .next()
                    .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
                    && n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
                    && n.len() <= 64;
                if !ok {
                    return Err(FieldError::new(
                        "name",
                        format!(
                            "`{n}` is not a C identifier of at most 64 characters (letters, digits, _; not starting with a digit)"
                        ),
                    ));
                }
                Ok(n.clone())
            }
            None => {
                let mut n: String = file
                    .name
                    .chars()
                    .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
                    .take(64)
                    .collect();
                if !n
                    .chars()
                    .next()
                    .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
                {
                    n.insert_str(0, "detector_");
                }
                Ok(n)
            }
        }
    }
}

/// The exported files' text.
#[derive(Debug, Clone, PartialEq)]
pub struct CSource {
    /// The C name (files' stem, identifiers' prefix).
    pub name: String,
    /// `NAME.h`.
    pub header: String,
    /// `NAME.c`.
    pub source: String,
}

impl CSource {
    /// The two files' paths in `dir`.
    pub fn paths(&self, dir: &Path) -> [PathBuf; 2] {
        [
            dir.join(format!("{}.h", self.name)),
            dir.join(format!("{}.c", self.name)),
        ]
    }

    /// Write both files into `dir` (created if missing), together: if
    /// either fails, neither replaces what was there.
    pub fn write(&self, dir: &Path) -> files::Result<()> {
        files::check_output(dir, true)?;
        std::fs::create_dir_all(dir).map_err(|source| files::FileError::Write {
            path: dir.to_path_buf(),
            source,
        })?;
        let [h, c] = self.paths(dir);
        let mut set = files::OutputSet::new();
        set.add_bytes(&h, self.header.as_bytes())?;
        set.add_bytes(&c, self.source.as_bytes())?;
        set.commit()
    }
}
