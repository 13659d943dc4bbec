//! Randomness of a run: one seed determines it (lock-step), and each part draws from its own
//! stream, derived here and nowhere else. The constants are the streams' names in ASCII, so a
//! stream never changes when another is added.

use rand::Rng;

/// A part of the run with a random stream of its own.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// The world-model memory ("WORLD_MO").
    World,
    /// The internal-model memory ("INTERNAL").
    Internal,
    /// The strategy memory ("STRATEGY").
    Strategy,
    /// The environment: sensor noise, where the turn task's cones go ("ENVIRONM").
    Environment,
    /// The baselines without models ("DIRECT").
    Direct,
    /// The order of the first strategies' design, `strategy.design` ("DESIGN").
    Design,
}

/// The seed of stream `s` of a run seeded `seed`.
pub fn stream(seed: u64, s: Stream) -> u64 {
    seed ^ match s {
        Stream::World => 0x574f_524c_445f_4d4f,
        Stream::Internal => 0x494e_5445_524e_414c,
        Stream::Strategy => 0x5354_5241_5445_4759,
        Stream::Environment => 0x454e_5649_524f_4e4d,
        Stream::Direct => 0x4449_5245_4354,
        Stream::Design => 0x4445_5349_474e,
    }
}

/// A standard normal sample (Box-Muller; u1 in (0, 1] so the log is finite). Every part of a
/// run draws its Gaussians here, so a stream of draws is the same in every role and build.
pub fn standard_normal(rng: &mut impl Rng) -> f32 {
    let u1: f32 = 1.0 - rng.random::<f32>();
    let u2: f32 = rng.random::<f32>();
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_differ_and_gaussians_are_standard() {
        let all =
            [Stream::World, Stream::Internal, Stream::Strategy, Stream::Environment, Stream::Direct, Stream::Design];
        let seeds: std::collections::BTreeSet<u64> = all.iter().map(|s| stream(1, *s)).collect();
        assert_eq!(seeds.len(), all.len());
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(5);
        let v: Vec<f32> = (0..20_000).map(|_| standard_normal(&mut rng)).collect();
        let mean = v.iter().sum::<f32>() / v.len() as f32;
        let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f32>() / v.len() as f32;
        assert!(mean.abs() < 0.03 && (var - 1.0).abs() < 0.04, "{mean} {var}");
    }
}
