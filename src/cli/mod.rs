//! Argument parsing and output formatting of the `uio-fdi` binary.

#![allow(non_snake_case)]

use clap::{Parser, Subcommand};
use serde::Serialize;
use std::io::Write;
use std::path::PathBuf;
use uio_fdi::error::{Error, Result};
use uio_fdi::model::{linear_models, rows};
use uio_fdi::scenario::{Scenario, simulate};
use uio_fdi::spec::DesignSpec;

/// Unknown input observers for sensor fault detection and isolation on robot manipulators.
#[derive(Debug, Parser)]
#[command(name = "uio-fdi", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Linearise the plant of a design spec at rest and discretise it (eq. 5-9); prints YAML.
    Linearize {
        /// Design spec file (e.g. designs/manipulator-2dof.yaml).
        spec: PathBuf,
    },
    /// Simulate a scenario on the true nonlinear robot and write the run as CSV.
    Simulate {
        /// Scenario file (e.g. designs/scenarios/paper.yaml).
        scenario: PathBuf,
        /// Output CSV: t, true state, measurements, inputs, faults, disturbances.
        #[arg(long)]
        csv: PathBuf,
        /// Run index: selects the noise stream derived from the scenario's seed.
        #[arg(long, default_value_t = 0)]
        run: u64,
        /// Override the scenario's seed.
        #[arg(long)]
        seed: Option<u64>,
    },
}

#[derive(Serialize)]
struct LinearizeOutput {
    equilibrium: Vec<f64>,
    Ac: Vec<Vec<f64>>,
    Bc: Vec<Vec<f64>>,
    A: Vec<Vec<f64>>,
    B: Vec<Vec<f64>>,
    C: Vec<Vec<f64>>,
    dt: f64,
    discretization: String,
}

/// Run the parsed command.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Linearize { spec } => {
            let plant = DesignSpec::load(&spec)?;
            let (cont, disc) = linear_models(&plant)?;
            let out = LinearizeOutput {
                equilibrium: cont.x_e.iter().copied().collect(),
                Ac: rows(&cont.Ac),
                Bc: rows(&cont.Bc),
                A: rows(&disc.A),
                B: rows(&disc.B),
                C: rows(&disc.C),
                dt: disc.dt,
                discretization: disc.method.to_string(),
            };
            let text = uio_fdi::files::to_yaml(&out).expect("plain data serialises");
            print_stdout(&text)
        }
        Command::Simulate {
            scenario,
            csv,
            run,
            seed,
        } => {
            let mut sc = Scenario::load(&scenario)?;
            if let Some(seed) = seed {
                sc.seed = seed;
            }
            let trace = simulate(&sc, run)?;
            trace.write_csv(&csv)?;
            let [e1, e2] = trace.rms_tracking_error(&sc);
            eprintln!(
                "wrote {} samples ({} s, seed {}, run {run}) to {}",
                trace.samples.len(),
                sc.duration,
                sc.seed,
                csv.display()
            );
            eprintln!("RMS tracking error q - q_d: joint 1 {e1:.6} rad, joint 2 {e2:.6} rad");
            Ok(())
        }
    }
}

fn print_stdout(text: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|_| out.flush())
        .map_err(|source| Error::Write {
            path: PathBuf::from("<stdout>"),
            source,
        })
}
