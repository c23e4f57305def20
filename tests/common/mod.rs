//! Shared fixtures of the integration tests.
#![allow(dead_code, non_snake_case)]

use nalgebra::DMatrix;
use std::path::Path;
use uio_fdi::conditions::System;
use uio_fdi::model::Plant;
use uio_fdi::model::linear_models;
use uio_fdi::spec::{DesignSpec, Spec};

/// The shipped spec: the plant and its design settings.
pub fn paper_spec() -> Spec {
    DesignSpec::load(Path::new("designs/manipulator-2dof.yaml")).unwrap()
}

/// The shipped plant.
pub fn paper_plant() -> Plant {
    paper_spec().plant
}

/// The paper's system (eq. 9, 30).
pub fn paper_system() -> System {
    let p = paper_plant();
    let (_, disc) = linear_models(&p).unwrap();
    System::new(&disc, &p.structure)
}

/// The paper's plant with disturbances entering through the input matrix
/// (B_d = B, D_d = 0): a structure where (17)-(21) can hold with every fault
/// visible.
pub fn input_disturbance_system() -> System {
    let mut s = paper_system();
    s.Bd = s.B.clone();
    s.Dd = DMatrix::zeros(4, 2);
    s
}

/// Run the binary with `args`.
pub fn run(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_uio-fdi"))
        .args(args)
        .output()
        .unwrap()
}

/// A path in the repository, as a string.
pub fn repo(p: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(p)
        .display()
        .to_string()
}

/// Assert a success, showing stderr if not; the output.
pub fn assert_ok(out: std::process::Output) -> std::process::Output {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Assert a clean failure: exit code 2, no panic, stderr containing every `needle`.
pub fn assert_fails(out: &std::process::Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "missing {n:?} in: {err}");
    }
}

/// The shipped PUMA 560 spec's system (12 states, 12 sensors, 6
/// disturbances entering the angles).
pub fn puma_system() -> System {
    let p = DesignSpec::load(Path::new("designs/puma560.yaml"))
        .unwrap()
        .plant;
    let (_, disc) = linear_models(&p).unwrap();
    System::new(&disc, &p.structure)
}
