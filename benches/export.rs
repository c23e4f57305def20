//! Per-sample cost of an exported detector's C step against the Rust
//! `Detector::step` it mirrors, on run 0 of the detector's own scenario
//! (faults, diagnoses and accommodation's replays included): each shipped
//! detector, reset before every run of the samples.
//! Goal (issue 23): the C step costs at most the Rust step.
//!
//! The C is compiled here by the system compiler (`cc -std=c99 -O2
//! -shared -fPIC`, what a controller build would use) and loaded with
//! `dlopen`, so that both are timed by the same harness in one process.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::ffi::{CString, c_char, c_int, c_void};
use std::hint::black_box;
use std::path::Path;
use std::process::Command;
use uio_fdi::detection::DetectorFile;
use uio_fdi::export::{ExportSettings, to_c};
use uio_fdi::observer::Measurement;
use uio_fdi::scenario::{Scenario, simulate};

#[link(name = "dl")]
unsafe extern "C" {
    fn dlopen(filename: *const c_char, flag: c_int) -> *mut c_void;
    fn dlsym(handle: *mut c_void, symbol: *const c_char) -> *mut c_void;
}

type Init = unsafe extern "C" fn(*mut c_void);
type Step = unsafe extern "C" fn(*mut c_void, *const f64, *const f64, *mut c_void) -> c_int;
type Size = unsafe extern "C" fn() -> usize;

/// The exported step of `file`, compiled and loaded.
struct CDetector {
    init: Init,
    step: Step,
    state: Vec<u64>,
    out: Vec<u64>,
}

impl CDetector {
    fn build(file: &DetectorFile, dir: &Path) -> Self {
        let c = to_c(file, &ExportSettings::default()).expect("export");
        c.write(dir).expect("write");
        let lib = dir.join(format!("lib{}.so", c.name));
        let status = Command::new("cc")
            .args(["-std=c99", "-O2", "-shared", "-fPIC", "-o"])
            .arg(&lib)
            .arg(dir.join(format!("{}.c", c.name)))
            .arg("-lm")
            .status()
            .expect("a C compiler (cc)");
        assert!(status.success(), "cc failed");
        let path = CString::new(lib.to_str().expect("a UTF-8 path")).unwrap();
        // SAFETY: the library was just built from the export, whose symbols
        // have exactly these C signatures (its header declares them).
        unsafe {
            let h = dlopen(path.as_ptr(), 2 /* RTLD_NOW */);
            assert!(!h.is_null(), "dlopen failed");
            let sym = |s: &str| {
                let n = CString::new(format!("{}_{s}", c.name)).unwrap();
                let p = dlsym(h, n.as_ptr());
                assert!(!p.is_null(), "no symbol {s}");
                p
            };
            let size: Size = std::mem::transmute(sym("state_size"));
            let words = size() / 8 + 1;
            CDetector {
                init: std::mem::transmute::<*mut c_void, Init>(sym("init")),
                step: std::mem::transmute::<*mut c_void, Step>(sym("step")),
                state: vec![0; words],
                // The output holds a few values per residual: far less.
                out: vec![0; 4096],
            }
        }
    }

    fn run(&mut self, rows: &[(Vec<f64>, Vec<f64>)]) -> i64 {
        let mut alarms = 0;
        // SAFETY: the buffers outlive the calls and are at least as large
        // as the state (its size from the library) and the output.
        unsafe {
            (self.init)(self.state.as_mut_ptr().cast());
            for (y, u) in rows {
                let rc = (self.step)(
                    self.state.as_mut_ptr().cast(),
                    y.as_ptr(),
                    u.as_ptr(),
                    self.out.as_mut_ptr().cast(),
                );
                alarms += i64::from(rc);
            }
        }
        alarms
    }
}

fn exported(c: &mut Criterion) {
    let mut g = c.benchmark_group("export");
    for (name, scenario) in [
        ("paper", "designs/scenarios/paper.yaml"),
        ("paper-robust", "designs/scenarios/robust/paper-robust.yaml"),
        ("torque-encoder", "designs/scenarios/torque-encoder.yaml"),
        ("torque-paper", "designs/scenarios/torque-paper.yaml"),
        ("torque-robust", "designs/scenarios/torque-paper.yaml"),
        (
            "puma560-robust",
            "designs/scenarios/robust/puma560-robust.yaml",
        ),
    ] {
        let path = format!("designs/detectors/{name}.detector.yaml");
        let file = DetectorFile::load(path.as_ref()).expect("detector");
        let sc = Scenario::load(scenario.as_ref()).expect("scenario");
        let trace = simulate(&sc, 0).expect("run");
        let rows: Vec<(Vec<f64>, Vec<f64>)> = trace
            .samples
            .iter()
            .map(|s| (s.y.iter().copied().collect(), s.u.iter().copied().collect()))
            .collect();
        g.throughput(Throughput::Elements(rows.len() as u64));
        let mut det = file.detector().expect("detector");
        g.bench_function(format!("{name}/rust"), |b| {
            b.iter(|| {
                det.reset();
                let mut starts = 0;
                for (y, u) in &rows {
                    starts += det.step(&Measurement { y, u, truth: None }).starts;
                }
                black_box(starts)
            })
        });
        let dir = tempfile::tempdir().expect("temp");
        let mut cdet = CDetector::build(&file, dir.path());
        g.bench_function(format!("{name}/c"), |b| {
            b.iter(|| black_box(cdet.run(&rows)))
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = exported
}
criterion_main!(benches);
