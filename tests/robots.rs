//! Real robots' URDFs (the UR5 and the Franka Panda from example-robot-data)
//! become the arms asked for, and their dynamics match Pinocchio 4.1's on the
//! same files (tests/fixtures/robots/dynamics.yaml, written by
//! scripts/robot_fixtures.py); trees the loader cannot hold are refused
//! naming the joint.
#![allow(non_snake_case)]

use nalgebra::{DMatrix, DVector, Vector3};
use serde::Deserialize;
use std::collections::BTreeMap;
use uio_fdi::model::{ChainSelection, SerialArm};

#[derive(Deserialize)]
struct Fixture {
    gravity: [f64; 3],
    robots: Vec<Robot>,
}

#[derive(Deserialize)]
struct Robot {
    name: String,
    urdf: String,
    tip: Option<String>,
    lock: BTreeMap<String, f64>,
    joints: Vec<String>,
    cases: Vec<Case>,
}

#[derive(Deserialize)]
struct Case {
    q: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    tau: Vec<f64>,
    M: Vec<Vec<f64>>,
    rnea: Vec<f64>,
    aba: Vec<f64>,
}

fn fixture() -> Fixture {
    let text = std::fs::read_to_string("tests/fixtures/robots/dynamics.yaml").unwrap();
    serde_yaml::from_str(&text).unwrap()
}

fn arm(r: &Robot, gravity: [f64; 3]) -> SerialArm {
    let sel = ChainSelection {
        tip: r.tip.clone(),
        lock: r.lock.clone(),
        ..ChainSelection::default()
    };
    let text = std::fs::read_to_string(&r.urdf).unwrap();
    SerialArm::try_from_urdf_with(&text, &sel)
        .unwrap_or_else(|e| panic!("{}: {e}", r.name))
        .with_gravity(Vector3::from(gravity))
}

/// |a − b| relative to the largest |b|.
fn rel(a: &DVector<f64>, b: &DVector<f64>) -> f64 {
    (a - b).amax() / b.amax()
}

#[test]
fn the_ur5_and_the_panda_match_pinocchio_to_1e_12() {
    let f = fixture();
    assert_eq!(f.robots.len(), 2);
    for r in &f.robots {
        let arm = arm(r, f.gravity);
        let joints: Vec<&str> = arm.bodies.iter().map(|b| b.joint.as_str()).collect();
        assert_eq!(joints, r.joints, "{}", r.name);
        assert_eq!(r.cases.len(), 5);
        for c in &r.cases {
            let v = |x: &[f64]| DVector::from_column_slice(x);
            let (q, qd) = (v(&c.q), v(&c.v));
            let M = DMatrix::from_fn(c.M.len(), c.M.len(), |i, j| c.M[i][j]);
            let m = arm.mass_matrix(&q);
            let eM = (&m - &M).amax() / M.amax();
            let eR = rel(&arm.inverse_dynamics(&q, &qd, &v(&c.a)), &v(&c.rnea));
            let eA = rel(&arm.forward_dynamics(&q, &qd, &v(&c.tau)), &v(&c.aba));
            for (what, e) in [("M", eM), ("RNEA", eR), ("ABA", eA)] {
                assert!(e < 1e-12, "{} {what}: {e:e} relative at q = {q}", r.name);
            }
        }
    }
}

#[test]
fn the_panda_fingers_are_lumped_into_the_hand() {
    let f = fixture();
    let panda = &f.robots[1];
    let full = arm(panda, f.gravity);
    assert_eq!(full.dof(), 7);
    let locked: Vec<(&str, f64)> = full.locked.iter().map(|(j, v)| (j.as_str(), *v)).collect();
    assert_eq!(
        locked,
        [("panda_finger_joint1", 0.02), ("panda_finger_joint2", 0.02)]
    );
    // Hand 0.73 kg and two fingers of 0.015 kg on link 7 (0.735522 kg);
    // panda_link8 and the TCP frame are massless.
    let m7 = full.bodies[6].inertia.m;
    assert!((m7 - (0.735522 + 0.73 + 0.03)).abs() < 1e-12, "{m7}");
    // Opening the fingers moves their mass: the wrist's inertia changes.
    let mut sel = ChainSelection {
        tip: panda.tip.clone(),
        ..ChainSelection::default()
    };
    sel.lock.insert("panda_finger_joint1".into(), 0.04);
    let text = std::fs::read_to_string(&panda.urdf).unwrap();
    let open = SerialArm::try_from_urdf_with(&text, &sel).unwrap();
    assert_eq!(open.locked[1].1, 0.04, "the mimic follows its joint");
    assert!((open.bodies[6].inertia.m - m7).abs() < 1e-15);
    assert_ne!(open.bodies[6].inertia, full.bodies[6].inertia);
}

fn refusal(path: &str, sel: &ChainSelection) -> String {
    let text = std::fs::read_to_string(path).unwrap();
    SerialArm::try_from_urdf_with(&text, sel)
        .unwrap_err()
        .to_string()
}

#[test]
fn trees_the_selection_does_not_resolve_are_refused_naming_the_joint() {
    let panda = "designs/robots/panda.urdf";
    let none = ChainSelection::default();
    let e = refusal(panda, &none);
    assert!(
        e.starts_with("joint `panda_finger_joint2`")
            && e.contains("`panda_hand` is the parent of both joint `panda_finger_joint1`")
            && e.contains("branched tree"),
        "{e}"
    );
    // Locking the fingers is enough: the chain then ends at the hand.
    let fingers = ChainSelection {
        lock: [("panda_finger_joint1".to_string(), 0.02)].into(),
        ..ChainSelection::default()
    };
    let text = std::fs::read_to_string(panda).unwrap();
    assert_eq!(
        SerialArm::try_from_urdf_with(&text, &fingers)
            .unwrap()
            .dof(),
        7
    );
    let tip = |t: &str| ChainSelection {
        tip: Some(t.into()),
        ..ChainSelection::default()
    };
    // The fingers, unlocked, are off the chain ending at the hand.
    let e = refusal(panda, &tip("panda_hand"));
    assert!(
        e.contains("panda_finger_joint1: 0") && e.contains("lock:"),
        "{e}"
    );
    // The chain down a finger holds a <mimic>ed joint's source, so the
    // other finger would move with the chain.
    let e = refusal(panda, &tip("panda_leftfinger"));
    assert!(
        e.starts_with("joint `panda_finger_joint2`")
            && e.contains("mimics joint `panda_finger_joint1`"),
        "{e}"
    );
    let e = refusal(panda, &tip("panda_rightfinger"));
    assert!(
        e.starts_with("joint `panda_finger_joint2`") && e.contains("<mimic>"),
        "{e}"
    );
    let e = refusal(panda, &tip("nowhere"));
    assert!(e.starts_with("tip") && e.contains("`nowhere`"), "{e}");
    let lock = |j: &str, v: f64| ChainSelection {
        tip: Some("panda_hand".into()),
        lock: [(j.to_string(), v)].into(),
        ..ChainSelection::default()
    };
    let e = refusal(panda, &lock("panda_finger_joint1", 0.05));
    assert!(
        e.starts_with("lock.panda_finger_joint1") && e.contains("limits [0, 0.04]"),
        "{e}"
    );
    let e = refusal(panda, &lock("panda_joint3", 0.0));
    assert!(
        e.starts_with("lock.panda_joint3") && e.contains("on the arm's chain"),
        "{e}"
    );
    let e = refusal(panda, &lock("panda_hand_joint", 0.0));
    assert!(e.contains("fixed joint"), "{e}");
    let e = refusal(panda, &lock("ghost", 0.0));
    assert!(e.starts_with("lock.ghost"), "{e}");
    let mut both = lock("panda_finger_joint1", 0.01);
    both.lock.insert("panda_finger_joint2".into(), 0.03);
    let e = refusal(panda, &both);
    assert!(
        e.starts_with("lock.panda_finger_joint2") && e.contains("puts it at 0.01"),
        "{e}"
    );
    // A base that a joint moves.
    let base = ChainSelection {
        base: Some("shoulder_link".into()),
        ..ChainSelection::default()
    };
    let e = refusal("designs/robots/ur5.urdf", &base);
    assert!(
        e.starts_with("joint `shoulder_pan_joint`") && e.contains("base must be fixed"),
        "{e}"
    );
}

#[test]
fn a_named_base_and_tip_select_part_of_the_arm() {
    let text = std::fs::read_to_string("designs/robots/ur5.urdf").unwrap();
    let whole = SerialArm::try_from_urdf(&text).unwrap();
    assert_eq!(whole.dof(), 6);
    let sel = ChainSelection {
        base: Some("base_link".into()),
        tip: Some("forearm_link".into()),
        lock: [
            ("wrist_1_joint".to_string(), 0.0),
            ("wrist_2_joint".to_string(), 0.0),
            ("wrist_3_joint".to_string(), 0.0),
        ]
        .into(),
    };
    let part = SerialArm::try_from_urdf_with(&text, &sel).unwrap();
    assert_eq!(part.dof(), 3);
    // The wrist, locked at zero, is the same load on the elbow as in the
    // whole arm at zero wrist angles: the gravity torques agree.
    let g = Vector3::new(0.0, 0.0, -9.81);
    let (whole, part) = (whole.with_gravity(g), part.with_gravity(g));
    let q = [0.3, -1.1, 0.7];
    let gw = whole.gravity_torques(&DVector::from_iterator(6, q.into_iter().chain([0.0; 3])));
    let gp = part.gravity_torques(&DVector::from_column_slice(&q));
    assert!(
        (gw.rows(0, 3) - &gp).amax() < 1e-12 * gp.amax(),
        "{gw} {gp}"
    );
}

/// A chain of `links` links: two revolute joints, then fixed ones.
fn long_chain(links: usize) -> String {
    let link = |i: usize| {
        format!(
            r#"<link name="l{i}"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>"#
        )
    };
    let mut t = String::from(r#"<robot name="long"><link name="l0"/>"#);
    for i in 1..links {
        let kind = if i <= 2 { "revolute" } else { "fixed" };
        t += &link(i);
        t += &format!(
            r#"<joint name="j{i}" type="{kind}"><parent link="l{}"/><child link="l{i}"/><origin xyz="0 0 0.001"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#,
            i - 1
        );
    }
    t + "</robot>"
}

#[test]
fn a_thousand_links_load_and_more_are_refused() {
    // On a test thread's small stack: the loader's walk is recursive.
    let arm = SerialArm::try_from_urdf(&long_chain(1024)).unwrap();
    assert_eq!(arm.dof(), 2);
    assert!(
        (arm.bodies[1].inertia.m - 1022.0).abs() < 1e-9,
        "every fixed link lumped"
    );
    let e = SerialArm::try_from_urdf(&long_chain(1025))
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("URDF") && e.contains("at most 1024"), "{e}");
}
