//! Sensor noise, seeded and reproducible across runs and platforms.
//!
//! The stream is specified to the bit, so a seed names the same noise everywhere:
//! - [`SplitMix64`]: Vigna's `splitmix64.c` (the fixed-increment form of Java 8's
//!   `SplittableRandom`), 64-bit state, checked against its published reference outputs;
//! - uniforms `u = (x >> 11) · 2⁻⁵³ ∈ [0, 1)` from its outputs;
//! - standard normals by Marsaglia's polar method: `a = 2u₁ − 1`, `b = 2u₂ − 1`, rejected unless
//!   `0 < s = a² + b² < 1`, then `a √(−2 ln s / s)` (the second normal, `b √(…)`, is kept for the
//!   next draw). The logarithm is [`portable_ln`], written with `+ − × ÷` only, so that no
//!   platform's `libm` enters the stream (`sqrt` is correctly rounded by IEEE 754).

/// The splitmix64 generator (Steele, Lea & Flood 2014; Vigna's reference `splitmix64.c`).
///
/// # Example
/// ```
/// use covariant_control::noise::SplitMix64;
/// // the first output of the reference implementation for this seed (rand_xoshiro's test)
/// assert_eq!(SplitMix64::new(1477776061723855037).next_u64(), 1985237415132408290);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        SplitMix64 { state: seed }
    }

    /// The next 64-bit output.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// A uniform number in `[0, 1)`: the top 53 bits of [`SplitMix64::next_u64`] times `2⁻⁵³`.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// `ln x` for finite `x > 0`, from `+ − × ÷` alone (bit-identical on every IEEE 754 platform):
/// `x = m 2ᵉ` with `m ∈ [1/√2, √2)`, then `ln m = 2 atanh(t) = 2 Σ t²ᵏ⁺¹/(2k+1)`,
/// `t = (m − 1)/(m + 1)`, `|t| < 0.172`, summed to 20 terms (`t⁴¹ < 10⁻³¹`), plus `e ln 2`.
/// Within `10⁻¹⁵` relative of the correctly rounded value (a few units in the last place). `NaN` for `x ≤ 0` or non-finite `x`.
///
/// # Example
/// ```
/// use covariant_control::noise::portable_ln;
/// assert!((portable_ln(10.0) - 10f64.ln()).abs() < 1e-15);
/// assert_eq!(portable_ln(1.0), 0.0);
/// ```
pub fn portable_ln(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return f64::NAN;
    }
    // ln 2 split as fdlibm does (the high part has 11 trailing zero bits, so `e · LN2_HI` is exact)
    const LN2_HI: f64 = f64::from_bits(0x3FE6_2E42_FEE0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3DEA_39EF_3579_3C76);
    let (mut m, mut e) = (x, 0i32);
    if m < f64::MIN_POSITIVE {
        m *= (1u64 << 54) as f64;
        e -= 54;
    }
    let bits = m.to_bits();
    e += ((bits >> 52) & 0x7ff) as i32 - 1023;
    m = f64::from_bits((bits & !(0x7ff << 52)) | (1023 << 52));
    if m > std::f64::consts::SQRT_2 {
        m *= 0.5;
        e += 1;
    }
    let t = (m - 1.0) / (m + 1.0);
    let t2 = t * t;
    let mut sum = 0.0;
    for k in (0..20).rev() {
        sum = sum * t2 + 1.0 / (2 * k + 1) as f64;
    }
    let e = e as f64;
    e * LN2_HI + (2.0 * t * sum + e * LN2_LO)
}

/// Standard normal numbers from a [`SplitMix64`] stream by Marsaglia's polar method (see the
/// [module docs](self) for the exact stream).
///
/// # Example
/// ```
/// use covariant_control::noise::Gaussian;
/// let (mut a, mut b) = (Gaussian::new(7), Gaussian::new(7));
/// let xs: Vec<f64> = (0..4).map(|_| a.sample()).collect();
/// assert_eq!(xs, (0..4).map(|_| b.sample()).collect::<Vec<_>>());
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gaussian {
    rng: SplitMix64,
    spare: Option<f64>,
}

impl Gaussian {
    /// The normal stream of seed `seed`.
    pub fn new(seed: u64) -> Self {
        Gaussian {
            rng: SplitMix64::new(seed),
            spare: None,
        }
    }

    /// The next standard normal number.
    pub fn sample(&mut self) -> f64 {
        if let Some(x) = self.spare.take() {
            return x;
        }
        loop {
            let a = 2.0 * self.rng.uniform() - 1.0;
            let b = 2.0 * self.rng.uniform() - 1.0;
            let s = a * a + b * b;
            if s > 0.0 && s < 1.0 {
                let f = (-2.0 * portable_ln(s) / s).sqrt();
                self.spare = Some(b * f);
                return a * f;
            }
        }
    }
}
