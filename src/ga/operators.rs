//! Selection, crossover and mutation operators on real genes.

use rand::{Rng, RngExt};
use rand_distr::{Distribution, StandardNormal};

/// Tournament selection: the best (lowest `rank`) of `size` members drawn
/// uniformly with replacement. `rank[i]` is member i's position in the sorted
/// population (0 = best).
pub fn tournament<R: Rng>(rank: &[usize], size: usize, rng: &mut R) -> usize {
    let mut best = rng.random_range(0..rank.len());
    for _ in 1..size {
        let c = rng.random_range(0..rank.len());
        if rank[c] < rank[best] {
            best = c;
        }
    }
    best
}

/// Simulated binary crossover (Deb & Agrawal) of two parents, one child:
/// per gene, a spread factor β from the polynomial distribution of index η
/// around the parents' mean.
pub fn sbx<R: Rng>(a: &[f64], b: &[f64], eta: f64, rng: &mut R) -> Vec<f64> {
    a.iter()
        .zip(b)
        .map(|(&x, &y)| {
            let u: f64 = rng.random();
            let beta = if u <= 0.5 {
                (2.0 * u).powf(1.0 / (eta + 1.0))
            } else {
                (1.0 / (2.0 * (1.0 - u))).powf(1.0 / (eta + 1.0))
            };
            let (c1, c2) = (
                0.5 * ((1.0 + beta) * x + (1.0 - beta) * y),
                0.5 * ((1.0 - beta) * x + (1.0 + beta) * y),
            );
            if rng.random::<bool>() { c1 } else { c2 }
        })
        .collect()
}

/// BLX-α: each gene uniform on [min − αd, max + αd] with d = |x − y|.
pub fn blx_alpha<R: Rng>(a: &[f64], b: &[f64], alpha: f64, rng: &mut R) -> Vec<f64> {
    a.iter()
        .zip(b)
        .map(|(&x, &y)| {
            let (lo, hi) = (x.min(y), x.max(y));
            let d = hi - lo;
            let u: f64 = rng.random();
            lo - alpha * d + u * (1.0 + 2.0 * alpha) * d
        })
        .collect()
}

/// Gaussian mutation: each gene, with probability `rate`, gets + σ N(0, 1).
pub fn gaussian_mutation<R: Rng>(genes: &mut [f64], rate: f64, sigma: f64, rng: &mut R) {
    for g in genes {
        if rng.random::<f64>() < rate {
            let z: f64 = StandardNormal.sample(rng);
            *g += sigma * z;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::ChaCha8Rng;

    #[test]
    fn sbx_children_are_centred_on_parents() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (a, b) = ([0.0, 2.0], [1.0, 4.0]);
        let n = 20_000;
        let mut mean = [0.0; 2];
        for _ in 0..n {
            let c = sbx(&a, &b, 15.0, &mut rng);
            mean[0] += c[0] / n as f64;
            mean[1] += c[1] / n as f64;
        }
        assert!(
            (mean[0] - 0.5).abs() < 0.01 && (mean[1] - 3.0).abs() < 0.02,
            "{mean:?}"
        );
    }

    #[test]
    fn blx_stays_in_its_widened_interval() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for _ in 0..1000 {
            let c = blx_alpha(&[1.0], &[3.0], 0.5, &mut rng);
            assert!((0.0..=4.0).contains(&c[0]));
        }
    }

    #[test]
    fn tournament_prefers_the_best() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let rank = [3, 0, 2, 1];
        let wins = (0..4000)
            .filter(|_| tournament(&rank, 3, &mut rng) == 1)
            .count();
        // P(best is drawn at least once in 3) = 1 − (3/4)³ ≈ 0.58.
        assert!((2100..2550).contains(&wins), "{wins}");
    }
}
