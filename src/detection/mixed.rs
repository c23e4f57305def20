//! Several tests in one detector: each residual channel is tested by the
//! test [`TestSettings::channels`] assigns it (the main test by default).
//!
//! The channels keep the detector's standardisation and their own
//! thresholds, so calibration, the false-alarm budget and the hypothesis
//! fit (which reads the whitened residuals of all channels at once) are
//! those of a single test: only the statistic of each channel comes from
//! a different rule.

use super::{ResidualTest, Standardizer, TestCalibration, TestSettings};

/// One test and the channels it sees.
struct Group {
    /// Channels of the detector (0-based), in the test's order.
    channels: Vec<usize>,
    test: Box<dyn ResidualTest>,
    r: Vec<f64>,
    stat: Vec<f64>,
}

/// Tests side by side on disjoint sets of channels.
pub struct Mixed {
    groups: Vec<Group>,
    z: Vec<f64>,
}

impl Mixed {
    /// The tests of `settings` (checked by
    /// [`TestSettings::validate_channels`]) on residuals standardised by
    /// `standardizer`.
    pub fn new(settings: &TestSettings, standardizer: &Standardizer) -> Self {
        let n = standardizer.len();
        let owner = settings.channel_owner(n);
        let mut groups = Vec::new();
        let main = TestSettings {
            channels: vec![],
            ..settings.clone()
        };
        let sub: Vec<TestSettings> = settings
            .channels
            .iter()
            .map(|t| t.settings(settings))
            .collect();
        for (who, s) in
            std::iter::once((None, &main)).chain(sub.iter().enumerate().map(|(i, s)| (Some(i), s)))
        {
            let channels: Vec<usize> = (0..n).filter(|&c| owner[c] == who).collect();
            if channels.is_empty() {
                continue;
            }
            let part = Standardizer::new(
                channels
                    .iter()
                    .map(|&c| standardizer.channels[c].clone())
                    .collect(),
            );
            let test = super::build_test(s, &TestCalibration::Standardized(part));
            groups.push(Group {
                r: vec![0.0; channels.len()],
                stat: vec![0.0; channels.len()],
                channels,
                test,
            });
        }
        Self {
            groups,
            z: vec![0.0; n],
        }
    }
}

impl ResidualTest for Mixed {
    fn channels(&self) -> usize {
        self.z.len()
    }

    fn reset(&mut self) {
        for g in &mut self.groups {
            g.test.reset();
        }
    }

    fn step(&mut self, k: usize, r: &[f64], stat: &mut [f64]) {
        for g in &mut self.groups {
            for (v, &c) in g.r.iter_mut().zip(&g.channels) {
                *v = r[c];
            }
            g.test.step(k, &g.r, &mut g.stat);
            for (s, &c) in g.stat.iter().zip(&g.channels) {
                stat[c] = *s;
            }
            if let Some(z) = g.test.whitened() {
                for (v, &c) in z.iter().zip(&g.channels) {
                    self.z[c] = *v;
                }
            }
        }
    }

    fn whitened(&self) -> Option<&[f64]> {
        Some(&self.z)
    }

    fn allow_rewind(&mut self, samples: usize) {
        for g in &mut self.groups {
            g.test.allow_rewind(samples);
        }
    }

    fn save_state(&self, out: &mut Vec<f64>) -> bool {
        for g in &self.groups {
            if !g.test.save_state(out) {
                return false;
            }
        }
        out.extend_from_slice(&self.z);
        true
    }

    fn load_state(&mut self, s: &[f64]) -> usize {
        let mut at = 0;
        for g in &mut self.groups {
            at += g.test.load_state(&s[at..]);
        }
        super::read_into(s, at, [&mut self.z])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detection::{ChannelTest, GlrSettings, Reference, TestKind};
    use rand::SeedableRng;
    use rand::rngs::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    #[test]
    fn each_channel_gets_the_statistic_of_its_own_test() {
        // Three channels: r1 and r3 under the main GLR (level), r2 under
        // CUSUM. Every sample, each channel's statistic is bit for bit
        // what its test alone computes on that channel.
        let main = TestSettings {
            kind: TestKind::Glr,
            glr: GlrSettings {
                reference: Reference::Level,
                ..GlrSettings::default()
            },
            channels: vec![ChannelTest {
                channels: vec![2],
                kind: TestKind::Cusum,
                cusum: Default::default(),
                glr: Default::default(),
            }],
            ..TestSettings::default()
        };
        main.validate_channels(3).expect("valid channel tests");
        let cal = TestCalibration::Standardized(Standardizer::unit(3));
        let mut mixed = super::super::build_test(&main, &cal);
        let glr_alone = TestSettings {
            channels: vec![],
            ..main.clone()
        };
        let cusum_alone = main.channels[0].settings(&main);
        let one = TestCalibration::Standardized(Standardizer::unit(1));
        let mut alone = [
            super::super::build_test(&glr_alone, &one),
            super::super::build_test(&cusum_alone, &one),
            super::super::build_test(&glr_alone, &one),
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let (mut stat, mut single) = ([0.0; 3], [0.0; 1]);
        for k in 0..3000 {
            let r: Vec<f64> = (0..3)
                .map(|c| {
                    let e: f64 = StandardNormal.sample(&mut rng);
                    e + if k > 2000 && c == 1 { 0.8 } else { 0.0 }
                })
                .collect();
            mixed.step(k, &r, &mut stat);
            for (c, t) in alone.iter_mut().enumerate() {
                t.step(k, &r[c..=c], &mut single);
                assert_eq!(
                    stat[c].to_bits(),
                    single[0].to_bits(),
                    "sample {k}, r{}",
                    c + 1
                );
            }
        }
    }

    #[test]
    fn bad_channel_assignments_are_named() {
        let with = |channels: Vec<usize>, kind: TestKind| TestSettings {
            channels: vec![ChannelTest {
                channels,
                kind,
                cusum: Default::default(),
                glr: Default::default(),
            }],
            ..TestSettings::default()
        };
        let msg = |s: TestSettings| s.validate_channels(4).unwrap_err();
        assert!(msg(with(vec![5], TestKind::Cusum)).contains("channel 5 does not exist"));
        assert!(msg(with(vec![0], TestKind::Cusum)).contains("channel 0 does not exist"));
        assert!(msg(with(vec![2, 2], TestKind::Cusum)).contains("more than one test"));
        assert!(msg(with(vec![], TestKind::Cusum)).contains("names no channel"));
        assert!(msg(with(vec![1], TestKind::Fixed)).contains("must be cusum or glr"));
        let band_main = TestSettings {
            kind: TestKind::Adaptive,
            ..with(vec![1], TestKind::Cusum)
        };
        assert!(msg(band_main).contains("need a cusum or glr main test"));
    }
}
