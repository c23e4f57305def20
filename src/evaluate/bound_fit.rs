//! The fit of the momentum observers' state-dependent bounds
//! ([`crate::observer::bound`]) on fault-free calibration runs, before the
//! statistics and thresholds are taken on the divided residuals.

use super::drive::Data;
use super::{EvalError, RunId, in_run_order};
use crate::observer::{BoundFit, GeneratorConfig, Measurement, Momentum, ResidualGenerator};

/// `gens` with the bound of every momentum observer that has one fitted
/// (again) on calibration runs 0..`runs` of `data`, from sample `settle`
/// on. Without such an observer, `gens` as they are and no run.
pub(super) fn fit_bounds(
    data: &Data<'_>,
    gens: &[GeneratorConfig],
    runs: usize,
    settle: usize,
    tick: &(dyn Fn() + Sync),
) -> Result<Vec<GeneratorConfig>, EvalError> {
    let wanted: Vec<usize> = (0..gens.len()).filter(|&g| bounded(&gens[g])).collect();
    if wanted.is_empty() {
        return Ok(gens.to_vec());
    }
    // The observer as it runs before its bound is known.
    let unbounded = |g: usize| -> Momentum {
        let GeneratorConfig::Momentum {
            arm, dt, settings, ..
        } = &gens[g]
        else {
            unreachable!("bounded() picks momentum observers");
        };
        let mut s = settings.clone();
        s.bound = None;
        Momentum::new(arm, *dt, s)
    };
    let joints = |g: usize| gens[g].n_residuals();
    let mut fits: Vec<BoundFit> = wanted.iter().map(|&g| BoundFit::new(joints(g))).collect();
    let name = data.name();
    in_run_order(
        runs as u64,
        |i| {
            let mut obs: Vec<(Momentum, Vec<f64>, BoundFit)> = wanted
                .iter()
                .map(|&g| (unbounded(g), vec![0.0; joints(g)], BoundFit::new(joints(g))))
                .collect();
            data.drive(RunId::Calibration(i), |s| {
                let m = Measurement {
                    y: s.y,
                    u: s.u,
                    truth: s.truth,
                };
                for (j, (o, r, fit)) in obs.iter_mut().enumerate() {
                    o.step(&m, r);
                    if r.iter().any(|v| !v.is_finite()) {
                        return Err(EvalError::NonFinite {
                            name: gens[wanted[j]].name().to_string(),
                            scenario: name.clone(),
                            time: s.t,
                        });
                    }
                    if s.k >= settle {
                        let (acc, vel) = o.features();
                        fit.push(r, acc, vel);
                    }
                }
                Ok(())
            })?;
            tick();
            Ok(obs.into_iter().map(|(_, _, f)| f).collect::<Vec<_>>())
        },
        |run| {
            for (a, b) in fits.iter_mut().zip(&run) {
                a.merge(b);
            }
        },
    )?;
    let mut out = gens.to_vec();
    for (&g, fit) in wanted.iter().zip(&fits) {
        let bound = fit.solve().map_err(|message| EvalError::Calibration {
            name: gens[g].name().to_string(),
            message,
        })?;
        if let GeneratorConfig::Momentum { settings, .. } = &mut out[g] {
            settings.bound = Some(bound);
        }
    }
    Ok(out)
}

/// Whether `g` is a momentum observer with a bound (fitted or asked for).
pub(super) fn bounded(g: &GeneratorConfig) -> bool {
    matches!(g, GeneratorConfig::Momentum { settings, .. } if settings.bound.is_some())
}
