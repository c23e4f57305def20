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

use super::{ShippedDetector, ShippedFile, StudySettings};
use crate::error::Result;
use crate::evaluate::{self, Calibrated, EvaluationSettings};
use crate::metrics::Summary;
use crate::model::Arm;
use crate::scenario::{Scenario, TruthScale};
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
    let f = 1.0 + FRICTION_PER_ERROR * e;
    let scale = TruthScale {
        p: 1.0 + e,
        fd: f,
        fs: f,
    };
    let mut out = sc.clone();
    out.truth_arm = Some(Arm::TwoLink(scale.on(a)));
    Some(out)
}

/// Evaluate the shipped detectors: per plant with a detector of a family,
/// every shipped detector of that plant on its nominal scenarios, its
/// robust scenarios and (the study's own arm) the model-error sweep.
/// `shipped[i]` is the rebuild of `files[i]`.
pub(super) fn run(
    s: &StudySettings,
    shipped: &[ShippedDetector],
    files: &[ShippedFile],
    robust_scenarios: &[Scenario],
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Robustness> {
    let mut plants: Vec<(std::path::PathBuf, Vec<usize>)> = Vec::new();
    for (i, f) in files.iter().enumerate() {
        let spec = super::canonical(&f.scenario.spec_path);
        match plants.iter_mut().find(|(p, _)| *p == spec) {
            Some((_, v)) => v.push(i),
            None => plants.push((spec, vec![i])),
        }
    }
    let own_arm = super::canonical(&s.designs.join("manipulator-2dof.yaml"));
    let mut out = Robustness::default();
    for (spec, members) in plants {
        if !members.iter().any(|&i| files[i].robust) {
            continue;
        }
        let cal: Vec<Calibrated> = members
            .iter()
            .map(|&i| {
                Calibrated::from_file(&shipped[i].file).map_err(|source| {
                    crate::files::FileError::Invalid {
                        path: shipped[i].path.clone(),
                        source,
                    }
                })
            })
            .collect::<std::result::Result<_, _>>()?;
        // Scored after the longest settling time of the detectors compared.
        let settle = members
            .iter()
            .map(|&i| files[i].file.settle as f64 * files[i].file.dt)
            .fold(EvaluationSettings::default().settle, f64::max);
        let e = EvaluationSettings {
            runs: s.runs,
            settle,
            ..EvaluationSettings::default()
        };
        // The nominal scenarios first; the first is the sweep's e = 0.
        let nominal: Vec<&Scenario> = members
            .iter()
            .filter(|&&i| !files[i].robust)
            .map(|&i| &files[i].scenario)
            .collect();
        let swept = nominal
            .first()
            .filter(|sc| !s.quick && spec == own_arm && sc.family.is_none());
        let mut on: Vec<(Cow<'_, Scenario>, Option<f64>)> = nominal
            .iter()
            .enumerate()
            .map(|(j, sc)| {
                (
                    Cow::Borrowed(*sc),
                    (j == 0 && swept.is_some()).then_some(0.0),
                )
            })
            .collect();
        on.extend(
            robust_scenarios
                .iter()
                .filter(|sc| super::canonical(&sc.spec_path) == spec)
                .map(|sc| (Cow::Borrowed(sc), None)),
        );
        if let Some(sc) = swept {
            for &err in MODEL_ERRORS.iter().skip(1) {
                if let Some(m) = with_model_error(sc, err) {
                    on.push((Cow::Owned(m), Some(err)));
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
        let names = |robust: bool| -> Vec<String> {
            members
                .iter()
                .filter(|&&i| files[i].robust == robust)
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
