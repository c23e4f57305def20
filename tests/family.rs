//! Families of true robots and conditions, and changes of the robot during
//! a run: what each run draws, that the draws are reproducible and disjoint
//! between run kinds, and that the simulation runs the member it drew.

use std::path::Path;
use uio_fdi::model::Arm;
use uio_fdi::scenario::{ClosedLoop, Scenario, ScenarioFile, simulate};

fn file(name: &str) -> (ScenarioFile, Scenario) {
    let path = format!("designs/scenarios/{name}.yaml");
    let text = std::fs::read_to_string(&path).unwrap();
    let f: ScenarioFile = serde_yaml::from_str(&text).unwrap();
    (f, Scenario::load(Path::new(&path)).unwrap())
}

/// `text` as a scenario next to the shipped ones (its spec path resolves).
fn scenario(text: &str) -> Result<Scenario, String> {
    let dir = tempfile::tempdir_in("designs/scenarios").unwrap();
    let path = dir.path().join("s.yaml");
    std::fs::write(&path, text).unwrap();
    Scenario::load(&path).map_err(|e| e.to_string())
}

const PAPER_FAMILY: &str = "spec: ../../manipulator-2dof.yaml
duration: 20.0
seed: 3
noise_variance: [0.01, 0.01, 0.01, 0.01]
disturbances:
  - {channel: 1, magnitude: 0.25, start: 5, end: 10, entry: state}
family:
  truth_scale: {p: [0.8, 1.2], fd: [0.5, 1.5], fs: [0.5, 1.5]}
  noise_scale: [0.5, 2.0]
  disturbances:
    - {magnitude: [0.1, 0.5], either_sign: true, start: [3, 8], duration: [2, 6]}
";

fn two_link(sc: &Scenario) -> uio_fdi::model::TwoLinkArm {
    match &sc.truth_arm {
        Some(Arm::TwoLink(a)) => *a,
        other => panic!("not the closed form: {other:?}"),
    }
}

#[test]
fn members_are_drawn_within_their_ranges_per_stream_and_reproducibly() {
    let sc = scenario(PAPER_FAMILY).unwrap();
    let base = two_link(&sc);
    let mut seen_p = Vec::new();
    let mut signs = [0, 0];
    for stream in [0, 1, 2, 3, 1 << 32, 2 << 32, 3 << 32, (3 << 32) + 1] {
        let m = sc.member(stream);
        let again = sc.member(stream);
        assert_eq!(*m, *again, "stream {stream}: the same member twice");
        assert!(m.family.is_none(), "a member is concrete");
        let a = two_link(&m);
        let kp = a.p[0] / base.p[0];
        assert!((0.8..=1.2).contains(&kp), "{kp}");
        // One factor scales p1..p3 together, one fd, one fs.
        for i in 0..3 {
            assert!((a.p[i] / base.p[i] - kp).abs() < 1e-12);
        }
        let kfd = a.fd[0] / base.fd[0];
        assert!((0.5..=1.5).contains(&kfd));
        assert!((a.fd[1] / base.fd[1] - kfd).abs() < 1e-12);
        assert!((0.5..=1.5).contains(&(a.fs[1] / base.fs[1])));
        let kn = (m.noise_std[0] / sc.noise_std[0]).powi(2);
        assert!((0.5 - 1e-12..=2.0 + 1e-12).contains(&kn), "{kn}");
        let d = m.disturbances[0];
        assert!((0.1..=0.5).contains(&d.magnitude.abs()), "{d:?}");
        signs[usize::from(d.magnitude > 0.0)] += 1;
        assert!((3.0..=8.0).contains(&d.start));
        assert!((2.0..=6.0).contains(&(d.end - d.start)));
        seen_p.push(kp);
    }
    // Every stream draws its own member.
    let mut sorted = seen_p.clone();
    sorted.sort_by(f64::total_cmp);
    sorted.dedup();
    assert_eq!(sorted.len(), seen_p.len(), "{seen_p:?}");
    assert!(signs[0] > 0 && signs[1] > 0, "either sign: {signs:?}");
    // Another seed, other members.
    let other = scenario(&PAPER_FAMILY.replace("seed: 3", "seed: 4")).unwrap();
    assert_ne!(two_link(&other.member(0)), two_link(&sc.member(0)));
}

#[test]
fn a_run_of_a_family_is_the_run_of_its_member() {
    let sc = scenario(PAPER_FAMILY).unwrap();
    for run in [0, 5] {
        let m = sc.member(run);
        let a = simulate(&sc, run).unwrap();
        let arm = m.truth_arm.clone().unwrap();
        let b: Vec<_> = ClosedLoop::with_truth(&m, run, arm)
            .map(|s| s.unwrap())
            .collect();
        assert_eq!(a.samples, b, "run {run}");
        // And not the nominal robot's.
        let nominal: Vec<_> = ClosedLoop::with_truth(&m, run, sc.truth_arm.clone().unwrap())
            .map(|s| s.unwrap())
            .collect();
        assert_ne!(a.samples, nominal);
    }
}

#[test]
fn a_change_of_the_robot_acts_from_its_time_on() {
    let text = "spec: ../../manipulator-2dof.yaml
duration: 6.0
seed: 3
noise_variance: [0.01, 0.01, 0.01, 0.01]
changes:
  - {at: 3.0, truth_scale: {p: 1.3}}
";
    let sc = scenario(text).unwrap();
    let plain =
        scenario(&text.replace("changes:\n  - {at: 3.0, truth_scale: {p: 1.3}}\n", "")).unwrap();
    let a = simulate(&sc, 0).unwrap();
    let b = simulate(&plain, 0).unwrap();
    let k = sc.change_samples()[0];
    assert_eq!(k, 300);
    // The state at the change's sample is integrated by the old robot; the
    // next one by the new.
    assert_eq!(a.samples[..=k], b.samples[..=k]);
    assert_ne!(a.samples[k + 1].x, b.samples[k + 1].x);
    let m = sc.member(0);
    assert_eq!(m.changed.len(), 1);
    let after = match &m.changed[0].1 {
        Arm::TwoLink(a) => *a,
        _ => unreachable!(),
    };
    assert!((after.p[0] / two_link(&sc).p[0] - 1.3).abs() < 1e-12);
    assert_eq!(sc.change_labels()[0].0, "p x1.3 at 3 s");
}

#[test]
fn a_payload_at_the_flange_weighs_on_the_urdf_arm() {
    let (_, base) = file("plants/puma560");
    let puma = |family: &str| {
        let text = std::fs::read_to_string("designs/scenarios/plants/puma560.yaml")
            .unwrap()
            .replace(
                "spec: ../../puma560.yaml",
                &format!("spec: ../../../puma560.yaml\nfamily:\n{family}"),
            );
        let dir = tempfile::tempdir_in("designs/scenarios/plants").unwrap();
        let path = dir.path().join("p.yaml");
        std::fs::write(&path, text).unwrap();
        Scenario::load(&path).unwrap()
    };
    let Some(Arm::Serial(b)) = &base.truth_arm else {
        panic!("the PUMA is a URDF arm");
    };
    let n = b.bodies.len();
    // A payload alone: a point mass of 1-3 kg at 0.1 m along the last
    // body's z axis, nothing else changed.
    let sc = puma("  payload: {mass: [1.0, 3.0], offset: [0, 0, 0.1]}");
    let Some(Arm::Serial(m)) = &sc.member(4).truth_arm else {
        unreachable!()
    };
    let (lb, lm) = (&b.bodies[n - 1].inertia, &m.bodies[n - 1].inertia);
    let mass = lm.m - lb.m;
    assert!((1.0..=3.0).contains(&mass), "{mass}");
    assert!((lm.h - lb.h - nalgebra::Vector3::new(0.0, 0.0, 0.1 * mass)).norm() < 1e-12);
    assert_eq!(m.bodies[..n - 1], b.bodies[..n - 1]);
    // Its weight: the shoulder (joint 2) holds more at the rest pose.
    let q = nalgebra::DVector::from_element(n, 0.3);
    let (gb, gm) = (b.gravity_torques(&q), m.gravity_torques(&q));
    assert!((gm[1] - gb[1]).abs() > 0.1 * mass, "{gb} {gm}");
    // Links scaled one by one.
    let sc = puma("  link_mass_scale: [0.9, 1.1]");
    let Some(Arm::Serial(m)) = &sc.member(7).truth_arm else {
        unreachable!()
    };
    let k: Vec<f64> = (0..n)
        .map(|i| m.bodies[i].inertia.m / b.bodies[i].inertia.m)
        .collect();
    assert!(k.iter().all(|k| (0.9..=1.1).contains(k)), "{k:?}");
    assert!(
        k.windows(2).any(|w| w[0] != w[1]),
        "one factor per link: {k:?}"
    );
    for ((bb, mb), k) in b.bodies.iter().zip(&m.bodies).zip(&k) {
        let (bi, mi) = (&bb.inertia, &mb.inertia);
        assert!((mi.h - bi.h * *k).norm() < 1e-12 && (mi.Ibar - bi.Ibar * *k).norm() < 1e-12);
    }
    // The simulation runs the member.
    let mut short = sc.clone();
    short.duration = 1.0;
    assert_eq!(simulate(&short, 4).unwrap().samples.len(), 101);
}

#[test]
fn bad_families_and_changes_are_named() {
    let bad = |from: &str, to: &str, want: &[&str]| {
        let e = scenario(&PAPER_FAMILY.replace(from, to)).unwrap_err();
        for w in want {
            assert!(e.contains(w), "`{to}`: {e}");
        }
    };
    bad(
        "p: [0.8, 1.2]",
        "p: [1.2, 0.8]",
        &["family.truth_scale.p", "low"],
    );
    bad(
        "p: [0.8, 1.2]",
        "p: [0, 1.2]",
        &["family.truth_scale.p", "above 0"],
    );
    bad(
        "noise_scale: [0.5, 2.0]",
        "noise_scale: [-1, 2.0]",
        &["family.noise_scale"],
    );
    bad(
        "noise_scale: [0.5, 2.0]",
        "payload: {mass: [0, 1]}",
        &["family.payload", "URDF"],
    );
    bad(
        "start: [3, 8]",
        "start: [3, 30]",
        &["family.disturbances[0].start", "end of the run"],
    );
    bad(
        "    - {magnitude: [0.1, 0.5], either_sign: true, start: [3, 8], duration: [2, 6]}\n",
        "    - {}\n    - {}\n",
        &["family.disturbances", "2 entries", "1 disturbances"],
    );
    bad(
        "fd: [0.5, 1.5]",
        "fd: [0.5, .nan]",
        &["family.truth_scale.fd"],
    );
    let changes = |c: &str, want: &[&str]| {
        let e = scenario(&format!("{PAPER_FAMILY}changes:\n{c}")).unwrap_err();
        for w in want {
            assert!(e.contains(w), "`{c}`: {e}");
        }
    };
    changes(
        "  - {at: 30, truth_scale: {p: 1.3}}\n",
        &["changes[0].at", "inside the run"],
    );
    changes(
        "  - {at: 5, truth_scale: {p: 1.3}}\n  - {at: 4, truth_scale: {p: 1.1}}\n",
        &["changes[1].at", "time order"],
    );
    changes(
        "  - {at: 5, payload: {mass: 2}}\n",
        &["changes[0].payload", "URDF"],
    );
    changes("  - {at: 5}\n", &["changes[0]", "either"]);
    changes(
        "  - {at: 5, truth_scale: {p: -1}}\n",
        &["changes[0].truth_scale.p", "positive"],
    );
}
