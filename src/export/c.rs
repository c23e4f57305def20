//! The C text: the detector's constants, the state's layout and the
//! runtime (`runtime.c`, the step written once by hand), with the prefix
//! substituted.

#![allow(non_snake_case)]

use super::{CSource, ExportSettings};
use crate::detection::glr::Glr;
use crate::detection::hypothesis::Hypotheses;
use crate::detection::{
    DetectorCore, DetectorFile, Reference, Standardizer, TestCalibration, TestKind,
};
use crate::fields::FieldError;
use crate::model::{Arm, Coulomb, EkfResidual};
use crate::observer::{
    GeneratorConfig, Momentum, MomentumConstants, NonlinearStep, ResidualGenerator, TwoLinkEkf,
    TwoLinkEkfConstants,
};
use nalgebra::DMatrix;
use std::borrow::Cow;
use std::fmt::Write;

const RUNTIME: &str = include_str!("runtime.c");

/// The C of `file`, or the field it cannot export.
pub fn to_c(file: &DetectorFile, settings: &ExportSettings) -> Result<CSource, FieldError> {
    let name = settings.name_for(file)?;
    let gens = exported_generators(file)?;
    let nr: usize = gens.iter().map(|g| g.residuals).sum();
    let plan = exported_test(file, nr)?;
    let core = DetectorCore::new(file.parts()).map_err(|m| FieldError::new("detector", m))?;
    let parts = core.parts();
    let mut c = Consts::default();
    let ny = file.sensors;
    let iso = &file.isolation;
    let span = iso.signature_length().max(1);
    c.define("NY", ny);
    c.define("NU", file.inputs);
    c.define("NR", nr);
    c.define("NGEN", gens.len());
    c.define_f("DT", file.dt);
    c.define("SETTLE", file.settle);
    c.define("REF_LEVEL", 0);
    c.define("REF_TREND", 1);
    c.define("REF_EXTRAPOLATED", 2);
    c.define("REF_DRIFT", 3);
    let layout = generators(&mut c, &gens, ny);
    let ar_ring = standardizer(&mut c, &plan.std);
    let (ring, tring) = test(&mut c, file, &plan, core.rewindable());
    c.array("RULE_THRESHOLD", &file.rule.threshold);
    c.define_f("RULE_RELEASE", file.rule.release);
    c.define("RULE_DEBOUNCE", file.rule.debounce);
    c.define("ISO_WINDOW", iso.window);
    c.define("ISO_MAX_LAG", iso.max_onset_lag);
    c.define("ISO_P", iso.reference_length);
    c.define("ISO_REFERENCE", reference_code(iso.reference));
    c.define_f("ISO_MIN_GAIN", iso.min_gain);
    c.define("ACCOMMODATE", usize::from(iso.accommodate));
    c.define("REWINDABLE", usize::from(core.rewindable()));
    c.define("SPAN", span);
    // The rows from the older checkpoint on: at most two spans.
    c.define("ROWS_CAP", iso.rewind_samples());
    c.define("HIST", iso.history().max(1));
    // The model-change test reads the fit's history: with signatures only.
    let model_change = iso.model_change && file.signatures.is_some();
    c.define("MODEL_CHANGE", usize::from(model_change));
    if iso.accommodate || model_change {
        let discounted: Vec<f64> = (0..nr).map(|i| flag(parts.discounted(i))).collect();
        c.array("DISCOUNTED", &discounted);
    }
    if iso.accommodate {
        let model: Vec<f64> = parts.model_channels.iter().map(|m| flag(*m)).collect();
        c.array("MODEL_CHANNEL", &model);
    }
    if model_change {
        c.define_f("MODEL_CHANGE_Z", iso.model_change_z);
        c.array("FIT_WEIGHT", &parts.fit_weights());
    }
    let nresp = responses(&mut c, &core, file);
    let sizes = Sizes {
        ny,
        nu: file.inputs,
        nr,
        gen_state: layout.state,
        max_z: layout.max_z,
        ar_ring,
        ring: ring * nr,
        tring: tring * nr,
        hist: iso.history().max(1) * nr,
        nresp: nresp.max(1),
        rows: if iso.accommodate {
            iso.rewind_samples() * (ny + file.inputs)
        } else {
            1
        },
    };
    let header = header(&name, file, &sizes);
    let source = source(&name, file, &c.text);
    Ok(CSource {
        name,
        header,
        source,
    })
}

/// What C runs of every generator, or the first one it cannot run.
fn exported_generators(file: &DetectorFile) -> Result<Vec<Exported>, FieldError> {
    let configs = file.generator_configs()?;
    configs
        .iter()
        .enumerate()
        .map(|(i, g)| {
            let refuse = |what: String| {
                Err(FieldError::new(
                    format!("generators[{i}]"),
                    format!(
                        "{what}: the C export carries the UIO (eq. 11, with or without nonlinear compensation), the EKF and the momentum observer on the paper's closed-form arm"
                    ),
                ))
            };
            let name = g.name();
            let residuals = g.n_residuals();
            let exported = |what: Gen, state: usize| {
                Ok(Exported {
                    what,
                    residuals,
                    state,
                })
            };
            match g {
                GeneratorConfig::Uio {
                    params,
                    C,
                    compensation,
                    ..
                } => {
                    let uio = Uio::of(params, C, compensation.as_deref());
                    // z and whether it started (the library's Uio::state_len).
                    let state = uio.F.nrows() + 1;
                    exported(Gen::Uio(Box::new(uio)), state)
                }
                GeneratorConfig::Ekf { arm: Arm::Serial(_), .. }
                | GeneratorConfig::Momentum { arm: Arm::Serial(_), .. } => refuse(format!(
                    "`{name}` runs on a URDF arm, whose dynamics the C does not carry"
                )),
                GeneratorConfig::Ekf {
                    arm: Arm::TwoLink(a),
                    coulomb_smoothing,
                    dt,
                    noise_variance,
                    settings,
                    ..
                } => {
                    if settings.residual == EkfResidual::StateError {
                        return refuse(format!(
                            "`{name}` reports the state error, which needs the true state"
                        ));
                    }
                    let coulomb = Coulomb::Smooth {
                        eps: *coulomb_smoothing,
                    };
                    let ekf = TwoLinkEkf::new(*a, coulomb, *dt, noise_variance, settings.clone());
                    let what = Gen::Ekf {
                        c: ekf.constants(),
                        eps: *coulomb_smoothing,
                    };
                    exported(what, ekf.state_len())
                }
                GeneratorConfig::Momentum {
                    arm: arm @ Arm::TwoLink(_),
                    dt,
                    settings,
                    ..
                } => {
                    let m = Momentum::new(arm, *dt, settings.clone());
                    let what = Gen::Momentum(Mom {
                        eps: settings.coulomb_smoothing,
                        dt: *dt,
                        c: m.constants(),
                    });
                    exported(what, m.state_len())
                }
            }
        })
        .collect()
}

/// The test as C runs it: the standardiser, the GLR's settings if some
/// channels are under a GLR, and the drift of the CUSUM of each channel a
/// CUSUM tests. Channel groups (`test.channels`) keep the detector's
/// standardisation, and both tests are per channel, so one GLR over every
/// channel and one CUSUM with a drift per channel compute what the groups
/// do; two GLRs with different settings would need two, and are refused.
struct TestPlan {
    std: Standardizer,
    glr: Option<crate::detection::GlrSettings>,
    cusum: Vec<Option<f64>>,
}

/// The plan of an exportable test (GLR and CUSUM, on all channels or in
/// groups).
fn exported_test(file: &DetectorFile, channels: usize) -> Result<TestPlan, FieldError> {
    let t = &file.test;
    let std = match (&file.calibration, t.kind) {
        (TestCalibration::Standardized(s), TestKind::Glr | TestKind::Cusum) => s.clone(),
        _ => {
            return Err(FieldError::new(
                "test.kind",
                format!("a {} test is not exported to C (GLR and CUSUM are)", t.kind),
            ));
        }
    };
    let owner = t.channel_owner(channels);
    let mut glr = None;
    let mut cusum = vec![None; channels];
    for (c, who) in owner.iter().enumerate() {
        // The settings of the test the channel is under, as Mixed builds it.
        let (field, s) = match who {
            None => ("test".to_string(), Cow::Borrowed(t)),
            Some(i) => (
                format!("test.channels[{i}]"),
                Cow::Owned(t.channels[*i].settings(t)),
            ),
        };
        match s.kind {
            TestKind::Cusum => cusum[c] = Some(s.cusum.drift),
            TestKind::Glr => match glr {
                None => glr = Some(s.glr),
                Some(other) if other == s.glr => {}
                Some(_) => {
                    return Err(FieldError::new(
                        field,
                        "a second GLR with other settings than the first is not exported to C (one GLR and CUSUMs are)",
                    ));
                }
            },
            k => {
                return Err(FieldError::new(
                    format!("{field}.kind"),
                    format!("a {k} test is not exported to C (GLR and CUSUM are)"),
                ));
            }
        }
    }
    Ok(TestPlan { std, glr, cusum })
}

impl Uio {
    /// The matrices of `params` (with the plant's `C` for the start map)
    /// and its compensation.
    fn of(
        params: &crate::conditions::UioParams,
        C: &DMatrix<f64>,
        compensation: Option<&NonlinearStep>,
    ) -> Self {
        Uio {
            F: params.F.clone(),
            G: params.G.clone(),
            J: params.J.clone(),
            L1: params.L1.clone(),
            L2: params.L2.clone(),
            z0: crate::observer::start_map(params, C),
            compensation: compensation.map(|c| (c.clone(), params.T.clone())),
        }
    }
}

/// A generator as C runs it, with its residuals and the length of its
/// running state (the library's).
struct Exported {
    what: Gen,
    residuals: usize,
    state: usize,
}

/// What C runs of a generator.
enum Gen {
    Uio(Box<Uio>),
    /// The filter's constants and its Coulomb width.
    Ekf {
        c: TwoLinkEkfConstants,
        eps: f64,
    },
    Momentum(Mom),
}

/// A momentum observer of the paper's arm.
struct Mom {
    eps: f64,
    dt: f64,
    c: MomentumConstants,
}

struct Uio {
    F: DMatrix<f64>,
    G: DMatrix<f64>,
    J: DMatrix<f64>,
    L1: DMatrix<f64>,
    L2: DMatrix<f64>,
    z0: DMatrix<f64>,
    /// The model error φ and the T it enters by.
    compensation: Option<(NonlinearStep, DMatrix<f64>)>,
}

/// Where the generators' running states lie.
struct Layout {
    state: usize,
    max_z: usize,
}

/// Sizes of the state's arrays (each at least 1: C has no empty arrays).
struct Sizes {
    ny: usize,
    nu: usize,
    nr: usize,
    gen_state: usize,
    max_z: usize,
    ar_ring: usize,
    ring: usize,
    tring: usize,
    hist: usize,
    nresp: usize,
    rows: usize,
}

fn flag(b: bool) -> f64 {
    if b { 1.0 } else { 0.0 }
}

fn reference_code(r: Reference) -> usize {
    match r {
        Reference::Level => 0,
        Reference::Trend => 1,
        Reference::Extrapolated => 2,
        Reference::Drift => 3,
    }
}

/// The constants, as C text.
#[derive(Default)]
struct Consts {
    text: String,
}

/// A double as a C literal that reads back to the same bits.
fn lit(x: f64) -> String {
    if x == f64::INFINITY {
        "HUGE_VAL".into()
    } else if x == f64::NEG_INFINITY {
        "(-HUGE_VAL)".into()
    } else {
        // Rust's shortest round-trip form ("0.1", "1e-9", "-0.0") is a C
        // double literal.
        format!("{x:?}")
    }
}

impl Consts {
    fn define(&mut self, name: &str, v: usize) {
        let _ = writeln!(self.text, "#define {name} {v}");
    }
    fn define_f(&mut self, name: &str, v: f64) {
        let _ = writeln!(self.text, "#define {name} ({})", lit(v));
    }
    fn values<T: std::fmt::Display>(&mut self, ty: &str, name: &str, v: &[T]) {
        let _ = writeln!(
            self.text,
            "static const {ty} {name}[{}] = {{",
            v.len().max(1)
        );
        if v.is_empty() {
            let _ = writeln!(self.text, "    0");
        }
        for chunk in v.chunks(4) {
            let row: Vec<String> = chunk.iter().map(|x| x.to_string()).collect();
            let _ = writeln!(self.text, "    {},", row.join(", "));
        }
        let _ = writeln!(self.text, "}};");
    }
    fn array(&mut self, name: &str, v: &[f64]) {
        let v: Vec<String> = v.iter().map(|x| lit(*x)).collect();
        self.values("double", name, &v);
    }
    fn ints(&mut self, name: &str, v: &[usize]) {
        self.values("int64_t", name, v);
    }
}

/// The generators' tables: one row per generator of each kind, and the
/// entry of every generator in `GENS`.
#[derive(Default)]
struct Tables {
    uios: Vec<String>,
    ekfs: Vec<String>,
    moms: Vec<String>,
    comps: Vec<String>,
    entries: Vec<String>,
}

/// Each generator's constants and its entry in `GENS` (kind, index in its
/// kind's table, offset of its state, residuals).
fn generators(c: &mut Consts, gens: &[Exported], ny: usize) -> Layout {
    let mut t = Tables::default();
    let (mut at, mut max_z) = (0, 1);
    for (i, g) in gens.iter().enumerate() {
        let (kind, index) = match &g.what {
            Gen::Uio(u) => {
                let row = uio_row(c, i, u, ny, &mut t.comps);
                t.uios.push(row);
                max_z = max_z.max(u.F.nrows());
                ("GEN_UIO", t.uios.len() - 1)
            }
            Gen::Ekf { c: e, eps } => {
                t.ekfs.push(ekf_row(e, *eps));
                ("GEN_EKF", t.ekfs.len() - 1)
            }
            Gen::Momentum(m) => {
                t.moms.push(momentum_row(m));
                ("GEN_MOMENTUM", t.moms.len() - 1)
            }
        };
        t.entries
            .push(format!("    {{{kind}, {index}, {at}, {}}},", g.residuals));
        at += g.state;
    }
    c.define("GEN_UIO", 0);
    c.define("GEN_EKF", 1);
    c.define("GEN_MOMENTUM", 2);
    c.define("NUIO", t.uios.len());
    c.define("NEKF", t.ekfs.len());
    c.define("NMOM", t.moms.len());
    c.define("NCOMP", t.comps.len());
    let arm = !t.ekfs.is_empty() || !t.comps.is_empty();
    c.define("HAVE_ARM", usize::from(arm));
    // The library's state lengths, which the runtime's layouts must match.
    if let Some(g) = gens.iter().find(|g| matches!(g.what, Gen::Ekf { .. })) {
        c.define("EKF_STATE", g.state);
    }
    if let Some(g) = gens.iter().find(|g| matches!(g.what, Gen::Momentum(_))) {
        c.define("MOM_STATE", g.state);
    }
    tables(c, &t);
    c.define("GEN_STATE", at);
    Layout { state: at, max_z }
}

/// A UIO's matrices (column-major, as nalgebra holds them and the step
/// reads them) and its row of `UIOS`; its compensation's row of `COMPS`.
fn uio_row(c: &mut Consts, i: usize, u: &Uio, ny: usize, comps: &mut Vec<String>) -> String {
    for (m, a) in [
        ("F", &u.F),
        ("G", &u.G),
        ("J", &u.J),
        ("L1", &u.L1),
        ("L2", &u.L2),
        ("Z0", &u.z0),
    ] {
        c.array(&format!("GEN{i}_{m}"), a.as_slice());
    }
    debug_assert_eq!(u.z0.ncols(), ny);
    let comp = match &u.compensation {
        None => "0".to_string(),
        Some((step, T)) => {
            c.array(&format!("GEN{i}_T"), T.as_slice());
            comps.push(format!(
                "    {{{}, {}, {}, {{{}}}, {{{}}}, {{{}}}, GEN{i}_T}},",
                arm(&step.arm, step.coulomb_smoothing),
                lit(step.substep()),
                step.settings.substeps,
                list(step.x_e.as_slice()),
                list(step.A.as_slice()),
                list(step.B.as_slice()),
            ));
            format!("&COMPS[{}]", comps.len() - 1)
        }
    };
    format!(
        "    {{{}, {}, GEN{i}_F, GEN{i}_G, GEN{i}_J, GEN{i}_L1, GEN{i}_L2, GEN{i}_Z0, {comp}}},",
        u.F.nrows(),
        u.L1.nrows()
    )
}

/// An EKF's row of `EKFS`.
fn ekf_row(e: &TwoLinkEkfConstants, eps: f64) -> String {
    format!(
        "    {{{}, {}, {}, {{{}}}, {{{}}}, {}, {}}},",
        arm(&e.arm, eps),
        lit(e.h),
        e.substeps,
        list(&e.q),
        list(&e.r),
        lit(e.p0),
        usize::from(e.residual == EkfResidual::Posterior),
    )
}

/// A momentum observer's row of `MOMS` (a bound's coefficients 0 where
/// it has none: not read then).
fn momentum_row(m: &Mom) -> String {
    let k = &m.c;
    let b = k.bound.clone().unwrap_or_default();
    let or_zero = |v: &[f64]| {
        if v.is_empty() {
            list(&[0.0, 0.0])
        } else {
            list(v)
        }
    };
    format!(
        "    {{{}, {}, {}, {}, {}, {{{}}}, {{{}}}, {}, {{{}}}, {{{}}}, {{{}}}}},",
        lit(m.eps),
        lit(k.a),
        lit(m.dt),
        usize::from(k.forgetting.is_some()),
        lit(k.forgetting.unwrap_or(1.0)),
        list(&k.theta0),
        list(&k.prior_std),
        usize::from(k.bound.is_some()),
        or_zero(&b.c),
        or_zero(&b.acc),
        or_zero(&b.vel),
    )
}

/// The generators' types, and their tables where there are rows (C has
/// no empty arrays).
fn tables(c: &mut Consts, t: &Tables) {
    let mut table = |ty: &str, name: &str, fields: &str, rows: &[String]| {
        let _ = writeln!(c.text, "typedef struct {{\n{fields}\n}} {ty};");
        if !rows.is_empty() {
            let _ = writeln!(
                c.text,
                "static const {ty} {name}[{}] = {{\n{}\n}};",
                rows.len(),
                rows.join("\n")
            );
        }
    };
    table(
        "arm_constants",
        "",
        "    double p[3], fd[2], fs[2], eps;",
        &[],
    );
    table(
        "compensation_constants",
        "COMPS",
        "    arm_constants arm;\n    double h;\n    int substeps;\n    double x_e[4], A[16], B[8];\n    const double *T;",
        &t.comps,
    );
    table(
        "uio_constants",
        "UIOS",
        "    int nz, nr;\n    const double *F, *G, *J, *L1, *L2, *z0;\n    const compensation_constants *comp;",
        &t.uios,
    );
    table(
        "ekf_constants",
        "EKFS",
        "    arm_constants arm;\n    double h;\n    int substeps;\n    double Q[16], R[16], p0;\n    int posterior;",
        &t.ekfs,
    );
    table(
        "momentum_constants",
        "MOMS",
        "    double eps, a, dt;\n    int adapt;\n    double forgetting, theta0[7], prior_std[7];\n    int bounded;\n    double bound_c[2], bound_acc[2], bound_vel[2];",
        &t.moms,
    );
    table(
        "gen_entry",
        "GENS",
        "    int kind, index, at, nr;",
        &t.entries,
    );
}

/// An `arm_constants` initialiser: the paper's arm and its Coulomb width.
fn arm(a: &crate::model::TwoLinkArm, eps: f64) -> String {
    format!(
        "{{{{{}}}, {{{}}}, {{{}}}, {}}}",
        list(&a.p),
        list(&a.fd),
        list(&a.fs),
        lit(eps)
    )
}

/// `a, b, c` of C literals.
fn list(v: &[f64]) -> String {
    v.iter().map(|x| lit(*x)).collect::<Vec<_>>().join(", ")
}

/// The standardiser's constants; the length of its filters' ring.
fn standardizer(c: &mut Consts, s: &Standardizer) -> usize {
    let ring = s.channels.iter().map(|ch| ch.ar.len()).max().unwrap_or(0);
    c.define("AR_ORDER", ring);
    c.define("AR_RING", ring.max(1));
    let col = |f: &dyn Fn(&crate::detection::standardize::ChannelStandardizer) -> f64| {
        s.channels.iter().map(f).collect::<Vec<f64>>()
    };
    c.array("STD_MEAN", &col(&|ch| ch.mean));
    c.array("STD_ISTD", &col(&|ch| ch.innovation_std));
    c.ints(
        "STD_ZERO",
        &s.channels
            .iter()
            .map(|ch| usize::from(ch.zero))
            .collect::<Vec<_>>(),
    );
    c.ints(
        "STD_AR_LEN",
        &s.channels.iter().map(|ch| ch.ar.len()).collect::<Vec<_>>(),
    );
    let mut ar = vec![0.0; s.len() * ring.max(1)];
    for (i, ch) in s.channels.iter().enumerate() {
        ar[i * ring.max(1)..i * ring.max(1) + ch.ar.len()].copy_from_slice(&ch.ar);
    }
    c.array("STD_AR", &ar);
    ring.max(1)
}

/// The test's constants; the rows of the GLR's rings of sums (and of
/// time-weighted sums, which only the drift reference reads), 1 where
/// there is none.
fn test(c: &mut Consts, file: &DetectorFile, plan: &TestPlan, rewindable: bool) -> (usize, usize) {
    let have_cusum = plan.cusum.iter().any(Option::is_some);
    c.define("HAVE_CUSUM", usize::from(have_cusum));
    if have_cusum {
        let flags: Vec<usize> = plan
            .cusum
            .iter()
            .map(|d| usize::from(d.is_some()))
            .collect();
        c.ints("CH_CUSUM", &flags);
        let drift: Vec<f64> = plan.cusum.iter().map(|d| d.unwrap_or(0.0)).collect();
        c.array("CH_DRIFT", &drift);
    }
    let Some(settings) = plan.glr else {
        c.define("TEST_GLR", 0);
        return (1, 1);
    };
    c.define("TEST_GLR", 1);
    // The test as the detector builds it, ring and all, over every channel
    // (the CUSUM channels' entries are not read).
    let mut g = Glr::new(plan.std.clone().restored(), settings);
    if rewindable {
        crate::detection::ResidualTest::allow_rewind(&mut g, file.isolation.rewind_samples());
    }
    c.define("GLR_REFERENCE", reference_code(g.reference));
    c.define("GLR_P", g.p);
    c.define("GLR_MASK", g.mask);
    c.define("GLR_NCAND", g.candidates.len());
    let _ = writeln!(
        c.text,
        "typedef struct {{\n    int64_t l, a;\n    double inv_l, inv_var, ext, inv_a, u;\n}} glr_candidate;"
    );
    let rows: Vec<String> = g
        .candidates
        .iter()
        .map(|k| {
            format!(
                "    {{{}, {}, {}, {}, {}, {}, {}}},",
                k.l,
                k.a,
                lit(k.inv_l),
                lit(k.inv_var),
                lit(k.ext),
                lit(k.inv_a),
                lit(k.u)
            )
        })
        .collect();
    let _ = writeln!(
        c.text,
        "static const glr_candidate GLR_CAND[{}] = {{\n{}\n}};",
        g.candidates.len().max(1),
        if rows.is_empty() {
            "    {0, 0, 0.0, 0.0, 0.0, 0.0, 0.0}".to_string()
        } else {
            rows.join("\n")
        }
    );
    let drift = if g.drift.is_empty() {
        vec![0.0; plan.std.len()]
    } else {
        g.drift.clone()
    };
    c.array("GLR_DRIFT", &drift);
    c.define("GLR_NBEFORE", g.before.len());
    c.define("GLR_NAFTER", g.after.len());
    c.ints("GLR_BEFORE", &g.before);
    c.ints("GLR_AFTER", &g.after);
    c.define_f("GLR_WEIGHT", g.weight);
    let rows = g.mask + 1;
    (
        rows,
        if g.reference == Reference::Drift {
            rows
        } else {
            1
        },
    )
}

/// The hypothesis fit's responses (whitened and weighted as the detector
/// holds them) and their running sums; the number of responses.
fn responses(c: &mut Consts, core: &DetectorCore, file: &DetectorFile) -> usize {
    let Some(sig) = &file.signatures else {
        c.define("HAVE_SIGNATURES", 0);
        return 0;
    };
    let r = core.responses();
    c.define("HAVE_SIGNATURES", 1);
    let shapes = match file.isolation.hypotheses {
        Hypotheses::Step => 1,
        Hypotheses::StepAndRamp => 2,
    };
    c.define("NSHAPES", shapes);
    c.define("SIG_LEN", r.length);
    let n = sig.sensors() * shapes;
    c.define("NRESP", n);
    let (mut v, mut s0, mut s1, mut energy, mut ramp) = (vec![], vec![], vec![], vec![], vec![]);
    for sensor in 0..sig.sensors() {
        for shape in 0..shapes {
            let (values, sums) = if shape == 0 {
                (&r.step[sensor], &r.step_sums[sensor])
            } else {
                (&r.ramp[sensor], &r.ramp_sums[sensor])
            };
            v.extend_from_slice(values);
            s0.extend_from_slice(&sums.s0);
            s1.extend_from_slice(&sums.s1);
            energy.extend_from_slice(&sums.energy);
            ramp.push(shape);
        }
    }
    c.array("RESP_V", &v);
    c.array("RESP_S0", &s0);
    c.array("RESP_S1", &s1);
    c.array("RESP_ENERGY", &energy);
    let ramp_flags: Vec<String> = ramp.iter().map(|s| s.to_string()).collect();
    c.values("int", "RESP_RAMP", &ramp_flags);
    n
}

fn header(name: &str, file: &DetectorFile, z: &Sizes) -> String {
    let u = name.to_ascii_uppercase();
    let mut h = String::new();
    let _ = write!(
        h,
        r#"/* {name}.h: the detector `{det}` (uio-fdi {version}), exported to C99.
 * Generated: do not edit; export the detector file again instead.
 *
 * Every constant is in {name}.c; every running value is in a
 * {name}_state the caller owns (no heap, no global state, libm only).
 * One call of {name}_step per sample, every {dt} s: y are the {ny}
 * measurements and u the {nu} inputs in the detector file's order. It
 * does what `uio-fdi detect` does for that sample: the residuals, the
 * test's statistic, the alarms and, {window} samples after an alarm
 * episode began, the diagnosis (with accommodation, the estimated fault is
 * then removed from the measurements that follow).
 *
 *     {name}_state s;        (static or on the stack: {name}_state_size() bytes)
 *     {name}_output out;
 *     {name}_init(&s);
 *     each sample: if ({name}_step(&s, y, u, &out) == {u}_OK && out.diagnosed) ...
 */
#ifndef {u}_H
#define {u}_H

#include <stddef.h>
#include <stdint.h>

#define {u}_NY {ny}
#define {u}_NU {nu}
#define {u}_NR {nr}
#define {u}_OK 0
/* A non-finite measurement or input: the sample is not fed. */
#define {u}_BAD_INPUT (-1)

typedef struct {{
    int64_t alarm_k;   /* sample of the alarm that began the episode */
    int64_t decided_k; /* sample at which it was decided */
    int64_t onset_k;   /* estimated onset sample */
    int sensor;        /* declared sensor, 0-based; -1: none */
    int ramp;          /* 1: a ramp (size per second), 0: a step */
    int model_change;  /* 1: explained by a change of the arm's model */
    double size;       /* estimated size, sensor units */
    double gain;       /* energy the hypothesis explains */
}} {name}_diagnosis;

typedef struct {{
    int64_t k;                    /* index of the sample (0: the first fed) */
    int alarm[{u}_NR];            /* per residual: in alarm */
    int started[{u}_NR];          /* per residual: the alarm started now */
    int starts;                   /* how many started */
    int episode;                  /* an alarm episode began */
    int any_alarm;                /* some residual is in alarm */
    int diagnosed;                /* a diagnosis was decided now */
    {name}_diagnosis diagnosis;   /* it, when diagnosed */
    double residual[{u}_NR];      /* the generators' residuals */
    double statistic[{u}_NR];     /* the test's statistic */
}} {name}_output;

/* The running state; read it through {name}_output only. */
typedef struct {{
    int64_t std_head, std_seen, seen;
    double past[{past}];
    double total[{nr}], ttotal[{nr}], z[{nr}], up[{nr}], down[{nr}];
}} {name}_test;

typedef struct {{
    double gen[{gen}], gen_next[{maxz}], r[{nr}];
    {name}_test test;
    double ring[{ring}], tring[{tring}];
    int64_t last_best[{nr}];
    double stat[{nr}];
    int64_t above[{nr}];
    int alarm[{nr}], started[{nr}], episode_ch[{nr}];
    int starts, episode, diagnosed;
    int64_t pending, last_alarm, out_k, since_start, next_k, k;
    {name}_diagnosis diagnosis;
    double hist[{hist}], fit[{hist}];
    int64_t hist_len, hist_head;
    double sum_y[{nr}], sum_xy[{nr}], dots[{nresp}];
    double bias_step[{ny}], bias_slope[{ny}], y[{ny}];
    int64_t bias_from[{ny}];
    double rows[{rows}];
    int64_t base, cp_k[2];
    double cp_gen[{cpgen}];
    {name}_test cp_test[2];
    int cp_test_ok[2];
}} {name}_state;

/* Zero the state and start a run. */
void {name}_init({name}_state *s);
/* Back to the start of a run (no alarm for the first {settle} samples). */
void {name}_reset({name}_state *s);
/* Feed one sample: {u}_OK, or {u}_BAD_INPUT (state unchanged). */
int {name}_step({name}_state *s, const double y[{u}_NY], const double u[{u}_NU], {name}_output *out);
/* sizeof({name}_state), for callers that allocate it themselves. */
size_t {name}_state_size(void);

#endif
"#,
        det = file.name,
        version = env!("CARGO_PKG_VERSION"),
        dt = lit(file.dt),
        ny = z.ny,
        nu = z.nu,
        nr = z.nr,
        window = file.isolation.window,
        settle = file.settle,
        past = z.nr * z.ar_ring,
        gen = z.gen_state.max(1),
        maxz = z.max_z,
        ring = z.ring,
        tring = z.tring,
        hist = z.hist,
        nresp = z.nresp,
        rows = z.rows,
        cpgen = 2 * z.gen_state.max(1),
    );
    h
}

fn source(name: &str, file: &DetectorFile, consts: &str) -> String {
    let u = name.to_ascii_uppercase();
    let runtime = RUNTIME
        .replace("UPFX_", &format!("{u}_"))
        .replace("PFX_", &format!("{name}_"));
    format!(
        "/* {name}.c: the detector `{det}` (uio-fdi {version}), exported to C99.\n * Generated: do not edit. Build: cc -std=c99 -O2 -c {name}.c (link with -lm). */\n\
         #include \"{name}.h\"\n#include <math.h>\n#include <string.h>\n\n\
         /* ---- the detector's constants ---- */\n{consts}\n{runtime}",
        det = file.name,
        version = env!("CARGO_PKG_VERSION"),
    )
}
