//! A design spec and a scenario for a URDF arm, written in one step
//! (`uio-fdi init`): the chain asked for, a rest pose and its gravity
//! torques, joint PIDs placed from M at the rest pose, the fault and
//! disturbance structure by shorthand, and noise defaults.

use super::{DisturbanceShorthand, FaultShorthand};
use crate::fields::{FieldError, num};
use crate::files::{self, FileError, OutputSet};
use crate::model::{ChainSelection, SerialArm};
use nalgebra::{DVector, Vector3};
use std::path::{Path, PathBuf};

/// What `init` writes, each setting with a default.
#[derive(Debug, Clone, PartialEq)]
pub struct InitSettings {
    /// Which part of the URDF is the arm; joints off the chain without a
    /// lock are locked at 0 (or the limit nearest it), and the spec says so.
    pub selection: ChainSelection,
    /// The rest pose q (rad or m): where the linear model is taken and the
    /// centre of the reference every joint tracks (default: the middle of
    /// each joint's range in the URDF, 0 where it states none).
    pub rest: Option<Vec<f64>>,
    /// Closed-loop bandwidth ω of each joint's PID (rad/s; default 30, at
    /// most 0.5 / dt); the gains it gives are in [`Gains`]. CHOSEN on the
    /// UR5 and the Panda, where 30 rad/s tracks the reference to 0.016 and
    /// 0.052 rad RMS at the worst joint and 10 rad/s leaves 0.18 and 1.39
    /// (the same to 3 digits on three seeds). On arms it was not chosen on,
    /// 30 rad/s gives 0.010 rad (PUMA 560) and 0.008 rad (the paper's arm).
    pub bandwidth: f64,
    /// Sampling period (s; default 0.01).
    pub dt: f64,
    /// Gravity in the base frame (m/s²; default 9.81 down z).
    pub gravity: [f64; 3],
    /// Which sensors can fail (default every sensor).
    pub faults: FaultShorthand,
    /// Where disturbances enter (default every joint's torque).
    pub disturbances: DisturbanceShorthand,
    /// Noise variance of each position sensor (default 1e-6: 1 mrad).
    pub position_noise: f64,
    /// Noise variance of each rate sensor (default 1e-4: 0.01 rad/s).
    pub rate_noise: f64,
    /// Amplitude (rad) and frequency (rad/s) of the reference
    /// q_d = rest + a sin(ω t) every joint tracks (default 0.3 rad at 1 rad/s).
    pub reference: [f64; 2],
}

impl Default for InitSettings {
    fn default() -> Self {
        Self {
            selection: ChainSelection::default(),
            rest: None,
            bandwidth: 30.0,
            dt: 0.01,
            gravity: [0.0, 0.0, -9.81],
            faults: FaultShorthand::Sensors,
            disturbances: DisturbanceShorthand::JointTorques,
            position_noise: 1e-6,
            rate_noise: 1e-4,
            reference: [0.3, 1.0],
        }
    }
}

impl InitSettings {
    /// Check the numbers, naming the setting.
    pub fn validate(&self) -> Result<(), FieldError> {
        let positive = [
            ("bandwidth", self.bandwidth),
            ("dt", self.dt),
            ("position_noise", self.position_noise),
            ("rate_noise", self.rate_noise),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(FieldError::new(
                    name,
                    format!("must be positive, got {}", num(v)),
                ));
            }
        }
        if self.bandwidth * self.dt > 0.5 {
            return Err(FieldError::new(
                "bandwidth",
                format!(
                    "{} rad/s is too fast for a {} s sample: keep bandwidth x dt at most 0.5",
                    num(self.bandwidth),
                    num(self.dt)
                ),
            ));
        }
        crate::fields::check_finite("gravity", &self.gravity)?;
        crate::fields::check_finite("reference", &self.reference)?;
        if let Some(q) = &self.rest {
            crate::fields::check_finite("rest", q)?;
        }
        Ok(())
    }
}

/// The path [`init`]'s errors name when an [`InitSettings`] field, not
/// the URDF, is wrong.
pub const SETTINGS: &str = "<init settings>";

/// The two files `init` writes.
#[derive(Debug, Clone, PartialEq)]
pub struct InitFiles {
    /// The design spec's path and text.
    pub spec: (PathBuf, String),
    /// The scenario's path (next to the spec, `NAME.scenario.yaml`) and text.
    pub scenario: (PathBuf, String),
    /// The arm as the spec reads it.
    pub arm: SerialArm,
}

impl InitFiles {
    /// Write both files, or neither.
    pub fn write(&self) -> files::Result<()> {
        let mut out = OutputSet::new();
        out.add_bytes(&self.spec.0, self.spec.1.as_bytes())?;
        out.add_bytes(&self.scenario.0, self.scenario.1.as_bytes())?;
        out.commit()
    }
}

/// The spec (at `spec_path`) and scenario for the arm in `urdf`.
///
/// ```
/// use uio_fdi::spec::init::{InitSettings, init};
/// let dir = tempfile::tempdir()?;
/// let spec = dir.path().join("ur5.yaml");
/// let files = init("designs/robots/ur5.urdf".as_ref(), &spec, &InitSettings::default())?;
/// files.write()?;
/// let loaded = uio_fdi::spec::DesignSpec::load(&spec)?;
/// assert_eq!(loaded.plant.n_states(), 12);
/// assert!(uio_fdi::scenario::Scenario::load(&files.scenario.0).is_ok());
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn init(urdf: &Path, spec_path: &Path, s: &InitSettings) -> files::Result<InitFiles> {
    s.validate()
        .map_err(|e| FileError::invalid(Path::new(SETTINGS), e))?;
    let text = files::read_to_string(urdf)?;
    let sel = s
        .selection
        .completed(&text)
        .and_then(|sel| SerialArm::try_from_urdf_with(&text, &sel).map(|arm| (sel, arm)));
    let (sel, arm) = sel.map_err(|e| FileError::invalid(urdf, e))?;
    let n = arm.dof();
    // Default: the middle of each joint's range (0 where the URDF states none).
    let middle = |b: &crate::model::Body| b.limits.map_or(0.0, |[lo, hi]| (lo + hi) / 2.0);
    let rest = s
        .rest
        .clone()
        .unwrap_or_else(|| arm.bodies.iter().map(middle).collect());
    if rest.len() != n {
        let e = FieldError::new(
            "rest",
            format!("has {} entries; the arm has {n} joints", rest.len()),
        );
        return Err(FileError::invalid(Path::new(SETTINGS), e));
    }
    let arm = arm.with_gravity(Vector3::from(s.gravity));
    let stem = spec_path
        .file_stem()
        .map_or("arm".into(), |f| f.to_string_lossy().into_owned());
    let dir = spec_path.parent().unwrap_or(Path::new(""));
    let scenario_path = dir.join(format!("{stem}.scenario.yaml"));
    let urdf_rel = files::relative_path(urdf, dir);
    let gains = Gains::of(&arm, &rest, s);
    let spec = spec_text(&arm, &sel, &urdf_rel, &rest, &gains, s);
    let spec_name = spec_path
        .file_name()
        .map_or("arm.yaml".into(), |f| f.to_string_lossy().into_owned());
    let scenario = scenario_text(&arm, &spec_name, &rest, &gains, s);
    Ok(InitFiles {
        spec: (spec_path.to_path_buf(), spec),
        scenario: (scenario_path, scenario),
        arm,
    })
}

/// A list of numbers in YAML flow form, to 5 significant digits.
fn list(v: &[f64]) -> String {
    let items: Vec<String> = v
        .iter()
        .map(|x| format!("{:.4e}", x).parse::<f64>().map_or(num(*x), num))
        .collect();
    format!("[{}]", items.join(", "))
}

/// Joint PID gains for bandwidth ω (what `init` writes), per joint from the lightest and the
/// heaviest inertia it moves where the reference goes:
///
/// - I_lo = the smallest 1 / (M⁻¹)_ii: joint i with the others free. Its
///   fast modes (two joints about nearly one axis: the Panda's 1 and 3 at
///   rest) are what a sampled PID must not outrun.
/// - I_hi = the largest M_ii: joint i with the others held.
///
/// kp = ω² I_lo; kd = 2 ω √(I_lo I_hi), which damps the heavy mode
/// critically, capped at I_lo / (2 dt) so the fast one stays inside the
/// sample; ki = kp ω / 10 · I_lo / I_hi, a twentieth of the Routh bound
/// kd kp / I_hi of the heavy mode. On a joint whose inertia barely changes
/// this is the usual ω² I, 2 ω I, kp ω / 10.
pub struct Gains {
    /// I_lo per joint (kg m² or kg).
    pub low: Vec<f64>,
    /// I_hi per joint.
    pub high: Vec<f64>,
    /// Proportional gains.
    pub kp: Vec<f64>,
    /// Derivative gains.
    pub kd: Vec<f64>,
    /// Integral gains.
    pub ki: Vec<f64>,
}

impl Gains {
    /// The gains for `arm` about `rest` under `s`'s bandwidth, reference
    /// amplitude and sampling period.
    pub fn of(arm: &SerialArm, rest: &[f64], s: &InitSettings) -> Self {
        let n = arm.dof();
        let (mut low, mut high) = (vec![f64::INFINITY; n], vec![0.0f64; n]);
        for q in poses(rest, s.reference[0]) {
            let M = arm.mass_matrix(&DVector::from_vec(q));
            // M is positive definite (every moving body has mass); a
            // numerically singular pose bounds nothing.
            let Some(Minv) = M.clone().cholesky().map(|c| c.inverse()) else {
                continue;
            };
            for i in 0..n {
                low[i] = low[i].min(1.0 / Minv[(i, i)]);
                high[i] = high[i].max(M[(i, i)]);
            }
        }
        let w = s.bandwidth;
        let kp: Vec<f64> = low.iter().map(|lo| w * w * lo).collect();
        let kd = (0..n)
            .map(|i| (2.0 * w * (low[i] * high[i]).sqrt()).min(low[i] / (2.0 * s.dt)))
            .collect();
        let ki = (0..n)
            .map(|i| kp[i] * w / 10.0 * low[i] / high[i])
            .collect();
        Gains {
            low,
            high,
            kp,
            kd,
            ki,
        }
    }
}

/// The poses the reference reaches: the rest pose, each joint at rest ±
/// `a`, and every corner of that box up to 10 joints.
fn poses(rest: &[f64], a: f64) -> Vec<Vec<f64>> {
    let n = rest.len();
    let mut poses: Vec<Vec<f64>> = vec![rest.to_vec()];
    for i in 0..n {
        for sign in [-1.0, 1.0] {
            let mut q = rest.to_vec();
            q[i] += sign * a;
            poses.push(q);
        }
    }
    if n <= 10 {
        poses.extend((0..1usize << n).map(|c| {
            (0..n)
                .map(|i| rest[i] + if c >> i & 1 == 1 { a } else { -a })
                .collect()
        }));
    }
    poses
}

fn spec_text(
    arm: &SerialArm,
    sel: &ChainSelection,
    urdf: &Path,
    rest: &[f64],
    k: &Gains,
    s: &InitSettings,
) -> String {
    let n = arm.dof();
    let g = arm.gravity_torques(&DVector::from_column_slice(rest));
    let joints: Vec<&str> = arm.bodies.iter().map(|b| b.joint.as_str()).collect();
    let mut chain = String::new();
    for (key, v) in [("base", &sel.base), ("tip", &sel.tip)] {
        if let Some(v) = v {
            chain += &format!("  {key}: {v}\n");
        }
    }
    if !sel.lock.is_empty() {
        let locks: Vec<String> = sel
            .lock
            .iter()
            .map(|(j, v)| format!("{j}: {}", num(*v)))
            .collect();
        chain += "  # Joints off the chain, held where they are locked; their links are lumped\n";
        chain += "  # into the chain (a <mimic> joint follows the joint it mimics).\n";
        chain += &format!("  lock: {{{}}}\n", locks.join(", "));
    }
    let design = match n > 2 {
        true => {
            "\n# A smaller GA search than the default (32 x 60), so that a first design is quick.\ndesign:\n  ga:\n    population: 8\n    generations: 10\n    stall_generations: 5\n"
        }
        false => "",
    };
    format!(
        r#"# {name} ({n} joints) from {urdf}, written by `uio-fdi init`.
# State x = [q; dq] of its joints, every state measured:
#   {joints}

robot:
  urdf: {urdf}
{chain}  gravity: {gravity}   # m/s^2 in the base frame
  # No friction: URDF does not give it in this form. fd / fs take one value per joint.

# CHOSEN by init (w = {w} rad/s), per joint from the inertia it moves where
# the reference goes (kg m^2, or kg):
#   I_lo = the smallest 1 / (M^-1)_ii (the others free): {low}
#   I_hi = the largest M_ii (the others held):          {high}
# kp = w^2 I_lo, kd = 2 w sqrt(I_lo I_hi) (at most I_lo / (2 dt)),
# ki = kp w / 10 * I_lo / I_hi. The integral holds the arm against gravity;
# nothing feeds g(q) forward.
controller:
  kp: {kp}
  kd: {kd}
  ki: {ki}

# Every joint tracks q_d(t) = center + {a} sin({omega} t) rad, about the rest pose.
reference:
  amplitude: {a}
  omega: {omega}
  center: {rest}

sampling:
  dt: {dt}                   # s
  discretization: euler

# The rest pose (the middle of each joint's range in the URDF, 0 where it
# states none), and the gravity torques there (N m, or N):
#   {g}
linearization:
  q: {rest}

structure:
  faults: {faults}
  disturbances: {disturbances}

ekf:
  substeps: 1                # no Coulomb term: the model is not stiff
{design}"#,
        name = arm.name,
        urdf = urdf.display(),
        joints = joints.join(", "),
        gravity = list(&s.gravity),
        w = num(s.bandwidth),
        low = list(&k.low),
        high = list(&k.high),
        kp = list(&k.kp),
        kd = list(&k.kd),
        ki = list(&k.ki),
        a = num(s.reference[0]),
        omega = num(s.reference[1]),
        dt = num(s.dt),
        g = list(g.as_slice()),
        rest = list(rest),
        faults = shorthand(&s.faults),
        disturbances = shorthand(&s.disturbances),
    )
}

fn shorthand<T: serde::Serialize>(v: &T) -> String {
    files::to_yaml(v).map_or_else(|_| String::new(), |y| y.trim().to_string())
}

fn scenario_text(
    arm: &SerialArm,
    spec: &str,
    rest: &[f64],
    gains: &Gains,
    s: &InitSettings,
) -> String {
    let n = arm.dof();
    let noise: Vec<f64> = (0..2 * n)
        .map(|i| {
            if i < n {
                s.position_noise
            } else {
                s.rate_noise
            }
        })
        .collect();
    // Faults on the sensors the structure lets fail: a step on the second
    // and a ramp three quarters along (1-based, as scenarios count).
    let sensors = s.faults.sensors(2 * n, n);
    let step = sensors[1.min(sensors.len() - 1)];
    let ramp = sensors[sensors.len() * 3 / 4];
    let size = |i: usize| match i < n {
        true => num(20.0 * s.position_noise.sqrt()),
        false => num(30.0 * s.rate_noise.sqrt()),
    };
    let label = |i: usize| match i < n {
        true => format!("q{}", i + 1),
        false => format!("dq{}", i + 1 - n),
    };
    let (entry, d, unit) = match s.disturbances {
        DisturbanceShorthand::JointTorques => ("torque", gains.kp[0] * 0.01, "N m"),
        DisturbanceShorthand::JointPositions => ("state", 0.05, "rad/s"),
    };
    format!(
        r#"# {name} under its joint PIDs for 60 s: two sensor faults and a disturbance,
# written by `uio-fdi init` with {spec}.
# CHOSEN: faults of 20 (angles) and 30 (rates) noise levels, and the torque
# that joint 1's PID answers with a 10 mrad error.

spec: {spec}
duration: 60.0
seed: 1
substeps: 1
noise_variance: {noise}
initial_state: {x0}         # at rest in the rest pose

faults:
  - {{sensor: {s1}, shape: step, magnitude: {m1}, start: 15.0, end: 25.0}}   # {l1} offset
  - {{sensor: {s2}, shape: ramp, magnitude: {m2}, start: 35.0, end: 50.0, rise_time: 5.0}}   # {l2} drift

disturbances:
  - {{channel: 1, entry: {entry}, magnitude: {d}, start: 28.0, end: 32.0}}   # {unit} on joint 1
"#,
        name = arm.name,
        noise = list(&noise),
        x0 = list(&[rest, &vec![0.0; n][..]].concat()),
        s1 = step + 1,
        m1 = size(step),
        l1 = label(step),
        s2 = ramp + 1,
        m2 = size(ramp),
        l2 = label(ramp),
        d = list(&[d]).trim_matches(['[', ']']),
    )
}
