//! The linear model against the paper's printed eq. (6) and (9).

#![allow(non_snake_case)]

use nalgebra::{DMatrix, Vector2};
use std::path::Path;
use uio_fdi::model::{Coulomb, State, discretize, equilibrium, linear_models, linearize};
use uio_fdi::model::{Discretization, Plant};
use uio_fdi::spec::DesignSpec;

fn plant() -> Plant {
    DesignSpec::load(Path::new("designs/manipulator-2dof.yaml"))
        .unwrap()
        .plant
}

/// Compare to printed values: each printed number is the true value rounded
/// to `decimals` places, so the difference is at most half a unit there.
fn assert_printed(
    name: &str,
    got: &DMatrix<f64>,
    printed: &[f64],
    decimals: i32,
    skip: &[(usize, usize)],
) {
    let tol = 0.5 * 10f64.powi(-decimals) + 1e-12;
    let cols = got.ncols();
    for (k, want) in printed.iter().enumerate() {
        let (i, j) = (k / cols, k % cols);
        if skip.contains(&(i, j)) {
            continue;
        }
        assert!(
            (got[(i, j)] - want).abs() <= tol,
            "{name}({},{}) = {} but the paper prints {want}",
            i + 1,
            j + 1,
            got[(i, j)]
        );
    }
}

#[test]
fn jacobians_match_eq_6_to_printed_precision() {
    let (cont, _) = linear_models(&plant()).unwrap();
    #[rustfmt::skip]
    let Ac = [0.0, 0.0, 1.0, 0.0,
              0.0, 0.0, 0.0, 1.0,
              0.0, 0.0, -0.4367, 0.6630,
              0.0, 0.0, 0.9844, -6.0615];
    #[rustfmt::skip]
    let Bc = [0.0, 0.0,
              0.0, 0.0,
              0.3360, -0.7572,
              -0.7572, 6.8880];
    // A_c(3,4) is checked separately: the paper's 0.6630 is a misprint.
    assert_printed("Ac", &cont.Ac, &Ac, 4, &[(2, 3)]);
    assert_printed("Bc", &cont.Bc, &Bc, 4, &[]);
}

#[test]
fn ac_3_4_is_0_6663_not_the_printed_0_6630() {
    let p = plant();
    let (cont, _) = linear_models(&p).unwrap();
    // At rest the velocity block of A_c is −M(0)⁻¹ diag(f_d), and the lower
    // block of B_c is M(0)⁻¹: so A_c(3,4) = −B_c(3,4) · f_d2 = 0.7572 · 0.88.
    let from_bc = -cont.Bc[(2, 1)] * p.two_link().unwrap().fd[1];
    assert!((cont.Ac[(2, 3)] - from_bc).abs() < 1e-12);
    assert!(
        (cont.Ac[(2, 3)] - 0.6663).abs() < 0.5e-4,
        "{}",
        cont.Ac[(2, 3)]
    );
    assert!((cont.Ac[(2, 3)] - 0.6630).abs() > 3e-3);
}

#[test]
fn discrete_model_matches_eq_9_to_printed_precision() {
    let (_, disc) = linear_models(&plant()).unwrap();
    assert_eq!(disc.method, Discretization::Euler);
    #[rustfmt::skip]
    let A = [1.0, 0.0, 0.01, 0.0,
             0.0, 1.0, 0.0, 0.01,
             0.0, 0.0, 0.995633, 0.006630,
             0.0, 0.0, 0.009844, 0.939385];
    #[rustfmt::skip]
    let B = [0.0, 0.0,
             0.0, 0.0,
             0.003360, -0.007572,
             -0.007572, 0.068880];
    assert_printed("A", &disc.A, &A, 6, &[(2, 3)]);
    assert_printed("B", &disc.B, &B, 6, &[]);
    // The paper's A(3,4) = 0.006630 inherits the A_c misprint; eq. (8) gives 0.006663.
    assert!((disc.A[(2, 3)] - 0.006663).abs() < 0.5e-6);
    assert_eq!(disc.C, DMatrix::identity(4, 4));
}

#[test]
fn euler_converges_to_zoh_quadratically_per_step() {
    let p = plant();
    let cont = linearize(p.two_link().unwrap(), Vector2::zeros()).unwrap();
    let gap = |dt: f64| {
        let e = discretize(&cont, dt, Discretization::Euler).unwrap();
        let z = discretize(&cont, dt, Discretization::Zoh).unwrap();
        (&e.A - &z.A).norm() + (&e.B - &z.B).norm()
    };
    let mut prev = gap(0.04);
    for dt in [0.02, 0.01, 0.005, 0.0025] {
        let g = gap(dt);
        // A one-step error of order dt² quarters when dt halves.
        let ratio = prev / g;
        assert!((3.6..4.4).contains(&ratio), "dt {dt}: ratio {ratio}");
        prev = g;
    }
    // The leading term is ½(‖A_c²‖ + ‖A_c B_c‖) dt²: about 2e-7 at dt = 1e-4.
    assert!(gap(1e-4) < 1e-6);
}

#[test]
fn zoh_matches_fine_euler_composition() {
    // exp(A_c dt) is the limit of (I + A_c dt/N)^N; check the ZOH A against it.
    let p = plant();
    let cont = linearize(p.two_link().unwrap(), Vector2::zeros()).unwrap();
    let z = discretize(&cont, 0.01, Discretization::Zoh).unwrap();
    let n = 1 << 16;
    let step = DMatrix::identity(4, 4) + &cont.Ac * (0.01 / n as f64);
    let mut pow = step.clone();
    for _ in 0..16 {
        pow = &pow * &pow;
    }
    assert!((&pow - &z.A).norm() < 1e-6, "{}", (&pow - &z.A).norm());
}

#[test]
fn equilibria_are_rest_poses() {
    let p = plant();
    for q in [Vector2::zeros(), Vector2::new(0.7, -1.2)] {
        let x_e = equilibrium(p.two_link().unwrap(), q).unwrap();
        assert_eq!(x_e, State::new(q.x, q.y, 0.0, 0.0));
    }
    // A moving arm is not at equilibrium.
    let moving = State::new(0.0, 0.0, 0.1, 0.0);
    assert!(
        p.two_link()
            .unwrap()
            .rate(&moving, &Default::default(), Coulomb::Sign)
            .norm()
            > 0.0
    );
    // Away from q2 = 0 the inertia changes and so does A_c.
    let bent = linearize(p.two_link().unwrap(), Vector2::new(0.0, 1.0)).unwrap();
    let rest = linearize(p.two_link().unwrap(), Vector2::zeros()).unwrap();
    assert!((bent.Ac - rest.Ac).norm() > 1e-2);
}
