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
use crate::observer::GeneratorConfig;
use nalgebra::DMatrix;
use std::fmt::Write;

const RUNTIME: &str = include_str!("runtime.c");

/// The C of `file`, or the field it cannot export.
pub fn to_c(file: &DetectorFile, settings: &ExportSettings) -> Result<CSource, FieldError> {
    let name = settings.name_for(file)?;
    let gens = uio_generators(file)?;
    let std = exported_test(file)?;
    if file.isolation.model_change {
        // It needs model-based and model-free UIOs side by side, which no
        // detector the tests compare has: refused rather than untested.
        return Err(FieldError::new(
            "isolation.model_change",
            "telling a model change from a sensor fault is not exported to C",
        ));
    }
    let core = DetectorCore::new(file.parts()).map_err(|m| FieldError::new("detector", m))?;
    let parts = core.parts();
    let mut c = Consts::default();
    let ny = file.sensors;
    let nr: usize = gens.iter().map(|g| g.L1.nrows()).sum();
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
    let ar_ring = standardizer(&mut c, &std);
    let (ring, tring) = test(&mut c, file, &std, core.rewindable());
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
    if iso.accommodate {
        let discounted: Vec<f64> = (0..nr).map(|i| flag(parts.discounted(i))).collect();
        c.array("DISCOUNTED", &discounted);
        let model: Vec<f64> = parts.model_channels.iter().map(|m| flag(*m)).collect();
        c.array("MODEL_CHANNEL", &model);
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

/// The UIO parameters of every generator, or the first one C cannot run.
fn uio_generators(file: &DetectorFile) -> Result<Vec<Uio>, FieldError> {
    let configs = file.generator_configs()?;
    configs
        .iter()
        .enumerate()
        .map(|(i, g)| {
            let refuse = |what: &str| {
                Err(FieldError::new(
                    format!("generators[{i}]"),
                    format!("{what}: the C export carries UIO generators (eq. 11) without nonlinear compensation only"),
                ))
            };
            match g {
                GeneratorConfig::Uio {
                    params,
                    C,
                    compensation: None,
                    ..
                } => Ok(Uio {
                    F: params.F.clone(),
                    G: params.G.clone(),
                    J: params.J.clone(),
                    L1: params.L1.clone(),
                    L2: params.L2.clone(),
                    z0: crate::observer::start_map(params, C),
                }),
                GeneratorConfig::Uio { name, .. } => {
                    refuse(&format!("`{name}` has nonlinear compensation, which needs the arm's dynamics"))
                }
                GeneratorConfig::Ekf { name, .. } => {
                    refuse(&format!("`{name}` is an EKF, which needs the arm's dynamics"))
                }
                GeneratorConfig::Momentum { name, .. } => refuse(&format!(
                    "`{name}` is a momentum observer, which needs the arm's dynamics"
                )),
            }
        })
        .collect()
}

/// The standardiser of an exportable test (GLR or CUSUM on every channel).
fn exported_test(file: &DetectorFile) -> Result<Standardizer, FieldError> {
    let t = &file.test;
    if !t.channels.is_empty() {
        return Err(FieldError::new(
            "test.channels",
            "a test per group of channels is not exported to C (one GLR or CUSUM test on every channel is)",
        ));
    }
    match (&file.calibration, t.kind) {
        (TestCalibration::Standardized(s), TestKind::Glr | TestKind::Cusum) => Ok(s.clone()),
        _ => Err(FieldError::new(
            "test.kind",
            format!("a {} test is not exported to C (GLR and CUSUM are)", t.kind),
        )),
    }
}

struct Uio {
    F: DMatrix<f64>,
    G: DMatrix<f64>,
    J: DMatrix<f64>,
    L1: DMatrix<f64>,
    L2: DMatrix<f64>,
    z0: DMatrix<f64>,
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

/// Each generator's matrices (column-major, as nalgebra holds them and
/// the step reads them) and its entry in `GENS`.
fn generators(c: &mut Consts, gens: &[Uio], ny: usize) -> Layout {
    let mut entries = vec![];
    let (mut at, mut max_z) = (0, 1);
    for (i, g) in gens.iter().enumerate() {
        for (m, a) in [
            ("F", &g.F),
            ("G", &g.G),
            ("J", &g.J),
            ("L1", &g.L1),
            ("L2", &g.L2),
            ("Z0", &g.z0),
        ] {
            c.array(&format!("GEN{i}_{m}"), a.as_slice());
        }
        let nz = g.F.nrows();
        debug_assert_eq!(g.z0.ncols(), ny);
        entries.push(format!(
            "    {{{nz}, {}, {at}, GEN{i}_F, GEN{i}_G, GEN{i}_J, GEN{i}_L1, GEN{i}_L2, GEN{i}_Z0}},",
            g.L1.nrows()
        ));
        at += nz + 1;
        max_z = max_z.max(nz);
    }
    let _ = writeln!(
        c.text,
        "typedef struct {{\n    int nz, nr, at;\n    const double *F, *G, *J, *L1, *L2, *z0;\n}} uio_constants;"
    );
    let _ = writeln!(
        c.text,
        "static const uio_constants GENS[{}] = {{\n{}\n}};",
        gens.len(),
        entries.join("\n")
    );
    c.define("GEN_STATE", at);
    Layout { state: at, max_z }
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
fn test(
    c: &mut Consts,
    file: &DetectorFile,
    std: &Standardizer,
    rewindable: bool,
) -> (usize, usize) {
    if file.test.kind == TestKind::Cusum {
        c.define("TEST_GLR", 0);
        c.define_f("CUSUM_DRIFT", file.test.cusum.drift);
        return (1, 1);
    }
    c.define("TEST_GLR", 1);
    // The test as the detector builds it, ring and all.
    let mut g = Glr::new(std.clone().restored(), file.test.glr);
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
        vec![0.0; std.len()]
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
