//! Plants other than the paper's closed-form arm through the binary: a
//! linear plant (`plant: linear`) and the 6-DOF PUMA 560 from URDF, with
//! `analyze`, `design`, `check`, `simulate`, `evaluate`, `calibrate` and
//! `detect`; bad URDF, scenarios that do not fit the plant and the EKF
//! (which needs the closed-form arm) are refused with exit code 2.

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

/// A scenario file in `dir` on the spec `spec` with the YAML `body`.
fn scenario(dir: &Path, name: &str, spec: &str, body: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, format!("spec: {spec}\n{body}")).unwrap();
    p.display().to_string()
}

#[test]
fn the_linear_plant_is_simulated_calibrated_and_detected_on() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sc = repo("designs/scenarios/plants/dc-motor.yaml");
    let csv = d.join("run.csv").display().to_string();
    ok(&run(&["simulate", &sc, "--csv", &csv, "--run", "5"]));
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("t,x1,x2,x3,y1,y2,y3,u1,f1,f2,f3,d1"),
        "columns named from the plant"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 10_001);
    let at = |t: f64| rows.iter().find(|r| (r[0] - t).abs() < 1e-9).unwrap();
    // The open-loop input u = 6 sin(2 t), the tachometer fault on f2 over
    // [3, 5) s and the load torque over [5.5, 8) s.
    assert!((at(1.0)[7] - 6.0 * 2.0f64.sin()).abs() < 1e-12);
    assert_eq!((at(2.9)[9], at(4.0)[9], at(5.0)[9]), (0.0, 0.5, 0.0));
    assert_eq!((at(5.0)[11], at(6.0)[11]), (0.0, 0.002));

    let (dz, observer) = design(&repo("designs/dc-motor.yaml"), d, "qp", &[]);
    ok(&dz);
    let detector = d.join("dc.detector.yaml").display().to_string();
    ok(&run(&[
        "calibrate",
        "--scenario",
        &sc,
        "--observer",
        &observer,
        "--test",
        "cusum",
        "--calibration-hours",
        "0.3",
        "-o",
        &detector,
    ]));
    // On the run simulated above (not a calibration run): the tachometer
    // is blamed while its fault acts.
    let alarms = ok(&run(&["detect", &detector, "--csv", &csv, "--raw"]));
    let blamed = |sensor: &str, from: f64, to: f64| {
        alarms.lines().skip(1).any(|l| {
            let c: Vec<&str> = l.split(',').collect();
            let start: f64 = c[0].parse().unwrap();
            c[3] == sensor && (from..to).contains(&start)
        })
    };
    assert!(blamed("2", 3.0, 3.5), "{alarms}");
    // The current sensor's fault raises an alarm of its own as it starts
    // (residual 3; the first alarm still runs, so it is not isolated).
    let raised = alarms.lines().skip(1).any(|l| {
        let c: Vec<&str> = l.split(',').collect();
        c[2] == "3" && (6.5..7.0).contains(&c[0].parse::<f64>().unwrap())
    });
    assert!(raised, "{alarms}");

    // The EKF integrates an arm's nonlinear model: refused, naming the plant.
    assert_fails(
        &run(&["evaluate", "--scenario", &sc, "--ekf"]),
        &["a linear plant", "robot arm"],
    );
    // So does the momentum observer.
    assert_fails(
        &run(&["evaluate", "--scenario", &sc, "--momentum"]),
        &["--momentum", "momentum observer", "a linear plant"],
    );
    // Scenarios are checked against the plant's sizes and kind.
    let spec = repo("designs/dc-motor.yaml");
    for (body, needles) in [
        (
            "duration: 1\nseed: 1\nnoise_variance: [0.01, 0.01, 0.01, 0.01]\n",
            &["noise_variance", "4 entries", "3 sensors"][..],
        ),
        (
            "duration: 1\nseed: 1\nnoise_variance: [0, 0, 0]\ninitial_state: [1, 2]\n",
            &["initial_state", "3 states"],
        ),
        (
            "duration: 1\nseed: 1\nnoise_variance: [0, 0, 0]\nfaults: [{sensor: 4, shape: step, magnitude: 1, start: 0.5}]\n",
            &["faults[0].sensor", "column k of Bf/Df", "3 faults"],
        ),
        (
            "duration: 1\nseed: 1\nnoise_variance: [0, 0, 0]\ndisturbances: [{channel: 1, entry: torque, magnitude: 1, start: 0.5}]\n",
            &["disturbances[0].entry", "B_d"],
        ),
        (
            "duration: 1\nseed: 1\nnoise_variance: [0, 0, 0]\ndisturbances: [{channel: 2, magnitude: 1, start: 0.5}]\n",
            &["disturbances[0].channel", "column c of Bd/Dd", "has 1"],
        ),
        (
            "duration: 1\nseed: 1\nnoise_variance: [0, 0, 0]\nreference: {amplitude: 1, omega: 1}\n",
            &["reference", "input"],
        ),
        (
            "duration: 1\nseed: 1\nnoise_variance: [0, 0, 0]\ntruth_scale: {p: 2}\n",
            &["truth_scale", "linear plant"],
        ),
    ] {
        let p = scenario(d, "bad.yaml", &spec, body);
        assert_fails(&run(&["simulate", &p, "--csv", "/dev/null"]), needles);
    }
}

#[test]
fn the_puma_runs_under_its_joint_pids() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sc = repo("designs/scenarios/plants/puma560.yaml");
    let csv = d.join("puma.csv").display().to_string();
    let out = run(&["simulate", &sc, "--csv", &csv]);
    let said = String::from_utf8_lossy(&out.stderr).into_owned();
    ok(&out);
    let text = std::fs::read_to_string(&csv).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    assert_eq!(header.len(), 1 + 12 + 12 + 6 + 12 + 6);
    assert_eq!(
        (header[1], header[7], header[12], header[13]),
        ("q1", "dq1", "dq6", "y1")
    );
    // Every joint tracks 0.5 sin(t) under gravity within a fifth of the
    // amplitude (the integral holds the arm up).
    let rms: Vec<f64> = said
        .lines()
        .find(|l| l.starts_with("RMS tracking error"))
        .unwrap()
        .split("joint ")
        .skip(1)
        .map(|p| p.split_whitespace().nth(1).unwrap().parse().unwrap())
        .collect();
    assert_eq!(rms.len(), 6, "{said}");
    assert!(rms.iter().all(|e| *e < 0.1), "{said}");

    // A URDF spec without a controller runs no scenario, and says why.
    let text = std::fs::read_to_string(repo("designs/puma560.yaml")).unwrap();
    let start = text.find("controller:").unwrap();
    let end = text.find("sampling:").unwrap();
    let bare = format!("{}{}", &text[..start], &text[end..]).replace(
        "robots/puma560-akb.urdf",
        &repo("designs/robots/puma560-akb.urdf"),
    );
    let spec = d.join("bare.yaml");
    std::fs::write(&spec, &bare).unwrap();
    let noise = format!("[{}]", ["0"; 12].join(", "));
    let p = scenario(
        d,
        "s.yaml",
        spec.to_str().unwrap(),
        &format!("duration: 1\nseed: 1\nnoise_variance: {noise}\n"),
    );
    assert_fails(
        &run(&["simulate", &p, "--csv", "/dev/null"]),
        &["puma560", "controller", "reference"],
    );
    // Half a controller, or gains for the wrong number of joints.
    let half = bare.replace(
        "sampling:",
        "reference: {amplitude: 1, omega: 1}\nsampling:",
    );
    std::fs::write(&spec, half).unwrap();
    assert_fails(
        &run(&["analyze", spec.to_str().unwrap()]),
        &["controller", "missing"],
    );
    let short = text
        .replace("kp: [673, 582, 71.0, 0.383, 0.144, 0.009]", "kp: [1, 2]")
        .replace(
            "robots/puma560-akb.urdf",
            &repo("designs/robots/puma560-akb.urdf"),
        );
    std::fs::write(&spec, short).unwrap();
    assert_fails(
        &run(&["analyze", spec.to_str().unwrap()]),
        &["controller.kp", "2 entries", "6 joints"],
    );
    // A faulty angle sensor beyond the twelve.
    let p = scenario(
        d,
        "s.yaml",
        &repo("designs/puma560.yaml"),
        &format!(
            "duration: 1\nseed: 1\nnoise_variance: {noise}\nfaults: [{{sensor: 13, shape: step, magnitude: 1, start: 0.5}}]\n"
        ),
    );
    assert_fails(
        &run(&["simulate", &p, "--csv", "/dev/null"]),
        &["faults[0].sensor", "from 1 to 12", "y1 = q1"],
    );
}

#[test]
fn the_puma_is_evaluated() {
    let dir = tempfile::tempdir().unwrap();
    let (d, observer) = design(&repo("designs/puma560.yaml"), dir.path(), "qp", &[]);
    ok(&d);
    let sc = repo("designs/scenarios/plants/puma560.yaml");
    let out = ok(&run(&[
        "evaluate",
        "--scenario",
        &sc,
        "--observer",
        &observer,
        "--ekf",
        "--test",
        "cusum",
        "--false-alarm-rate",
        "10",
        "--calibration-hours",
        "0.2",
        "--runs",
        "4",
        "--format",
        "yaml",
    ]));
    let v: serde_yaml::Value = serde_yaml::from_str(&out).unwrap();
    // The EKF on the 12-state arm (complex-step Jacobians of the URDF
    // model) finds the encoder offset at once.
    let ekf = &v["results"][1];
    assert_eq!(ekf["detector"].as_str(), Some("ekf/cusum"), "{out}");
    assert_eq!(
        ekf["faults"][0]["detection_rate"].as_f64(),
        Some(1.0),
        "{out}"
    );
    assert!(
        ekf["faults"][0]["max_delay_s"].as_f64().unwrap() < 0.1,
        "{out}"
    );
    // It has no detector-file form on a URDF arm yet: calibrate says so
    // before any run.
    let det = dir.path().join("ekf.detector.yaml");
    assert_fails(
        &run(&[
            "calibrate",
            "--scenario",
            &sc,
            "--ekf",
            "--test",
            "cusum",
            "-o",
            det.to_str().unwrap(),
        ]),
        &["--ekf", "URDF arm", "detector file"],
    );
    assert!(!det.exists());
    // Its process noise must have one entry per state.
    let text = std::fs::read_to_string(repo("designs/puma560.yaml"))
        .unwrap()
        .replace(
            "robots/puma560-akb.urdf",
            &repo("designs/robots/puma560-akb.urdf"),
        );
    let spec = dir.path().join("q.yaml");
    std::fs::write(
        &spec,
        text.replace(
            "  substeps: 1",
            "  substeps: 1\n  process_noise: [1, 2, 3, 4]",
        ),
    )
    .unwrap();
    assert_fails(
        &run(&["analyze", spec.to_str().unwrap()]),
        &["ekf.process_noise", "4 entries", "12 states"],
    );
    let r = &v["results"][0];
    assert_eq!(r["scenario"].as_str(), Some("puma560"), "{out}");
    // Both faults (an encoder offset on q2, a ramp on dq3) are found in
    // every run, within the 5 s horizon.
    let faults = r["faults"].as_sequence().unwrap();
    assert_eq!(faults.len(), 2, "{out}");
    for f in faults {
        assert_eq!(f["detection_rate"].as_f64(), Some(1.0), "{out}");
        assert!(f["max_delay_s"].as_f64().unwrap() < 5.0, "{out}");
    }
    // Twelve residual channels, thresholds from the budget: the six the
    // design zeroes are never tested, the others finite.
    let thr: Vec<f64> = serde_yaml::from_value(r["thresholds"].clone()).unwrap();
    assert_eq!(thr.len(), 12);
    let zero: Vec<bool> = serde_yaml::from_value(r["zero_by_design"].clone()).unwrap();
    for (t, z) in thr.iter().zip(&zero) {
        assert_eq!(t.is_finite(), !z, "{out}");
    }
    assert!(
        r["held_out"]["false_alarms"]["per_hour"].as_f64().unwrap() < 20.0,
        "{out}"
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

#[test]
fn a_simulation_with_more_faults_than_a_sample_holds_is_refused() {
    // 40 fault columns are a valid structure (at most 64), but a Sample
    // holds at most 32 values per kind: the scenario says so.
    let dir = tempfile::tempdir().unwrap();
    let cols = |v: &str| format!("[{}]", vec![v; 40].join(", "));
    let spec = format!(
        "plant: linear\nlinear:\n  A_c: [[-1, 0, 0], [0, -1, 0], [0, 0, -1]]\n  B_c: [[1], [0], [0]]\n  C: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\nsampling: {{dt: 0.01}}\nstructure:\n  Bf: [{z}, {z}, {z}]\n  Df: [{o}, {z}, {z}]\n  Bd: [[0], [1], [0]]\n  Dd: [[0], [0], [0]]\n",
        z = cols("0"),
        o = cols("1"),
    );
    let p = dir.path().join("wide.yaml");
    std::fs::write(&p, spec).unwrap();
    let sc = scenario(
        dir.path(),
        "s.yaml",
        p.to_str().unwrap(),
        "duration: 1\nseed: 1\nnoise_variance: [0, 0, 0]\n",
    );
    assert_fails(
        &run(&["simulate", &sc, "--csv", "/dev/null"]),
        &["40 faults", "at most 32"],
    );
}
