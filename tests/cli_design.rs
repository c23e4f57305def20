//! `design`, `check` and `analyze` through the binary.

mod common;
use common::{assert_fails, repo, run};
use std::path::{Path, PathBuf};
const SPEC: &str = include_str!("../designs/manipulator-2dof.yaml");

fn spec_with(dir: &Path, extra: &str) -> PathBuf {
    let p = dir.join("spec.yaml");
    std::fs::write(&p, format!("{SPEC}\n{extra}")).unwrap();
    p
}

#[test]
fn check_yaml_has_radius_and_residuals() {
    let out = run(&[
        "check",
        &repo("designs/paper-published.observer.yaml"),
        "--format",
        "yaml",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_yaml::Value = serde_yaml::from_slice(&out.stdout).unwrap();
    assert_eq!(v["spectral_radius"].as_f64().unwrap(), 0.5);
    for k in 17..=23 {
        assert!(
            v["residuals"][k.to_string().as_str()].as_f64().is_some(),
            "missing {k}"
        );
    }
    // The published G = I, T B_d = 0: (20) holds; J is not T B.
    assert_eq!(v["residuals"]["20"].as_f64().unwrap(), 0.0);
    assert!(v["residuals"]["17"].as_f64().unwrap() > 1e-4);
    let table = run(&["check", &repo("designs/paper-published.observer.yaml")]);
    assert!(String::from_utf8_lossy(&table.stdout).contains("(18)"));
}

#[test]
fn analyze_yaml_lists_detectable_and_isolable() {
    let out = run(&[
        "analyze",
        &repo("designs/manipulator-2dof.yaml"),
        "--format",
        "yaml",
    ]);
    assert!(out.status.success());
    let v: serde_yaml::Value = serde_yaml::from_slice(&out.stdout).unwrap();
    let det: Vec<bool> = serde_yaml::from_value(v["detectable"].clone()).unwrap();
    assert_eq!(det, vec![false, false, true, true]);
    let iso: Vec<Vec<bool>> = serde_yaml::from_value(v["isolable"].clone()).unwrap();
    assert_eq!(iso.len(), 4);
    assert!((0..4).all(|i| iso[i][i] == det[i]));
}

#[test]
fn design_each_method_then_check_it() {
    let dir = tempfile::tempdir().unwrap();
    for m in ["hybrid", "ga", "qp", "analytic", "kinematic"] {
        let out_path = dir.path().join(format!("{m}.yaml"));
        let out = run(&[
            "design",
            &repo("designs/manipulator-2dof.yaml"),
            "-o",
            out_path.to_str().unwrap(),
            "--method",
            m,
            "--quiet",
        ]);
        assert!(
            out.status.success(),
            "{m}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_yaml::Value =
            serde_yaml::from_str(&std::fs::read_to_string(&out_path).unwrap()).unwrap();
        for key in [
            "F",
            "G",
            "J",
            "L1",
            "L2",
            "T",
            "eigenvalues",
            "conditions",
            "fitness",
            "design",
        ] {
            assert!(v.get(key).is_some(), "{m}: missing {key}");
        }
        assert_eq!(v["design"]["method"].as_str(), Some(m));
        // The file names its spec relative to itself: check finds it.
        let chk = run(&["check", out_path.to_str().unwrap(), "--format", "yaml"]);
        assert!(
            chk.status.success(),
            "{m}: {}",
            String::from_utf8_lossy(&chk.stderr)
        );
    }
    // Only the observer files are left: no temporary file.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 5);
}

#[test]
fn bad_design_specs_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().join("o.yaml");
    let o = o.to_str().unwrap();
    let cases: [(&str, &[&str]); 5] = [
        (
            "design:\n  method: magic\n",
            &["unknown variant `magic`", "line"],
        ),
        (
            "design:\n  weights: {w1: 100, w2: -1, w3: 0.1, w4: 1, w5: 1, w6: 10, w7: 10}\n",
            &["design.weights.w2", "negative"],
        ),
        (
            "design:\n  ga: {population: 0}\n",
            &["design.ga", "population"],
        ),
        ("design:\n  hard: [17, 23]\n", &["design.hard", "23"]),
        ("design:\n  hard: sometimes\n", &["hard must be"]),
    ];
    for (extra, needles) in cases {
        let spec = spec_with(dir.path(), extra);
        assert_fails(
            &run(&["design", spec.to_str().unwrap(), "-o", o, "--quiet"]),
            needles,
        );
    }
    assert!(!Path::new(o).exists());
    // A flag that is not a method or hard setting.
    let out = run(&[
        "design",
        &repo("designs/manipulator-2dof.yaml"),
        "-o",
        o,
        "--method",
        "magic",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let out = run(&[
        "design",
        &repo("designs/manipulator-2dof.yaml"),
        "-o",
        o,
        "--hard",
        "some",
    ]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn singular_structures_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().join("o.yaml");
    // A fault that enters nowhere.
    let bad = SPEC.replace("  Df: [[1, 0, 0, 0],", "  Df: [[0, 0, 0, 0],");
    let p = dir.path().join("s.yaml");
    std::fs::write(&p, bad).unwrap();
    assert_fails(
        &run(&[
            "design",
            p.to_str().unwrap(),
            "-o",
            o.to_str().unwrap(),
            "--quiet",
        ]),
        &["fault 1 enters nowhere"],
    );
    // Repeated disturbance directions: the Chen–Patton Gram matrix is singular.
    let bad = SPEC.replace(
        "  Bd: [[1, 0],\n       [0, 1],",
        "  Bd: [[1, 1],\n       [0, 0],",
    );
    std::fs::write(&p, bad).unwrap();
    assert_fails(
        &run(&[
            "design",
            p.to_str().unwrap(),
            "-o",
            o.to_str().unwrap(),
            "--method",
            "analytic",
            "--quiet",
        ]),
        &["analytic", "singular"],
    );
}

#[test]
fn check_rejects_an_observer_of_the_wrong_size() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(repo("designs/paper-published.observer.yaml")).unwrap();
    let bad = text.replace("  - [1.0, 0.0, -1.9213, -2.8212]\n", "");
    let p = dir.path().join("obs.yaml");
    std::fs::write(&p, bad).unwrap();
    assert_fails(
        &run(&[
            "check",
            p.to_str().unwrap(),
            "--spec",
            &repo("designs/manipulator-2dof.yaml"),
        ]),
        // An L1 of 3 rows makes a 3-residual observer; L2 then does not fit.
        &["L2", "4x4", "3x4", "3 residuals"],
    );
    // No spec named and none given.
    let nospec = text.replace("spec: manipulator-2dof.yaml\n", "");
    std::fs::write(&p, nospec).unwrap();
    assert_fails(&run(&["check", p.to_str().unwrap()]), &["--spec"]);
}
