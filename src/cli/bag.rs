//! The bag flags `calibrate` and `detect` share.

use super::command_line;
use clap::{Args, ValueEnum};
use uio_fdi::bag::{BagSettings, Stamps};
use uio_fdi::error::Result;
use uio_fdi::model::{Arm, PlantModel};
use uio_fdi::spec::Spec;

/// Which time places a message (`--stamps`).
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum StampsArg {
    /// header.stamp, when the sensor was read.
    Header,
    /// When the recorder received it.
    Log,
}

/// How a ROS 2 bag is read.
#[derive(Debug, Args)]
pub struct BagArgs {
    /// The sensor_msgs/msg/JointState topic (default /joint_states).
    #[arg(long)]
    topic: Option<String>,
    /// A topic of commanded torques (JointState effort, or Float64MultiArray data in joint order); default: the joint states' own effort.
    #[arg(long)]
    command_topic: Option<String>,
    /// The joints, in the detector's order, comma-separated (default: the --spec's URDF joints).
    #[arg(long, value_delimiter = ',')]
    joints: Vec<String>,
    /// Place messages at their header stamps or their log (receive) times (default header).
    #[arg(long)]
    stamps: Option<StampsArg>,
    /// How far a message may lie from its grid point, in sampling periods (default 0.25, at most 0.5).
    #[arg(long)]
    bag_tolerance: Option<f64>,
}

impl BagArgs {
    /// The first bag flag given, if any: an error where no bag is read
    /// (clap's `requires` is bypassed when the bag conflicts with a given
    /// flag, clap-rs/clap#4520).
    pub fn refuse_without_bag(&self, extra: &[(&str, bool)]) -> Result<()> {
        let given = [
            ("--topic", self.topic.is_some()),
            ("--command-topic", self.command_topic.is_some()),
            ("--joints", !self.joints.is_empty()),
            ("--stamps", self.stamps.is_some()),
            ("--bag-tolerance", self.bag_tolerance.is_some()),
        ];
        match given.iter().chain(extra).find(|(_, g)| *g) {
            Some((flag, _)) => Err(command_line(flag, "reads a bag: it needs --bag")),
            None => Ok(()),
        }
    }

    /// The settings the flags give; the joints from `--joints`, else from
    /// the spec's URDF arm.
    pub fn settings(&self, spec: Option<&Spec>) -> Result<BagSettings> {
        let d = BagSettings::default();
        let joints = match (self.joints.is_empty(), spec.map(|s| &s.plant.model)) {
            (false, _) => self.joints.clone(),
            (true, Some(PlantModel::Arm(Arm::Serial(arm)))) => {
                arm.bodies.iter().map(|b| b.joint.clone()).collect()
            }
            (true, _) => {
                return Err(command_line(
                    "--joints",
                    "name the joints of the bag's JointState messages, in the detector's order (or give --spec with a URDF arm)",
                ));
            }
        };
        let s = BagSettings {
            topic: self.topic.clone().unwrap_or(d.topic),
            command_topic: self.command_topic.clone(),
            joints,
            stamps: match self.stamps {
                None => d.stamps,
                Some(StampsArg::Header) => Stamps::Header,
                Some(StampsArg::Log) => Stamps::Log,
            },
            tolerance: self.bag_tolerance.unwrap_or(d.tolerance),
        };
        s.validate().map_err(|e| {
            let flag = match e.field.as_str() {
                "tolerance" => "--bag-tolerance".to_string(),
                f => format!("--{}", f.replace('_', "-")),
            };
            command_line(&flag, e.message)
        })?;
        Ok(s)
    }
}

/// What a bag gave, for stderr: segments, gaps and jitter.
pub fn summary(bag: &uio_fdi::bag::BagLog) -> Vec<String> {
    let samples: usize = bag.segments.iter().map(|l| l.len()).sum();
    let mut lines = vec![format!(
        "{}: {} messages, {samples} samples in {} run(s), jitter at most {:.3} ms",
        bag.path.display(),
        bag.messages,
        bag.segments.len(),
        bag.max_jitter * 1e3
    )];
    for (g, next) in bag.gaps.iter().zip(&bag.segments[1..]) {
        lines.push(format!(
            "  gap after {} s: {} sample(s) missing, detector restarted at {} s",
            g.after, g.missing, next.t0
        ));
    }
    lines
}
