//! Counter-based random numbers: draw `d` of a parameter is a pure function of the seed, the
//! draw and the parameter's path, so a sample's values do not depend on the order in which
//! threads, shards or machines compute them (no generator state is shared).

/// SplitMix64's output function (Steele, Lea and Flood, "Fast splittable pseudorandom number
/// generators", OOPSLA 2014): a bijective mix of 64 bits.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// FNV-1a of a string: the stream of a parameter, from its path.
pub(crate) fn stream(path: &str) -> u64 {
    path.bytes().fold(0xCBF2_9CE4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01B3)
    })
}

/// A uniform number in `[0, 1)` with 53 random bits: the `k`-th number of draw `draw` in
/// stream `stream` under `seed`.
pub(crate) fn unit(seed: u64, draw: u64, stream: u64, k: u64) -> f64 {
    let h = mix(mix(mix(mix(seed) ^ draw) ^ stream) ^ k);
    (h >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// A standard normal number (Box–Muller from two uniform numbers of the same draw).
pub(crate) fn normal(seed: u64, draw: u64, stream: u64) -> f64 {
    // 1 − u is in (0, 1], so the logarithm is finite
    let u1 = 1.0 - unit(seed, draw, stream, 0);
    let u2 = unit(seed, draw, stream, 1);
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The empirical CDF of 20 000 draws is within the Kolmogorov–Smirnov 0.1 % critical
    /// distance 1.95/√n of the exact CDF, for the uniform and the normal law.
    #[test]
    fn draws_follow_their_laws() {
        let n = 20_000u64;
        let critical = 1.95 / (n as f64).sqrt();
        let ks = |mut x: Vec<f64>, cdf: &dyn Fn(f64) -> f64| {
            x.sort_by(f64::total_cmp);
            x.iter()
                .enumerate()
                .map(|(i, &v)| {
                    let f = cdf(v);
                    (f - i as f64 / n as f64)
                        .abs()
                        .max((f - (i + 1) as f64 / n as f64).abs())
                })
                .fold(0.0, f64::max)
        };
        let s = stream("controller.k1");
        let u: Vec<f64> = (0..n).map(|d| unit(7, d, s, 0)).collect();
        assert!(u.iter().all(|&x| (0.0..1.0).contains(&x)));
        let d = ks(u, &|x| x);
        assert!(d < critical, "uniform: KS distance {d} >= {critical}");
        let z: Vec<f64> = (0..n).map(|d| normal(7, d, s)).collect();
        // Φ(x) = (1 + erf(x/√2))/2, erf by Abramowitz & Stegun 7.1.26 (|error| < 1.5e-7)
        let phi = |x: f64| {
            let t = 1.0 / (1.0 + 0.327_591_1 * x.abs() / std::f64::consts::SQRT_2);
            let poly = t
                * (0.254_829_592
                    + t * (-0.284_496_736
                        + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
            let erf = 1.0 - poly * (-(x * x) / 2.0).exp();
            0.5 * (1.0 + erf.copysign(x))
        };
        let d = ks(z, &phi);
        assert!(d < critical, "normal: KS distance {d} >= {critical}");
    }

    /// Different seeds, draws and streams give different numbers.
    #[test]
    fn streams_are_distinct() {
        let a = unit(1, 0, stream("a"), 0);
        assert_ne!(a, unit(2, 0, stream("a"), 0));
        assert_ne!(a, unit(1, 1, stream("a"), 0));
        assert_ne!(a, unit(1, 0, stream("b"), 0));
        assert_eq!(a, unit(1, 0, stream("a"), 0));
    }
}
