//! `evaluate` through the binary.

mod common;
use common::{assert_fails, repo, run};

/// Arguments for a quick evaluation: short calibration and held-out runs.
pub fn quick(extra: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = [
        "--runs",
        "3",
        "--stats-runs",
        "2",
        "--calibration-hours",
        "0.03",
        "--held-out-hours",
        "0.03",
        "--signature-runs",
        "1",
        "--quiet",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    v.extend(extra.iter().map(|s| s.to_string()));
    v
}

#[test]
fn yaml_results_and_csv_traces() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("csv");
    let alarms = dir.path().join("alarms");
    let mut args = vec![
        "evaluate".to_string(),
        "--scenario".into(),
        repo("designs/scenarios/paper.yaml"),
        "--observer".into(),
        repo("designs/paper-published.observer.yaml"),
        "--ekf".into(),
        "--test".into(),
        "glr,adaptive".into(),
        "--format".into(),
        "yaml".into(),
        "--csv-dir".into(),
        csv.display().to_string(),
        "--alarms-dir".into(),
        alarms.display().to_string(),
    ];
    args.extend(quick(&[]));
    let out = run(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_yaml::Value = serde_yaml::from_slice(&out.stdout).unwrap();
    let results = v["results"].as_sequence().unwrap();
    assert_eq!(results.len(), 4, "2 generators x 2 tests x 1 budget");
    for r in results {
        for key in [
            "detector",
            "generators",
            "test",
            "scenario",
            "runs",
            "held_out",
            "thresholds",
            "lag1_autocorrelation_before",
            "lag1_autocorrelation_after",
            "false_alarms_per_hour",
            "disturbance_alarms_per_min",
            "whole_run",
            "faults",
            "signature",
        ] {
            assert!(r.get(key).is_some(), "missing {key}");
        }
        let w = &r["whole_run"];
        for key in [
            "false_alarms",
            "disturbance_alarms_per_min",
            "alarms_per_detected_fault",
            "wrong_diagnosis_run_fraction",
            "mean_time_to_first_wrong_diagnosis_s",
        ] {
            assert!(w.get(key).is_some(), "missing whole_run.{key}");
        }
        assert_eq!(r["runs"].as_u64(), Some(3));
        let f = &r["faults"][0];
        for key in [
            "label",
            "sensor",
            "detection_rate",
            "mean_delay_s",
            "p95_delay_s",
            "isolation_rate",
            "confusion",
        ] {
            assert!(f.get(key).is_some(), "missing faults[0].{key}");
        }
        assert_eq!(f["confusion"].as_sequence().unwrap().len(), 5);
        let h = &r["held_out"]["false_alarms"];
        assert!(h["upper_95_per_hour"].as_f64().unwrap() >= h["per_hour"].as_f64().unwrap());
    }
    assert_eq!(results[0]["detector"].as_str(), Some("paper-published/glr"));
    let text = std::fs::read_to_string(csv.join("ekf-glr@1__paper.csv")).unwrap();
    assert!(text.starts_with("t,r1,r2,r3,r4,stat1,"), "{}", &text[..60]);
    assert_eq!(text.lines().count(), 10_002);
    let text = std::fs::read_to_string(alarms.join("ekf-glr@1__paper.csv")).unwrap();
    assert!(text.starts_with("run,start,end,sensor,size,diagnosis,channels\n"));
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
            "--test",
            "sometimes",
        ]),
        &["unknown test `sometimes`"],
    );
    assert_fails(
        &run(&["evaluate", "--scenario", &paper]),
        &["nothing to evaluate"],
    );
    assert_fails(
        &run(&[
            "evaluate",
            "--scenario",
            &paper,
            "--ekf",
            "--false-alarm-rate",
            "0",
        ]),
        &["false-alarm rate must be in (0, 3600000] per hour, got 0"],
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
            "--test",
            "adaptive",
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

/// Run the binary; assert success and return stdout and stderr.
fn ok(args: &[String]) -> (String, String) {
    let out = run(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "{args:?}: {err}");
    (String::from_utf8_lossy(&out.stdout).to_string(), err)
}

fn args(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

#[test]
fn detect_on_a_simulated_log_reproduces_the_evaluation_of_that_run() {
    let dir = tempfile::tempdir().unwrap();
    let at = |p: &str| dir.path().join(p).display().to_string();
    let paper = repo("designs/scenarios/paper.yaml");
    // A detector with every moving part: two generators, the GLR, the
    // hypothesis fit and accommodation, at a budget that also alarms
    // outside the faults. Aimed at a fifth of it: accommodating a false
    // alarm removes a bias that is not there, a step the detector finds
    // again, and the held-out check (which counts those) refuses a
    // detector aimed at the usual half.
    let mut cal = args(&[
        "calibrate",
        "--scenario",
        &paper,
        "--observer",
        &repo("designs/paper-published.observer.yaml"),
        "--ekf",
        "--test",
        "glr",
        "--safety",
        "0.2",
        "--false-alarm-rate",
        "60",
        "--accommodate",
        "-o",
        &at("d.detector.yaml"),
    ]);
    cal.extend(quick(&[]).into_iter().skip(2)); // no --runs for calibrate
    ok(&cal);
    // What `evaluate --alarms-dir DIR` with `extra` flags wrote for the
    // detector, and what `detect` with `extra` flags wrote to `out`.
    let evaluated = |alarms: &str, extra: &[&str]| -> String {
        let base = [
            "evaluate",
            "--scenario",
            &paper,
            "--detector",
            &at("d.detector.yaml"),
            "--runs",
            "3",
            "--alarms-dir",
            &at(alarms),
            "--quiet",
        ];
        ok(&args(&[&base[..], extra].concat()));
        std::fs::read_to_string(dir.path().join(alarms).join("d@60__paper.csv")).unwrap()
    };
    let detected = |out: &str, extra: &[&str]| -> String {
        let base = [
            "detect",
            &at("d.detector.yaml"),
            "--csv",
            &at("run.csv"),
            "-o",
            &at(out),
        ];
        ok(&args(&[&base[..], extra].concat()));
        std::fs::read_to_string(dir.path().join(out)).unwrap()
    };
    let recorded = evaluated("alarms", &[]);
    let run = 2;
    ok(&args(&[
        "simulate",
        &paper,
        "--csv",
        &at("run.csv"),
        "--run",
        &run.to_string(),
    ]));
    let found = detected("found.csv", &["--plot", &at("found.png")]);
    let of_run = |recorded: &str| -> Vec<String> {
        recorded
            .lines()
            .skip(1)
            .filter_map(|l| l.strip_prefix(&format!("{run},")).map(str::to_string))
            .collect()
    };
    let want = of_run(&recorded);
    let got: Vec<String> = found.lines().skip(1).map(str::to_string).collect();
    assert!(
        want.len() >= 2,
        "too few alarm episodes in run {run} to compare: {recorded}"
    );
    assert_eq!(got, want, "detect vs evaluate, run {run}");
    assert!(found.starts_with("start,end,sensor,size,diagnosis,channels\n"));
    // The raw intervals, behind a flag, agree as well, and there are at
    // least as many of them as episodes.
    let raw = evaluated("raw", &["--raw-alarms"]);
    let found_raw = detected("found-raw.csv", &["--raw"]);
    assert!(found_raw.starts_with("start,end,residual,sensor,size\n"));
    let got_raw: Vec<String> = found_raw.lines().skip(1).map(str::to_string).collect();
    assert_eq!(
        got_raw,
        of_run(&raw),
        "detect --raw vs evaluate --raw-alarms"
    );
    assert!(got_raw.len() >= got.len());
    assert!(
        std::fs::metadata(dir.path().join("found.png"))
            .unwrap()
            .len()
            > 10_000
    );
}

#[test]
fn calibrating_on_fewer_hours_than_the_budget_needs_says_it_extrapolates() {
    // 0.2 h of threshold runs: less than 10 / budget at 1 per hour (10 h),
    // more than at 60 per hour (0.17 h). Asking for the hours does not make
    // them enough.
    let dir = tempfile::tempdir().unwrap();
    for (rate, extrapolated) in [("1", true), ("60", false)] {
        let out = dir.path().join(format!("d{rate}.detector.yaml"));
        let (_, err) = ok(&args(&[
            "calibrate",
            "--scenario",
            "designs/scenarios/fault-free.yaml",
            "--observer",
            "designs/observers/hybrid.observer.yaml",
            "--test",
            "cusum",
            "--false-alarm-rate",
            rate,
            "--calibration-hours",
            "0.2",
            "--held-out-hours",
            "0.05",
            "--stats-runs",
            "2",
            "--signature-runs",
            "1",
            "-o",
            out.to_str().unwrap(),
        ]));
        let v: serde_yaml::Value =
            serde_yaml::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
        let p = &v["provenance"];
        assert_eq!(
            p["extrapolated"].as_bool(),
            Some(extrapolated),
            "{rate}: {err}"
        );
        let notes = p["notes"].as_sequence().map_or(0, Vec::len);
        assert_eq!(notes > 0, extrapolated, "{rate}: {:?}", p["notes"]);
        assert_eq!(err.contains("extrapolate"), extrapolated, "{rate}: {err}");
    }
}

#[test]
fn calibrate_on_recorded_logs_says_it_extrapolates() {
    let dir = tempfile::tempdir().unwrap();
    let at = |p: &str| dir.path().join(p).display().to_string();
    let free = repo("designs/scenarios/fault-free.yaml");
    for run in 0..2 {
        ok(&args(&[
            "simulate",
            &free,
            "--csv",
            &at(&format!("log{run}.csv")),
            "--run",
            &run.to_string(),
        ]));
    }
    let (_, err) = ok(&args(&[
        "calibrate",
        "--csv",
        &at("log0.csv"),
        &at("log1.csv"),
        "--spec",
        &repo("designs/manipulator-2dof.yaml"),
        "--observer",
        &repo("designs/paper-published.observer.yaml"),
        "--block-seconds",
        "10",
        "--signature-runs",
        "1",
        "-o",
        &at("logs.detector.yaml"),
    ]));
    assert!(err.contains("extrapolat"), "{err}");
    // The EKF on logs needs one valid noise variance per sensor.
    let spec = repo("designs/manipulator-2dof.yaml");
    let ekf = |noise: &str| {
        let log = at("log0.csv");
        let out = at("ekf.detector.yaml");
        run(&[
            "calibrate",
            "--csv",
            &log,
            "--spec",
            &spec,
            "--ekf",
            noise,
            "-o",
            &out,
        ])
    };
    assert_fails(
        &ekf("--noise-variance=0.01,0.01,0.01"),
        &["--noise-variance", "4 sensors' noise variances, got 3"],
    );
    assert_fails(
        &ekf("--noise-variance=0.01,-0.01,0.01,0.01"),
        &[
            "--noise-variance",
            "noise_variance[1]",
            "must not be negative",
        ],
    );
    // The detector runs on a log with a fault.
    ok(&args(&[
        "simulate",
        &repo("designs/scenarios/paper.yaml"),
        "--csv",
        &at("faulty.csv"),
    ]));
    let (out, _) = ok(&args(&[
        "detect",
        &at("logs.detector.yaml"),
        "--csv",
        &at("faulty.csv"),
    ]));
    assert!(
        out.starts_with("start,end,sensor,size,diagnosis,channels\n"),
        "{out}"
    );
}

/// A detector file evaluated on 10 runs of a scenario: its result (YAML)
/// and the command's output.
fn shipped_on(scenario: &str, detector: &str, extra: &[&str]) -> (serde_yaml::Value, String) {
    let mut a = vec![
        "evaluate",
        "--scenario",
        scenario,
        "--detector",
        detector,
        "--runs",
        "10",
        "--format",
        "yaml",
    ];
    a.extend_from_slice(extra);
    let (out, _) = ok(&args(&a));
    let v: serde_yaml::Value = serde_yaml::from_str(&out).unwrap();
    (v["results"][0].clone(), out)
}

#[test]
fn the_shipped_detector_sees_every_fault_of_a_scenario_it_was_not_tuned_on() {
    // designs/detectors/paper.detector.yaml, calibrated on the paper
    // scenario and tuned on the training one, on 10 runs of a held-out
    // paper-like scenario (other sizes, onsets and order): the dq-sensor
    // steps are caught and named in every run within 0.2 s, the q-sensor
    // steps (one to two noise σ, among rate disturbances) in most.
    let (result, out) = shipped_on(
        "designs/scenarios/checks/paper-like-holdout.yaml",
        "designs/detectors/paper.detector.yaml",
        &["--allow-spec-mismatch"],
    );
    let r = &result;
    assert_eq!(r["false_alarms_per_hour"].as_f64(), Some(0.0), "{out}");
    assert_eq!(r["disturbance_alarms_per_min"].as_f64(), Some(0.0));
    for f in r["faults"].as_sequence().unwrap() {
        let label = f["label"].as_str().unwrap();
        let (det, iso) = (
            f["detection_rate"].as_f64().unwrap(),
            f["isolation_rate"].as_f64().unwrap(),
        );
        let delay = f["mean_delay_s"].as_f64().unwrap_or(f64::INFINITY);
        match label {
            "f3" | "f4" => {
                assert_eq!((det, iso), (1.0, 1.0), "{label}");
                assert!(delay < 0.2, "{label}: {delay}");
            }
            _ => assert!(det >= 0.8 && delay < 1.5, "{label}: {det} after {delay}"),
        }
    }
}

#[test]
fn the_shipped_torque_detectors_see_and_name_every_fault() {
    // designs/detectors/torque-paper.detector.yaml (the kinematic observer,
    // tuned on training/torque-like.yaml and torque-small.yaml) on 10 runs
    // of the held-out torque check: every step caught and named, the q
    // steps within 0.5 s, the rate steps within 1 s. And the encoder-noise
    // detector (an EKF at 0.01 false alarms per hour) on its scenario:
    // every fault caught and named at its onset sample.
    for (scenario, detector, q_delay, dq_delay) in [
        (
            "designs/scenarios/checks/torque-like-holdout.yaml",
            "designs/detectors/torque-paper.detector.yaml",
            0.5,
            1.0,
        ),
        (
            "designs/scenarios/torque-encoder.yaml",
            "designs/detectors/torque-encoder.detector.yaml",
            0.0,
            0.0,
        ),
    ] {
        let (result, out) = shipped_on(scenario, detector, &[]);
        let r = &result;
        assert_eq!(r["false_alarms_per_hour"].as_f64(), Some(0.0), "{out}");
        for f in r["faults"].as_sequence().unwrap() {
            let label = f["label"].as_str().unwrap();
            let det = f["detection_rate"].as_f64().unwrap();
            let iso = f["isolation_rate"].as_f64().unwrap();
            let worst = f["max_delay_s"].as_f64().unwrap_or(f64::INFINITY);
            let limit = if matches!(label, "f1" | "f2") {
                q_delay
            } else {
                dq_delay
            };
            assert_eq!((det, iso), (1.0, 1.0), "{detector}: {label}");
            assert!(worst <= limit + 1e-9, "{detector}: {label} after {worst} s");
        }
    }
}

/// Copy a folder tree.
fn copy_tree(from: &std::path::Path, to: &std::path::Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_tree(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

/// `report --quick` from `designs` into `out` fails cleanly naming every
/// needle, and writes nothing.
fn report_fails(designs: &std::path::Path, out: &std::path::Path, needles: &[&str]) {
    assert_fails(
        &run(&[
            "report",
            "--designs",
            designs.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quick",
            "--quiet",
        ]),
        needles,
    );
    assert!(!out.exists(), "a failed report wrote {}", out.display());
}

#[test]
fn a_shipped_detector_without_its_scenario_or_unreadable_is_named() {
    // The report rebuilds designs/detectors/NAME.detector.yaml on
    // scenarios/NAME.yaml: a detector with no such scenario, or a file
    // that is no detector, stops the report before anything is written.
    let dir = tempfile::tempdir().unwrap();
    let designs = dir.path().join("designs");
    copy_tree(std::path::Path::new("designs"), &designs);
    let out = dir.path().join("r");
    let report = |needles: &[&str]| report_fails(&designs, &out, needles);
    let shipped = designs.join("detectors/paper.detector.yaml");
    let elsewhere = designs.join("detectors/elsewhere.detector.yaml");
    std::fs::rename(&shipped, &elsewhere).unwrap();
    report(&["elsewhere.detector.yaml", "scenarios/elsewhere.yaml"]);
    std::fs::write(&elsewhere, "name: [not, a, detector]\n").unwrap();
    report(&["elsewhere.detector.yaml"]);
}

#[test]
fn a_bad_plant_scenario_stops_the_report() {
    // scenarios/plants/ is read with the 2-DOF scenarios, before the study
    // spends its minutes: a scenario that does not fit its plant is named
    // and nothing is written.
    let dir = tempfile::tempdir().unwrap();
    let designs = dir.path().join("designs");
    copy_tree(std::path::Path::new("designs"), &designs);
    let puma = designs.join("scenarios/plants/puma560.yaml");
    let text = std::fs::read_to_string(&puma).unwrap();
    std::fs::write(&puma, text.replace("{sensor: 9,", "{sensor: 13,")).unwrap();
    report_fails(
        &designs,
        &dir.path().join("r"),
        &["puma560.yaml", "faults[1].sensor", "from 1 to 12"],
    );
}

#[test]
fn the_drift_bound_is_measured_from_the_calibration_runs_and_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let at = |p: &str| dir.path().join(p).display().to_string();
    let calibrate = |scenario: &str, out: &str| {
        ok(&args(&[
            "calibrate",
            "--scenario",
            &repo(scenario),
            "--observer",
            &repo("designs/observers/kinematic-trapezoid.observer.yaml"),
            "--test",
            "glr",
            "--reference",
            "drift",
            "--max-drift",
            "auto",
            "--drift-margin",
            "1.5",
            "--allow-spec-mismatch",
            "--calibration-hours",
            "0.2",
            "--held-out-hours",
            "0.05",
            "--stats-runs",
            "6",
            "-o",
            &at(out),
        ]))
    };
    let read = |out: &str| -> (f64, f64) {
        let v: serde_yaml::Value =
            serde_yaml::from_str(&std::fs::read_to_string(at(out)).unwrap()).unwrap();
        let g = &v["test"]["glr"];
        (
            g["auto_drift"]["measured"].as_f64().unwrap(),
            g["max_drift"].as_f64().unwrap(),
        )
    };
    // The paper scenario's fastest rate disturbance is 0.25 rad/s: the
    // kinematic residual ramps at 0.0025 rad per sample while it acts.
    let (_, err) = calibrate("designs/scenarios/paper.yaml", "a.yaml");
    assert!(
        err.contains("drift bound from the calibration runs"),
        "{err}"
    );
    let (measured, bound) = read("a.yaml");
    assert!((0.0024..0.003).contains(&measured), "{measured}");
    assert!((bound - 1.5 * measured).abs() < 1e-15, "{bound}");
    // Without disturbances what is measured is the noise's own slope over
    // 2 s, a quarter of that.
    calibrate("designs/scenarios/fault-free.yaml", "b.yaml");
    let (quiet, _) = read("b.yaml");
    assert!(quiet < 0.3 * measured, "{quiet} vs {measured}");
    // Bad values are named.
    let refused = |flags: &[&str], want: &[&str]| {
        let paper = repo("designs/scenarios/paper.yaml");
        let kinematic = repo("designs/observers/kinematic-trapezoid.observer.yaml");
        let out = at("c.yaml");
        let base = ["calibrate", "--scenario", &paper, "--observer", &kinematic];
        let tail = ["-o", out.as_str()];
        assert_fails(&run(&[&base[..], flags, &tail[..]].concat()), want);
    };
    refused(&["--max-drift", "fast"], &["--max-drift", "`fast`", "auto"]);
    refused(
        &[
            "--reference",
            "drift",
            "--max-drift",
            "auto",
            "--drift-margin",
            "0.5",
            "--allow-spec-mismatch",
        ],
        &["auto_drift.margin", "between 1 and 100"],
    );
}

#[test]
fn a_detector_that_breaks_its_budget_held_out_is_refused_and_a_family_is_recorded() {
    let dir = tempfile::tempdir().unwrap();
    let at = |p: &str| dir.path().join(p).display().to_string();
    // A family of true robots (the paper's arm, 20 % on its inertia, 50 %
    // on its friction) and a detector of it: the file records the family.
    let family = at("family.yaml");
    std::fs::write(
        &family,
        std::fs::read_to_string(repo("designs/scenarios/fault-free.yaml"))
            .unwrap()
            .replace(
                "spec: ../manipulator-2dof.yaml",
                &format!(
                    "spec: {}\nfamily:\n  truth_scale: {{p: [0.8, 1.2], fd: [0.5, 1.5], fs: [0.5, 1.5]}}\n  noise_scale: [0.8, 1.2]",
                    repo("designs/manipulator-2dof.yaml")
                ),
            ),
    )
    .unwrap();
    let calibrate = |observer: &str, extra: &[&str]| {
        let mut a = args(&[
            "calibrate",
            "--scenario",
            &family,
            "--observer",
            &repo(observer),
            "--test",
            "cusum",
            "--allow-spec-mismatch",
            "--stats-runs",
            "3",
            "--signature-runs",
            "1",
            "-o",
            &at("d.yaml"),
        ]);
        a.extend(extra.iter().map(|s| s.to_string()));
        run(&a.iter().map(String::as_str).collect::<Vec<_>>())
    };
    let out = calibrate(
        "designs/observers/kinematic-trapezoid.observer.yaml",
        &["--calibration-hours", "0.1", "--held-out-hours", "0.05"],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(at("d.yaml")).unwrap();
    let v: serde_yaml::Value = serde_yaml::from_str(&text).unwrap();
    let f = &v["provenance"]["family"];
    assert_eq!(f["truth_scale"]["p"][1].as_f64(), Some(1.2), "{text}");
    assert_eq!(f["noise_scale"][0].as_f64(), Some(0.8));
    assert!(v["provenance"]["tail_checks"].as_sequence().is_some());
    assert_eq!(v["provenance"]["budget_held"].as_bool(), Some(true));
    // A model-based observer fitted on three members of the family, aimed
    // at the full budget of 60 per hour: on 0.3 h held out (other members)
    // it raises thousands per hour. It is refused, and nothing is written.
    std::fs::remove_file(at("d.yaml")).unwrap();
    let out = calibrate(
        "designs/observers/hybrid.observer.yaml",
        &[
            "--false-alarm-rate",
            "60",
            "--safety",
            "1",
            "--calibration-hours",
            "0.05",
            "--min-runs",
            "3",
            "--held-out-hours",
            "0.3",
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("breaks its budget of 60"), "{err}");
    assert!(!std::path::Path::new(&at("d.yaml")).exists());
}

#[test]
fn the_momentum_observer_s_flags_are_checked() {
    let paper = repo("designs/scenarios/paper.yaml");
    let puma = repo("designs/scenarios/plants/puma560.yaml");
    for (scenario, flags, needles) in [
        (
            &paper,
            &["--momentum-gain", "0"][..],
            &["--momentum", "momentum.gain"][..],
        ),
        (
            &paper,
            &["--momentum-adapt", "--rls-memory", "-3"],
            &["momentum.adapt.memory_s"],
        ),
        // Online estimation is the closed-form arm's; the PUMA's observer
        // runs on its URDF model.
        (
            &puma,
            &["--momentum-adapt"],
            &["momentum.adapt", "closed-form"],
        ),
        // A model change is told from a sensor fault by model-free
        // residuals beside model-based ones: the momentum observer alone
        // has none.
        (
            &paper,
            &["--model-change"],
            &["isolation.model_change", "model-free"],
        ),
        (
            &paper,
            &["--model-change", "--model-change-z", "-1"],
            &["isolation.model_change_z"],
        ),
    ] {
        let mut args = vec!["evaluate", "--scenario", scenario, "--momentum"];
        args.extend_from_slice(flags);
        assert_fails(&run(&args), needles);
    }
    // A flag of the observer without it is refused by the parser.
    let out = run(&["evaluate", "--scenario", &paper, "--momentum-gain", "3"]);
    assert_eq!(out.status.code(), Some(2));
}
