//! Plants other than the paper's closed-form arm through the binary: a
//! linear plant (`plant: linear`) and the 6-DOF PUMA 560 from URDF, with
//! `analyze`, `design` and `check`; bad URDF and the commands that need the
//! closed-form arm are refused with exit code 2.

mod common;
use common::{assert_fails, repo, run};
use std::path::Path;

fn ok(out: &std::process::Output) -> String {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// `design SPEC --method METHOD EXTRA..` into `dir`: the command's output,
/// and the observer file it should have written.
fn design(spec: &str, dir: &Path, method: &str, extra: &[&str]) -> (std::process::Output, String) {
    let out = dir
        .join(format!("{method}.observer.yaml"))
        .display()
        .to_string();
    let mut args = vec!["design", spec, "-o", &out, "--method", method, "--quiet"];
    args.extend(extra);
    (run(&args), out)
}

/// `check` of an observer file as YAML; the observer must be stable.
fn check_stable(observer: &str) -> serde_yaml::Value {
    let c = ok(&run(&["check", observer, "--format", "yaml"]));
    let v: serde_yaml::Value = serde_yaml::from_str(&c).unwrap();
    assert!(
        v["spectral_radius"].as_f64().unwrap() < 1.0,
        "{observer}: {c}"
    );
    v
}

#[test]
fn a_linear_plant_is_analysed_designed_and_checked() {
    let spec = repo("designs/dc-motor.yaml");
    let a = ok(&run(&["analyze", &spec, "--format", "yaml"]));
    let v: serde_yaml::Value = serde_yaml::from_str(&a).unwrap();
    // Three sensor faults, each detectable despite the load torque.
    let det: Vec<bool> = serde_yaml::from_value(v["detectable"].clone()).unwrap();
    assert_eq!(det, vec![true; 3], "{a}");
    assert_eq!(v["base_rank"].as_u64(), Some(4), "{a}");
    let dir = tempfile::tempdir().unwrap();
    for method in ["hybrid", "qp", "analytic", "ga", "bank", "kinematic"] {
        let small: &[&str] = if matches!(method, "hybrid" | "ga") {
            &["--generations", "3", "--population", "6"]
        } else {
            &[]
        };
        let (d, out) = design(&spec, dir.path(), method, small);
        if method == "kinematic" {
            // Three states are not joint angles and rates: refused, naming why.
            assert_fails(&d, &["kinematic"]);
            continue;
        }
        ok(&d);
        check_stable(&out);
    }
}

#[test]
fn the_puma_is_designed_for_from_its_urdf() {
    let spec = repo("designs/puma560.yaml");
    // linearize says which torques hold the rest pose under gravity.
    let lin = ok(&run(&["linearize", &spec]));
    let v: serde_yaml::Value = serde_yaml::from_str(&lin).unwrap();
    let u_e: Vec<f64> = serde_yaml::from_value(v["equilibrium_input"].clone()).unwrap();
    assert_eq!(u_e.len(), 6);
    assert!(u_e[1] < -10.0 && u_e[0].abs() < 1e-12, "{u_e:?}");
    assert_eq!(v["A"].as_sequence().unwrap().len(), 12);
    let motor = ok(&run(&["linearize", &repo("designs/dc-motor.yaml")]));
    // A linear plant has no gravity to hold: its given A_c is printed, no u_e.
    assert!(
        !motor.contains("equilibrium_input") && motor.contains("Ac:"),
        "{motor}"
    );
    let dir = tempfile::tempdir().unwrap();
    let (d, out) = design(&spec, dir.path(), "qp", &[]);
    ok(&d);
    let v = check_stable(&out);
    // (17)-(21) hold to rounding at F = ρ* I, 12 states.
    for k in 17..=21 {
        let r = v["residuals"][k.to_string().as_str()].as_f64().unwrap();
        assert!(r < 1e-8, "({k}) = {r}");
    }
    let file = std::fs::read_to_string(&out).unwrap();
    let f: serde_yaml::Value = serde_yaml::from_str(&file).unwrap();
    assert_eq!(f["F"].as_sequence().unwrap().len(), 12);
    // Every other method runs on it too (small searches: the point is that
    // they run and give stable observers, not their quality).
    let poles = ["0.99"; 6].join(",");
    for (method, extra) in [
        ("hybrid", vec!["--generations", "1", "--population", "4"]),
        ("ga", vec!["--generations", "1", "--population", "4"]),
        ("analytic", vec![]),
        ("bank", vec![]),
        ("kinematic", vec!["--poles", poles.as_str()]),
    ] {
        let (d, out) = design(&spec, dir.path(), method, &extra);
        ok(&d);
        check_stable(&out);
    }
}

fn urdf_spec(dir: &Path, urdf: &str) -> String {
    let text = std::fs::read_to_string(repo("designs/puma560.yaml")).unwrap();
    std::fs::write(dir.join("arm.urdf"), urdf).unwrap();
    let p = dir.join("spec.yaml");
    std::fs::write(&p, text.replace("robots/puma560-akb.urdf", "arm.urdf")).unwrap();
    p.display().to_string()
}

#[test]
fn bad_urdf_is_refused_naming_the_link_or_joint() {
    let dir = tempfile::tempdir().unwrap();
    let puma = std::fs::read_to_string(repo("designs/robots/puma560-akb.urdf")).unwrap();
    let cases: [(String, &[&str]); 5] = [
        (
            puma.replacen(r#"type="continuous""#, r#"type="planar""#, 1),
            &["arm.urdf", "joint `joint1`", "planar"],
        ),
        (
            puma.replace(r#"<mass value="4.8"/>"#, r#"<mass value="0"/>"#),
            &["link `link3`", "mass must be positive"],
        ),
        (
            puma.replace(r#"<mass value="4.8"/>"#, r#"<mass value="-1"/>"#),
            &["link `link3`", "mass must be positive"],
        ),
        (
            puma.replace(r#"ixx="0.066" ixy="0""#, r#"ixx="-0.066" ixy="0""#),
            &["link `link3`", "not positive definite"],
        ),
        (
            puma.replace(
                "</robot>",
                r#"<link name="extra"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <joint name="branch" type="continuous"><parent link="link2"/><child link="extra"/></joint></robot>"#,
            ),
            &["branched tree", "link2"],
        ),
    ];
    for (urdf, needles) in cases {
        let spec = urdf_spec(dir.path(), &urdf);
        assert_fails(&run(&["analyze", &spec]), needles);
    }
    // Numbers that overflow in the dynamics (finite in the file).
    let huge = puma.replace(r#"<mass value="4.8"/>"#, r#"<mass value="1e308"/>"#);
    let spec = urdf_spec(dir.path(), &huge);
    assert_fails(&run(&["analyze", &spec]), &["robot.urdf", "overflow"]);
    // A URDF file that is not there.
    let text = std::fs::read_to_string(repo("designs/puma560.yaml")).unwrap();
    let p = dir.path().join("missing.yaml");
    std::fs::write(&p, text.replace("robots/puma560-akb.urdf", "nowhere.urdf")).unwrap();
    assert_fails(
        &run(&["analyze", p.to_str().unwrap()]),
        &["nowhere.urdf", "cannot read"],
    );
    // Per-joint settings must match the arm.
    let p = dir.path().join("fd.yaml");
    let text = text.replace(
        "robots/puma560-akb.urdf",
        &repo("designs/robots/puma560-akb.urdf"),
    );
    std::fs::write(
        &p,
        text.replace(
            "gravity: [0, 0, -9.81]",
            "gravity: [0, 0, -9.81]\n  fd: [1, 2]",
        ),
    )
    .unwrap();
    assert_fails(
        &run(&["analyze", p.to_str().unwrap()]),
        &["robot.fd", "6 joints"],
    );
}

#[test]
fn simulation_commands_say_they_need_the_closed_form_arm() {
    let dir = tempfile::tempdir().unwrap();
    let sc = dir.path().join("s.yaml");
    std::fs::write(
        &sc,
        format!(
            "spec: {}\nduration: 1\nseed: 1\nnoise_variance: [0.01, 0.01, 0.01, 0.01]\n",
            repo("designs/dc-motor.yaml")
        ),
    )
    .unwrap();
    assert_fails(
        &run(&["simulate", sc.to_str().unwrap(), "--csv", "/dev/null"]),
        &[
            "dc-motor.yaml",
            "plant",
            "a linear plant",
            "closed-form 2-DOF arm",
        ],
    );
    assert_fails(
        &run(&["evaluate", "--scenario", sc.to_str().unwrap(), "--ekf"]),
        &["a linear plant", "closed-form 2-DOF arm"],
    );
    // A linear plant's spec with a half model is refused naming it.
    let text = std::fs::read_to_string(repo("designs/dc-motor.yaml")).unwrap();
    let p = dir.path().join("half.yaml");
    std::fs::write(&p, text.replace("  B_c:", "  B:")).unwrap();
    assert_fails(
        &run(&["analyze", p.to_str().unwrap()]),
        &["linear", "not half"],
    );
}

#[test]
fn absurd_or_inconsistent_linear_plants_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    let rows = |n: usize, m: usize| {
        format!(
            "[{}]",
            (0..n)
                .map(|i| format!(
                    "[{}]",
                    (0..m)
                        .map(|j| if i == j { "1" } else { "0" })
                        .collect::<Vec<_>>()
                        .join(",")
                ))
                .collect::<Vec<_>>()
                .join(",")
        )
    };
    let spec = |n: usize, c: &str| {
        format!(
            "plant: linear\nlinear:\n  A_c: {}\n  B_c: {}\n  C: {c}\nsampling: {{dt: 0.01}}\nstructure:\n  Bf: {}\n  Df: {}\n  Bd: {}\n  Dd: {}\n",
            rows(n, n),
            rows(n, 1),
            rows(n, n),
            rows(n, n),
            rows(n, 1),
            rows(n, 1)
        )
    };
    // Too many states: refused before any matrix work, naming the limit.
    let big = write("big.yaml", &spec(33, &rows(33, 33)));
    assert_fails(
        &run(&["analyze", &big]),
        &["linear.A_c", "33", "at most 32"],
    );
    // C with the wrong number of columns.
    let bad_c = write("c.yaml", &spec(3, &rows(3, 2)));
    assert_fails(
        &run(&["analyze", &bad_c]),
        &["linear.C", "3x2", "n = 3 states"],
    );
    // More faults than the analysis can pair up.
    let wide = spec(3, &rows(3, 3))
        .replace(
            &format!("  Df: {}", rows(3, 3)),
            &format!("  Df: {}", rows(3, 65)),
        )
        .replace(
            &format!("  Bf: {}", rows(3, 3)),
            &format!("  Bf: {}", rows(3, 65)),
        );
    let wide = write("wide.yaml", &wide);
    assert_fails(
        &run(&["analyze", &wide]),
        &["structure.Df", "65 columns", "at most 64"],
    );
    // A structure that does not fit the sensors.
    let ok = spec(3, &rows(2, 3));
    let bad_df = write("df.yaml", &ok);
    assert_fails(
        &run(&["analyze", &bad_df]),
        &["structure.Df", "l = 2 sensors"],
    );
}
