//! The binary, driven as a user would: good runs and every kind of bad input.

mod common;
use common::{assert_fails, run};
use std::path::{Path, PathBuf};

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

const SPEC: &str = include_str!("../designs/manipulator-2dof.yaml");

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// A scenario in `dir` pointing at the shipped spec, with `extra` appended.
fn scenario(dir: &Path, body: &str) -> PathBuf {
    let spec = repo("designs/manipulator-2dof.yaml");
    write(dir, "s.yaml", &format!("spec: {}\n{body}", spec.display()))
}

const OK_BODY: &str = "duration: 1.0\nseed: 1\nnoise_variance: [0.01, 0.01, 0.01, 0.01]\n";

#[test]
fn help_on_every_command() {
    for args in [
        &["--help"][..],
        &["linearize", "--help"],
        &["simulate", "--help"],
    ] {
        let out = run(args);
        assert!(out.status.success());
        assert!(String::from_utf8_lossy(&out.stdout).contains("Usage"));
    }
}

#[test]
fn linearize_prints_the_model() {
    let out = run(&[
        "linearize",
        repo("designs/manipulator-2dof.yaml").to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let v: serde_yaml::Value = serde_yaml::from_slice(&out.stdout).unwrap();
    for key in ["Ac", "Bc", "A", "B", "C", "dt", "discretization"] {
        assert!(v.get(key).is_some(), "missing {key}");
    }
    assert_eq!(
        v["A"][2][2].as_f64().unwrap(),
        1.0 - 0.01 * 0.4367458344647993
    );
    assert_eq!(v["discretization"].as_str(), Some("euler"));
}

#[test]
fn simulate_writes_the_csv() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("out.csv");
    let out = run(&[
        "simulate",
        repo("designs/scenarios/paper.yaml").to_str().unwrap(),
        "--csv",
        csv.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("t,q1,q2,dq1,dq2,y1,y2,y3,y4,u1,u2,f1,f2,f3,f4,d1,d2")
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 10_001);
    assert!(rows.iter().all(|r| r.len() == 17));
    let last = rows.last().unwrap();
    assert_eq!(last[0], 100.0);
    assert_eq!(&last[11..15], &[0.2, 0.1, 0.25, 0.35]);
    // Only the CSV is left in the folder: no temporary file.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn missing_file_names_the_path() {
    assert_fails(
        &run(&["linearize", "no/such/spec.yaml"]),
        &["no/such/spec.yaml", "cannot read"],
    );
    let dir = tempfile::tempdir().unwrap();
    let sc = write(
        dir.path(),
        "s.yaml",
        &format!("spec: missing.yaml\n{OK_BODY}"),
    );
    let csv = dir.path().join("o.csv");
    assert_fails(
        &run(&[
            "simulate",
            sc.to_str().unwrap(),
            "--csv",
            csv.to_str().unwrap(),
        ]),
        &["missing.yaml"],
    );
    assert!(!csv.exists(), "nothing is written on failure");
}

#[test]
fn malformed_yaml_gives_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "bad.yaml", "robot:\n  p: [3.4, 0.1\n  fd: ]\n");
    assert_fails(
        &run(&["linearize", p.to_str().unwrap()]),
        &["bad.yaml", "line", "column"],
    );
}

#[test]
fn unknown_field_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(
        dir.path(),
        "x.yaml",
        &SPEC.replace("  omega: 1.75", "  omega: 1.75\n  phase: 0.3"),
    );
    assert_fails(
        &run(&["linearize", p.to_str().unwrap()]),
        &["unknown field `phase`", "line"],
    );
    let sc = scenario(dir.path(), &format!("{OK_BODY}noise: 3\n"));
    assert_fails(
        &run(&["simulate", sc.to_str().unwrap(), "--csv", "/dev/null"]),
        &["unknown field `noise`"],
    );
}

#[test]
fn wrong_matrix_shape_names_matrix_and_shapes() {
    let dir = tempfile::tempdir().unwrap();
    let bad = SPEC.replace(
        "  Bd: [[1, 0],\n       [0, 1],\n       [0, 0],\n       [0, 0]]",
        "  Bd: [[1, 0],\n       [0, 1],\n       [0, 0]]",
    );
    assert_ne!(bad, SPEC);
    let p = write(dir.path(), "x.yaml", &bad);
    assert_fails(
        &run(&["linearize", p.to_str().unwrap()]),
        &["structure.Bd", "3x2", "4x2"],
    );
    let dd = "  Dd: [[0, 0],\n       [0, 0],\n       [0, 0],\n       [0, 0]]";
    assert!(SPEC.contains(dd));
    let bad = SPEC.replace(dd, "  Dd: [[0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]]");
    let p = write(dir.path(), "y.yaml", &bad);
    assert_fails(
        &run(&["linearize", p.to_str().unwrap()]),
        &["structure.Dd", "4x3", "4x2"],
    );
}

#[test]
fn negative_variance_is_rejected() {
    let dir = tempfile::tempdir().unwrap();
    let sc = scenario(
        dir.path(),
        "duration: 1.0\nseed: 1\nnoise_variance: [0.01, -0.01, 0.01, 0.01]\n",
    );
    assert_fails(
        &run(&["simulate", sc.to_str().unwrap(), "--csv", "/dev/null"]),
        &["noise_variance[1]", "negative"],
    );
}

#[test]
fn fault_on_sensor_7_is_rejected() {
    let dir = tempfile::tempdir().unwrap();
    let sc = scenario(
        dir.path(),
        &format!("{OK_BODY}faults:\n  - {{sensor: 7, magnitude: 0.2, start: 0.5}}\n"),
    );
    assert_fails(
        &run(&["simulate", sc.to_str().unwrap(), "--csv", "/dev/null"]),
        &["faults[0].sensor", "got 7"],
    );
}

#[test]
fn nan_and_infinite_numbers_are_rejected() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(dir.path(), "x.yaml", &SPEC.replace("dt: 0.01", "dt: .nan"));
    assert_fails(
        &run(&["linearize", p.to_str().unwrap()]),
        &["sampling.dt", "finite"],
    );
    let p = write(
        dir.path(),
        "y.yaml",
        &SPEC.replace("kp: [100, 80]", "kp: [100, .inf]"),
    );
    assert_fails(
        &run(&["linearize", p.to_str().unwrap()]),
        &["controller.kp[1]", "finite"],
    );
    let p = write(
        dir.path(),
        "z.yaml",
        &SPEC.replace("  Bd: [[1, 0],", "  Bd: [[1, .nan],"),
    );
    assert_fails(
        &run(&["linearize", p.to_str().unwrap()]),
        &["structure.Bd[1][2]", "finite"],
    );
    let sc = scenario(
        dir.path(),
        &format!("{OK_BODY}faults:\n  - {{sensor: 1, magnitude: .inf, start: 0.5}}\n"),
    );
    assert_fails(
        &run(&["simulate", sc.to_str().unwrap(), "--csv", "/dev/null"]),
        &["faults[0].magnitude", "finite"],
    );
}

#[test]
fn duration_shorter_than_dt_is_rejected() {
    let dir = tempfile::tempdir().unwrap();
    let sc = scenario(
        dir.path(),
        "duration: 0.005\nseed: 1\nnoise_variance: [0.01, 0.01, 0.01, 0.01]\n",
    );
    assert_fails(
        &run(&["simulate", sc.to_str().unwrap(), "--csv", "/dev/null"]),
        &["duration", "shorter", "dt = 0.01"],
    );
}

#[test]
fn other_bad_values_are_located() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(
        dir.path(),
        "x.yaml",
        &SPEC.replace("discretization: euler", "discretization: tustin"),
    );
    assert_fails(
        &run(&["linearize", p.to_str().unwrap()]),
        &["unknown variant `tustin`"],
    );
    let p = write(
        dir.path(),
        "y.yaml",
        &SPEC.replace("p: [3.473, 0.193, 0.242]", "p: [0.1, 0.193, 0.242]"),
    );
    assert_fails(
        &run(&["linearize", p.to_str().unwrap()]),
        &["robot.p", "positive definite"],
    );
    let sc = scenario(
        dir.path(),
        &format!("{OK_BODY}faults:\n  - {{sensor: 1, magnitude: 0.2, start: 0.5, shape: ramp}}\n"),
    );
    assert_fails(
        &run(&["simulate", sc.to_str().unwrap(), "--csv", "/dev/null"]),
        &["faults[0]", "rise_time"],
    );
    let sc = scenario(
        dir.path(),
        &format!("{OK_BODY}disturbances:\n  - {{channel: 3, magnitude: 0.2, start: 0.5}}\n"),
    );
    assert_fails(
        &run(&["simulate", sc.to_str().unwrap(), "--csv", "/dev/null"]),
        &["disturbances[0].channel"],
    );
}

#[test]
fn bad_flags_are_usage_errors() {
    let out = run(&["simulate", "x.yaml", "--csv"]);
    assert_eq!(out.status.code(), Some(2));
    let out = run(&["frobnicate"]);
    assert_eq!(out.status.code(), Some(2));
    let out = run(&["simulate", "x.yaml", "--csv", "o.csv", "--run", "-3"]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn outputs_that_cannot_be_written_are_refused_before_the_work() {
    // Each would run minutes of simulation before writing; each is refused
    // first, with exit 2, naming the path, and writes nothing.
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("plain.txt");
    std::fs::write(&file, "keep").unwrap();
    let f = file.display().to_string();
    let d = dir.path().display().to_string();
    let d = d.trim_end_matches('/').to_string();
    let under = file.join("x.yaml").display().to_string();
    let paper = common::repo("designs/scenarios/paper.yaml");
    let hybrid = common::repo("designs/observers/hybrid.observer.yaml");
    let cases: [(Vec<&str>, [&str; 2]); 4] = [
        (
            vec!["report", "--quick", "--out", &f, "-q"],
            [&f, "is not a folder"],
        ),
        (
            vec![
                "calibrate",
                "--scenario",
                &paper,
                "--observer",
                &hybrid,
                "-o",
                &d,
            ],
            [&d, "is a folder"],
        ),
        (
            vec!["evaluate", "--scenario", &paper, "--ekf", "--csv-dir", &f],
            [&f, "is not a folder"],
        ),
        (
            vec!["evaluate", "--scenario", &paper, "--ekf", "-o", &under],
            [&under, "is a file, not a folder"],
        ),
    ];
    for (args, needles) in cases {
        assert_fails(&run(&args), &needles);
    }
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep");
}

/// `detect --follow` with `input` on stdin: (exit status, stdout, stderr).
fn follow(detector: &str, input: &[u8]) -> (std::process::ExitStatus, String, String) {
    use std::io::Write;
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_uio-fdi"))
        .args(["detect", detector, "--follow"])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(input).unwrap();
    let out = child.wait_with_output().unwrap();
    let text = |b: Vec<u8>| String::from_utf8(b).unwrap();
    (out.status, text(out.stdout), text(out.stderr))
}

#[test]
fn follow_ends_each_episode_on_the_row_detect_writes() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("run.csv").display().to_string();
    common::assert_ok(run(&[
        "simulate",
        &repo("designs/scenarios/paper.yaml").display().to_string(),
        "--csv",
        &csv,
    ]));
    let det = repo("designs/detectors/paper.detector.yaml")
        .display()
        .to_string();
    let batch = common::assert_ok(run(&["detect", &det, "--csv", &csv]));
    let batch = String::from_utf8(batch.stdout).unwrap();
    let (status, streamed, err) = follow(&det, &std::fs::read(&csv).unwrap());
    assert!(status.success(), "{err}");
    // The last row of each start, in order of the starts.
    let mut last: Vec<(String, String)> = Vec::new();
    for line in streamed.lines().skip(1) {
        let start = line.split(',').next().unwrap().to_string();
        match last.iter_mut().find(|(s, _)| *s == start) {
            Some(entry) => entry.1 = line.to_string(),
            None => last.push((start, line.to_string())),
        }
    }
    let rows: Vec<&str> = batch.lines().collect();
    assert_eq!(streamed.lines().next(), rows.first().copied());
    assert!(last.len() >= 4, "{streamed}");
    assert_eq!(
        last.iter().map(|(_, l)| l.as_str()).collect::<Vec<_>>(),
        rows[1..]
    );
    // Each episode was written when raised, before its diagnosis.
    assert!(
        last.iter()
            .all(|(s, _)| streamed.contains(&format!("{s},,,,,"))),
        "{streamed}"
    );
}

#[test]
fn a_broken_stream_is_refused_naming_the_line() {
    let det = repo("designs/detectors/paper.detector.yaml")
        .display()
        .to_string();
    let good = "t,y1,y2,y3,y4,u1,u2\n0,0,0,0,0,0,0\n0.01,0,0,0,0,0,0\n";
    for (tail, needle) in [
        ("0.02,0,0,x,0,0,0\n", "line 4, column y3"),
        ("0.05,0,0,0,0,0,0\n", "line 4, column t"),
        ("0.02,0,0,0,0,0\n", "line 4"),
        ("0.02,0,0,NaN,0,0,0\n", "must be finite"),
    ] {
        let (status, _, err) = follow(&det, format!("{good}{tail}").as_bytes());
        assert_eq!(status.code(), Some(2), "{err}");
        assert!(
            err.contains("<stdin>") && err.contains(needle),
            "{needle}: {err}"
        );
    }
    let (status, _, err) = follow(&det, b"");
    assert_eq!(status.code(), Some(2));
    assert!(err.contains("header"), "{err}");
    let (status, out, _) = follow(&det, good.as_bytes());
    assert!(status.success());
    assert_eq!(
        out, "start,end,sensor,size,diagnosis,channels\n",
        "a closed input ends it cleanly"
    );
}

#[test]
fn follow_reads_a_file_as_it_grows() {
    use std::io::Write;
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("run.csv");
    let sc = repo("designs/scenarios/paper.yaml").display().to_string();
    let full = dir.path().join("full.csv").display().to_string();
    common::assert_ok(run(&["simulate", &sc, "--csv", &full]));
    let det = repo("designs/detectors/paper.detector.yaml")
        .display()
        .to_string();
    let text = std::fs::read_to_string(&full).unwrap();
    // The first half is there when it starts; the rest comes in pieces, a
    // piece cut mid-line, while it follows.
    let half = text.len() / 2;
    std::fs::write(&csv, &text[..half]).unwrap();
    let follow_file = || {
        std::process::Command::new(env!("CARGO_BIN_EXE_uio-fdi"))
            .args(["detect", &det, "--follow", "--csv"])
            .arg(&csv)
            .args(["--idle-timeout", "5"])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    let child = follow_file();
    let mut f = std::fs::OpenOptions::new().append(true).open(&csv).unwrap();
    for piece in text.as_bytes()[half..].chunks(text.len() / 7) {
        std::thread::sleep(std::time::Duration::from_millis(50));
        f.write_all(piece).unwrap();
        f.flush().unwrap();
    }
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (_, streamed, _) = follow(&det, text.as_bytes());
    assert_eq!(String::from_utf8(out.stdout).unwrap(), streamed);
    // A file that shrinks under it is an error, not a restart.
    // (The idle timeout bounds the test: a stall of 5 s between two
    // appends would end the follow early.)
    std::fs::write(&csv, &text[..half]).unwrap();
    let child = follow_file();
    // Once it has read the header (and written its own), cut the file.
    let mut child = child;
    let mut stdout = std::io::BufReader::new(child.stdout.take().unwrap());
    let mut header = String::new();
    std::io::BufRead::read_line(&mut stdout, &mut header).unwrap();
    assert!(header.starts_with("start,end"), "{header}");
    std::fs::write(&csv, "t\n").unwrap();
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("shrank"), "{err}");
}
