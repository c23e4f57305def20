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
use uio_fdi::observer::Measurement;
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

/// The samples of a run of `scenario`, and as text (y then u per row).
fn samples(sc: &Scenario, run: u64) -> (Vec<Row>, String) {
    let r = scenario::simulate(sc, run).unwrap();
    let rows: Vec<Row> = r
        .samples
        .iter()
        .map(|s| (s.y.iter().copied().collect(), s.u.iter().copied().collect()))
        .collect();
    let mut text = String::new();
    for (y, u) in &rows {
        let v: Vec<String> = y
            .iter()
            .chain(u.iter())
            .map(|x: &f64| format!("{x:?}"))
            .collect();
        text.push_str(&v.join(" "));
        text.push('\n');
    }
    (rows, text)
}

fn close(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1e-3)
}

/// Run the C and the library on the same samples; how many alarms
/// started and diagnoses were made (both sides agree on every one).
fn compare(file: &DetectorFile, scenario: &str, run: u64, tag: &str) -> (usize, usize) {
    let c = to_c(file, &ExportSettings::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let exe = build(&c, dir.path());
    let sc = Scenario::load(scenario.as_ref()).unwrap();
    let (rows, text) = samples(&sc, run);
    let mut child = Command::new(&exe)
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
    let lines: Vec<&str> = std::str::from_utf8(&out.stdout).unwrap().lines().collect();
    assert_eq!(lines.len(), rows.len(), "{tag}: one line per sample");
    let mut det = file.detector().unwrap();
    let nr = det.statistic().len();
    let (mut starts, mut diagnoses) = (0, 0);
    for (k, ((y, u), line)) in rows.iter().zip(&lines).enumerate() {
        let a = det.step(&Measurement { y, u, truth: None }).clone();
        let f: Vec<&str> = line.split(' ').collect();
        let at = |i: usize| f[i].parse::<f64>().unwrap();
        assert_eq!(f[0].parse::<usize>().unwrap(), a.k, "{tag}: sample {k}");
        assert_eq!(
            f[1].parse::<usize>().unwrap(),
            a.starts,
            "{tag}: starts at {k}"
        );
        assert_eq!(f[2] == "1", a.episode, "{tag}: episode at {k}");
        for ch in 0..nr {
            assert_eq!(f[3 + ch] == "1", a.alarm[ch], "{tag}: alarm {ch} at {k}");
            let (cs, rs) = (at(3 + nr + ch), det.statistic()[ch]);
            assert!(
                close(cs, rs),
                "{tag}: statistic {ch} at {k}: C {cs}, Rust {rs}"
            );
        }
        starts += a.starts;
        let rest = &f[3 + 2 * nr..];
        match a.diagnosis {
            None => assert!(rest.is_empty(), "{tag}: C diagnosed at {k}, Rust did not"),
            Some(d) => {
                diagnoses += 1;
                assert_eq!(rest.len(), 9, "{tag}: Rust diagnosed at {k}, C did not");
                let n = |i: usize| rest[i].parse::<i64>().unwrap();
                assert_eq!(n(1), d.alarm_k as i64, "{tag}: alarm_k at {k}");
                assert_eq!(n(2), d.decided_k as i64, "{tag}: decided_k at {k}");
                assert_eq!(n(3), d.onset_k as i64, "{tag}: onset at {k}");
                assert_eq!(
                    n(4),
                    d.sensor.map_or(-1, |s| s as i64),
                    "{tag}: sensor at {k}"
                );
                let ramp = d.shape == uio_fdi::detection::hypothesis::Shape::Ramp;
                assert_eq!(n(5) == 1, ramp, "{tag}: shape at {k}");
                assert_eq!(n(6) == 1, d.model_change, "{tag}: model change at {k}");
                let (size, gain) = (rest[7].parse().unwrap(), rest[8].parse().unwrap());
                assert!(
                    close(size, d.size),
                    "{tag}: size at {k}: C {size}, Rust {}",
                    d.size
                );
                assert!(
                    close(gain, d.gain),
                    "{tag}: gain at {k}: C {gain}, Rust {}",
                    d.gain
                );
            }
        }
    }
    (starts, diagnoses)
}

fn load(name: &str) -> DetectorFile {
    DetectorFile::load(format!("designs/detectors/{name}.detector.yaml").as_ref()).unwrap()
}

#[test]
fn shipped_uio_detectors_in_c_raise_the_alarms_and_diagnoses_detect_does() {
    for (name, scenario) in [
        ("torque-paper", "designs/scenarios/torque-paper.yaml"),
        ("torque-robust", "designs/scenarios/torque-paper.yaml"),
        (
            "puma560-robust",
            "designs/scenarios/robust/puma560-robust.yaml",
        ),
    ] {
        let (starts, diagnoses) = compare(&load(name), scenario, 0, name);
        eprintln!("{name}: {starts} alarms, {diagnoses} diagnoses");
        // The runs have faults: the comparison covers alarms, the fit and
        // the accommodation's replay, not only quiet samples.
        assert!(
            starts >= 2 && diagnoses >= 2,
            "{name}: {starts} alarms, {diagnoses} diagnoses"
        );
    }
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
        let (starts, diag) = compare(&f, sc, 1, &tag);
        eprintln!("{tag}: {starts} alarms, {diag} diagnoses");
        assert!(starts >= 2, "{tag}: {starts} alarms");
    }
}

#[test]
fn the_c_has_no_heap_no_mutable_global_and_names_what_it_cannot_export() {
    let c = to_c(&load("puma560-robust"), &ExportSettings::default()).unwrap();
    for word in ["malloc", "calloc", "realloc", "free(", "#include <stdio.h>"] {
        assert!(
            !c.source.contains(word) && !c.header.contains(word),
            "{word}"
        );
    }
    // Every file-scope `static` object is const (functions aside).
    for line in c.source.lines().filter(|l| l.starts_with("static ")) {
        assert!(
            line.starts_with("static const") || line.contains('('),
            "a mutable global: {line}"
        );
    }
    for (name, field, what) in [
        ("paper", "generators[1]", "EKF"),
        ("paper-robust", "generators[1]", "momentum"),
        ("torque-encoder", "generators[0]", "EKF"),
    ] {
        let e = to_c(&load(name), &ExportSettings::default()).unwrap_err();
        assert_eq!(e.field, field, "{name}");
        assert!(e.message.contains(what), "{name}: {}", e.message);
    }
    let mut band = load("torque-paper");
    band.test.kind = TestKind::Adaptive;
    let e = to_c(&band, &ExportSettings::default()).unwrap_err();
    assert_eq!(e.field, "test.kind");
    assert!(e.message.contains("adaptive"), "{}", e.message);
    let mut model_change = load("torque-paper");
    model_change.isolation.model_change = true;
    let e = to_c(&model_change, &ExportSettings::default()).unwrap_err();
    assert_eq!(e.field, "isolation.model_change");
    let mut mixed = load("torque-paper");
    let mut grouped = load("paper");
    mixed.test.channels = std::mem::take(&mut grouped.test.channels);
    mixed
        .test
        .channels
        .iter_mut()
        .for_each(|c| c.channels = vec![1]);
    assert_eq!(
        to_c(&mixed, &ExportSettings::default()).unwrap_err().field,
        "test.channels"
    );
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
