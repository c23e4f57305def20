//! Plain-text tables of results, for people: what the `evaluate`, `check`
//! and `analyze` commands print as tables (their YAML is the results serialised).

use crate::analysis::{Analysis, FeasibleSelection};
use crate::conditions::Condition;
use crate::design::CheckReport;
use crate::design::predict::{Prediction, StructureReport};
use crate::evaluate::{DetectorResult, EvaluationSettings};
use std::fmt::Write;
use std::path::Path;

fn opt(v: Option<f64>) -> String {
    v.map_or("-".into(), |x| format!("{x:.2}"))
}

/// The `evaluate` table: one row per (detector, budget, scenario).
pub fn evaluation(settings: &EvaluationSettings, results: &[DetectorResult]) -> String {
    let mut s = String::new();
    let c = &settings.calibration;
    let thresholds = match c.t_beta {
        Some(t) => format!("the paper's bands at t_beta {t}"),
        None => format!(
            "thresholds for {} false alarms per hour",
            c.false_alarm_rates
                .iter()
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let _ = writeln!(
        s,
        "{} runs per scenario, horizon {} s, settle {} s; {thresholds} ({} statistics runs, aiming at {} x the budget)",
        settings.runs, settings.horizon, settings.settle, c.stats_runs, c.safety
    );
    // Columns as wide as their longest entry, so that long generator or
    // scenario names do not shift the rest.
    let width = |name: fn(&DetectorResult) -> &str| {
        results
            .iter()
            .map(|p| name(p).chars().count())
            .fold("scenario".len(), usize::max)
            + 2
    };
    let dw = width(|p| &p.detector);
    let sw = width(|p| &p.scenario);
    let _ = writeln!(
        s,
        "{:<dw$}{:>6}  {:<sw$}{:>5}{:>22}{:>10}{:>10}{:>9}{:>8}  per fault: detected / mean delay s / isolated",
        "detector",
        "budget",
        "scenario",
        "runs",
        "held-out FA/h [UB]",
        "pre FA/h",
        "all FA/h",
        "dist/min",
        "a/fault"
    );
    for p in results {
        row(&mut s, p, dw, sw);
    }
    notes(&mut s, results);
    s
}

/// One row of the `evaluate` table, with its change lines.
fn row(s: &mut String, p: &DetectorResult, dw: usize, sw: usize) {
    let m = &p.summary;
    let faults: Vec<String> = m
        .faults
        .iter()
        .map(|f| {
            format!(
                "{} {:.2}/{}/{:.2}",
                f.label,
                f.detection_rate,
                opt(f.mean_delay_s),
                f.isolation_rate
            )
        })
        .collect();
    let budget = match (p.rate, p.t_beta) {
        (Some(r), _) => format!("{r}"),
        (None, Some(t)) => format!("tb{t}"),
        _ => "-".into(),
    };
    let held = p
        .held_out
        .map(|h| {
            format!(
                "{:.2} [{:.2}]{}",
                h.false_alarms.per_hour,
                h.false_alarms.upper_95_per_hour,
                if p.budget_held == Some(false) {
                    "!"
                } else {
                    ""
                }
            )
        })
        .unwrap_or_else(|| "-".into());
    let w = &m.whole_run;
    let _ = writeln!(
        s,
        "{:<dw$}{:>6}  {:<sw$}{:>5}{:>22}{:>10.2}{:>10.2}{:>9.2}{:>8}  {}",
        p.detector,
        budget,
        p.scenario,
        m.runs,
        held,
        m.false_alarms_per_hour,
        w.false_alarms.per_hour,
        w.disturbance_alarms_per_min,
        opt(w.alarms_per_detected_fault),
        faults.join("  ")
    );
    for c in &m.changes {
        let _ = writeln!(
            s,
            "{:<dw$}        {}: a sensor named in {:.2} of runs, a model change in {:.2}",
            "", c.label, c.sensor_alarm_run_fraction, c.model_change_run_fraction
        );
    }
}

/// The legend and the notes under the `evaluate` table.
fn notes(s: &mut String, results: &[DetectorResult]) {
    let mut kinds: Vec<(String, String)> = Vec::new();
    for p in results {
        for (g, k) in p.generators.iter().zip(&p.kinds) {
            if k != "UIO" && !kinds.contains(&(g.clone(), k.clone())) {
                kinds.push((g.clone(), k.clone()));
            }
        }
    }
    let _ = writeln!(
        s,
        "pre FA/h: alarm starts per hour before the faults (fault- and disturbance-free); all FA/h: false alarm episodes per hour over the whole run outside fault windows and disturbances; dist/min: false episodes per minute of disturbance; a/fault: episodes per detected fault"
    );
    for (g, k) in kinds {
        let _ = writeln!(s, "note: `{g}` is the {k}");
    }
    for p in results.iter().filter(|p| p.extrapolated) {
        let _ = writeln!(
            s,
            "note: `{}` was calibrated on {:.2} h of fault-free data, less than 10 / budget: its thresholds extrapolate",
            p.detector, p.calibration_hours
        );
    }
    for p in results.iter().filter(|p| p.budget_held == Some(false)) {
        let _ = writeln!(
            s,
            "warning: `{}` breaks its budget on held-out runs (marked !): its held-out count is significantly above budget x hours",
            p.detector
        );
    }
    for p in results
        .iter()
        .filter(|p| p.tail_checks.iter().flatten().any(|t| !t.gumbel_holds))
    {
        let _ = writeln!(
            s,
            "note: `{}`: the Gumbel law does not fit the calibration maxima of some residuals; their thresholds are the conservative fallback (the YAML output's tail_checks say which)",
            p.detector
        );
    }
    for p in results.iter().filter(|p| p.summary.generator_restarts > 0) {
        let _ = writeln!(
            s,
            "note: `{}` restarted {} time(s) after a numerical failure on `{}`",
            p.detector, p.summary.generator_restarts, p.scenario
        );
    }
}

const CONDITIONS: [(Condition, &str, &str); 7] = [
    (Condition::InputDecoupled, "J - T B", "= 0  input decoupled"),
    (
        Condition::StatesOutOfE,
        "G C - T A + F T",
        "= 0  states decoupled from e",
    ),
    (
        Condition::StatesOutOfR,
        "L2 C + L1 T",
        "= 0  states decoupled from r",
    ),
    (
        Condition::DisturbanceOutOfE,
        "G Dd - T Bd",
        "= 0  disturbance decoupled from e",
    ),
    (
        Condition::DisturbanceOutOfR,
        "L2 Dd",
        "= 0  disturbance decoupled from r",
    ),
    (
        Condition::FaultsReachE,
        "G Df - T Bf",
        "!= 0 faults reach e",
    ),
    (Condition::FaultsReachR, "L2 Df", "!= 0 faults reach r"),
];

fn list(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:.3e}"))
        .collect::<Vec<_>>()
        .join("  ")
}

/// The `check` table.
pub fn check(observer: &Path, spec: &Path, r: &CheckReport) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "observer {}  (spec {})",
        observer.display(),
        spec.display()
    );
    let _ = writeln!(
        s,
        "(16) spectral radius of F = {:.6}  -> {}",
        r.spectral_radius,
        if r.stable {
            "stable (< 1)"
        } else {
            "UNSTABLE (>= 1)"
        }
    );
    let eig: Vec<String> = r
        .eigenvalues
        .iter()
        .map(|[re, im]| format!("{re:.4}{im:+.4}i"))
        .collect();
    let _ = writeln!(s, "     eigenvalues: {}", eig.join(", "));
    let _ = writeln!(
        s,
        "{:<6}{:<18}{:>14}  goal",
        "cond", "left-hand side", "||.||_F"
    );
    for (k, lhs, goal) in CONDITIONS {
        let v = r.residuals.get(k.key()).copied().unwrap_or(f64::NAN);
        let _ = writeln!(s, "({k})  {lhs:<18}{v:>14.6e}  {goal}");
    }
    let _ = writeln!(
        s,
        "fitness (24) = {:.6e}   weighted terms:",
        r.fitness.total
    );
    let terms: Vec<String> = r
        .fitness
        .terms
        .iter()
        .map(|(k, v)| format!("{k} {v:.3e}"))
        .collect();
    let _ = writeln!(s, "     {}", terms.join("  "));
    let _ = writeln!(s, "transfer gains at z = {:.4} (column norms):", r.gains.z);
    let _ = writeln!(s, "     faults -> r:       {}", list(&r.gains.fault));
    let _ = writeln!(s, "     disturbances -> r: {}", list(&r.gains.disturbance));
    let _ = writeln!(s, "     inputs -> r:       {}", list(&r.gains.input));
    s
}

fn yes(b: bool) -> &'static str {
    if b { "yes" } else { "no" }
}

/// The `analyze` table of the spec at `spec`.
pub fn structure(spec: &Path, r: &StructureReport) -> String {
    let mut s = analysis(spec, &r.analysis, &r.feasible);
    match (&r.prediction, &r.prediction_failed) {
        (Some(p), _) => s.push_str(&prediction(p)),
        (None, Some(m)) => s.push_str(&format!("{m}\n")),
        (None, None) => {}
    }
    s
}

fn analysis(spec: &Path, a: &Analysis, f: &FeasibleSelection) -> String {
    let mut s = String::new();
    let r = a.detectable.len();
    let _ = writeln!(s, "structure of {}", spec.display());
    let _ = writeln!(
        s,
        "normal rank of [[A - zI, Bd], [C, Dd]] = {}; with all faults = {} (at most {} faults told apart at once)",
        a.base_rank,
        a.rank_with_all_faults,
        a.rank_with_all_faults - a.base_rank
    );
    let _ = writeln!(
        s,
        "ranks are decided on the equilibrated matrix (unit columns and rows); margin = the singular value the answer rests on, relative to the largest"
    );
    let _ = writeln!(
        s,
        "{:<8}{:>6}{:>12}{:>10}{:>22}",
        "fault", "rank", "detectable", "margin", "reaches r under 17-21"
    );
    for i in 0..r {
        let _ = writeln!(
            s,
            "f{:<7}{:>6}{:>12}{:>10.1e}{:>22}",
            i + 1,
            a.rank_with_fault[i],
            yes(a.detectable[i]),
            a.detectable_margin[i],
            yes(a.visible_under_17_21[i])
        );
    }
    let _ = write!(s, "isolable pairs (margin):");
    let mut any = false;
    for i in 0..r {
        for k in i + 1..r {
            if a.isolable[i][k] {
                let _ = write!(
                    s,
                    " (f{}, f{}) {:.1e}",
                    i + 1,
                    k + 1,
                    a.isolable_margin[i][k]
                );
                any = true;
            }
        }
    }
    let _ = writeln!(s, "{}", if any { "" } else { " none" });
    for w in &a.weak {
        let _ = writeln!(
            s,
            "warning: {w}: mathematically a yes, but it rests on terms below {:.0e} of the model's scale (O(dt^2) terms, say): a fault would have to be about 1/margin times the noise to be told apart, so it is useless against noise",
            crate::analysis::WEAK_MARGIN
        );
    }
    let _ = writeln!(
        s,
        "(17)-(21) can hold with a non-zero fault response: {}",
        yes(a.conditions_17_21_with_fault_response)
    );
    let _ = writeln!(s, "hard: feasible -> {:?}; {}", f.hard, f.note);
    s
}

fn prediction(p: &Prediction) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "smallest step detectable within {} s at {} false alarm(s) per hour (a prediction: best fault-to-noise design over {:.3}-{:.3} rad/s, white residual, Lorden's bound; per-sample SNR needed {:.3})",
        p.settings.within_s, p.settings.false_alarm_rate, p.band[0], p.band[1], p.required_snr
    );
    let _ = writeln!(s, "{:<6}{:>12}{:>16}", "fault", "ratio", "smallest step");
    for (j, (r, f)) in p.ratio.iter().zip(&p.smallest_step).enumerate() {
        let step = if f.is_finite() {
            format!("{f:.4}")
        } else {
            "not seen".into()
        };
        let _ = writeln!(s, "{:<6}{:>12.4}{:>16}", format!("f{}", j + 1), r, step);
    }
    s
}
