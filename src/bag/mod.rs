//! ROS 2 bags as logs: `sensor_msgs/msg/JointState` messages (and, if
//! asked for, a second topic of commanded torques) from a rosbag2 folder
//! (MCAP or SQLite storage), a plain `.mcap` or a `.db3` file, aligned to a
//! detector's sampling period.
//!
//! **Layout.** The k-th sample's measurements are the named joints'
//! positions then their rates, `y = [q_1..q_n, q̇_1..q̇_n]`; its inputs
//! are their efforts, `u = [τ_1..τ_n]`, from the JointState itself or from
//! the command topic. Joints are matched by name, in the order the
//! settings list them; a message may order them as it likes and carry
//! other joints, which are ignored.
//!
//! **Alignment** (CHOSEN, [`BagSettings::tolerance`]). The samples fix a
//! grid t0 + k dt: through the first, shifted by the mean offset of the
//! first 100 from it (so that the first one's jitter does not move the
//! grid for all). Every message belongs to the nearest grid
//! point and must lie within `tolerance · dt` of it: logging jitter, not a
//! resampling. A message further off, a second message for one grid
//! point, a time that goes back, a missing joint and a non-finite value
//! are errors naming the topic, the time and the field. Grid points with
//! no message are a gap: the log is cut there into segments, on which a
//! detector restarts ([`BagLog::gaps`] says where). The command topic is
//! held (zero-order hold): sample k takes the newest command stamped at
//! most `tolerance · dt` after it, and a command older than one period
//! (plus the tolerance) counts as none — that sample is a gap too.
//!
//! ```
//! use uio_fdi::bag::{read_bag, BagSettings};
//! let s = BagSettings::for_joints(&["joint1", "joint2"]);
//! // A rosbag2 folder (MCAP) of the paper arm at 100 Hz: 4 measurements, 2 torques.
//! let bag = read_bag("tests/fixtures/bags/faulty-mcap".as_ref(), &s, 0.01, 4, 2)?;
//! // Five samples are missing after 4.99 s: two segments.
//! assert_eq!((bag.segments.len(), bag.gaps[0].after, bag.gaps[0].missing), (2, 4.99, 5));
//! assert_eq!((bag.segments[1].t0, bag.segments[1].len()), (5.05, 1496));
//! # Ok::<(), uio_fdi::files::FileError>(())
//! ```

mod alarms;
mod align;
pub mod cdr;
mod storage;

use crate::fields::FieldError;
use crate::files::FileError;
use crate::logs::Log;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub use alarms::{ALARMS_TOPIC, alarms_mcap, read_alarms_mcap};
pub use align::Gap;

/// The ROS 2 type of joint states.
pub const JOINT_STATE: &str = "sensor_msgs/msg/JointState";

/// The ROS 2 type of a command topic without joint names (its `data` in
/// the settings' joint order).
pub const FLOAT64_MULTI_ARRAY: &str = "std_msgs/msg/Float64MultiArray";

/// Which time a message is placed at.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stamps {
    /// `header.stamp`, when the sensor was read (a command without a header
    /// uses its log time).
    #[default]
    Header,
    /// The time the recorder received it.
    Log,
}

/// How a bag becomes a log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BagSettings {
    /// The JointState topic (default `/joint_states`).
    pub topic: String,
    /// A topic of commanded torques (JointState's `effort`, or a
    /// Float64MultiArray's `data` in joint order); without one, the
    /// JointState's own `effort`.
    pub command_topic: Option<String>,
    /// The joints, in the detector's order.
    pub joints: Vec<String>,
    /// Header stamps or log times (default header).
    pub stamps: Stamps,
    /// How far a message may lie from its grid point, as a fraction of dt
    /// (default 0.25; at most 0.5, where grid points would be ambiguous).
    pub tolerance: f64,
}

impl Default for BagSettings {
    fn default() -> Self {
        BagSettings {
            topic: "/joint_states".into(),
            command_topic: None,
            joints: Vec::new(),
            stamps: Stamps::Header,
            tolerance: 0.25,
        }
    }
}

impl BagSettings {
    /// The defaults, for these joints.
    pub fn for_joints(joints: &[&str]) -> Self {
        BagSettings {
            joints: joints.iter().map(|j| j.to_string()).collect(),
            ..Default::default()
        }
    }

    /// Check the settings, naming the field that is wrong.
    pub fn validate(&self) -> Result<(), FieldError> {
        if self.topic.is_empty() || self.command_topic.as_deref() == Some("") {
            return Err(FieldError::new("topic", "must not be empty"));
        }
        if self.command_topic.as_deref() == Some(self.topic.as_str()) {
            return Err(FieldError::new(
                "command_topic",
                "is the joint-state topic: leave it out to use that topic's effort",
            ));
        }
        if self.joints.is_empty() {
            return Err(FieldError::new("joints", "name at least one joint"));
        }
        for (i, j) in self.joints.iter().enumerate() {
            if self.joints[..i].contains(j) {
                return Err(FieldError::new("joints", format!("`{j}` is named twice")));
            }
        }
        if !(self.tolerance > 0.0 && self.tolerance <= 0.5) {
            return Err(FieldError::new(
                "tolerance",
                format!(
                    "must be in (0, 0.5] periods, got {}: beyond half a period a message's grid point is ambiguous",
                    self.tolerance
                ),
            ));
        }
        Ok(())
    }

    /// The measurements' names: each joint's position, then each rate.
    pub fn sensor_names(&self) -> Vec<String> {
        let pos = self.joints.iter().map(|j| format!("{j} position"));
        pos.chain(self.joints.iter().map(|j| format!("{j} velocity")))
            .collect()
    }
}

/// A bag read as logs.
#[derive(Debug, Clone, PartialEq)]
pub struct BagLog {
    /// Where it came from.
    pub path: PathBuf,
    /// The first sample's time (ns since the epoch); the segments' times
    /// are seconds after it.
    pub start_ns: i64,
    /// The samples between gaps, in order (at least one).
    pub segments: Vec<Log>,
    /// The gaps, `gaps[i]` between `segments[i]` and `segments[i + 1]`.
    pub gaps: Vec<Gap>,
    /// Joint-state messages read.
    pub messages: usize,
    /// Largest distance of a sample from its grid point (s).
    pub max_jitter: f64,
}

/// Read the bag at `path` as logs of `sensors` measurements and `inputs`
/// inputs per sample, `dt` apart (the detector's or spec's), under `s`.
/// Errors name the bag's file, and the topic, time and field.
pub fn read_bag(
    path: &Path,
    s: &BagSettings,
    dt: f64,
    sensors: usize,
    inputs: usize,
) -> Result<BagLog, FileError> {
    let invalid = |e: FieldError| FileError::invalid(path, e);
    s.validate().map_err(invalid)?;
    let n = s.joints.len();
    if sensors != 2 * n || inputs != n {
        return Err(invalid(FieldError::new(
            "joints",
            format!(
                "{n} joints give {} measurements (positions, then rates) and {n} inputs (efforts), but the detector reads {sensors} and {inputs}",
                2 * n
            ),
        )));
    }
    let mut reader = align::Collector::new(s);
    let mut topics = vec![s.topic.as_str()];
    topics.extend(s.command_topic.as_deref());
    storage::for_each_message(path, &topics, &mut |m| reader.message(m))?;
    let bag = reader.finish(dt).map_err(invalid)?;
    Ok(BagLog {
        path: path.to_path_buf(),
        segments: bag
            .segments
            .into_iter()
            .map(|log| Log {
                path: path.to_path_buf(),
                ..log
            })
            .collect(),
        ..bag
    })
}
