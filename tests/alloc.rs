//! The simulator's step loop allocates nothing (checked with a counting allocator).
//!
//! The count is kept per thread: the test harness runs other tests (and its
//! own bookkeeping) on other threads at the same time, and their allocations
//! must not land in the measured section. Only allocations made by the
//! thread that runs the loop are counted.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::hint::black_box;
use std::path::Path;
use uio_fdi::scenario::{ClosedLoop, Scenario};

struct Counting;

thread_local! {
    // `const` initialisation with a `Copy` value: reading it never allocates
    // and it has no destructor, so it is safe to use inside the allocator.
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by this thread while `f` runs.
fn allocations_in<T>(f: impl FnOnce() -> T) -> (usize, T) {
    let before = ALLOCS.with(Cell::get);
    let out = f();
    (ALLOCS.with(Cell::get) - before, out)
}

#[test]
fn step_loop_does_not_allocate() {
    let sc = Scenario::load(Path::new("designs/scenarios/paper.yaml")).unwrap();
    let mut sim = ClosedLoop::new(&sc, 0);
    let first = sim.next().unwrap().unwrap();
    let (allocs, (n, checksum)) = allocations_in(|| {
        let mut n = 1;
        let mut checksum: f64 = first.x.iter().sum();
        for s in sim.by_ref() {
            checksum += s.unwrap().x.iter().sum::<f64>();
            n += 1;
        }
        (n, checksum)
    });
    assert_eq!(n, sc.n_samples());
    assert!(checksum.is_finite());
    assert_eq!(allocs, 0, "allocations inside the step loop");
}

#[test]
fn the_six_joint_arm_steps_without_allocating() {
    // The PUMA 560 from URDF: ABA in its workspace, gravity, six PIDs.
    let sc = Scenario::load(Path::new("designs/scenarios/plants/puma560.yaml")).unwrap();
    let mut short = sc.clone();
    short.duration = 5.0;
    let mut sim = ClosedLoop::new(&short, 0);
    let first = sim.next().unwrap().unwrap();
    assert_eq!(first.x.len(), 12);
    let (allocs, n) = allocations_in(|| {
        let mut n = 1;
        for s in sim.by_ref() {
            assert!(s.unwrap().x.iter().all(|v| v.is_finite()));
            n += 1;
        }
        n
    });
    assert_eq!(n, short.n_samples());
    assert_eq!(allocs, 0, "allocations inside the 6-DOF step loop");
}

#[test]
fn the_counter_sees_an_allocation_on_this_thread() {
    // The canary: the same measurement around a loop that does allocate
    // must count it, or the test above would pass for the wrong reason.
    let (allocs, v) = allocations_in(|| {
        let mut total = 0usize;
        for k in 0..10 {
            total += black_box(vec![k; 3]).len();
        }
        total
    });
    assert_eq!(v, 30);
    assert!(allocs >= 10, "counted {allocs} allocations for 10 vectors");
}

#[test]
fn detector_step_does_not_allocate() {
    use uio_fdi::conditions::System;
    use uio_fdi::design::ObserverFile;
    use uio_fdi::detection::{IsolationSettings, TestKind, TestSettings};
    use uio_fdi::evaluate::{CalibrationSettings, DetectorPlan, EvaluationSettings, calibrate};
    use uio_fdi::observer::{Compensation, GeneratorConfig, Measurement};
    let sc = Scenario::load(Path::new("designs/scenarios/paper.yaml")).unwrap();
    let mut short = sc.clone();
    short.duration = 30.0;
    let sys = System::of(&sc.plant).unwrap();
    let path = Path::new("designs/observers/hybrid.observer.yaml");
    let mut file = ObserverFile::load(path).unwrap();
    // Compensated, so that the nonlinear prediction is in the measured loop.
    file.compensation = Compensation::Nonlinear;
    let gens = vec![
        file.generator(path, "hybrid".into(), &sc.plant, &sys, false)
            .unwrap(),
        GeneratorConfig::ekf(&sc.plant, &sc.noise_variances()).unwrap(),
        GeneratorConfig::momentum(
            &sc.plant,
            uio_fdi::observer::MomentumSettings {
                adapt: Some(Default::default()),
                ..Default::default()
            },
        )
        .unwrap(),
    ];
    // Every test on each generator, accommodating, at a budget high
    // enough that alarms and diagnoses happen in the measured loop; the
    // sequential tests on the momentum observer with verified
    // accommodation (the test's state is saved and replayed too).
    let mut plans: Vec<DetectorPlan> = TestKind::ALL
        .iter()
        .enumerate()
        .map(|(i, &k)| DetectorPlan {
            name: format!("{k}"),
            generators: vec![i % 2],
            test: TestSettings::of(k),
            isolation: IsolationSettings {
                accommodate: true,
                ..Default::default()
            },
            rates: None,
        })
        .collect();
    for k in [TestKind::Cusum, TestKind::Glr] {
        plans.push(DetectorPlan {
            name: format!("momentum/{k}"),
            generators: vec![0, 2],
            test: TestSettings::of(k),
            isolation: IsolationSettings {
                accommodate: true,
                verify: true,
                ..Default::default()
            },
            rates: None,
        });
    }
    let s = EvaluationSettings {
        calibration: CalibrationSettings {
            false_alarm_rates: vec![3600.0],
            stats_runs: 2,
            hours: Some(0.02),
            min_runs: 3,
            held_out_hours: Some(0.01),
            signature_runs: 1,
            ..Default::default()
        },
        ..Default::default()
    };
    let cal = calibrate(&short, &gens, &plans, &s, &|_, _| {}).unwrap();
    let trace = uio_fdi::scenario::simulate(&short, 0).unwrap();
    for c in &cal {
        let mut det = c.file(0).unwrap().detector().unwrap();
        // Warm up on the first samples (buffers reach their size).
        for s in &trace.samples[..300] {
            det.step(&Measurement {
                y: s.y.as_slice(),
                u: s.u.as_slice(),
                truth: None,
            });
        }
        let (allocs, (alarms, diagnoses)) = allocations_in(|| {
            let (mut alarms, mut diagnoses) = (0, 0);
            for s in &trace.samples[300..] {
                let a = det.step(&Measurement {
                    y: s.y.as_slice(),
                    u: s.u.as_slice(),
                    truth: None,
                });
                alarms += a.starts;
                diagnoses += usize::from(a.diagnosis.is_some());
            }
            (alarms, diagnoses)
        });
        assert!(
            alarms > 0 && diagnoses > 0,
            "{}: {alarms} alarms, {diagnoses} diagnoses",
            c.name
        );
        assert_eq!(allocs, 0, "{}: allocations in Detector::step", c.name);
    }
}
