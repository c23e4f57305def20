//! ROS 2 bags in: the fixtures of `tests/fixtures/bags/` were written by
//! an independent implementation, the Python `rosbags` package
//! (`scripts/bag_fixtures.py`), from the samples kept beside them as CSV.
//! Calibrating and detecting on the bags must give what the same samples
//! give as CSV, alarm for alarm; every broken bag exits 2 naming the
//! topic, the time and the field.

mod common;

use common::{assert_fails, assert_ok, repo, run};

const JOINTS: &str = "--joints=joint1,joint2";

fn bag(name: &str) -> String {
    repo(&format!("tests/fixtures/bags/{name}"))
}

fn stdout(out: std::process::Output) -> String {
    String::from_utf8(assert_ok(out).stdout).unwrap()
}

/// The rows of `detect --bag`, without their `run` column, and its runs.
fn rows_and_runs(csv: &str) -> (Vec<String>, Vec<String>) {
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some("run,start,end,sensor,size,diagnosis,channels")
    );
    lines
        .map(|l| {
            let (run, rest) = l.split_once(',').unwrap();
            (rest.to_string(), run.to_string())
        })
        .unzip()
}

/// The rows of `detect --csv` on each piece, in order.
fn csv_rows(detector: &str, pieces: &[&str]) -> Vec<String> {
    let mut rows = Vec::new();
    for p in pieces {
        let out = stdout(run(&["detect", detector, "--csv", &bag(p)]));
        rows.extend(out.lines().skip(1).map(str::to_string));
    }
    rows
}

/// A detector file's text without the lines that name its source.
fn without_provenance(path: &std::path::Path) -> String {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| !l.starts_with("name:") && !l.trim_start().starts_with("source:"))
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn bags_give_the_alarms_their_samples_give_as_csv() {
    let dir = tempfile::tempdir().unwrap();
    let spec = repo("designs/manipulator-2dof.yaml");
    let calibrate = |input: &[&str], out: &str| {
        let out = dir.path().join(out);
        let mut args = vec![
            "calibrate",
            "--spec",
            &spec,
            "--ekf",
            "--noise-variance=0.01,0.01,0.01,0.01",
            "--block-seconds",
            "2",
            "--signature-runs",
            "1",
            "--false-alarm-rate",
            "60",
            "-q",
            "-o",
        ];
        let o = out.display().to_string();
        args.push(&o);
        args.extend(input);
        assert_ok(run(&args));
        out
    };
    let csv_detector = calibrate(&["--csv", &bag("free.csv")], "csv.detector.yaml");
    let reference = without_provenance(&csv_detector);
    // MCAP and SQLite folders, the files inside them, both clocks.
    let sources = [
        "free-mcap",
        "free-sqlite",
        "free-mcap/free-mcap.mcap",
        "free-sqlite/free-sqlite.db3",
    ];
    for (i, source) in sources.iter().enumerate() {
        for stamps in ["--stamps=header", "--stamps=log"] {
            let b = bag(source);
            let d = calibrate(
                &["--bag", &b, JOINTS, stamps],
                &format!("b{i}.detector.yaml"),
            );
            assert_eq!(without_provenance(&d), reference, "{source} {stamps}");
        }
    }
    // The faulty run lost 5 samples at 5 s: two runs, the same rows as the
    // two CSV pieces (the q1 step at 12 s, found and named).
    let det = csv_detector.display().to_string();
    let expected = csv_rows(&det, &["faulty-1.csv", "faulty-2.csv"]);
    assert!(
        expected
            .iter()
            .any(|r| r.starts_with("12.") && r.contains(",1,")),
        "{expected:?}"
    );
    for source in [
        "faulty-mcap",
        "faulty-sqlite",
        "faulty-mcap/faulty-mcap.mcap",
    ] {
        let out = run(&["detect", &det, "--bag", &bag(source), JOINTS]);
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        assert!(
            err.contains("gap after 4.99 s: 5 sample(s) missing, detector restarted at 5.05 s"),
            "{err}"
        );
        let (rows, runs) = rows_and_runs(&stdout(out));
        assert_eq!(rows, expected, "{source}");
        assert!(runs.iter().all(|r| r == "1"), "{runs:?}");
    }
    // The torques on their own topic, held between commands: the same
    // episodes and the same raw intervals.
    let (commands, commands_csv) = (bag("commands-mcap"), bag("commands.csv"));
    for raw in [&[][..], &["--raw"][..]] {
        let mut args = vec!["detect", &det, "--bag", &commands, JOINTS];
        args.extend(["--command-topic", "/effort_commands"]);
        args.extend(raw);
        let from_bag = stdout(run(&args));
        let mut args = vec!["detect", &det, "--csv", &commands_csv];
        args.extend(raw);
        let from_csv = stdout(run(&args));
        let rows = |t: &str, skip_run: bool| -> Vec<String> {
            t.lines()
                .skip(1)
                .map(|l| match skip_run {
                    true => l.split_once(',').unwrap().1.to_string(),
                    false => l.to_string(),
                })
                .collect()
        };
        assert_eq!(rows(&from_bag, true), rows(&from_csv, false), "{raw:?}");
    }
}

#[test]
fn broken_bags_exit_2_naming_topic_time_and_field() {
    let det = repo("designs/detectors/paper.detector.yaml");
    let cases: &[(&str, &[&str])] = &[
        (
            "broken-jitter.mcap",
            &[
                "/joint_states at 0.40",
                "field time",
                "3.696 ms from the 0.01 s grid",
            ],
        ),
        (
            "broken-backwards",
            &[
                "broken-backwards.db3",
                "/joint_states at 0.29",
                "field time",
                "does not come after",
            ],
        ),
        (
            "broken-missing-joint",
            &["/joint_states at 0.20", "field name", "no joint `joint1`"],
        ),
        (
            "broken-nan",
            &[
                "/joint_states at 0.25",
                "field velocity",
                "NaN for joint `joint2`",
            ],
        ),
        (
            "broken-short-velocity",
            &[
                "/joint_states at 0.60",
                "field velocity",
                "2 values for 3 names",
            ],
        ),
        (
            "broken-type",
            &[
                "/joint_states",
                "std_msgs/msg/Float64MultiArray",
                "not sensor_msgs/msg/JointState",
            ],
        ),
        (
            "broken-cut.mcap",
            &[
                "broken-cut.mcap",
                "MCAP, after message 57 (/joint_states at log time 17660000005",
                "ended in the middle of a record",
            ],
        ),
        ("nothere", &["cannot read", "nothere"]),
        ("free.csv", &["free.csv", "neither a rosbag2 folder"]),
        ("", &["metadata.yaml", "is missing"]),
    ];
    for (name, needles) in cases {
        assert_fails(
            &run(&["detect", &det, "--bag", &bag(name), JOINTS]),
            needles,
        );
    }
    let free = bag("free-mcap");
    let flags: &[(&[&str], &[&str])] = &[
        (
            &["--joints=joint1,jointX"],
            &["field name", "no joint `jointX`", "joint2, gripper, joint1"],
        ),
        (
            &["--joints=joint1"],
            &["1 joints give 2 measurements", "reads 4 and 2"],
        ),
        (&["--joints=joint1,joint1"], &["--joints", "named twice"]),
        (&[], &["--joints", "name the joints"]),
        (&[JOINTS, "--topic=/js"], &["/js", "no message in the bag"]),
        (
            &[JOINTS, "--command-topic=/nope"],
            &["/nope", "no message in the bag"],
        ),
        (
            &[JOINTS, "--bag-tolerance=0.6"],
            &["--bag-tolerance", "(0, 0.5]"],
        ),
        (&[JOINTS, "--stamps=wall"], &["--stamps"]),
    ];
    for (extra, needles) in flags {
        let mut args = vec!["detect", &det, "--bag", &free];
        args.extend(*extra);
        assert_fails(&run(&args), needles);
    }
    // Files that are not what their names say, and metadata that is wrong.
    let dir = tempfile::tempdir().unwrap();
    let at = |p: &str| dir.path().join(p).display().to_string();
    std::fs::write(at("x.db3"), "hello").unwrap();
    std::fs::write(at("x.mcap"), "hello").unwrap();
    assert_fails(
        &run(&["detect", &det, "--bag", &at("x.db3"), JOINTS]),
        &["x.db3", "SQLite", "not a database"],
    );
    assert_fails(
        &run(&["detect", &det, "--bag", &at("x.mcap"), JOINTS]),
        &["x.mcap", "MCAP"],
    );
    let meta = [
        (
            "storage_identifier: foo",
            "storage_identifier: `foo`: only mcap and sqlite3",
        ),
        (
            "compression_format: zstd",
            "compression_format: `zstd`: compressed rosbag2 files are not read",
        ),
        ("storage_identifier: mcap", "gone.mcap"),
    ];
    std::fs::create_dir(at("b")).unwrap();
    for (line, needle) in meta {
        let text =
            format!("rosbag2_bagfile_information:\n  {line}\n  relative_file_paths: [gone.mcap]\n");
        std::fs::write(at("b/metadata.yaml"), text).unwrap();
        assert_fails(
            &run(&["detect", &det, "--bag", &at("b"), JOINTS]),
            &[needle],
        );
    }
    // The joint states carry no effort: the torques are on another topic.
    assert_fails(
        &run(&["detect", &det, "--bag", &bag("commands-mcap"), JOINTS]),
        &["/joint_states at 0.000000 s", "field effort", "is empty"],
    );
}

#[test]
fn a_bag_reads_as_the_samples_it_recorded_bit_for_bit() {
    use uio_fdi::bag::{BagSettings, Stamps, read_bag};
    use uio_fdi::logs::Log;
    let csv = |name: &str| Log::read(bag(name).as_ref(), 4, 2, 0.01).unwrap();
    let mut s = BagSettings::for_joints(&["joint1", "joint2"]);
    let cases: &[(&str, &[&str], Option<&str>)] = &[
        ("free-mcap", &["free.csv"], None),
        ("free-sqlite", &["free.csv"], None),
        ("faulty-mcap", &["faulty-1.csv", "faulty-2.csv"], None),
        ("faulty-sqlite", &["faulty-1.csv", "faulty-2.csv"], None),
        ("commands-mcap", &["commands.csv"], Some("/effort_commands")),
    ];
    for stamps in [Stamps::Header, Stamps::Log] {
        s.stamps = stamps;
        for (name, pieces, command) in cases {
            s.command_topic = command.map(str::to_string);
            let b = read_bag(bag(name).as_ref(), &s, 0.01, 4, 2).unwrap();
            assert_eq!(b.segments.len(), pieces.len(), "{name}");
            assert_eq!(b.gaps.len(), pieces.len() - 1);
            for (seg, piece) in b.segments.iter().zip(*pieces) {
                let c = csv(piece);
                assert_eq!(
                    (seg.y.as_slice(), seg.u.as_slice()),
                    (c.y.as_slice(), c.u.as_slice()),
                    "{name}"
                );
                assert!(
                    (seg.t0 - c.t0).abs() < 1e-9,
                    "{name}: {} vs {}",
                    seg.t0,
                    c.t0
                );
            }
            // Stamps jitter by up to 1.8 ms, receive times by 0.6 ms more.
            assert!(
                b.max_jitter > 1e-3 && b.max_jitter < 2.5e-3,
                "{name}: {}",
                b.max_jitter
            );
        }
    }
}

#[test]
fn alarms_go_into_an_mcap_file_in_the_bag_s_time() {
    use uio_fdi::bag::{BagSettings, read_alarms_mcap, read_bag};
    let dir = tempfile::tempdir().unwrap();
    let mcap = dir.path().join("alarms.mcap").display().to_string();
    let det = repo("designs/detectors/paper.detector.yaml");
    let faulty = bag("faulty-mcap");
    let csv = stdout(run(&[
        "detect",
        &det,
        "--bag",
        &faulty,
        JOINTS,
        "--alarms-mcap",
        &mcap,
    ]));
    let (rows, _) = rows_and_runs(&csv);
    let s = BagSettings::for_joints(&["joint1", "joint2"]);
    let start = read_bag(faulty.as_ref(), &s, 0.01, 4, 2).unwrap().start_ns;
    let alarms = read_alarms_mcap(&std::fs::read(&mcap).unwrap()).unwrap();
    // One message when each episode is raised (ERROR), one when it ends (OK).
    assert_eq!(alarms.len(), 2 * rows.len(), "{rows:?}");
    for (row, pair) in rows.iter().zip(alarms.chunks(2)) {
        let f: Vec<&str> = row.split(',').collect();
        let ns = |s: &str| start + (s.parse::<f64>().unwrap() * 1e9).round() as i64;
        let ((t0, raised), (t1, ended)) = (&pair[0], &pair[1]);
        assert_eq!(
            (*t0, raised.level, *t1, ended.level),
            (ns(f[0]), 2, ns(f[1]), 0)
        );
        assert_eq!(raised.message, "sensor fault: joint1 position");
        assert!(raised.values.contains(&("size".into(), f[3].into())));
    }
    // A refused output leaves nothing behind; --alarms-mcap needs a bag.
    let csv_in = bag("faulty-1.csv");
    assert_fails(
        &run(&["detect", &det, "--csv", &csv_in, "--alarms-mcap", &mcap]),
        &["--bag"],
    );
}

#[test]
fn a_urdf_spec_names_the_joints() {
    let dir = tempfile::tempdir().unwrap();
    let spec = dir.path().join("arm.yaml").display().to_string();
    let urdf = repo("designs/robots/paper-2dof.urdf");
    assert_ok(run(&["init", "--urdf", &urdf, "-o", &spec]));
    let det = repo("designs/detectors/paper.detector.yaml");
    let faulty = bag("faulty-mcap");
    let named = stdout(run(&["detect", &det, "--bag", &faulty, JOINTS]));
    let from_spec = stdout(run(&["detect", &det, "--bag", &faulty, "--spec", &spec]));
    assert_eq!(from_spec, named);
    assert!(named.lines().count() > 1, "{named}");
    // A spec without joint names (the paper's closed-form arm) does not.
    let paper = repo("designs/manipulator-2dof.yaml");
    assert_fails(
        &run(&["detect", &det, "--bag", &faulty, "--spec", &paper]),
        &["--joints", "name the joints"],
    );
}
