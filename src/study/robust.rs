//! The report's robustness section: each shipped detector calibrated on a
//! family (`designs/scenarios/robust/NAME.yaml`) against the shipped
//! detectors of the same plant calibrated on one nominal scenario, on every
//! robust scenario of that plant and on the nominal one; and, on the
//! closed-form arm, both against a growing model error.
//!
//! CHOSEN: the model error of size e is the true arm's inertia parameters
//! × (1 + e) and its viscous and Coulomb friction × (1 + 2.5 e): e = 0.2 is
//! the "20 % heavier, 50 % stickier" arm. The detectors keep the
//! spec's model.

use super::{ShippedDetector, StudySettings};
use crate::error::Result;
use crate::evaluate::{self, Calibrated, EvaluationSettings};
use crate::metrics::Summary;
use crate::model::{Arm, TwoLinkArm};
use crate::scenario::Scenario;
use serde::Serialize;
use std::borrow::Cow;

/// Model-error sizes of the sweep (see the module's CHOSEN).
pub const MODEL_ERRORS: [f64; 4] = [0.0, 0.1, 0.2, 0.3];

/// Friction factor per unit of model error.
pub const FRICTION_PER_ERROR: f64 = 2.5;

/// One detector on one scenario of the section.
#[derive(Debug, Clone, Serialize)]
pub struct RobustRow {
    /// The shipped detector.
    pub detector: String,
    /// The scenario (for the sweep: the nominal one's name and the size).
    pub scenario: String,
    /// The model error of the sweep, none for a scenario file.
    pub model_error: Option<f64>,
    /// What the evaluation measured.
    pub summary: Summary,
}

/// The section's data.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Robustness {
    /// Per plant: the detectors compared and their rows.
    pub plants: Vec<PlantRows>,
}

/// The detectors of one plant and what they measured.
#[derive(Debug, Clone, Serialize)]
pub struct PlantRows {
    /// The robust detectors (calibrated on a family).
    pub robust: Vec<String>,
    /// The nominal ones (calibrated on one scenario).
    pub nominal: Vec<String>,
    /// Rows, scenario by scenario.
    pub rows: Vec<RobustRow>,
}

/// The true arm of `sc` with a model error of size `e` (the module's
/// CHOSEN), if it is the closed-form arm.
pub fn with_model_error(sc: &Scenario, e: f64) -> Option<Scenario> {
    let Some(Arm::TwoLink(a)) = &sc.truth_arm else {
        return None;
    };
    let (p, f) = (1.0 + e, 1.0 + FRICTION_PER_ERROR * e);
    let mut out = sc.clone();
    out.truth_arm = Some(Arm::TwoLink(TwoLinkArm::new(
        a.p.map(|v| v * p),
        a.fd.map(|v| v * f),
        a.fs.map(|v| v * f),
    )));
    Some(out)
}

/// Evaluate the shipped detectors: per plant with a robust detector, the
/// robust and nominal detectors of that plant on the nominal scenarios,
/// the robust scenarios and (closed-form arm) the model-error sweep.
/// `robust[i]` says whether `shipped[i]` was calibrated on a family;
/// `scenarios[i]` is the scenario it was calibrated on.
pub fn run(
    s: &StudySettings,
    shipped: &[ShippedDetector],
    scenarios: &[&Scenario],
    robust: &[bool],
    robust_scenarios: &[Scenario],
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Robustness> {
    let mut plants: Vec<(std::path::PathBuf, Vec<usize>)> = Vec::new();
    for (i, sc) in scenarios.iter().enumerate() {
        let spec = super::canonical(&sc.spec_path);
        match plants.iter_mut().find(|(p, _)| *p == spec) {
            Some((_, v)) => v.push(i),
            None => plants.push((spec, vec![i])),
        }
    }
    // Scored after the longest settling time of the detectors compared.
    let settle = shipped
        .iter()
        .map(|d| d.file.settle as f64 * d.file.dt)
        .fold(EvaluationSettings::default().settle, f64::max);
    let e = EvaluationSettings {
        runs: s.runs,
        settle,
        ..EvaluationSettings::default()
    };
    let mut out = Robustness::default();
    for (spec, members) in plants {
        if !members.iter().any(|&i| robust[i]) {
            continue;
        }
        let cal: Vec<Calibrated> = members
            .iter()
            .map(|&i| Calibrated::from_file(&shipped[i].file))
            .collect::<std::result::Result<_, _>>()
            .map_err(|source| crate::files::FileError::Invalid {
                path: shipped[members[0]].path.clone(),
                source,
            })?;
        // The nominal scenarios first; the first is the sweep's e = 0.
        let mut on: Vec<(Cow<'_, Scenario>, Option<f64>)> = Vec::new();
        for &i in &members {
            if !robust[i] {
                let first = on.is_empty() && scenarios[i].family.is_none();
                on.push((Cow::Borrowed(scenarios[i]), first.then_some(0.0)));
            }
        }
        for sc in robust_scenarios {
            if super::canonical(&sc.spec_path) == spec {
                on.push((Cow::Borrowed(sc), None));
            }
        }
        // The sweep on the study's own arm, left out of a quick study.
        let sweep = !s.quick && spec == super::canonical(&s.designs.join("manipulator-2dof.yaml"));
        if let Some((nominal, _)) = on.first().filter(|(_, e)| sweep && e.is_some()) {
            let nominal = nominal.clone().into_owned();
            for &err in MODEL_ERRORS.iter().skip(1) {
                if let Some(sc) = with_model_error(&nominal, err) {
                    on.push((Cow::Owned(sc), Some(err)));
                }
            }
        }
        let mut rows = Vec::new();
        let total = on.len() * e.runs;
        let done = std::sync::atomic::AtomicUsize::new(0);
        for (sc, err) in &on {
            let results = evaluate::evaluate(sc, &cal, &e, &|| {
                let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                progress(d, total)
            })?;
            let name = evaluate::scenario_name(sc);
            for r in results {
                rows.push(RobustRow {
                    detector: r.detector,
                    scenario: match err {
                        Some(x) if *x > 0.0 => format!("{name}, model error {x}"),
                        _ => name.clone(),
                    },
                    model_error: *err,
                    summary: r.summary,
                });
            }
        }
        let names = |want: bool| -> Vec<String> {
            members
                .iter()
                .filter(|&&i| robust[i] == want)
                .map(|&i| shipped[i].name.clone())
                .collect()
        };
        out.plants.push(PlantRows {
            robust: names(true),
            nominal: names(false),
            rows,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn the_model_error_scales_the_true_arm_only() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("designs");
        let paper = Scenario::load(&dir.join("scenarios/paper.yaml")).unwrap();
        let Some(Arm::TwoLink(a)) = &paper.truth_arm else {
            panic!("the paper's arm is the closed form");
        };
        let heavy = with_model_error(&paper, 0.2).unwrap();
        let Some(Arm::TwoLink(b)) = &heavy.truth_arm else {
            panic!("still the closed form");
        };
        // e = 0.2: the 20 % heavier, 50 % stickier arm.
        for (x, y) in a.p.iter().zip(&b.p) {
            assert!((y / x - 1.2).abs() < 1e-12);
        }
        for (x, y) in a.fd.iter().chain(&a.fs).zip(b.fd.iter().chain(&b.fs)) {
            assert!((y / x - 1.5).abs() < 1e-12);
        }
        // The detectors' model, the spec's plant, is untouched.
        assert_eq!(heavy.plant, paper.plant);
        let puma = Scenario::load(&dir.join("scenarios/robust/puma560-robust.yaml")).unwrap();
        assert!(with_model_error(&puma, 0.2).is_none());
    }
}
