//! Hostile input, class by class: absurd sizes, YAML bombs, valid YAML that
//! makes no sense, outputs that must not be half-written, and messages.
//! Every refusal is exit code 2 with a message naming the file and field,
//! quickly, without a panic.

mod common;
use common::{assert_fails, assert_ok, repo, run};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

const SPEC: &str = include_str!("../designs/manipulator-2dof.yaml");

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// A scenario on the shipped spec (or `spec`), with `body` after the spec line.
fn scenario_on(dir: &Path, name: &str, spec: &str, body: &str) -> String {
    write(dir, name, &format!("spec: {spec}\n{body}"))
        .display()
        .to_string()
}

fn scenario(dir: &Path, body: &str) -> String {
    scenario_on(dir, "s.yaml", &repo("designs/manipulator-2dof.yaml"), body)
}

const NOISE: &str = "seed: 1\nnoise_variance: [0.01, 0.01, 0.01, 0.01]\n";

/// Run and require a clean refusal. (How fast is not asserted: a timed
/// test is a flaky test. Without the bounds these inputs take minutes or
/// exhaust memory, which no run of this suite would survive unnoticed.)
fn refused(args: &[&str], needles: &[&str]) {
    assert_fails(&run(args), needles);
}

fn simulate_args(sc: &str) -> Vec<String> {
    vec![
        "simulate".into(),
        sc.into(),
        "--csv".into(),
        "/dev/null".into(),
    ]
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

#[test]
fn absurd_sizes_are_refused_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    for (body, needles) in [
        (
            "duration: 1e9\n",
            &["duration", "samples per run", "at most"][..],
        ),
        ("duration: 1e308\n", &["duration", "inf samples"]),
        (
            "duration: 1.0\nsubsteps: 1000000000000\n",
            &["substeps", "between 1 and 10000"],
        ),
        (
            "duration: 1.0\nsubsteps: 0\n",
            &["substeps", "between 1 and"],
        ),
        (
            "duration: 100000\nsubsteps: 10000\n",
            &["substeps", "integration steps per run"],
        ),
    ] {
        let sc = scenario(dir.path(), &format!("{body}{NOISE}"));
        refused(&strs(&simulate_args(&sc)), needles);
    }
    // dt = 1e-300 wraps nothing to zero: it is refused.
    let tiny = write(
        dir.path(),
        "tiny.yaml",
        &SPEC.replace("dt: 0.01 ", "dt: 1e-300"),
    );
    let sc = scenario_on(
        dir.path(),
        "t.yaml",
        &tiny.display().to_string(),
        &format!("duration: 1.0\n{NOISE}"),
    );
    refused(
        &strs(&simulate_args(&sc)),
        &["duration", "dt = 1e-300", "samples"],
    );
    // Settings of the spec.
    for (extra, needles) in [
        (
            "ekf:\n  substeps: 1000000000000\n",
            &["ekf.substeps", "between 1 and 1000"][..],
        ),
        (
            "design:\n  ga:\n    population: 1000000000\n",
            &["design.ga", "population", "at most"],
        ),
        (
            "design:\n  ga:\n    population: 10000\n    generations: 100000\n",
            &["design.ga", "fitness evaluations"],
        ),
        (
            "design:\n  qp:\n    max_iter: 4000000000\n",
            &["qp.max_iter"],
        ),
    ] {
        let p = write(dir.path(), "x.yaml", &format!("{SPEC}{extra}"));
        refused(&["analyze", p.to_str().unwrap()], needles);
    }
    // Settings of an evaluation: runs and the total work they imply.
    let paper = repo("designs/scenarios/paper.yaml");
    refused(
        &[
            "evaluate",
            "--scenario",
            &paper,
            "--ekf",
            "--runs",
            "2000000",
        ],
        &["runs must be between 1 and 1000000"],
    );
    refused(
        &[
            "evaluate",
            "--scenario",
            &paper,
            "--ekf",
            "--runs",
            "1000000",
        ],
        &["steps; at most"],
    );
    refused(
        &[
            "evaluate",
            "--scenario",
            &paper,
            "--ekf",
            "--stats-runs",
            "1000000",
        ],
        &["stats_runs must be between 1 and 100000"],
    );
    refused(
        &[
            "evaluate",
            "--scenario",
            &paper,
            "--ekf",
            "--horizon",
            "1e12",
        ],
        &["horizon must be in (0, duration = 100 s], got 1e12"],
    );
    let long = scenario(dir.path(), &format!("duration: 30000\n{NOISE}"));
    refused(
        &[
            "evaluate",
            "--scenario",
            &long,
            "--ekf",
            "--test",
            "online",
            "--window",
            "2000000",
        ],
        &["window must be between 2 and 1000000"],
    );
    refused(
        &[
            "evaluate",
            "--scenario",
            &long,
            "--ekf",
            "--runs",
            "1",
            "--test",
            "adaptive",
        ],
        &["adaptive band", "use the fixed or online band"],
    );
}

#[test]
fn yaml_bombs_are_refused_quickly() {
    let dir = tempfile::tempdir().unwrap();
    let spec = repo("designs/manipulator-2dof.yaml");
    // Aliases: 40,000 references to a list of 40,000 numbers (360 KB) would
    // expand to 1.6e9 nodes.
    let n = 40_000;
    let bomb = format!(
        "a: &a [{}]\nF: [{}]\n",
        vec!["0.5"; n].join(", "),
        vec!["*a"; n].join(", ")
    );
    let p = write(dir.path(), "bomb.observer.yaml", &bomb);
    refused(
        &["check", p.to_str().unwrap(), "--spec", &spec],
        &["bomb.observer.yaml", "expands to more than", "aliases"],
    );
    // Flow nesting: the parser is quadratic in the depth (45 s for 100,000).
    let nest = format!("F: {}{}\n", "[".repeat(100_000), "]".repeat(100_000));
    let p = write(dir.path(), "nest.observer.yaml", &nest);
    refused(
        &["check", p.to_str().unwrap(), "--spec", &spec],
        &["nest.observer.yaml", "nested 100000 deep", "at most 64"],
    );
    // Brackets in quoted strings and comments do not count.
    let quoted = format!("{SPEC}# {}\n", "[".repeat(200))
        .replace("euler      #", &format!("euler      # {}", "{".repeat(100)));
    let p = write(dir.path(), "quoted.yaml", &quoted);
    assert!(run(&["analyze", p.to_str().unwrap()]).status.success());
    // Size: a file over 16 MiB is refused before it is read.
    let big = write(dir.path(), "big.yaml", &" ".repeat(17 << 20));
    refused(
        &["analyze", big.to_str().unwrap()],
        &["big.yaml", "larger than 16 MiB"],
    );
    // Anchors and aliases of ordinary size are fine.
    let anchors = "F: &f [[0.5,0,0,0],[0,0.5,0,0],[0,0,0.5,0],[0,0,0,0.5]]\n\
        G: &i [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]\nJ: [[0,0],[0,0],[0,0],[0,0]]\n\
        L1: *f\nL2: *i\nT: *i\n";
    let p = write(dir.path(), "anchors.observer.yaml", anchors);
    let out = run(&["check", p.to_str().unwrap(), "--spec", &spec]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn faults_and_disturbances_outside_the_run_or_overlapping_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let sc = scenario(
        dir.path(),
        &format!("duration: 10\n{NOISE}faults:\n  - {{sensor: 1, magnitude: 0.2, start: 10}}\n"),
    );
    refused(
        &strs(&simulate_args(&sc)),
        &["faults[0].start", "not before the end of the run"],
    );
    let sc = scenario(
        dir.path(),
        &format!(
            "duration: 10\n{NOISE}disturbances:\n  - {{channel: 2, magnitude: 0.2, start: 12}}\n"
        ),
    );
    refused(&strs(&simulate_args(&sc)), &["disturbances[0].start"]);
    let sc = scenario(
        dir.path(),
        &format!(
            "duration: 10\n{NOISE}faults:\n  - {{sensor: 3, magnitude: 0.2, start: 2, end: 5}}\n  - {{sensor: 3, magnitude: 0.1, start: 4.5}}\n"
        ),
    );
    refused(
        &strs(&simulate_args(&sc)),
        &["faults[1]", "overlaps faults[0] on the same sensor 3"],
    );
}

#[test]
fn successive_faults_on_one_sensor_are_labelled_apart() {
    let dir = tempfile::tempdir().unwrap();
    let sc = scenario(
        dir.path(),
        &format!(
            "duration: 12\n{NOISE}faults:\n  - {{sensor: 1, magnitude: 0.2, start: 3, end: 5}}\n  - {{sensor: 1, magnitude: 0.3, start: 7}}\n  - {{sensor: 4, magnitude: 0.3, start: 9}}\n"
        ),
    );
    let out = run(&[
        "evaluate",
        "--scenario",
        &sc,
        "--ekf",
        "--runs",
        "2",
        "--stats-runs",
        "1",
        "--calibration-hours",
        "0.01",
        "--min-runs",
        "3",
        "--held-out-hours",
        "0.01",
        "--signature-runs",
        "1",
        "--test",
        "glr",
        "--format",
        "yaml",
        "--quiet",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_yaml::Value = serde_yaml::from_slice(&out.stdout).unwrap();
    let labels: Vec<&str> = v["results"][0]["faults"]
        .as_sequence()
        .unwrap()
        .iter()
        .map(|f| f["label"].as_str().unwrap())
        .collect();
    assert_eq!(labels, ["f1@3s", "f1@7s", "f4"]);
}

fn published_with(dir: &Path, name: &str, from: &str, to: &str) -> String {
    let text = std::fs::read_to_string(repo("designs/paper-published.observer.yaml"))
        .unwrap()
        .replace(
            "spec: manipulator-2dof.yaml",
            &format!("spec: {}", repo("designs/manipulator-2dof.yaml")),
        );
    assert!(text.contains(from));
    write(dir, name, &text.replacen(from, to, 1))
        .display()
        .to_string()
}

#[test]
fn unstable_observers_are_refused_before_any_run() {
    let dir = tempfile::tempdir().unwrap();
    let paper = repo("designs/scenarios/paper.yaml");
    for (rho, shown) in [("1.0001", "1.0001"), ("2", "2")] {
        let obs = published_with(
            dir.path(),
            "u.observer.yaml",
            "  - [0.0, 0.0, 0.0, 0.5]",
            &format!("  - [0.0, 0.0, 0.0, {rho}]"),
        );
        refused(
            &[
                "evaluate",
                "--scenario",
                &paper,
                "--observer",
                &obs,
                "--runs",
                "1",
            ],
            &["u.observer.yaml", "F: spectral radius", shown, "unstable"],
        );
    }
}

#[test]
fn observers_run_only_on_the_plant_they_were_designed_for() {
    let dir = tempfile::tempdir().unwrap();
    let fine = write(
        dir.path(),
        "fine.yaml",
        &SPEC.replace("dt: 0.01 ", "dt: 0.001"),
    );
    let obs = dir.path().join("fine.observer.yaml");
    let out = run(&[
        "design",
        fine.to_str().unwrap(),
        "-o",
        obs.to_str().unwrap(),
        "--method",
        "qp",
        "--quiet",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let paper = repo("designs/scenarios/paper.yaml");
    let args = [
        "evaluate",
        "--scenario",
        &paper,
        "--observer",
        obs.to_str().unwrap(),
        "--runs",
        "1",
        "--stats-runs",
        "1",
        "--calibration-hours",
        "0.01",
        "--min-runs",
        "3",
        "--held-out-hours",
        "0.01",
        "--signature-runs",
        "1",
        "--test",
        "glr",
        "--quiet",
    ];
    refused(
        &args,
        &[
            "fine.observer.yaml",
            "designed_for",
            "dt = 0.001 s",
            "dt = 0.01 s",
            "--allow-spec-mismatch",
        ],
    );
    let mut forced = args.to_vec();
    forced.push("--allow-spec-mismatch");
    assert!(run(&forced).status.success());
    // Another structure, same dt: named by its matrix and entry.
    let other = write(
        dir.path(),
        "other.yaml",
        &SPEC.replace(
            "  Bd: [[1, 0],\n       [0, 1],",
            "  Bd: [[1, 0],\n       [0, 2],",
        ),
    );
    let sc = scenario_on(
        dir.path(),
        "o.yaml",
        &other.display().to_string(),
        &format!("duration: 5\n{NOISE}"),
    );
    let published = repo("designs/paper-published.observer.yaml");
    refused(
        &[
            "evaluate",
            "--scenario",
            &sc,
            "--observer",
            &published,
            "--runs",
            "1",
        ],
        &[
            "paper-published.observer.yaml",
            "Bd[2][2]",
            "designed for 1",
            "this plant has 2",
        ],
    );
}

#[test]
fn huge_numbers_are_caught_at_validation() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(
        dir.path(),
        "p.yaml",
        &SPEC.replace("p: [3.473, 0.193, 0.242]", "p: [1e308, 1e308, 0]"),
    );
    refused(
        &["linearize", p.to_str().unwrap()],
        &["robot.p", "1e308", "NaN"],
    );
    let p = write(
        dir.path(),
        "bd.yaml",
        &SPEC.replace("  Bd: [[1, 0],", "  Bd: [[1e308, 0],"),
    );
    for cmd in ["analyze", "design"] {
        let mut args = vec![cmd, p.to_str().unwrap()];
        if cmd == "design" {
            args.extend(["-o", "/dev/null", "--method", "qp"]);
        }
        refused(&args, &["structure.Bd", "too large", "overflow"]);
    }
}

#[test]
fn analyze_does_not_depend_on_units_and_flags_weak_answers() {
    let dir = tempfile::tempdir().unwrap();
    let yaml = |spec: &Path| -> serde_yaml::Value {
        let out = run(&["analyze", spec.to_str().unwrap(), "--format", "yaml"]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_yaml::from_slice(&out.stdout).unwrap()
    };
    let base = yaml(&PathBuf::from(repo("designs/manipulator-2dof.yaml")));
    for scale in ["1e10", "1e20", "1e-12"] {
        let p = write(
            dir.path(),
            "scaled.yaml",
            &SPEC.replace(
                "  Bd: [[1, 0],\n       [0, 1],",
                &format!("  Bd: [[{scale}, 0],\n       [0, {scale}],"),
            ),
        );
        let v = yaml(&p);
        for key in [
            "detectable",
            "isolable",
            "base_rank",
            "rank_with_all_faults",
            "visible_under_17_21",
        ] {
            assert_eq!(v[key], base[key], "{key} with Bd x {scale}");
        }
    }
    // B_d along the torques under zoh: every pair is "isolable", two of them
    // only through O(dt^2) terms. Said so, with the margin.
    let zoh = write(
        dir.path(),
        "zoh.yaml",
        &SPEC
            .replace("discretization: euler", "discretization: zoh")
            .replace(
                "  Bd: [[1, 0],\n       [0, 1],\n       [0, 0],\n       [0, 0]]",
                "  Bd: [[0, 0],\n       [0, 0],\n       [1, 0],\n       [0, 1]]",
            ),
    );
    let v = yaml(&zoh);
    let weak: Vec<&str> = v["weak"]
        .as_sequence()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap())
        .collect();
    assert_eq!(weak.len(), 2, "{weak:?}");
    assert!(
        weak[0].starts_with("(f1, f3) isolable with margin"),
        "{weak:?}"
    );
    assert!(v["isolable_margin"][0][2].as_f64().unwrap() < 1e-4);
    assert!(v["isolable_margin"][0][1].as_f64().unwrap() > 0.1);
    let text = run(&["analyze", zoh.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&text.stdout).contains("useless against noise"));
}

#[test]
fn failed_multi_file_outputs_leave_the_old_files() {
    let dir = tempfile::tempdir().unwrap();
    // A second scenario that diverges on its first calibration run.
    let hot = write(
        dir.path(),
        "hot.yaml",
        &SPEC.replace("kp: [100, 80]", "kp: [1e6, 1e6]"),
    );
    let late = scenario_on(
        dir.path(),
        "late.yaml",
        &hot.display().to_string(),
        &format!("duration: 20\n{NOISE}truth: linear\n"),
    );
    let csv = dir.path().join("csv");
    std::fs::create_dir(&csv).unwrap();
    let old = csv.join("ekf__paper.csv");
    std::fs::write(&old, "old").unwrap();
    let out_file = dir.path().join("out.yaml");
    std::fs::write(&out_file, "old").unwrap();
    let paper = repo("designs/scenarios/paper.yaml");
    let out = run(&[
        "evaluate",
        "--scenario",
        &paper,
        &late,
        "--ekf",
        "--runs",
        "2",
        "--stats-runs",
        "1",
        "--calibration-hours",
        "0.01",
        "--min-runs",
        "3",
        "--held-out-hours",
        "0.01",
        "--signature-runs",
        "1",
        "--test",
        "glr",
        "--csv-dir",
        csv.to_str().unwrap(),
        "-o",
        out_file.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("scenario `late` calibration run 0: simulation diverged"),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&old).unwrap(), "old");
    assert_eq!(std::fs::read_to_string(&out_file).unwrap(), "old");
    let names: Vec<_> = std::fs::read_dir(&csv)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "no new or temporary file: {names:?}");

    // `report` with one bad scenario writes nothing, not even observers.
    let designs = dir.path().join("designs");
    std::fs::create_dir_all(designs.join("scenarios")).unwrap();
    for f in ["manipulator-2dof.yaml", "paper-published.observer.yaml"] {
        std::fs::copy(repo(&format!("designs/{f}")), designs.join(f)).unwrap();
    }
    std::fs::copy(
        repo("designs/scenarios/paper.yaml"),
        designs.join("scenarios/paper.yaml"),
    )
    .unwrap();
    write(
        &designs.join("scenarios"),
        "bad.yaml",
        "spec: ../manipulator-2dof.yaml\nduration: 5\n",
    );
    let out_dir = dir.path().join("report");
    let out = run(&[
        "report",
        "--designs",
        designs.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
        "--quick",
        "--quiet",
    ]);
    assert_fails(&out, &["bad.yaml", "missing field"]);
    assert!(!out_dir.exists(), "nothing written");
}

#[test]
fn special_files_and_symlinks_are_written_through() {
    let dir = tempfile::tempdir().unwrap();
    let spec = repo("designs/manipulator-2dof.yaml");
    let paper = repo("designs/scenarios/paper.yaml");
    let out = run(&[
        "evaluate",
        "--scenario",
        &paper,
        "--ekf",
        "--runs",
        "1",
        "--stats-runs",
        "1",
        "--calibration-hours",
        "0.01",
        "--min-runs",
        "3",
        "--held-out-hours",
        "0.01",
        "--signature-runs",
        "1",
        "--test",
        "glr",
        "-o",
        "/dev/null",
        "--quiet",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let m = std::fs::metadata("/dev/null").unwrap();
        assert!(
            m.file_type().is_char_device(),
            "/dev/null is still a device"
        );
        let target = dir.path().join("target.yaml");
        std::fs::write(&target, "old").unwrap();
        let link = dir.path().join("link.yaml");
        std::os::unix::fs::symlink("target.yaml", &link).unwrap();
        let out = run(&[
            "design",
            &spec,
            "-o",
            link.to_str().unwrap(),
            "--method",
            "qp",
            "--quiet",
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert!(std::fs::read_to_string(&target).unwrap().contains("F:"));
    }
}

#[test]
fn a_closed_stdout_ends_quietly() {
    let mut child = Command::new(env!("CARGO_BIN_EXE_uio-fdi"))
        .args(["analyze", &repo("designs/manipulator-2dof.yaml")])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Close the reading end before the command gets to write.
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(0));
    assert!(
        out.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn messages_say_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let paper = repo("designs/scenarios/paper.yaml");
    let spec = repo("designs/manipulator-2dof.yaml");
    // Negative numbers reach the range check.
    refused(
        &["evaluate", "--scenario", &paper, "--ekf", "--t-beta", "-1"],
        &["t_beta must be positive, got -1"],
    );
    refused(
        &["evaluate", "--scenario", &paper, "--ekf", "--settle", "-1"],
        &["settle must be in [0"],
    );
    // --hard with analytic is refused, not ignored.
    refused(
        &[
            "design",
            &spec,
            "-o",
            "/dev/null",
            "--method",
            "analytic",
            "--hard",
            "none",
        ],
        &["--hard", "does not apply to method analytic"],
    );
    // The kinematic method: no --hard, one pole per joint, each in [0, 1).
    let torque = repo("designs/manipulator-2dof-torque.yaml");
    for (extra, needles) in [
        (
            &["--hard", "none"][..],
            &["--hard", "does not apply to method kinematic"][..],
        ),
        // The torque spec's design.poles are four, for analytic.
        (
            &[][..],
            &["design.poles", "one pole per joint (2), got 4", "--poles"][..],
        ),
        (
            &["--poles", "0.9,1.0"][..],
            &["design.poles", "1 is not in [0, 1)"][..],
        ),
        (
            &["--poles", "0.9,0.9,0.9"][..],
            &["one pole per joint (2), got 3"][..],
        ),
    ] {
        let mut a = vec![
            "design",
            &torque,
            "-o",
            "/dev/null",
            "--method",
            "kinematic",
        ];
        a.extend_from_slice(extra);
        refused(&a, needles);
    }
    // One weight given: the others keep their defaults.
    let p = write(
        dir.path(),
        "w.yaml",
        &format!("{SPEC}design:\n  weights: {{w1: 50}}\n"),
    );
    let out = run(&["analyze", p.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The equal-budget comparison is reproducible from the command line.
    let obs = dir.path().join("g.observer.yaml");
    let out = run(&[
        "design",
        &spec,
        "-o",
        obs.to_str().unwrap(),
        "--method",
        "ga",
        "--hard",
        "none",
        "--stall-generations",
        "60",
    ]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("1833 evaluations"));
}

#[test]
fn the_paper_ekf_residual_is_the_state_error() {
    let dir = tempfile::tempdir().unwrap();
    let spec = write(
        dir.path(),
        "spec.yaml",
        &format!("{SPEC}ekf:\n  residual: state_error\n"),
    );
    let sc = scenario_on(
        dir.path(),
        "s.yaml",
        &spec.display().to_string(),
        &format!("duration: 10\n{NOISE}"),
    );
    let out = run(&[
        "evaluate",
        "--scenario",
        &sc,
        "--ekf",
        "--runs",
        "1",
        "--stats-runs",
        "1",
        "--calibration-hours",
        "0.01",
        "--min-runs",
        "3",
        "--held-out-hours",
        "0.01",
        "--signature-runs",
        "1",
        "--test",
        "glr",
        "--format",
        "yaml",
        "--quiet",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_yaml::Value = serde_yaml::from_slice(&out.stdout).unwrap();
    assert_eq!(
        v["results"][0]["kinds"][0].as_str(),
        Some("EKF with the state_error residual")
    );
}

#[test]
fn a_true_robot_that_is_no_robot_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    for (body, needles) in [
        (
            "truth_scale: {p: -1}\n",
            &["truth_scale.p", "positive", "-1"][..],
        ),
        ("truth_scale: {p: 0}\n", &["truth_scale.p", "positive"]),
        (
            "truth_scale: {fs: -0.5}\n",
            &["truth_scale.fs", "non-negative"],
        ),
        ("truth_scale: {fd: .nan}\n", &["truth_scale.fd"]),
        ("truth_scale: {mass: 2}\n", &["unknown field", "mass"]),
        (
            "truth: linear\ntruth_scale: {p: 1.2}\n",
            &["truth_scale", "truth: linear"],
        ),
        (
            "reference: {amplitude: .inf, omega: 1}\n",
            &["reference.amplitude"],
        ),
        ("reference: {amplitude: 1}\n", &["reference", "omega"]),
    ] {
        let sc = scenario(dir.path(), &format!("duration: 1\n{NOISE}{body}"));
        refused(&strs(&simulate_args(&sc)), needles);
    }
}

#[test]
fn compensation_settings_and_files_are_checked() {
    let dir = tempfile::tempdir().unwrap();
    for (text, needles) in [
        (
            format!("{SPEC}\ncompensation: {{substeps: 0}}\n"),
            &["compensation.substeps", "between 1 and"][..],
        ),
        (
            format!("{SPEC}\ncompensation: {{substeps: 1e12}}\n"),
            &["compensation"],
        ),
        (
            format!("{SPEC}\ncompensation: {{order: 2}}\n"),
            &["unknown field", "order"],
        ),
    ] {
        let p = write(dir.path(), "c.yaml", &text);
        refused(&["linearize", p.to_str().unwrap()], needles);
    }
    let obs = std::fs::read_to_string(repo("designs/observers/hybrid.observer.yaml")).unwrap();
    let p = write(
        dir.path(),
        "o.yaml",
        &format!("{obs}\ncompensation: quadratic\n"),
    );
    refused(
        &[
            "evaluate",
            "--scenario",
            &repo("designs/scenarios/paper.yaml"),
            "--observer",
            p.to_str().unwrap(),
            "--runs",
            "1",
        ],
        &["compensation", "quadratic"],
    );
}

#[test]
fn channel_tests_and_ekf_settings_are_checked() {
    let dir = tempfile::tempdir().unwrap();
    let paper = repo("designs/scenarios/paper.yaml");
    let obs = repo("designs/paper-published.observer.yaml");
    let out = dir.path().join("d.detector.yaml");
    let out = out.to_str().unwrap();
    let args = |extra: &[&str]| -> Vec<String> {
        let base = [
            "calibrate",
            "--scenario",
            &paper,
            "--observer",
            &obs,
            "--calibration-hours",
            "0.1",
            "-o",
            out,
        ];
        base.iter().chain(extra).map(|a| a.to_string()).collect()
    };
    let calibrate = |extra: &[&str], needles: &[&str]| refused(&strs(&args(extra)), needles);
    calibrate(
        &["--channel-test", "5=cusum"],
        &["channel 5 does not exist", "r1..r4"],
    );
    calibrate(
        &["--channel-test", "1,1=cusum"],
        &["channel 1 is given more than one test"],
    );
    calibrate(&["--channel-test", "1=fixed"], &["must be cusum or glr"]);
    // The hypothesis fit's onsets and reference.
    calibrate(
        &["--max-onset-lag", "10000000"],
        &["isolation.max_onset_lag", "100000", "10000000"],
    );
    calibrate(
        &["--isolation-reference-length", "0"],
        &["isolation.reference_length", "got 0"],
    );
    calibrate(
        &["--isolation-reference", "bogus"],
        &["--isolation-reference", "`level`, `trend`, `extrapolated`"],
    );
    calibrate(
        &["--isolation-reference", "drift"],
        &["isolation.reference: drift is a detection reference"],
    );
    // The drift reference's bound and weight.
    calibrate(
        &["--test", "glr", "--reference", "drift", "--max-drift=-1"],
        &["glr.max_drift must be a non-negative number", "got -1"],
    );
    calibrate(
        &[
            "--test",
            "glr",
            "--reference",
            "level",
            "--max-drift",
            "0.01",
        ],
        &["glr.max_drift needs reference: drift", "level"],
    );
    calibrate(
        &[
            "--test",
            "glr",
            "--reference",
            "drift",
            "--drift-weight",
            "0.5",
        ],
        &["glr.drift_weight must be between 1 and 1e6", "got 0.5"],
    );
    calibrate(
        &["--channel-test", "x=cusum"],
        &["`x` is not a channel number"],
    );
    calibrate(
        &["--channel-test", "3-1=cusum"],
        &["not a range of channels"],
    );
    calibrate(
        &["--channel-test", "1=cusum:trend"],
        &["only glr takes a reference"],
    );
    calibrate(
        &["--channel-test", "1=glr:wavy"],
        &["unknown reference `wavy`"],
    );
    calibrate(
        &["--test", "adaptive", "--channel-test", "1=cusum"],
        &["need a cusum or glr main test"],
    );
    calibrate(&["--ekf-process-noise", "1,2,3,4"], &["--ekf"]);
    calibrate(
        &["--ekf", "--ekf-process-noise", "1,2,3"],
        &["needs 4 variances", "got 3"],
    );
    calibrate(
        &["--ekf", "--ekf-process-noise=-1,0,0,0"],
        &["ekf.process_noise must be non-negative"],
    );
    calibrate(
        &["--ekf", "--ekf-substeps", "0"],
        &["--ekf-substeps", "ekf.substeps must be between 1 and"],
    );
    // A detector file whose channel tests do not fit its residuals.
    let ok = run(&strs(&args(&["--channel-test", "3,4=cusum", "-q"])));
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    let text = std::fs::read_to_string(out).unwrap();
    assert!(text.contains("channels: [3, 4]"), "{text}");
    let bad = write(
        dir.path(),
        "bad.detector.yaml",
        &text.replace("channels: [3, 4]", "channels: [3, 9]"),
    );
    refused(
        &[
            "evaluate",
            "--scenario",
            &paper,
            "--detector",
            bad.to_str().unwrap(),
            "--runs",
            "1",
        ],
        &["bad.detector.yaml", "channel 9 does not exist"],
    );
}

#[test]
fn momentum_records_in_detector_files_are_checked() {
    // A detector of the momentum observer with online estimation, saved,
    // then edited: a negative friction, an inertia that is not positive
    // definite, a zero gain, a verify without accommodation, a bound with
    // a coefficient too many or none fitted are each named.
    let dir = tempfile::tempdir().unwrap();
    let paper = common::repo("designs/scenarios/paper.yaml");
    let out = dir.path().join("m.detector.yaml");
    assert_ok(run(&[
        "calibrate",
        "--scenario",
        &paper,
        "--momentum",
        "--momentum-adapt",
        "--momentum-bound",
        "--test",
        "cusum",
        "--false-alarm-rate",
        "60",
        "--calibration-hours",
        "0.05",
        "--held-out-hours",
        "0.05",
        "--stats-runs",
        "2",
        "--signature-runs",
        "1",
        "-q",
        "-o",
        out.to_str().unwrap(),
    ]));
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.contains("kind: momentum"), "{text}");
    for (from, to, want) in [
        ("fd: [1.3, 0.88]", "fd: [-1.3, 0.88]", "generators[0].fd"),
        (
            "p: [3.473, 0.193, 0.242]",
            "p: [3.473, 0.193, 2.0]",
            "generators[0].p",
        ),
        ("gain: 2.0", "gain: 0.0", "momentum.gain"),
        (
            "accommodate: false",
            "accommodate: false\n  verify: true",
            "isolation.verify",
        ),
        (
            "accommodate: false",
            "accommodate: false\n  model_weight: 0.0",
            "isolation.model_weight",
        ),
        (
            "vel: [",
            "vel: [0.5, ",
            "momentum.bound.vel needs one value per joint",
        ),
    ] {
        assert!(text.contains(from), "{from} in {text}");
        let bad = write(dir.path(), "bad.detector.yaml", &text.replacen(from, to, 1));
        refused(
            &["detect", bad.to_str().unwrap(), "--csv", "none.csv"],
            &["bad.detector.yaml", want],
        );
    }
    // The bound's coefficients removed: a file carries a fitted bound.
    let unfitted: String = text
        .lines()
        .filter(|l| {
            !["c: [", "acc: [", "vel: ["]
                .iter()
                .any(|k| l.trim_start().starts_with(k))
        })
        .map(|l| {
            if l.trim() == "bound:" {
                format!("{l} {{}}\n")
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    assert!(unfitted.contains("bound: {}"), "{unfitted}");
    let bad = write(dir.path(), "bad.detector.yaml", &unfitted);
    refused(
        &["detect", bad.to_str().unwrap(), "--csv", "none.csv"],
        &["bad.detector.yaml", "settings.bound", "has no coefficients"],
    );
    // The file as calibrated runs on a recorded log.
    let csv = dir.path().join("run.csv");
    assert_ok(run(&["simulate", &paper, "--csv", csv.to_str().unwrap()]));
    let det = assert_ok(run(&[
        "detect",
        out.to_str().unwrap(),
        "--csv",
        csv.to_str().unwrap(),
    ]));
    let alarms = String::from_utf8_lossy(&det.stdout);
    assert!(
        alarms.starts_with("start,end,sensor,size,diagnosis"),
        "{alarms}"
    );
}
