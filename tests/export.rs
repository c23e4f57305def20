//! The C export: the exported detector, compiled by the system C compiler
//! with every warning an error, run on scenario runs with faults, against
//! the library's `Detector::step` (what `detect` runs) sample by sample:
//! the same alarms, episodes and diagnoses, statistics and sizes within
//! 1e-9 relative. Variants of a shipped detector cover the settings the
//! shipped ones do not use (CUSUM, every GLR reference, ramps, verified
//! accommodation).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use uio_fdi::detection::{DetectorFile, Reference, TestKind};
use uio_fdi::export::{CSource, ExportSettings, to_c};
use uio_fdi::observer::{CompensationRecord, GeneratorRecord, Measurement, StateBound};
use uio_fdi::scenario::{self, Scenario};

const FLAGS: &[&str] = &[
    "-std=c99",
    "-Wall",
    "-Wextra",
    "-Werror",
    "-pedantic",
    "-O2",
];

/// A driver that feeds stdin's rows (y then u) and prints each output.
fn driver(name: &str) -> String {
    let u = name.to_ascii_uppercase();
    format!(
        r#"#include "{name}.h"
#include <stdio.h>
int main(void) {{
    static {name}_state s;
    {name}_output out;
    double y[{u}_NY], u[{u}_NU];
    int i;
    {name}_init(&s);
    for (;;) {{
        for (i = 0; i < {u}_NY; i++) if (scanf("%lf", &y[i]) != 1) return 0;
        for (i = 0; i < {u}_NU; i++) if (scanf("%lf", &u[i]) != 1) return 1;
        if ({name}_step(&s, y, u, &out) != {u}_OK) return 2;
        printf("%lld %d %d", (long long)out.k, out.starts, out.episode);
        for (i = 0; i < {u}_NR; i++) printf(" %d", out.alarm[i]);
        for (i = 0; i < {u}_NR; i++) printf(" %d", out.started[i]);
        for (i = 0; i < {u}_NR; i++) printf(" %.17g", out.statistic[i]);
        if (out.diagnosed)
            printf(" D %lld %lld %lld %d %d %d %.17g %.17g", (long long)out.diagnosis.alarm_k,
                   (long long)out.diagnosis.decided_k, (long long)out.diagnosis.onset_k,
                   out.diagnosis.sensor, out.diagnosis.ramp, out.diagnosis.model_change,
                   out.diagnosis.size, out.diagnosis.gain);
        printf("\n");
    }}
}}
"#
    )
}

/// Write, compile and link the export with the driver; the program.
fn build(c: &CSource, dir: &Path) -> PathBuf {
    c.write(dir).unwrap();
    std::fs::write(dir.join("main.c"), driver(&c.name)).unwrap();
    let exe = dir.join("run");
    let source = dir.join(format!("{}.c", c.name));
    cc(&[
        "-o".as_ref(),
        exe.as_os_str(),
        source.as_os_str(),
        dir.join("main.c").as_os_str(),
        "-lm".as_ref(),
    ]);
    exe
}

/// `cc` with [`FLAGS`] and `args`; fails the test with the compiler's words.
fn cc(args: &[&std::ffi::OsStr]) {
    let out = Command::new("cc")
        .args(FLAGS)
        .args(args)
        .output()
        .expect("a C compiler (cc)");
    assert!(
        out.status.success(),
        "cc {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// One sample: y and u.
type Row = (Vec<f64>, Vec<f64>);

/// Samples as the driver reads them: y then u per row, each value in its
/// shortest round-trip form.
fn text_of(rows: &[Row]) -> String {
    let mut text = String::new();
    for (y, u) in rows {
        let v: Vec<String> = y.iter().chain(u).map(|x| format!("{x:?}")).collect();
        text.push_str(&v.join(" "));
        text.push('\n');
    }
    text
}

/// The samples of a run of `scenario`, and as text (y then u per row).
fn samples(sc: &Scenario, run: u64) -> (Vec<Row>, String) {
    let r = scenario::simulate(sc, run).unwrap();
    let rows: Vec<Row> = r
        .samples
        .iter()
        .map(|s| (s.y.iter().copied().collect(), s.u.iter().copied().collect()))
        .collect();
    let text = text_of(&rows);
    (rows, text)
}

/// The driver's output for the samples `text` (y then u per row).
fn run_c(exe: &Path, text: String, tag: &str) -> String {
    let mut child = Command::new(exe)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let feeder = std::thread::spawn(move || {
        use std::io::Write;
        stdin.write_all(text.as_bytes()).unwrap();
    });
    let out = child.wait_with_output().unwrap();
    feeder.join().unwrap();
    assert!(out.status.success(), "{tag}: the C driver failed");
    String::from_utf8(out.stdout).unwrap()
}

fn close(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-3)
}

/// What a comparison covered (both sides agree on every one).
#[derive(Debug, Default, Clone, Copy)]
struct Covered {
    /// Alarms started.
    starts: usize,
    /// Diagnoses made.
    diagnoses: usize,
    /// Diagnoses of a model change.
    model_changes: usize,
}

/// Run the C and the library on the same samples; what they agreed on.
fn compare(file: &DetectorFile, scenario: &str, run: u64, tag: &str) -> Covered {
    let c = to_c(file, &ExportSettings::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let exe = build(&c, dir.path());
    let sc = Scenario::load(scenario.as_ref()).unwrap();
    let (rows, text) = samples(&sc, run);
    let out = run_c(&exe, text, tag);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), rows.len(), "{tag}: one line per sample");
    let mut det = file.detector().unwrap();
    let nr = det.statistic().len();
    let mut covered = Covered::default();
    for (k, ((y, u), line)) in rows.iter().zip(&lines).enumerate() {
        let a = det.step(&Measurement { y, u, truth: None }).clone();
        let (c, stat) = parse_line(line, nr);
        assert_eq!(c.k, a.k, "{tag}: sample {k}");
        assert_eq!(c.starts, a.starts, "{tag}: starts at {k}");
        assert_eq!(c.episode, a.episode, "{tag}: episode at {k}");
        assert_eq!(c.alarm, a.alarm, "{tag}: alarms at {k}");
        assert_eq!(c.started, a.started, "{tag}: starts per channel at {k}");
        for (ch, (cs, rs)) in stat.iter().zip(det.statistic()).enumerate() {
            assert!(
                close(*cs, *rs),
                "{tag}: statistic {ch} at {k}: C {cs}, Rust {rs}"
            );
        }
        covered.starts += a.starts;
        match (c.diagnosis, a.diagnosis) {
            (None, None) => {}
            (Some(cd), Some(d)) => {
                covered.diagnoses += 1;
                covered.model_changes += usize::from(d.model_change);
                assert_eq!(cd.alarm_k, d.alarm_k, "{tag}: alarm_k at {k}");
                assert_eq!(cd.decided_k, d.decided_k, "{tag}: decided_k at {k}");
                assert_eq!(cd.onset_k, d.onset_k, "{tag}: onset at {k}");
                assert_eq!(cd.sensor, d.sensor, "{tag}: sensor at {k}");
                assert_eq!(cd.shape, d.shape, "{tag}: shape at {k}");
                assert_eq!(
                    cd.model_change, d.model_change,
                    "{tag}: model change at {k}"
                );
                assert!(
                    close(cd.size, d.size),
                    "{tag}: size at {k}: C {}, Rust {}",
                    cd.size,
                    d.size
                );
                assert!(
                    close(cd.gain, d.gain),
                    "{tag}: gain at {k}: C {}, Rust {}",
                    cd.gain,
                    d.gain
                );
            }
            (cd, d) => panic!(
                "{tag}: at {k} the C diagnosed: {}, the Rust: {}",
                cd.is_some(),
                d.is_some()
            ),
        }
    }
    covered
}

/// The shipped detectors.
const SHIPPED: [&str; 6] = [
    "paper",
    "paper-robust",
    "torque-encoder",
    "torque-paper",
    "torque-robust",
    "puma560-robust",
];

fn load(name: &str) -> DetectorFile {
    DetectorFile::load(format!("designs/detectors/{name}.detector.yaml").as_ref()).unwrap()
}

#[test]
fn shipped_detectors_in_c_raise_the_alarms_and_diagnoses_detect_does() {
    for name in SHIPPED {
        // A faulty run of the detector's own scenario (paper-robust's run 0
        // has one diagnosis only).
        let (scenario, run) = match name {
            "paper" => ("paper.yaml", 0),
            "paper-robust" => ("robust/paper-robust.yaml", 1),
            "torque-encoder" => ("torque-encoder.yaml", 0),
            "torque-paper" | "torque-robust" => ("torque-paper.yaml", 0),
            "puma560-robust" => ("robust/puma560-robust.yaml", 0),
            other => panic!("no scenario for {other}"),
        };
        let c = compare(
            &load(name),
            &format!("designs/scenarios/{scenario}"),
            run,
            name,
        );
        eprintln!("{name}: {c:?}");
        // The runs have faults: the comparison covers alarms, the fit and
        // the accommodation's replay, not only quiet samples.
        assert!(c.starts >= 2 && c.diagnoses >= 2, "{name}: {c:?}");
    }
}

/// One line of the driver's output: the library's alarms (k, starts,
/// episode, alarms and starts per channel, diagnosis) and the statistics.
fn parse_line(line: &str, nr: usize) -> (uio_fdi::detection::Alarms, Vec<f64>) {
    use uio_fdi::detection::hypothesis::Shape;
    let f: Vec<&str> = line.split(' ').collect();
    let mut a = uio_fdi::detection::Alarms::new(nr);
    a.k = f[0].parse().unwrap();
    a.starts = f[1].parse().unwrap();
    a.episode = f[2] == "1";
    for ch in 0..nr {
        a.alarm[ch] = f[3 + ch] == "1";
        a.started[ch] = f[3 + nr + ch] == "1";
    }
    let stat = (0..nr)
        .map(|ch| f[3 + 2 * nr + ch].parse().unwrap())
        .collect();
    let rest = &f[3 + 3 * nr..];
    if !rest.is_empty() {
        assert_eq!(rest.len(), 9, "a diagnosis of 9 fields: {line}");
        let n = |i: usize| rest[i].parse::<i64>().unwrap();
        a.diagnosis = Some(uio_fdi::detection::Diagnosis {
            alarm_k: n(1) as usize,
            decided_k: n(2) as usize,
            onset_k: n(3) as usize,
            sensor: (n(4) >= 0).then(|| n(4) as usize),
            shape: if n(5) == 1 { Shape::Ramp } else { Shape::Step },
            model_change: n(6) == 1,
            size: rest[7].parse().unwrap(),
            gain: rest[8].parse().unwrap(),
        });
    }
    (a, stat)
}

#[test]
fn the_c_on_a_log_writes_the_episodes_detect_writes() {
    // The commands themselves: `simulate --csv` writes a log, `detect
    // --csv` its episodes; the C, fed the same log, gives the same rows
    // (sizes within 1e-9 relative).
    let exe = env!("CARGO_BIN_EXE_uio-fdi");
    for (name, scenario) in [
        ("paper", "paper.yaml"),
        ("paper-robust", "robust/paper-pickup.yaml"),
        ("torque-encoder", "torque-encoder.yaml"),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let (log, episodes) = (dir.path().join("log.csv"), dir.path().join("ep.csv"));
        let detector = format!("designs/detectors/{name}.detector.yaml");
        for args in [
            vec![
                "simulate".to_string(),
                format!("designs/scenarios/{scenario}"),
                "--csv".into(),
                log.display().to_string(),
            ],
            vec![
                "detect".into(),
                detector.clone(),
                "--csv".into(),
                log.display().to_string(),
                "-o".into(),
                episodes.display().to_string(),
            ],
        ] {
            let out = Command::new(exe).args(&args).output().unwrap();
            assert!(
                out.status.success(),
                "{args:?}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        let file = load(name);
        let data = uio_fdi::logs::Log::read(&log, file.sensors, file.inputs, file.dt).unwrap();
        let rows: Vec<Row> = data
            .y
            .chunks(file.sensors)
            .zip(data.u.chunks(file.inputs))
            .map(|(y, u)| (y.to_vec(), u.to_vec()))
            .collect();
        let text = text_of(&rows);
        let c = to_c(&file, &ExportSettings::default()).unwrap();
        let built = tempfile::tempdir().unwrap();
        let out = run_c(&build(&c, built.path()), text, name);
        let nr = file.rule.threshold.len();
        let mut tracker = uio_fdi::detection::EpisodeTracker::new();
        for line in out.lines() {
            tracker.observe(&parse_line(line, nr).0);
        }
        let episodes_c: Vec<_> = tracker
            .done
            .into_iter()
            .map(|episode| uio_fdi::evaluate::RunEpisode { run: 0, episode })
            .collect();
        let mut ours = Vec::new();
        uio_fdi::evaluate::write_episodes_csv(&mut ours, &episodes_c, data.dt, data.t0, false)
            .unwrap();
        let ours = String::from_utf8(ours).unwrap();
        let theirs = std::fs::read_to_string(&episodes).unwrap();
        let (ours, theirs): (Vec<&str>, Vec<&str>) =
            (ours.lines().collect(), theirs.lines().collect());
        assert_eq!(
            ours.len(),
            theirs.len(),
            "{name}: episodes\n{ours:?}\n{theirs:?}"
        );
        assert!(ours.len() >= 3, "{name}: {} episodes", ours.len() - 1);
        assert_eq!(ours[0], theirs[0], "{name}: header");
        for (a, b) in ours.iter().zip(&theirs).skip(1) {
            let (fa, fb): (Vec<&str>, Vec<&str>) = (a.split(',').collect(), b.split(',').collect());
            assert_eq!(fa.len(), fb.len(), "{name}: {a} / {b}");
            for (i, (x, y)) in fa.iter().zip(&fb).enumerate() {
                if i == 3 && !x.is_empty() && !y.is_empty() {
                    let (x, y): (f64, f64) = (x.parse().unwrap(), y.parse().unwrap());
                    assert!(close(x, y), "{name}: size {x} / {y}");
                } else {
                    assert_eq!(x, y, "{name}: {a} / {b}");
                }
            }
        }
        eprintln!("{name}: {} episodes as detect writes them", ours.len() - 1);
    }
}

#[test]
fn a_payload_picked_up_is_a_model_change_in_c_too() {
    // paper-robust tells a model change from a sensor fault, and its
    // momentum observer then starts its parameter estimate over: the
    // pickup scenario's runs reach both.
    let c = compare(
        &load("paper-robust"),
        "designs/scenarios/robust/paper-pickup.yaml",
        0,
        "paper-robust, pickup",
    );
    eprintln!("paper-robust, pickup: {c:?}");
    assert!(c.model_changes >= 1, "{c:?}");
}

#[test]
fn variants_cover_cusum_every_glr_reference_ramps_and_verified_accommodation() {
    let base = load("torque-paper");
    let sc = "designs/scenarios/torque-paper.yaml";
    let mut variants = vec![];
    for reference in [Reference::Extrapolated, Reference::Trend, Reference::Drift] {
        let mut f = base.clone();
        f.test.glr.reference = reference;
        if reference == Reference::Drift {
            f.test.glr.max_drift = 0.002;
            f.test.glr.drift_weight = 2.0;
        }
        variants.push((format!("glr {reference}"), f));
    }
    let mut cusum = base.clone();
    cusum.test.kind = TestKind::Cusum;
    // A CUSUM statistic is on another scale than the GLR's.
    cusum.rule.threshold = vec![12.0; cusum.rule.threshold.len()];
    variants.push(("cusum".into(), cusum));
    let mut ramps = base.clone();
    ramps.isolation.hypotheses = uio_fdi::detection::Hypotheses::StepAndRamp;
    ramps.isolation.reference = Reference::Trend;
    variants.push(("step and ramp, trend".into(), ramps));
    let mut verified = base.clone();
    verified.isolation.verify = true;
    variants.push(("verified accommodation".into(), verified));
    // A drift of a rate sensor under step hypotheses: corrections that do
    // not explain the alarm are withdrawn (the replay run back).
    let mut puma = load("puma560-robust");
    puma.isolation.verify = true;
    variants.push(("verified accommodation, puma560".into(), puma));
    let mut plain = base.clone();
    plain.isolation.accommodate = false;
    plain.signatures = None;
    variants.push(("no isolation".into(), plain));
    for (tag, f) in variants {
        f.check().unwrap();
        let sc = if tag.contains("puma560") {
            "designs/scenarios/robust/puma560-robust.yaml"
        } else {
            sc
        };
        let c = compare(&f, sc, 1, &tag);
        eprintln!("{tag}: {c:?}");
        assert!(c.starts >= 2, "{tag}: {c:?}");
    }
}

/// `m` as rows.
fn rows(m: &nalgebra::DMatrix<f64>) -> Vec<Vec<f64>> {
    m.row_iter().map(|r| r.iter().copied().collect()).collect()
}

#[test]
fn variants_cover_compensation_ekf_and_momentum_settings_and_channel_groups() {
    let mut variants = vec![];
    // torque-paper's UIO with the nonlinear compensation of its plant.
    let plant = uio_fdi::spec::DesignSpec::load("designs/manipulator-2dof-torque.yaml".as_ref())
        .unwrap()
        .plant;
    let (cont, disc) = uio_fdi::model::linear_models(&plant).unwrap();
    let arm = *plant.two_link().unwrap();
    let mut compensated = load("torque-paper");
    let GeneratorRecord::Uio { compensation, .. } = &mut compensated.generators[0] else {
        panic!("torque-paper's generator is a UIO");
    };
    *compensation = Some(CompensationRecord {
        p: arm.p,
        fd: arm.fd,
        fs: arm.fs,
        coulomb_smoothing: plant.coulomb_smoothing,
        dt: plant.dt,
        settings: Default::default(),
        x_e: std::array::from_fn(|i| cont.x_e[i]),
        A: rows(&disc.A),
        B: rows(&disc.B),
    });
    variants.push(("compensated UIO", compensated, "torque-paper.yaml"));
    let mut posterior = load("torque-encoder");
    let GeneratorRecord::Ekf { settings, .. } = &mut posterior.generators[0] else {
        panic!("torque-encoder's generator is an EKF");
    };
    settings.residual = uio_fdi::model::EkfResidual::Posterior;
    variants.push(("EKF posterior residual", posterior, "torque-encoder.yaml"));
    for (tag, adapt, bound) in [
        ("momentum without estimation", false, false),
        ("momentum with a fitted bound", true, true),
    ] {
        let mut f = load("paper-robust");
        let GeneratorRecord::Momentum { settings, .. } = &mut f.generators[1] else {
            panic!("paper-robust's second generator is a momentum observer");
        };
        if !adapt {
            settings.adapt = None;
        }
        if bound {
            settings.bound = Some(StateBound {
                c: vec![0.5, 0.2],
                acc: vec![0.02, 0.01],
                vel: vec![0.3, 0.1],
            });
        }
        variants.push((tag, f, "robust/paper-robust.yaml"));
    }
    // The paper's groups the other way round: CUSUM on the UIO's
    // channels, the GLR on the EKF's.
    let mut swapped = load("paper");
    let glr = swapped.test.glr;
    swapped.test.kind = TestKind::Cusum;
    let group = &mut swapped.test.channels[0];
    group.kind = TestKind::Glr;
    group.glr = glr;
    swapped.rule.threshold[..2].fill(12.0);
    variants.push(("cusum main, glr group", swapped, "paper.yaml"));
    for (tag, f, scenario) in variants {
        f.check().unwrap();
        let c = compare(&f, &format!("designs/scenarios/{scenario}"), 1, tag);
        eprintln!("{tag}: {c:?}");
        assert!(c.starts >= 2, "{tag}: {c:?}");
    }
}

#[test]
fn the_c_has_no_heap_no_mutable_global_and_names_what_it_cannot_export() {
    // SHIPPED is every detector designs/detectors holds.
    let mut on_disk: Vec<String> = std::fs::read_dir("designs/detectors")
        .unwrap()
        .filter_map(|e| {
            let name = e.unwrap().file_name().into_string().unwrap();
            name.strip_suffix(".detector.yaml").map(str::to_string)
        })
        .collect();
    on_disk.sort();
    let mut shipped: Vec<String> = SHIPPED.iter().map(|s| s.to_string()).collect();
    shipped.sort();
    assert_eq!(on_disk, shipped);
    for name in SHIPPED {
        let c = to_c(&load(name), &ExportSettings::default()).unwrap();
        for word in ["malloc", "calloc", "realloc", "free(", "#include <stdio.h>"] {
            assert!(
                !c.source.contains(word) && !c.header.contains(word),
                "{name}: {word}"
            );
        }
        // Every file-scope `static` object is const (functions aside).
        for line in c.source.lines().filter(|l| l.starts_with("static ")) {
            assert!(
                line.starts_with("static const") || line.contains('('),
                "{name}: a mutable global: {line}"
            );
        }
    }
    // Every shipped detector exports; what a detector file can hold but C
    // does not run is refused naming the field.
    let mut truth = load("torque-encoder");
    let GeneratorRecord::Ekf { settings, .. } = &mut truth.generators[0] else {
        panic!("torque-encoder's generator is an EKF");
    };
    settings.residual = uio_fdi::model::EkfResidual::StateError;
    let e = to_c(&truth, &ExportSettings::default()).unwrap_err();
    assert_eq!(e.field, "generators[0]");
    assert!(e.message.contains("true state"), "{}", e.message);
    let mut band = load("torque-paper");
    band.test.kind = TestKind::Adaptive;
    let e = to_c(&band, &ExportSettings::default()).unwrap_err();
    assert_eq!(e.field, "test.kind");
    assert!(e.message.contains("adaptive"), "{}", e.message);
    // Two GLRs with different settings: the C carries one.
    let mut two = load("paper");
    two.test.channels[0].kind = TestKind::Glr;
    two.test.channels[0].glr.reference = Reference::Level;
    let e = to_c(&two, &ExportSettings::default()).unwrap_err();
    assert_eq!(e.field, "test.channels[0]");
    assert!(e.message.contains("second GLR"), "{}", e.message);
    let bad = ExportSettings {
        name: Some("9lives".into()),
    };
    assert_eq!(to_c(&load("torque-paper"), &bad).unwrap_err().field, "name");
}

#[test]
fn the_docs_c_example_compiles_against_the_export() {
    let page = std::fs::read_to_string("docs/robot.md").unwrap();
    let start = page.find("```c\n").expect("a C block in docs/robot.md") + 5;
    let end = start + page[start..].find("```").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let c = to_c(&load("torque-paper"), &ExportSettings::default()).unwrap();
    c.write(dir.path()).unwrap();
    std::fs::write(dir.path().join("loop.c"), &page[start..end]).unwrap();
    let (obj, src) = (dir.path().join("loop.o"), dir.path().join("loop.c"));
    cc(&[
        "-c".as_ref(),
        "-o".as_ref(),
        obj.as_os_str(),
        src.as_os_str(),
    ]);
    // The state's size the example's comment gives is the one it has.
    let said: usize = page[start..end]
        .split("/* ")
        .find_map(bytes_said)
        .expect("the state's size in the example's comment");
    let size = dir.path().join("size.c");
    std::fs::write(
        &size,
        "#include \"torque_paper.h\"\n#include <stdio.h>\n\
         int main(void) { printf(\"%zu\", torque_paper_state_size()); return 0; }\n",
    )
    .unwrap();
    let (exe, lib) = (dir.path().join("size"), dir.path().join("torque_paper.c"));
    cc(&[
        "-o".as_ref(),
        exe.as_os_str(),
        size.as_os_str(),
        lib.as_os_str(),
        "-lm".as_ref(),
    ]);
    let out = Command::new(&exe).output().unwrap();
    assert_eq!(String::from_utf8(out.stdout).unwrap(), said.to_string());
}

/// The number before " bytes" at the start of a comment, without its commas.
fn bytes_said(comment: &str) -> Option<usize> {
    let (n, _) = comment.split_once(" bytes")?;
    n.replace(',', "").parse().ok()
}
