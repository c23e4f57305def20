//! `uio-fdi init` on real robots' URDFs: the shipped UR5 and Panda specs are
//! what it writes, every command runs on them, and what it cannot hold is
//! refused naming the joint. Also the structure shorthands it writes.

mod common;
use common::{assert_fails, assert_ok, repo, run};
use std::path::Path;
use uio_fdi::model::ChainSelection;
use uio_fdi::spec::DesignSpec;
use uio_fdi::spec::init::{InitSettings, init};

const ARMS: [(&str, Option<&str>); 2] = [("ur5", None), ("panda", Some("panda_hand"))];

fn settings(tip: Option<&str>) -> InitSettings {
    InitSettings {
        selection: ChainSelection {
            tip: tip.map(String::from),
            ..ChainSelection::default()
        },
        ..InitSettings::default()
    }
}

#[test]
fn the_shipped_specs_are_what_init_writes() {
    for (arm, tip) in ARMS {
        let urdf = format!("designs/robots/{arm}.urdf");
        let spec = format!("designs/{arm}.yaml");
        let f = init(urdf.as_ref(), spec.as_ref(), &settings(tip)).unwrap();
        assert_eq!(f.spec.1, std::fs::read_to_string(&spec).unwrap(), "{spec}");
        let scenario = format!("designs/{arm}.scenario.yaml");
        assert_eq!(f.scenario.0, Path::new(&scenario));
        assert_eq!(f.scenario.1, std::fs::read_to_string(&scenario).unwrap());
    }
}

/// The RMS tracking errors `simulate` prints, rad.
fn tracking(stderr: &str) -> Vec<f64> {
    let line = stderr
        .lines()
        .find(|l| l.starts_with("RMS tracking error"))
        .unwrap();
    line.split("joint ")
        .skip(1)
        .map(|p| p.split_whitespace().nth(1).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn every_command_runs_on_the_ur5_and_the_panda() {
    let dir = tempfile::tempdir().unwrap();
    let d = |f: &str| dir.path().join(f).display().to_string();
    for (arm, _) in ARMS {
        let spec = repo(&format!("designs/{arm}.yaml"));
        let scenario = repo(&format!("designs/{arm}.scenario.yaml"));
        assert_ok(run(&["analyze", &spec]));
        let (obs, kin) = (
            d(&format!("{arm}.observer.yaml")),
            d(&format!("{arm}.kin.observer.yaml")),
        );
        assert_ok(run(&["design", &spec, "-q", "-o", &obs]));
        assert_ok(run(&[
            "design",
            &spec,
            "-q",
            "--method",
            "kinematic",
            "-o",
            &kin,
        ]));
        let csv = d(&format!("{arm}.csv"));
        let out = assert_ok(run(&["simulate", &scenario, "--csv", &csv, "--run", "3"]));
        // The PIDs init placed track the reference about the rest pose
        // (the Panda's is far from zero: joint 4 at -1.57 rad).
        let rms = tracking(&String::from_utf8_lossy(&out.stderr));
        assert!(rms.iter().all(|e| *e < 0.06), "{arm}: {rms:?}");
        let det = d(&format!("{arm}.detector.yaml"));
        assert_ok(run(&[
            "calibrate",
            "--scenario",
            &scenario,
            "--observer",
            &kin,
            &obs,
            "--false-alarm-rate",
            "10",
            "--calibration-hours",
            "1",
            "-q",
            "-o",
            &det,
        ]));
        let out = assert_ok(run(&["detect", &det, "--csv", &csv]));
        let text = String::from_utf8_lossy(&out.stdout);
        // The 20-noise-level step on sensor 2 (q2) from 15 s is found and
        // named within half a second.
        let first = text.lines().nth(1).unwrap_or_default();
        let cols: Vec<&str> = first.split(',').collect();
        let start: f64 = cols[0].parse().unwrap();
        assert!(
            (15.0..15.5).contains(&start) && cols[2] == "2",
            "{arm}:\n{text}"
        );
    }
}

/// A URDF of links a, b, c (each 1 kg) below `base`, and `joints`; c hangs
/// from `base` by a fixed joint unless `joints` names it.
fn urdf(dir: &Path, name: &str, joints: &str) -> String {
    let link = |n: &str| {
        format!(
            r#"<link name="{n}"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>"#
        )
    };
    let c = match joints.contains(r#""c""#) {
        true => String::new(),
        false => joint("jc", "fixed", "base", "c", ""),
    };
    let text = format!(
        r#"<robot name="r"><link name="base"/>{}{}{}{joints}{c}</robot>"#,
        link("a"),
        link("b"),
        link("c")
    );
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.display().to_string()
}

fn joint(name: &str, kind: &str, parent: &str, child: &str, extra: &str) -> String {
    format!(
        r#"<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/>{extra}</joint>"#
    )
}

#[test]
fn trees_init_cannot_hold_are_refused_naming_the_joint() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.yaml").display().to_string();
    let j1 = joint("j1", "revolute", "base", "a", "");
    let cases = [
        (
            format!("{j1}{}", joint("j2", "floating", "a", "b", "")),
            "joint `j2`",
            "floating",
        ),
        (
            format!(
                "{j1}{}{}",
                joint("j2", "revolute", "a", "b", ""),
                joint("j3", "revolute", "b", "a", "")
            ),
            "joint `j3`",
            "closed chain",
        ),
        (
            format!(
                "{j1}{}{}",
                joint("j2", "revolute", "a", "b", ""),
                joint("j3", "revolute", "b", "c", "")
            ),
            "",
            "",
        ),
        (
            format!(
                "{j1}{}",
                joint(
                    "j2",
                    "revolute",
                    "a",
                    "b",
                    r#"<mimic joint="j1" multiplier="-1"/>"#
                )
            ),
            "joint `j2`",
            "mimics joint `j1`",
        ),
    ];
    for (i, (joints, field, message)) in cases.iter().enumerate() {
        let path = urdf(dir.path(), &format!("r{i}.urdf"), joints);
        if field.is_empty() {
            let ok = dir.path().join("ok.yaml").display().to_string();
            assert_ok(run(&["init", "--urdf", &path, "-o", &ok]));
            continue;
        }
        let o = run(&["init", "--urdf", &path, "-o", &out]);
        assert_fails(&o, &[field, message]);
    }
    // A loop of joints unreachable from the base is a loop, not a branch.
    let looped = format!(
        "{j1}{}{}",
        joint("j2", "revolute", "b", "c", ""),
        joint("j3", "revolute", "c", "b", "")
    );
    let path = urdf(dir.path(), "loop.urdf", &looped);
    assert_fails(
        &run(&["init", "--urdf", &path, "-o", &out]),
        &["the joints form a loop"],
    );
    let panda = repo("designs/robots/panda.urdf");
    let flags = [
        (
            vec!["--lock", "panda_finger_joint1=0.5", "--tip", "panda_hand"],
            "--lock panda_finger_joint1",
        ),
        (vec!["--lock", "nope"], "JOINT=VALUE"),
        (vec!["--tip", "nowhere"], "--tip"),
        (
            vec!["--bandwidth", "90", "--tip", "panda_hand"],
            "--bandwidth",
        ),
        (
            vec!["--rest", "0,0", "--tip", "panda_hand"],
            "--rest: has 2",
        ),
        (vec![], "--tip"),
    ];
    for (extra, needle) in flags {
        let mut args = vec!["init", "--urdf", &panda, "-o", &out];
        args.extend(extra);
        assert_fails(&run(&args), &[needle]);
    }
    assert!(!Path::new(&out).exists(), "a refused init writes nothing");
    // The output is a folder: refused before anything is written.
    assert_fails(
        &run(&[
            "init",
            "--urdf",
            &repo("designs/robots/ur5.urdf"),
            "-o",
            &dir.path().display().to_string(),
        ]),
        &["folder"],
    );
}

/// The PUMA spec with its structure written as `structure`.
fn puma_with(dir: &Path, structure: &str) -> std::path::PathBuf {
    let text = std::fs::read_to_string("designs/puma560.yaml").unwrap();
    let (head, rest) = text.split_once("structure:").unwrap();
    let tail = &rest[rest.find("\ndesign:").unwrap()..];
    let p = dir.join("puma.yaml");
    let body = format!("{head}{structure}{tail}")
        .replace("robots/puma560", &repo("designs/robots/puma560"));
    std::fs::write(&p, body).unwrap();
    p
}

#[test]
fn structure_shorthands_are_the_matrices_they_stand_for() {
    let dir = tempfile::tempdir().unwrap();
    let full = DesignSpec::load("designs/puma560.yaml".as_ref())
        .unwrap()
        .plant
        .structure;
    let short = puma_with(
        dir.path(),
        "structure:\n  faults: sensors\n  disturbances: joint_positions\n",
    );
    assert_eq!(DesignSpec::load(&short).unwrap().plant.structure, full);
    let torques = puma_with(
        dir.path(),
        "structure:\n  faults: joint_rates\n  disturbances: joint_torques\n",
    );
    let s = DesignSpec::load(&torques).unwrap().plant.structure;
    assert_eq!((s.Df.ncols(), s.Bd.ncols()), (6, 6));
    assert_eq!(
        s.Df[(6, 0)],
        1.0,
        "the first fault is on the first rate sensor"
    );
    assert_eq!(
        s.Bd[(6, 0)],
        1.0,
        "the first disturbance on the first joint's acceleration"
    );
    assert_eq!(s.Bd.rows(0, 6).amax(), 0.0);
    for (structure, needle) in [
        (
            "structure:\n  faults: sensors\n  Df: [[1]]\n  disturbances: joint_torques\n",
            "structure.faults",
        ),
        (
            "structure:\n  disturbances: joint_torques\n",
            "needs the faults",
        ),
        (
            "structure:\n  faults: elbows\n  disturbances: joint_torques\n",
            "elbows",
        ),
    ] {
        let e = DesignSpec::load(&puma_with(dir.path(), structure))
            .unwrap_err()
            .to_string();
        assert!(e.contains(needle), "{e}");
    }
    // On a linear plant the joint shorthands have no joints to name.
    let text = std::fs::read_to_string("designs/dc-motor.yaml").unwrap();
    let (head, rest) = text.split_once("structure:").unwrap();
    let after = rest.find("\n\n").map_or("", |i| &rest[i..]);
    let p = dir.path().join("motor.yaml");
    std::fs::write(
        &p,
        format!("{head}structure:\n  faults: joint_rates\n  disturbances: joint_torques\n{after}"),
    )
    .unwrap();
    let e = DesignSpec::load(&p).unwrap_err().to_string();
    assert!(
        e.contains("structure.faults") && e.contains("names joints"),
        "{e}"
    );
}
