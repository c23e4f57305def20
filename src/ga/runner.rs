//! The generational loop, with members evaluated in parallel by rayon.

use super::operators::{blx_alpha, gaussian_mutation, sbx, tournament};
use super::{Cost, CostFunction, Crossover, GaError, GaResult, GaSettings, History, Termination};
use rand::rngs::ChaCha8Rng;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

fn member_rng(seed: u64, generation: usize, index: usize) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(((generation as u64) << 32) | index as u64);
    rng
}

/// Admissible members first, then by cost, ties by index: a total order, so
/// the ranking does not depend on evaluation order.
fn ranking(costs: &[Cost]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..costs.len()).collect();
    order.sort_by(|&a, &b| {
        let (ca, cb) = (costs[a], costs[b]);
        cb.admissible
            .cmp(&ca.admissible)
            .then(ca.value.total_cmp(&cb.value))
            .then(a.cmp(&b))
    });
    order
}

fn stats(costs: &[Cost]) -> (f64, f64) {
    let best = costs
        .iter()
        .filter(|c| c.admissible)
        .map(|c| c.value)
        .fold(f64::INFINITY, f64::min);
    let finite: Vec<f64> = costs
        .iter()
        .filter(|c| c.admissible)
        .map(|c| c.value)
        .filter(|v| v.is_finite())
        .collect();
    let mean = if finite.is_empty() {
        f64::INFINITY
    } else {
        finite.iter().sum::<f64>() / finite.len() as f64
    };
    (best, mean)
}

/// Run the GA on `problem`.
///
/// The initial population holds the `seeds` (in order) and then random
/// members `center + init_sigma · N(0, 1)`. `on_generation(g, best)` is
/// called after each generation (for a progress bar).
pub fn run<P: CostFunction>(
    problem: &P,
    settings: &GaSettings,
    seed: u64,
    seeds: &[Vec<f64>],
    center: &[f64],
    on_generation: &(dyn Fn(usize, f64) + Sync),
) -> Result<GaResult, GaError> {
    settings.validate().map_err(GaError::Settings)?;
    let dim = problem.dim();
    for (index, s) in seeds
        .iter()
        .enumerate()
        .chain(std::iter::once((seeds.len(), &center.to_vec())))
    {
        if s.len() != dim {
            return Err(GaError::SeedLength {
                index,
                got: s.len(),
                want: dim,
            });
        }
    }
    let pop = settings.population;
    let mut genes: Vec<Vec<f64>> = (0..pop)
        .map(|i| match seeds.get(i) {
            Some(s) => s.clone(),
            None => {
                let mut rng = member_rng(seed, 0, i);
                center
                    .iter()
                    .map(|c| {
                        let z: f64 = StandardNormal.sample(&mut rng);
                        c + settings.init_sigma * z
                    })
                    .collect()
            }
        })
        .collect();
    let mut costs: Vec<Cost> = genes.par_iter().map(|g| problem.cost(g)).collect();
    let mut evaluations = pop;
    let mut history = History::default();
    let (mut best, mean) = stats(&costs);
    history.best.push(best);
    history.mean.push(mean);
    on_generation(0, best);

    let mut termination = Termination::Generations;
    let mut since_improvement = 0;
    let target_hit = |b: f64| settings.target_fitness.is_some_and(|t| b <= t);
    if target_hit(best) {
        termination = Termination::Target;
    } else {
        for g in 1..=settings.generations {
            let order = ranking(&costs);
            let mut rank = vec![0; pop];
            for (r, &i) in order.iter().enumerate() {
                rank[i] = r;
            }
            let elites: Vec<(Vec<f64>, Cost)> = order[..settings.elitism]
                .iter()
                .map(|&i| (genes[i].clone(), costs[i]))
                .collect();
            let children: Vec<(Vec<f64>, Cost)> = (settings.elitism..pop)
                .into_par_iter()
                .map(|i| {
                    let mut rng = member_rng(seed, g, i);
                    let a = tournament(&rank, settings.tournament, &mut rng);
                    let b = tournament(&rank, settings.tournament, &mut rng);
                    let mut child = if rng.random::<f64>() < settings.crossover_rate {
                        match settings.crossover {
                            Crossover::Sbx { eta } => sbx(&genes[a], &genes[b], eta, &mut rng),
                            Crossover::Blx { alpha } => {
                                blx_alpha(&genes[a], &genes[b], alpha, &mut rng)
                            }
                        }
                    } else {
                        genes[a].clone()
                    };
                    gaussian_mutation(
                        &mut child,
                        settings.mutation_rate,
                        settings.mutation_sigma,
                        &mut rng,
                    );
                    let c = problem.cost(&child);
                    (child, c)
                })
                .collect();
            evaluations += children.len();
            let (g_next, c_next): (Vec<_>, Vec<_>) = elites.into_iter().chain(children).unzip();
            genes = g_next;
            costs = c_next;
            let (b, mean) = stats(&costs);
            history.best.push(b);
            history.mean.push(mean);
            on_generation(g, b);
            if b < best - 1e-12 * best.abs().max(1e-300) {
                since_improvement = 0;
            } else {
                since_improvement += 1;
            }
            best = best.min(b);
            if target_hit(best) {
                termination = Termination::Target;
                break;
            }
            if since_improvement >= settings.stall_generations {
                termination = Termination::Stall;
                break;
            }
        }
    }
    let order = ranking(&costs);
    let top = order[0];
    if !costs[top].admissible || !costs[top].value.is_finite() {
        return Err(GaError::NoAdmissible);
    }
    Ok(GaResult {
        best: genes[top].clone(),
        best_cost: costs[top].value,
        history,
        evaluations,
        termination,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A shifted sphere with an inadmissible half-space.
    struct Sphere;
    impl CostFunction for Sphere {
        fn dim(&self) -> usize {
            3
        }
        fn cost(&self, g: &[f64]) -> Cost {
            let v = g.iter().map(|x| (x - 0.7).powi(2)).sum();
            Cost {
                value: v,
                admissible: g[0] < 1.0,
            }
        }
    }

    #[test]
    fn converges_on_a_sphere_and_is_deterministic() {
        let s = GaSettings {
            generations: 80,
            stall_generations: 80,
            ..GaSettings::default()
        };
        let run1 = run(&Sphere, &s, 9, &[], &[0.0; 3], &|_, _| {}).unwrap();
        assert!(run1.best_cost < 1e-3, "{}", run1.best_cost);
        assert!(run1.best[0] < 1.0);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let run2 = pool.install(|| run(&Sphere, &s, 9, &[], &[0.0; 3], &|_, _| {}).unwrap());
        assert_eq!(run1, run2);
        // Best is non-increasing thanks to elitism.
        assert!(run1.history.best.windows(2).all(|w| w[1] <= w[0]));
        assert_eq!(run1.evaluations, 32 + 80 * 30);
    }

    #[test]
    fn stops_on_target_and_stall() {
        let s = GaSettings {
            target_fitness: Some(0.5),
            ..GaSettings::default()
        };
        let r = run(&Sphere, &s, 1, &[], &[0.0; 3], &|_, _| {}).unwrap();
        assert_eq!(r.termination, Termination::Target);
        assert!(r.best_cost <= 0.5);
        let s = GaSettings {
            mutation_rate: 0.0,
            crossover_rate: 0.0,
            stall_generations: 3,
            ..GaSettings::default()
        };
        let r = run(&Sphere, &s, 1, &[], &[0.0; 3], &|_, _| {}).unwrap();
        assert_eq!(r.termination, Termination::Stall);
        assert_eq!(r.history.best.len(), 4);
    }

    #[test]
    fn bad_settings_are_named() {
        let s = GaSettings {
            population: 0,
            ..GaSettings::default()
        };
        let e = run(&Sphere, &s, 1, &[], &[0.0; 3], &|_, _| {}).unwrap_err();
        assert!(e.to_string().contains("ga.population"), "{e}");
        let e = run(
            &Sphere,
            &GaSettings::default(),
            1,
            &[vec![1.0]],
            &[0.0; 3],
            &|_, _| {},
        )
        .unwrap_err();
        assert!(matches!(
            e,
            GaError::SeedLength {
                index: 0,
                got: 1,
                want: 3
            }
        ));
    }
}
