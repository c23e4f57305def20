//! Plain-text tables of the reporting commands.

use std::fmt::Write;
use std::path::Path;
use uio_fdi::analysis::{Analysis, FeasibleSelection};
use uio_fdi::design::CheckReport;

const CONDITIONS: [(&str, &str, &str); 7] = [
    ("17", "J - T B", "= 0  input decoupled"),
    ("18", "G C - T A + F T", "= 0  states decoupled from e"),
    ("19", "L2 C + L1 T", "= 0  states decoupled from r"),
    ("20", "G Dd - T Bd", "= 0  disturbance decoupled from e"),
    ("21", "L2 Dd", "= 0  disturbance decoupled from r"),
    ("22", "G Df - T Bf", "!= 0 faults reach e"),
    ("23", "L2 Df", "!= 0 faults reach r"),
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
        let v = r.residuals.get(k).copied().unwrap_or(f64::NAN);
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

/// The `analyze` table.
pub fn analysis(spec: &Path, a: &Analysis, f: &FeasibleSelection) -> String {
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
        "{:<8}{:>6}{:>12}{:>22}",
        "fault", "rank", "detectable", "reaches r under 17-21"
    );
    for i in 0..r {
        let _ = writeln!(
            s,
            "f{:<7}{:>6}{:>12}{:>22}",
            i + 1,
            a.rank_with_fault[i],
            yes(a.detectable[i]),
            yes(a.visible_under_17_21[i])
        );
    }
    let _ = write!(s, "isolable pairs:");
    let mut any = false;
    for i in 0..r {
        for k in i + 1..r {
            if a.isolable[i][k] {
                let _ = write!(s, " (f{}, f{})", i + 1, k + 1);
                any = true;
            }
        }
    }
    let _ = writeln!(s, "{}", if any { "" } else { " none" });
    let _ = writeln!(
        s,
        "(17)-(21) can hold with a non-zero fault response: {}",
        yes(a.conditions_17_21_with_fault_response)
    );
    let _ = writeln!(s, "hard: feasible -> {:?}; {}", f.hard, f.note);
    s
}
