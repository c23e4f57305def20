//! Serial arms from URDF: the recursive algorithms against the paper's
//! closed form, the physics a 6-DOF arm must obey, and refusals of bad
//! URDF that name the link or joint.
#![allow(non_snake_case)]

use nalgebra::{Complex, DMatrix, DVector, Matrix3, Matrix4, Vector2, Vector3, Vector4};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use uio_fdi::model::{Coulomb, SerialArm, TwoLinkArm};

fn load(path: &str) -> SerialArm {
    SerialArm::try_from_urdf(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn paper_closed_form() -> TwoLinkArm {
    TwoLinkArm::new([3.473, 0.193, 0.242], [1.3, 0.88], [1.519, 0.932])
}

fn paper_urdf() -> SerialArm {
    load("designs/robots/paper-2dof.urdf")
        .with_friction(vec![1.3, 0.88], vec![1.519, 0.932])
        .unwrap()
}

fn puma() -> SerialArm {
    load("designs/robots/puma560-akb.urdf").with_gravity(Vector3::new(0.0, 0.0, -9.81))
}

fn random(rng: &mut ChaCha8Rng, n: usize, scale: f64) -> DVector<f64> {
    DVector::from_fn(n, |_, _| rng.random_range(-scale..scale))
}

/// Largest |a − b| relative to max(1, |b|).
fn rel(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).amax() / b.amax().max(1.0)
}

#[test]
fn the_paper_arm_as_urdf_is_the_closed_form() {
    let (urdf, closed) = (paper_urdf(), paper_closed_form());
    assert_eq!(urdf.dof(), 2);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let coulomb = Coulomb::Smooth { eps: 0.05 };
    for _ in 0..50 {
        let q = random(&mut rng, 2, 3.2);
        let qd = random(&mut rng, 2, 3.0);
        let tau = random(&mut rng, 2, 20.0);
        let M = urdf.mass_matrix(&q);
        let Mc = closed.mass_matrix(q[1]);
        let Mc = DMatrix::from_column_slice(2, 2, Mc.as_slice());
        assert!(rel(&M, &Mc) < 1e-12, "M: {M} vs {Mc}");
        // c(q, q̇) of eq. (2) includes the friction; RNEA's bias does not.
        let (tf, _) = urdf.friction(&qd, coulomb);
        let c = urdf.bias(&q, &qd) + tf;
        let cc = closed.bias(q[1], &Vector2::new(qd[0], qd[1]), coulomb);
        let cc = DVector::from_column_slice(cc.as_slice());
        assert!(
            (&c - &cc).amax() < 1e-12 * cc.amax().max(1.0),
            "c: {c} vs {cc}"
        );
        // Forward dynamics and the linearisation's Jacobians.
        let x = Vector4::new(q[0], q[1], qd[0], qd[1]);
        let u = Vector2::new(tau[0], tau[1]);
        let f = closed.rate(&x, &u, coulomb);
        let qdd = urdf.acceleration(&q, &qd, &tau, coulomb);
        assert!((qdd[0] - f[2]).abs().max((qdd[1] - f[3]).abs()) < 1e-10 * f.amax().max(1.0));
        let (A, B) = urdf.state_jacobians(&q, &qd, &tau, coulomb).unwrap();
        let (Ac, Bc) = closed.rate_jacobians(&x, &u, coulomb);
        let Ac = DMatrix::from_column_slice(4, 4, Ac.as_slice());
        let Bc = DMatrix::from_column_slice(4, 2, Bc.as_slice());
        assert!(rel(&A, &Ac) < 1e-10, "A: {A} vs {Ac}");
        assert!(rel(&B, &Bc) < 1e-10, "B: {B} vs {Bc}");
    }
}

#[test]
fn the_puma_mass_matrix_is_symmetric_positive_definite() {
    let arm = puma();
    assert_eq!(arm.dof(), 6);
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    for _ in 0..200 {
        let q = random(&mut rng, 6, std::f64::consts::PI);
        let M = arm.mass_matrix(&q);
        assert!((&M - M.transpose()).amax() < 1e-15 * M.amax());
        let eig = M.clone().symmetric_eigen();
        assert!(
            eig.eigenvalues.min() > 0.0,
            "M({q}) eigenvalues {}",
            eig.eigenvalues
        );
        // CRBA and RNEA agree: column j of M is RNEA(q, 0, e_j) without gravity.
        for j in 0..6 {
            let mut e = vec![0.0; 6];
            e[j] = 1.0;
            let col = arm.rnea_generic(q.as_slice(), &[0.0; 6], &e, false);
            for i in 0..6 {
                assert!((M[(i, j)] - col[i]).abs() < 1e-13 * M.amax());
            }
        }
    }
}

/// M(q) on any scalar, by RNEA columns (complex for its derivative).
fn mass_matrix_c(arm: &SerialArm, q: &[Complex<f64>]) -> Vec<Vec<Complex<f64>>> {
    let n = q.len();
    let zero = vec![Complex::new(0.0, 0.0); n];
    (0..n)
        .map(|j| {
            let mut e = zero.clone();
            e[j] = Complex::new(1.0, 0.0);
            arm.rnea_generic(q, &zero, &e, false)
        })
        .collect()
}

#[test]
fn mdot_minus_2c_is_skew_symmetric() {
    // C from the Christoffel symbols of M: C_ij = Σ_k ½ (∂M_ij/∂q_k +
    // ∂M_ik/∂q_j − ∂M_jk/∂q_i) q̇_k, with ∂M/∂q_k by the complex step.
    let arm = puma();
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let h = 1e-20;
    for _ in 0..20 {
        let q = random(&mut rng, 6, 3.0);
        let qd = random(&mut rng, 6, 2.0);
        let dM: Vec<DMatrix<f64>> = (0..6)
            .map(|k| {
                let qc: Vec<Complex<f64>> = (0..6)
                    .map(|i| Complex::new(q[i], if i == k { h } else { 0.0 }))
                    .collect();
                let cols = mass_matrix_c(&arm, &qc);
                DMatrix::from_fn(6, 6, |i, j| cols[j][i].im / h)
            })
            .collect();
        let Mdot = dM
            .iter()
            .enumerate()
            .fold(DMatrix::zeros(6, 6), |acc, (k, d)| acc + d * qd[k]);
        let C = DMatrix::from_fn(6, 6, |i, j| {
            (0..6)
                .map(|k| 0.5 * (dM[k][(i, j)] + dM[j][(i, k)] - dM[i][(j, k)]) * qd[k])
                .sum::<f64>()
        });
        // The same C gives RNEA's velocity terms c(q, q̇) = C q̇.
        let mut g_free = arm.clone();
        g_free.gravity = Vector3::zeros();
        let c = g_free.bias(&q, &qd);
        assert!(
            (&C * &qd - &c).amax() < 1e-12 * c.amax().max(1.0),
            "C q̇ vs c"
        );
        let N = &Mdot - &C * 2.0;
        assert!(
            (&N + N.transpose()).amax() < 1e-12 * N.amax().max(1e-3),
            "N + Nᵀ = {}",
            &N + N.transpose()
        );
    }
}

#[test]
fn free_motion_conserves_kinetic_energy() {
    // No friction, no gravity, no torque: RK4 at 0.5 ms for 10 s.
    let arm = load("designs/robots/puma560-akb.urdf");
    let mut q = DVector::from_vec(vec![0.1, -0.7, 0.4, 1.0, -0.5, 0.3]);
    let mut qd = DVector::from_vec(vec![0.8, -0.6, 1.1, 2.0, -1.5, 3.0]);
    let tau = DVector::zeros(6);
    let e0 = arm.kinetic_energy(&q, &qd);
    let h = 5e-4;
    let f = |q: &DVector<f64>, qd: &DVector<f64>| arm.forward_dynamics(q, qd, &tau);
    let mut worst: f64 = 0.0;
    for _ in 0..20_000 {
        let a1 = f(&q, &qd);
        let (q2, qd2) = (&q + &qd * (h / 2.0), &qd + &a1 * (h / 2.0));
        let a2 = f(&q2, &qd2);
        let (q3, qd3) = (&q + &qd2 * (h / 2.0), &qd + &a2 * (h / 2.0));
        let a3 = f(&q3, &qd3);
        let (q4, qd4) = (&q + &qd3 * h, &qd + &a3 * h);
        let a4 = f(&q4, &qd4);
        q += (&qd + &qd2 * 2.0 + &qd3 * 2.0 + &qd4) * (h / 6.0);
        qd += (&a1 + &a2 * 2.0 + &a3 * 2.0 + &a4) * (h / 6.0);
        worst = worst.max((arm.kinetic_energy(&q, &qd) - e0).abs() / e0);
    }
    assert!(worst < 1e-8, "kinetic energy drifted by {worst:e} of {e0}");
    // The motion was not trivial: the wrist turned through several radians.
    assert!(q[5].abs() > 3.0, "{q}");
}

/// RNEA(q, q̇, ABA(q, q̇, τ)) = τ to 1e-10, and ABA = M⁻¹ (τ − bias) by
/// CRBA, at 200 random states.
fn assert_rnea_inverts_aba(arm: &SerialArm, seed: u64, q_scale: f64, tau_scale: f64) {
    let n = arm.dof();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for _ in 0..200 {
        let q = random(&mut rng, n, q_scale);
        let qd = random(&mut rng, n, 3.0);
        let tau = random(&mut rng, n, tau_scale);
        let qdd = arm.forward_dynamics(&q, &qd, &tau);
        let back = arm.inverse_dynamics(&q, &qd, &qdd);
        assert!(
            (&back - &tau).amax() < 1e-10 * tau.amax(),
            "{back} vs {tau}"
        );
        let direct = arm
            .mass_matrix(&q)
            .cholesky()
            .unwrap()
            .solve(&(&tau - arm.bias(&q, &qd)));
        assert!((&direct - &qdd).amax() < 1e-9 * qdd.amax().max(1.0));
    }
}

#[test]
fn rnea_inverts_aba() {
    assert_rnea_inverts_aba(&puma(), 14, 3.0, 50.0);
}

#[test]
fn gravity_torques_hold_the_arm_still() {
    let arm = puma();
    let mut rng = ChaCha8Rng::seed_from_u64(15);
    let z = DVector::zeros(6);
    for _ in 0..50 {
        let q = random(&mut rng, 6, 3.0);
        let g = arm.gravity_torques(&q);
        assert!(arm.forward_dynamics(&q, &z, &g).amax() < 1e-9);
        // Gravity is conservative: g(q) = ∂V/∂q, and along a joint whose
        // axis is vertical (joint 1) it does nothing.
        assert!(g[0].abs() < 1e-12, "{g}");
    }
    // At the zero pose the upper arm is horizontal: joint 2 carries the
    // weight of links 2-6 (tens of N m), joint 3 that of links 3-6.
    let g = arm.gravity_torques(&z);
    assert!(g[1].abs() > 10.0 && g[1].abs() > g[2].abs(), "{g}");
}

/// M(0) of the PUMA 560 by the textbook sum M = Σ J_vᵀ m J_v + J_ωᵀ R I Rᵀ J_ω
/// over the modified-DH frames of Armstrong, Khatib & Burdick, written here
/// from their table and not through the URDF.
fn puma_mass_matrix_by_jacobians(q: &[f64; 6]) -> DMatrix<f64> {
    use std::f64::consts::FRAC_PI_2;
    let alpha = [0.0, -FRAC_PI_2, 0.0, FRAC_PI_2, -FRAC_PI_2, FRAC_PI_2];
    let a = [0.0, 0.0, 0.4318, -0.0203, 0.0, 0.0];
    let d = [0.0, 0.2435, -0.0934, 0.4331, 0.0, 0.0];
    let m = [1.0, 17.4, 4.8, 0.82, 0.34, 0.09];
    let r = [
        [0.0, 0.0, 0.0],
        [0.068, 0.006, -0.016],
        [0.0, -0.070, 0.014],
        [0.0, 0.0, -0.019],
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.032],
    ];
    let I = [
        [0.35, 0.35, 0.35],
        [0.13, 0.524, 0.539],
        [0.066, 0.0125, 0.066],
        [1.8e-3, 1.8e-3, 1.3e-3],
        [0.3e-3, 0.3e-3, 0.4e-3],
        [0.15e-3, 0.15e-3, 0.04e-3],
    ];
    // ⁱ⁻¹T_i = Rx(α) Tx(a) Rz(θ) Tz(d).
    let mut T = vec![Matrix4::identity()];
    for i in 0..6 {
        let (sa, ca) = alpha[i].sin_cos();
        let (st, ct) = q[i].sin_cos();
        let Ti = Matrix4::new(
            ct,
            -st,
            0.0,
            a[i],
            st * ca,
            ct * ca,
            -sa,
            -sa * d[i],
            st * sa,
            ct * sa,
            ca,
            ca * d[i],
            0.0,
            0.0,
            0.0,
            1.0,
        );
        let next = T[i] * Ti;
        T.push(next);
    }
    let z = |i: usize| T[i + 1].fixed_view::<3, 1>(0, 2).into_owned();
    let o = |i: usize| T[i + 1].fixed_view::<3, 1>(0, 3).into_owned();
    let mut M = DMatrix::zeros(6, 6);
    for b in 0..6 {
        let R: Matrix3<f64> = T[b + 1].fixed_view::<3, 3>(0, 0).into_owned();
        let com = o(b) + R * Vector3::from(r[b]);
        let Iw = R * Matrix3::from_diagonal(&Vector3::from(I[b])) * R.transpose();
        let mut Jv = DMatrix::zeros(3, 6);
        let mut Jw = DMatrix::zeros(3, 6);
        for j in 0..=b {
            Jw.set_column(j, &z(j));
            Jv.set_column(j, &z(j).cross(&(com - o(j))));
        }
        M += Jv.transpose() * &Jv * m[b]
            + Jw.transpose() * DMatrix::from_column_slice(3, 3, Iw.as_slice()) * &Jw;
    }
    M
}

#[test]
fn the_puma_mass_matrix_at_the_zero_pose_matches_the_published_parameters() {
    let arm = puma();
    let M = arm.mass_matrix(&DVector::zeros(6));
    // Entries worked out by hand from the table: joint 6 turns link 6 about
    // its own z, through its centre of mass; joint 5 turns link 5 about its
    // z and link 6 about link 6's y, at 0.032 m: I_zz5 + I_yy6 + m6 0.032².
    assert!((M[(5, 5)] - 0.04e-3).abs() < 1e-15, "{}", M[(5, 5)]);
    assert!(
        (M[(4, 4)] - (0.4e-3 + 0.15e-3 + 0.09 * 0.032 * 0.032)).abs() < 1e-15,
        "{}",
        M[(4, 4)]
    );
    assert!(M[(4, 5)].abs() < 1e-15);
    // The whole matrix against the Jacobian sum, at zero and elsewhere.
    for q in [[0.0; 6], [0.3, -1.2, 0.8, 2.0, -0.4, 1.1]] {
        let want = puma_mass_matrix_by_jacobians(&q);
        let got = arm.mass_matrix(&DVector::from_column_slice(&q));
        assert!(rel(&got, &want) < 1e-12, "M({q:?}):\n{got}\nvs\n{want}");
    }
    // Link 1's mass and moments about x and y cannot matter (they are this
    // file's choice, not the paper's).
    let text = std::fs::read_to_string("designs/robots/puma560-akb.urdf").unwrap();
    let other = text
        .replace(r#"<mass value="1"/>"#, r#"<mass value="7.5"/>"#)
        .replace(
            r#"ixx="0.35" ixy="0" ixz="0" iyy="0.35""#,
            r#"ixx="0.9" ixy="0" ixz="0" iyy="0.6""#,
        );
    assert_ne!(text, other);
    let other = SerialArm::try_from_urdf(&other)
        .unwrap()
        .with_gravity(arm.gravity);
    let mut rng = ChaCha8Rng::seed_from_u64(16);
    for _ in 0..20 {
        let q = random(&mut rng, 6, 3.0);
        let qd = random(&mut rng, 6, 2.0);
        assert!(rel(&other.mass_matrix(&q), &arm.mass_matrix(&q)) < 1e-14);
        assert!((other.bias(&q, &qd) - arm.bias(&q, &qd)).amax() < 1e-12);
    }
}

#[test]
fn fixed_links_are_lumped_into_the_body_they_hang_from() {
    // A tool on a fixed joint at the tip of the paper arm adds its inertia
    // to link 2: the same as moving link 2's parameters by hand.
    let text = std::fs::read_to_string("designs/robots/paper-2dof.urdf").unwrap();
    let tool = r#"  <joint name="flange" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="0.8 0 0" rpy="0 0 1.0"/>
  </joint>
  <link name="tool">
    <inertial>
      <origin xyz="0.1 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.002"/>
    </inertial>
  </link>
</robot>"#;
    let with_tool = SerialArm::try_from_urdf(&text.replace("</robot>", tool)).unwrap();
    assert_eq!(with_tool.dof(), 2);
    // The tool's centre of mass in link 2's frame: 0.8 + 0.1 (cos 1, sin 1).
    let c = Vector2::new(0.8 + 0.1 * 1.0_f64.cos(), 0.1 * 1.0_f64.sin());
    let (m2, lc2, i2) = (1.0, 0.242, 0.134436);
    let m = m2 + 0.5;
    let com = (Vector2::new(lc2, 0.0) * m2 + c * 0.5) / m;
    // Planar inertia about the joint axis, then the closed form's p's.
    let j2 = i2 + m2 * lc2 * lc2 + 0.002 + 0.5 * c.norm_squared();
    let p3 = m * 1.0 * com.norm();
    let p2 = j2;
    let p1 = 1.78 + 2.0 * 0.25 + m * 1.0 + j2;
    let closed = TwoLinkArm::new([p1, p2, p3], [0.0; 2], [0.0; 2]);
    // With the tool the second link's centre of mass leaves its x axis, so
    // M12 = p2 + p3 cos(q2 + δ): compare at q2 = −δ and at δ's antipode.
    let delta = com.y.atan2(com.x);
    for q2 in [-delta, std::f64::consts::PI - delta] {
        let M = with_tool.mass_matrix(&DVector::from_vec(vec![0.4, q2]));
        let Mc = closed.mass_matrix(q2 + delta);
        let Mc = DMatrix::from_column_slice(2, 2, Mc.as_slice());
        assert!(rel(&M, &Mc) < 1e-12, "{M} vs {Mc}");
    }
}

/// A chain mixing revolute and prismatic joints about tilted axes, with
/// offset origins, rotated joint frames, offset centres of mass and full
/// inertia tensors: every term of the recursions in play.
const MIXED: &str = r#"<robot name="mixed">
  <link name="base"/>
  <link name="a"><inertial><origin xyz="0.1 -0.05 0.2" rpy="0.1 0.2 0.3"/><mass value="3"/>
    <inertia ixx="0.2" ixy="0.01" ixz="-0.02" iyy="0.15" iyz="0.03" izz="0.1"/></inertial></link>
  <link name="b"><inertial><origin xyz="0 0.1 0.3"/><mass value="1.5"/>
    <inertia ixx="0.05" ixy="-0.004" ixz="0.002" iyy="0.06" iyz="0.001" izz="0.02"/></inertial></link>
  <link name="c"><inertial><origin xyz="0.05 0 0.1" rpy="-0.3 0 0.5"/><mass value="0.8"/>
    <inertia ixx="0.01" ixy="0.001" ixz="0" iyy="0.012" iyz="-0.002" izz="0.008"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
    <origin xyz="0 0 0.4" rpy="0 0 0.2"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="j2" type="prismatic"><parent link="a"/><child link="b"/>
    <origin xyz="0.2 0.1 0" rpy="0.4 -0.2 0.1"/><axis xyz="0.3 0.5 0.8"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="j3" type="revolute"><parent link="b"/><child link="c"/>
    <origin xyz="0 0.3 0.1" rpy="-0.5 0.3 0"/><axis xyz="1 -1 0.5"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
</robot>"#;

#[test]
fn rnea_inverts_aba_on_prismatic_and_tilted_joints() {
    let arm = SerialArm::try_from_urdf(MIXED)
        .unwrap()
        .with_gravity(nalgebra::Vector3::new(0.3, -0.2, -9.81));
    assert_rnea_inverts_aba(&arm, 15, 1.0, 20.0);
}

fn refusal(urdf: &str) -> String {
    SerialArm::try_from_urdf(urdf).unwrap_err().to_string()
}

const HEAD: &str = r#"<robot name="r"><link name="base"/>"#;

fn link(name: &str, mass: &str, inertia: [&str; 3]) -> String {
    format!(
        r#"<link name="{name}"><inertial><mass value="{mass}"/><inertia ixx="{}" ixy="0" ixz="0" iyy="{}" iyz="0" izz="{}"/></inertial></link>"#,
        inertia[0], inertia[1], inertia[2]
    )
}

fn joint(name: &str, kind: &str, parent: &str, child: &str) -> String {
    format!(
        r#"<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/><axis xyz="0 0 1"/></joint>"#
    )
}

#[test]
fn bad_urdf_is_refused_naming_the_link_or_joint() {
    let good = link("a", "1", ["1", "1", "1"]);
    let cases = [
        (
            format!("{HEAD}{good}{}</robot>", joint("j1", "planar", "base", "a")),
            "joint `j1`",
            "planar",
        ),
        (
            format!(
                "{HEAD}{good}{}</robot>",
                joint("j1", "floating", "base", "a")
            ),
            "joint `j1`",
            "floating",
        ),
        (
            format!(
                "{HEAD}{good}{}{}{}</robot>",
                link("b", "1", ["1", "1", "1"]),
                joint("j1", "revolute", "base", "a"),
                joint("j2", "revolute", "base", "b")
            ),
            "joint `j2`",
            "branched tree",
        ),
        (
            format!(
                "{HEAD}{good}{}{}{}{}</robot>",
                link("b", "1", ["1", "1", "1"]),
                joint("j1", "revolute", "base", "a"),
                joint("j2", "revolute", "a", "b"),
                joint("j3", "revolute", "b", "a")
            ),
            "joint `j3`",
            "closed chain",
        ),
        (
            format!(
                "{HEAD}{}{}</robot>",
                link("a", "0", ["1", "1", "1"]),
                joint("j1", "revolute", "base", "a")
            ),
            "link `a`",
            "mass must be positive",
        ),
        (
            format!(
                "{HEAD}{}{}</robot>",
                link("a", "-2", ["1", "1", "1"]),
                joint("j1", "revolute", "base", "a")
            ),
            "link `a`",
            "mass must be positive",
        ),
        (
            format!(
                "{HEAD}{}{}</robot>",
                link("a", "1", ["1", "-1", "1"]),
                joint("j1", "revolute", "base", "a")
            ),
            "link `a`",
            "not positive definite",
        ),
        (
            format!(
                "{HEAD}{}{}</robot>",
                link("a", "1", ["0.1", "0.1", "1"]),
                joint("j1", "revolute", "base", "a")
            ),
            "link `a`",
            "triangle inequality",
        ),
        (
            format!(
                "{HEAD}{good}{}</robot>",
                joint("j1", "revolute", "base", "ghost")
            ),
            "joint `j1`",
            "`ghost` is not defined",
        ),
        (
            format!("{HEAD}{good}{}</robot>", joint("j1", "fixed", "base", "a")),
            "URDF",
            "no moving joint",
        ),
        (
            "<robot name=\"r\"><link".to_string(),
            "URDF",
            "cannot be parsed",
        ),
    ];
    for (text, field, message) in cases {
        let e = refusal(&text);
        assert!(e.starts_with(field) && e.contains(message), "{text}\n→ {e}");
    }
    // A zero axis is not a direction.
    let zero_axis = format!(
        "{HEAD}{good}{}</robot>",
        joint("j1", "revolute", "base", "a").replace("0 0 1", "0 0 0")
    );
    assert!(refusal(&zero_axis).starts_with("joint `j1`"));
}

#[test]
fn linearisation_matches_the_closed_form_and_holds_gravity() {
    // The paper arm: the same A_c, B_c at rest as eq. (6), at any q_e.
    let (urdf, closed) = (paper_urdf(), paper_closed_form());
    for q in [[0.0, 0.0], [0.4, -1.3], [2.0, 0.7]] {
        let want = uio_fdi::model::linearize(&closed, Vector2::from(q)).unwrap();
        let got = urdf.linearize(&DVector::from_column_slice(&q)).unwrap();
        assert!(rel(&got.Ac, &want.Ac) < 1e-10 && rel(&got.Bc, &want.Bc) < 1e-10);
        assert_eq!(got.x_e, want.x_e);
        assert!(got.u_e.amax() < 1e-15 && want.u_e.amax() == 0.0);
    }
    // The PUMA under gravity: u_e = g(q_e) holds the pose, and A_c's
    // velocity rows are the identity.
    let arm = puma();
    let q_e = DVector::from_vec(vec![0.0, -0.5, 0.8, 0.0, 0.6, 0.0]);
    let lin = arm.linearize(&q_e).unwrap();
    assert_eq!(lin.u_e, arm.gravity_torques(&q_e));
    assert!(lin.u_e[1].abs() > 10.0, "{}", lin.u_e);
    assert_eq!(lin.Ac.view((0, 6), (6, 6)), DMatrix::<f64>::identity(6, 6));
    assert_eq!(lin.x_e.rows(0, 6), q_e);
    // Under gravity A_c depends on the pose through ∂g/∂q: its q-block is
    // −M⁻¹ ∂g/∂q, not zero.
    assert!(lin.Ac.view((6, 0), (6, 6)).amax() > 1.0);
}

#[test]
fn the_paper_closed_loop_runs_the_same_on_the_urdf_arm() {
    use uio_fdi::scenario::{ClosedLoop, Scenario};
    // The whole paper scenario: PID, faults in the loop, disturbances,
    // noise, the exact Coulomb sign with refined zero crossings.
    let sc = Scenario::load(std::path::Path::new("designs/scenarios/paper.yaml")).unwrap();
    let urdf = paper_urdf();
    let (mut worst, mut n) = (0.0_f64, 0);
    for (a, b) in ClosedLoop::new(&sc, 0).zip(ClosedLoop::with_truth(&sc, 0, urdf)) {
        let (a, b) = (a.unwrap(), b.unwrap());
        let diff = |p: &[f64], q: &[f64]| {
            p.iter()
                .zip(q)
                .map(|(p, q)| (p - q).abs())
                .fold(0.0, f64::max)
        };
        worst = worst.max(diff(&a.x, &b.x)).max(diff(&a.u, &b.u));
        n += 1;
    }
    assert_eq!(n, sc.n_samples());
    eprintln!("paper closed loop, URDF against closed form: largest difference {worst:e}");
    assert!(worst < 1e-10, "largest difference in x or u: {worst:e}");
}

#[test]
fn fixed_joints_before_the_first_moving_joint_only_place_the_chain() {
    // Mount the paper arm on a world frame through a fixed joint that
    // raises it and turns it about z: M(q) and c(q, q̇) do not change, and
    // the links hanging from the world (none move) add nothing.
    let text = std::fs::read_to_string("designs/robots/paper-2dof.urdf").unwrap();
    let mounted = text.replace(
        r#"<link name="base"/>"#,
        r#"<link name="world"><inertial><mass value="50"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <joint name="mount" type="fixed">
    <parent link="world"/>
    <child link="base"/>
    <origin xyz="0.3 -0.2 0.9" rpy="0 0 0.7"/>
  </joint>
  <link name="base"/>"#,
    );
    let mounted = SerialArm::try_from_urdf(&mounted).unwrap();
    let arm = load("designs/robots/paper-2dof.urdf");
    assert_eq!(mounted.dof(), 2);
    assert_eq!(mounted.bodies[0].joint, "joint1");
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    for _ in 0..20 {
        let q = random(&mut rng, 2, 3.0);
        let qd = random(&mut rng, 2, 3.0);
        assert!(rel(&mounted.mass_matrix(&q), &arm.mass_matrix(&q)) < 1e-14);
        assert!((mounted.bias(&q, &qd) - arm.bias(&q, &qd)).amax() < 1e-12);
    }
}

/// The PUMA with its base `offset` (m) from the base frame's origin.
fn puma_at(offset: Vector3<f64>) -> SerialArm {
    let mut arm = puma();
    arm.bodies[0].tree.r += offset;
    arm
}

#[test]
fn aba_is_as_accurate_a_kilometre_from_the_origin() {
    // Within 1e-14 relative of M⁻¹ (τ − bias) (CRBA and RNEA, in link
    // coordinates) at the origin, 10 m and 1 km away; about one common
    // point ABA lost digits to the distance (2e-6 relative at 1 km) and to
    // the wrist's inertia about the shoulder (5e-13 at the origin).
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for d in [0.0, 10.0, 1e3] {
        let (far, home) = (puma_at(Vector3::new(d, -0.7 * d, 0.3 * d)), puma());
        let mut worst = 0.0f64;
        for _ in 0..200 {
            let (q, qd, tau) = (
                random(&mut rng, 6, 3.0),
                random(&mut rng, 6, 3.0),
                random(&mut rng, 6, 50.0),
            );
            let qdd = far.forward_dynamics(&q, &qd, &tau);
            let direct = far
                .mass_matrix(&q)
                .cholesky()
                .unwrap()
                .solve(&(&tau - far.bias(&q, &qd)));
            worst = worst.max((&qdd - &direct).amax() / direct.amax());
            assert_eq!(
                qdd,
                home.forward_dynamics(&q, &qd, &tau),
                "a translation of the base changes nothing"
            );
        }
        assert!(worst < 1e-14, "{d} m away: {worst:e}");
    }
}
