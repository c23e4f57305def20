//! `evaluate` through the binary.

mod common;
use common::{assert_fails, repo, run};

#[test]
fn yaml_results_and_csv_traces() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("csv");
    let out = run(&[
        "evaluate",
        "--scenario",
        &repo("designs/scenarios/paper.yaml"),
        "--observer",
        &repo("designs/paper-published.observer.yaml"),
        "--ekf",
        "--runs",
        "3",
        "--calibration-runs",
        "2",
        "--format",
        "yaml",
        "--csv-dir",
        csv.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_yaml::Value = serde_yaml::from_slice(&out.stdout).unwrap();
    let results = v["results"].as_sequence().unwrap();
    assert_eq!(results.len(), 2);
    for r in results {
        for key in [
            "generator",
            "scenario",
            "runs",
            "false_alarms_per_min",
            "false_alarm_run_fraction",
            "disturbance_alarms_per_min",
            "faults",
            "signature",
        ] {
            assert!(r.get(key).is_some(), "missing {key}");
        }
        assert_eq!(r["runs"].as_u64(), Some(3));
        let f = &r["faults"][0];
        for key in ["sensor", "detection_rate", "mean_delay_s", "isolation_rate"] {
            assert!(f.get(key).is_some(), "missing faults[0].{key}");
        }
        assert_eq!(r["signature"].as_sequence().unwrap().len(), 4);
    }
    assert_eq!(results[0]["generator"].as_str(), Some("paper-published"));
    let text = std::fs::read_to_string(csv.join("ekf__paper.csv")).unwrap();
    assert!(text.starts_with("t,r1,r2,r3,r4,lo1,"));
    assert_eq!(text.lines().count(), 10_002);
}

#[test]
fn bad_evaluation_inputs_are_named() {
    let paper = repo("designs/scenarios/paper.yaml");
    let published = repo("designs/paper-published.observer.yaml");
    assert_fails(
        &run(&["evaluate", "--scenario", &paper, "--ekf", "--runs", "0"]),
        &["runs must be between 1 and"],
    );
    assert_fails(
        &run(&[
            "evaluate",
            "--scenario",
            &paper,
            "--ekf",
            "--threshold",
            "sometimes",
        ]),
        &["unknown threshold kind `sometimes`"],
    );
    assert_fails(
        &run(&["evaluate", "--scenario", &paper]),
        &["nothing to evaluate"],
    );
    // Window longer than the run.
    let dir = tempfile::tempdir().unwrap();
    let short = dir.path().join("short.yaml");
    std::fs::write(
        &short,
        format!(
            "spec: {}\nduration: 0.5\nseed: 1\nnoise_variance: [0.01, 0.01, 0.01, 0.01]\n",
            repo("designs/manipulator-2dof.yaml")
        ),
    )
    .unwrap();
    assert_fails(
        &run(&[
            "evaluate",
            "--scenario",
            short.to_str().unwrap(),
            "--ekf",
            "--settle",
            "0",
            "--horizon",
            "0.5",
            "--window",
            "100",
        ]),
        &["window of 100 samples is longer than the run (51 samples)"],
    );
    // An observer whose dimensions do not match the spec.
    let text = std::fs::read_to_string(&published).unwrap();
    let bad = dir.path().join("bad.observer.yaml");
    std::fs::write(
        &bad,
        text.replace("spec: manipulator-2dof.yaml\n", "")
            .replace("  - [-0.002319, 0.029124]\n", ""),
    )
    .unwrap();
    assert_fails(
        &run(&[
            "evaluate",
            "--scenario",
            &paper,
            "--observer",
            bad.to_str().unwrap(),
        ]),
        &["bad.observer.yaml", "J", "3x2", "4x2"],
    );
}

#[test]
fn bad_report_inputs_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r");
    assert_fails(
        &run(&[
            "report",
            "--designs",
            "no/such/dir",
            "--out",
            out.to_str().unwrap(),
            "--quick",
        ]),
        &["no/such/dir"],
    );
    assert_fails(
        &run(&["report", "--runs", "0", "--out", out.to_str().unwrap()]),
        &["--runs", "at least 1"],
    );
    let out = run(&["report", "--quick", "--frobnicate"]);
    assert_eq!(out.status.code(), Some(2));
}
