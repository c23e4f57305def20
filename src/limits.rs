//! Upper bounds on everything an input can ask for.
//!
//! An input that asks for more is refused with a message naming the field,
//! before any work starts: the toolkit never tries to allocate 13 TB or to
//! integrate 10¹² substeps because a file said so. The bounds are generous
//! for real studies and listed in docs/cli.md.

/// Largest input file (YAML) read, in bytes.
pub const MAX_INPUT_BYTES: u64 = 16 << 20;

/// Deepest nesting of YAML flow collections (`[...]`, `{...}`). The YAML
/// parser is quadratic in this depth; real files nest three levels.
pub const MAX_YAML_FLOW_DEPTH: usize = 64;

/// Most YAML nodes a file may expand to, aliases included: a small file of
/// aliases cannot expand to gigabytes.
pub const MAX_YAML_NODES: usize = 2_000_000;

/// Most samples in one run (duration / dt + 1): 11.6 days at 100 Hz.
pub const MAX_SAMPLES_PER_RUN: u64 = 100_000_000;

/// Most RK4 substeps per sampling period (the scenario's `substeps`).
pub const MAX_SUBSTEPS: usize = 10_000;

/// Most RK4 substeps per sampling period of the EKF's prediction.
pub const MAX_EKF_SUBSTEPS: usize = 1_000;

/// Most integration steps of one run: samples × substeps.
pub const MAX_STEPS_PER_RUN: u64 = 10_000_000_000;

/// Most Monte Carlo runs per scenario.
pub const MAX_RUNS: usize = 1_000_000;

/// Most calibration runs per scenario.
pub const MAX_CALIBRATION_RUNS: usize = 100_000;

/// Most integration steps of a whole evaluation of one scenario: (runs +
/// calibration runs) × samples × (substeps of the truth + substeps of every
/// generator that integrates). About three hours of one core.
pub const MAX_EVALUATION_STEPS: u64 = 100_000_000_000;

/// Samples per run beyond which the `adaptive` band (stored per sample) is
/// refused: about 5.5 h at 100 Hz, 16 bytes per residual and sample.
pub const MAX_ADAPTIVE_SAMPLES: u64 = 2_000_000;

/// Samples per run beyond which a residual trace is not kept in memory
/// (`evaluate --csv-dir`, the report's residual figures).
pub const MAX_TRACE_SAMPLES: u64 = 2_000_000;

/// Largest GA population.
pub const MAX_GA_POPULATION: usize = 10_000;

/// Most GA generations.
pub const MAX_GA_GENERATIONS: usize = 1_000_000;

/// Most fitness evaluations of one GA run: population × (generations + 1).
pub const MAX_GA_EVALUATIONS: u64 = 10_000_000;

/// Most clarabel iterations of one QP stage.
pub const MAX_QP_ITERATIONS: u32 = 100_000;

/// Largest window (samples) of a threshold or test.
pub const MAX_WINDOW: usize = 1_000_000;

/// Most states an observer file may have (a bank of 256 full-order
/// observers of the 4-state arm).
pub const MAX_OBSERVER_STATES: usize = 1024;

/// Most links a URDF may have: the tree loader walks it recursively (a
/// humanoid has about a hundred).
pub const MAX_URDF_LINKS: usize = 1024;

/// Most states a plant may have: the QP stages of a design hold dense maps
/// of n² rows by about 2 n² unknowns, so their memory and time grow as n⁴
/// (32 states: about 16 MB per condition and minutes per design).
pub const MAX_PLANT_STATES: usize = 32;

/// Most faults (columns of D_f) or disturbances (columns of B_d) a
/// structure may have: the analysis tests every pair of faults.
pub const MAX_STRUCTURE_COLUMNS: usize = 64;

/// Largest bag file (one `.mcap` or `.db3`) read, in bytes: an MCAP file is
/// read into memory whole. rosbag2 splits longer recordings into several
/// files, each read in turn.
pub const MAX_BAG_FILE_BYTES: u64 = 2 << 30;
