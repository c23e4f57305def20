//! Designs: every method, the hard conditions, determinism, stability.

#![allow(non_snake_case)]

mod common;
use common::*;
use nalgebra::DMatrix;
use std::path::Path;
use uio_fdi::conditions::{Condition, ConditionReport, System, UioParams, fitness};
use uio_fdi::design::ObserverFile;
use uio_fdi::design::{self, analytic::chen_patton};
use uio_fdi::qp::{QpSettings, design_for_f};
use uio_fdi::settings::{DesignSection, HardConditions, Method};

fn settings(method: Method, hard: HardConditions) -> DesignSection {
    DesignSection {
        method,
        hard,
        ..paper_spec().design
    }
}

fn run(method: Method, hard: HardConditions) -> design::Design {
    design::design(&paper_plant(), &settings(method, hard), &|_, _| {}).unwrap()
}

/// Conditions by the paper's numbers.
fn conds(numbers: &[u8]) -> Vec<Condition> {
    numbers
        .iter()
        .map(|&n| Condition::try_from(n).unwrap())
        .collect()
}

fn assert_hard_hold(
    name: &str,
    sys: &uio_fdi::conditions::System,
    p: &UioParams,
    hard: &[Condition],
) {
    let rep = ConditionReport::evaluate(sys, p).unwrap();
    for &k in hard {
        assert!(
            rep.residual(k) < 1e-8,
            "{name}: ({k}) = {:e}",
            rep.residual(k)
        );
    }
}

#[test]
fn analytic_and_qp_hold_17_to_21_when_disturbance_enters_through_b() {
    let sys = input_disturbance_system();
    let cp = chen_patton(&sys, &[0.5, 0.4, 0.3, 0.6]).unwrap();
    assert_hard_hold("analytic", &sys, &cp, &conds(&[17, 18, 19, 20, 21]));
    let rep = ConditionReport::evaluate(&sys, &cp).unwrap();
    assert!((rep.spectral_radius - 0.6).abs() < 1e-12);
    let qp = design_for_f(
        &sys,
        &cp.F,
        &conds(&[17, 18, 19, 20, 21]),
        &Default::default(),
        &QpSettings::default(),
    )
    .unwrap();
    assert!(qp.is_success());
    assert_hard_hold("qp", &sys, &qp.params, &conds(&[17, 18, 19, 20, 21]));
}

#[test]
fn analytic_fails_clearly_when_rank_condition_fails() {
    let mut sys = paper_system();
    // A disturbance in an unmeasured direction: C B_d loses rank.
    sys.C = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![0.0, 1.0, 1.0, 1.0]));
    let e = chen_patton(&sys, &[0.5; 4]).unwrap_err();
    assert!(e.to_string().contains("rank(C B_d) = rank(B_d)"), "{e}");
    let mut sys = paper_system();
    sys.Bd = DMatrix::from_row_slice(4, 2, &[1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let e = chen_patton(&sys, &[0.5; 4]).unwrap_err();
    assert!(e.to_string().contains("singular"), "{e}");
}

#[test]
fn reported_hard_conditions_hold_on_the_paper_structure() {
    let sys = System::of(&paper_plant()).unwrap();
    for method in [Method::Qp, Method::Hybrid, Method::Analytic] {
        let d = run(method, HardConditions::Feasible);
        assert_eq!(d.record.hard, conds(&[17, 18, 19, 20, 21]), "{method}");
        assert_hard_hold(&method.to_string(), &sys, &d.params, &d.record.hard);
        assert!(d.conditions.spectral_radius < 1.0);
    }
}

#[test]
fn qp_equalities_hold_whenever_reported_hard() {
    // Many F (stable, random) and hard sets, on two structures.
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(7);
    let hard_sets: [&[u8]; 4] = [
        &[17, 18, 19, 20, 21],
        &[17, 20, 21],
        &[17, 18, 20],
        &[17, 19],
    ];
    for sys in [paper_system(), input_disturbance_system()] {
        for _ in 0..10 {
            let F = DMatrix::from_fn(4, 4, |i, j| {
                let z: f64 = StandardNormal.sample(&mut rng);
                0.2 * z + if i == j { 0.4 } else { 0.0 }
            });
            for hard in hard_sets {
                let hard = &conds(hard);
                let d = design_for_f(&sys, &F, hard, &Default::default(), &QpSettings::default())
                    .unwrap();
                if d.is_success() {
                    assert!(d.stage1.hard_residual <= 1e-8 && d.stage2.hard_residual <= 1e-8);
                    assert_hard_hold("qp", &sys, &d.params, hard);
                }
            }
        }
    }
}

#[test]
fn hybrid_with_hard_none_beats_the_published_matrices() {
    let sys = System::of(&paper_plant()).unwrap();
    let file = ObserverFile::load(Path::new("designs/paper-published.observer.yaml")).unwrap();
    let paper = file.params(&sys).unwrap();
    let s = paper_spec().design;
    let published = fitness(&sys, &paper, &s.weights, s.rho_star).unwrap().total;
    let hybrid = run(Method::Hybrid, HardConditions::None);
    assert!(
        hybrid.fitness.total <= published,
        "{} > {published}",
        hybrid.fitness.total
    );
    // And it is a real improvement, not a tie.
    assert!(hybrid.fitness.total < 0.5 * published);
}

fn file_without_wall_time(d: &design::Design) -> String {
    let mut f = d.to_file(None);
    f.design.as_mut().unwrap().wall_time_s = 0.0;
    uio_fdi::files::to_yaml(&f).unwrap()
}

#[test]
fn ga_methods_are_deterministic_across_thread_counts() {
    for method in [Method::Hybrid, Method::Ga] {
        let mut s = settings(method, HardConditions::None);
        s.ga.generations = 15;
        let once = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                file_without_wall_time(&design::design(&paper_plant(), &s, &|_, _| {}).unwrap())
            })
        };
        let (one, two) = (once(1), once(2));
        assert_eq!(one, two, "{method}");
        s.seed += 1;
        let other =
            file_without_wall_time(&design::design(&paper_plant(), &s, &|_, _| {}).unwrap());
        if method == Method::Hybrid {
            assert_ne!(one, other, "another seed explores differently");
        }
    }
}

#[test]
fn no_design_is_unstable() {
    // ρ* near 1 pulls eigenvalues towards the unit circle; the GA must still
    // return a member strictly inside it.
    for method in [Method::Hybrid, Method::Ga] {
        for seed in 0..3 {
            let mut s = settings(method, HardConditions::None);
            s.rho_star = 0.98;
            s.seed = seed;
            s.ga.generations = 20;
            s.ga.mutation_sigma = 0.2;
            let d = design::design(&paper_plant(), &s, &|_, _| {}).unwrap();
            assert!(
                d.conditions.spectral_radius < 1.0,
                "{method} seed {seed}: {}",
                d.conditions.spectral_radius
            );
        }
    }
}

#[test]
fn observer_file_round_trips() {
    let dir = tempfile::tempdir().unwrap();
    let sys = System::of(&paper_plant()).unwrap();
    for method in [Method::Hybrid, Method::Analytic] {
        let d = run(method, HardConditions::Feasible);
        let path = dir.path().join(format!("{method}.yaml"));
        d.to_file(None).save(&path).unwrap();
        let back = ObserverFile::load(&path).unwrap();
        assert_eq!(back.params(&sys).unwrap(), d.params, "{method}");
        // Everything round-trips but the wall time, which is never written.
        let mut want = d.to_file(None);
        want.design.as_mut().unwrap().wall_time_s = 0.0;
        assert_eq!(back, want);
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(!text.contains("wall_time"), "{text}");
        let h = back.history.as_ref();
        assert_eq!(h.is_some(), method == Method::Hybrid);
    }
}

#[test]
fn hard_setting_parses() {
    assert_eq!(
        "feasible".parse::<HardConditions>().unwrap(),
        HardConditions::Feasible
    );
    assert_eq!(
        "17,20, 21".parse::<HardConditions>().unwrap(),
        HardConditions::List(conds(&[17, 20, 21]))
    );
    assert!("some".parse::<HardConditions>().is_err());
    let s = DesignSection {
        hard: HardConditions::List(conds(&[17, 22])),
        ..DesignSection::default()
    };
    assert!(
        s.validate(4)
            .unwrap_err()
            .to_string()
            .contains("condition 22 cannot be hard")
    );
}

#[test]
fn hybrid_beats_ga_at_an_equal_budget() {
    // Same population and generations (so the same number of fitness
    // evaluations, plus the ga's one QP seed) and the same `hard: none`.
    for seed in [1, 2] {
        let mut s = settings(Method::Hybrid, HardConditions::None);
        s.seed = seed;
        s.ga.stall_generations = s.ga.generations;
        let hybrid = design::design(&paper_plant(), &s, &|_, _| {}).unwrap();
        s.method = Method::Ga;
        let ga = design::design(&paper_plant(), &s, &|_, _| {}).unwrap();
        assert!(hybrid.record.evaluations <= ga.record.evaluations);
        assert!(
            hybrid.fitness.total < ga.fitness.total,
            "seed {seed}: hybrid {} vs ga {}",
            hybrid.fitness.total,
            ga.fitness.total
        );
    }
}

/// The fault transfer of residual rows `rows` of `p` at z, per fault.
fn fault_gains(
    sys: &uio_fdi::conditions::System,
    p: &UioParams,
    rows: std::ops::Range<usize>,
    z: f64,
) -> Vec<f64> {
    let t = uio_fdi::conditions::Transfers::at(sys, p, z).unwrap();
    (0..sys.r())
        .map(|j| t.faults.view((rows.start, j), (rows.len(), 1)).norm())
        .collect()
}

#[test]
fn a_bank_isolates_every_pair_that_analyze_calls_isolable() {
    // Member i of the bank is decoupled from fault i; it must respond to
    // fault j wherever (i, j) is isolable (and cannot where it is not: a
    // residual blind to f_i is blind to anything f_i can imitate). Then the
    // quiet members name the fault. On the paper's structure and on the
    // torque structure, whose isolable pairs differ.
    for spec in [
        "designs/manipulator-2dof.yaml",
        "designs/manipulator-2dof-torque.yaml",
    ] {
        let spec_file = uio_fdi::spec::DesignSpec::load(Path::new(spec)).unwrap();
        let plant = spec_file.plant;
        let sys = System::of(&plant).unwrap();
        let a = uio_fdi::analysis::analyze(&sys).unwrap();
        let s = DesignSection {
            method: Method::Bank,
            ..spec_file.design
        };
        let d = design::design(&plant, &s, &|_, _| {}).unwrap();
        let k = sys.r();
        assert_eq!(d.params.F.nrows(), k * sys.n(), "{spec}");
        assert_hard_hold(spec, &sys, &d.params, &conds(&[17, 18, 19, 20, 21]));
        let per = d.params.L1.nrows() / k;
        for z in [1.7238, -0.37, 3.1] {
            for i in 0..k {
                let g = fault_gains(&sys, &d.params, i * per..(i + 1) * per, z);
                assert!(
                    g[i] < 1e-9,
                    "{spec}: member {} sees its own fault: {g:?}",
                    i + 1
                );
                for j in (0..k).filter(|&j| j != i) {
                    if a.detectable[j] && (a.isolable[i][j] || !a.detectable[i]) {
                        assert!(
                            g[j] > 1e-3,
                            "{spec}: member {} blind to f{} at z = {z}: {g:?}",
                            i + 1,
                            j + 1
                        );
                    } else if a.detectable[i] || !a.detectable[j] {
                        // (A fault no residual can see is decoupled for
                        // free: its member sees every detectable fault.)
                        assert!(
                            g[j] < 1e-9,
                            "{spec}: member {} sees f{}: {g:?}",
                            i + 1,
                            j + 1
                        );
                    }
                }
            }
        }
    }
}
