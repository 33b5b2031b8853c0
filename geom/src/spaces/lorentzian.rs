//! Lorentzian built-ins (signature `(−, +, …, +)`, units with `G = c = 1`): Minkowski space,
//! the Schwarzschild black hole in Schwarzschild and in ingoing Eddington-Finkelstein
//! coordinates with the chart change between them, and de Sitter space in flat slicing.

use crate::chart::{Chart, Coordinate, SmoothMap, Transition};
use crate::metric::{Metric, Signature};
use crate::scalar::Real;
use nalgebra::{Matrix4, SMatrix, SVector, Vector4};
use std::f64::consts::PI;

/// Minkowski space `R^{1,N−1}` in inertial coordinates `(t, x¹, …, x^{N−1})`:
/// `G = diag(−1, 1, …, 1)`, flat.
///
/// # Example
/// ```
/// use covariant_geom::{Metric, metric::CausalCharacter, spaces::Minkowski};
/// use nalgebra::Vector4;
/// let q = Vector4::zeros();
/// let light = Vector4::new(1.0, 1.0, 0.0, 0.0);
/// assert_eq!(Minkowski::<4>.causal_character(&q, &light, 1e-12), CausalCharacter::Null);
/// assert_eq!(Minkowski::<4>.inner(&q, &Vector4::x(), &Vector4::x()), -1.0);
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Minkowski<const N: usize>;

impl<const N: usize> Chart<N> for Minkowski<N> {
    fn name(&self) -> &'static str {
        "Minkowski"
    }
    fn coordinates(&self) -> [Coordinate; N] {
        [Coordinate::Line; N]
    }
}

impl<const N: usize> Metric<N> for Minkowski<N> {
    const SIGNATURE: Signature = Signature::LORENTZIAN;
    fn matrix<T: Real>(&self, _q: &SVector<T, N>) -> SMatrix<T, N, N> {
        SMatrix::from_fn(|i, j| match (i, j) {
            (0, 0) => -T::one(),
            _ if i == j => T::one(),
            _ => T::zero(),
        })
    }
}

/// The Schwarzschild metric of mass `M` in Schwarzschild coordinates `(t, r, θ, φ)`, outside
/// the horizon (`r > 2M`):
///
/// ```text
/// ds² = −(1 − 2M/r) dt² + dr² / (1 − 2M/r) + r² (dθ² + sin²θ dφ²).
/// ```
///
/// # Example
/// ```
/// use covariant_geom::{Curvature, spaces::Schwarzschild};
/// use nalgebra::Vector4;
/// let k = Curvature::at(&Schwarzschild::new(1.0), &Vector4::new(0.0, 6.0, 1.0, 0.0)).unwrap();
/// assert!((k.kretschmann() - 48.0 / 6f64.powi(6)).abs() < 1e-12);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Schwarzschild {
    /// The mass `M > 0` (geometric units: the horizon is at `r = 2M`).
    pub mass: f64,
}

impl Schwarzschild {
    /// The black hole of mass `mass`.
    pub fn new(mass: f64) -> Self {
        Schwarzschild { mass }
    }

    /// The conserved energy `E = (1 − 2M/r) ṫ` and angular momentum `L = r² sin²θ φ̇` of a
    /// geodesic with velocity `v` at `q` (per unit mass for a timelike geodesic in proper
    /// time): the Killing vectors `∂_t` and `∂_φ` contracted with the velocity, `E = −g(∂_t, v)`,
    /// `L = g(∂_φ, v)`.
    pub fn energy_angular_momentum(&self, q: &SVector<f64, 4>, v: &SVector<f64, 4>) -> (f64, f64) {
        let f = 1.0 - 2.0 * self.mass / q[1];
        let s = q[2].sin();
        (f * v[0], q[1] * q[1] * s * s * v[3])
    }
}

impl Chart<4> for Schwarzschild {
    fn name(&self) -> &'static str {
        "Schwarzschild"
    }
    fn coordinates(&self) -> [Coordinate; 4] {
        [
            Coordinate::Line,
            Coordinate::Interval {
                lo: 2.0 * self.mass,
                hi: f64::INFINITY,
            },
            Coordinate::Interval { lo: 0.0, hi: PI },
            Coordinate::Angle,
        ]
    }
}

impl Metric<4> for Schwarzschild {
    const SIGNATURE: Signature = Signature::LORENTZIAN;
    #[inline]
    fn matrix<T: Real>(&self, q: &SVector<T, 4>) -> SMatrix<T, 4, 4> {
        let r = q[1];
        let f = T::one() - r.recip() * (2.0 * self.mass);
        let r2 = r * r;
        let s = q[2].sin();
        Matrix4::from_diagonal(&Vector4::new(-f, f.recip(), r2, r2 * s * s))
    }
}

/// The Schwarzschild metric of mass `M` in ingoing Eddington-Finkelstein coordinates
/// `(v, r, θ, φ)`, `v = t + r + 2M ln(r/2M − 1)`, regular across the horizon (`r > 0`):
///
/// ```text
/// ds² = −(1 − 2M/r) dv² + 2 dv dr + r² (dθ² + sin²θ dφ²).
/// ```
///
/// At `r = 2M` the `(v, r)` block is `[[0, 1], [1, 0]]`: nondegenerate but with zero diagonal,
/// which the pivoted factorization ([`crate::scalar::SymFactor`]) handles.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EddingtonFinkelstein {
    /// The mass `M > 0`.
    pub mass: f64,
}

impl EddingtonFinkelstein {
    /// The black hole of mass `mass`.
    pub fn new(mass: f64) -> Self {
        EddingtonFinkelstein { mass }
    }
}

impl Chart<4> for EddingtonFinkelstein {
    fn name(&self) -> &'static str {
        "ingoing Eddington-Finkelstein"
    }
    fn coordinates(&self) -> [Coordinate; 4] {
        [
            Coordinate::Line,
            Coordinate::POSITIVE,
            Coordinate::Interval { lo: 0.0, hi: PI },
            Coordinate::Angle,
        ]
    }
}

impl Metric<4> for EddingtonFinkelstein {
    const SIGNATURE: Signature = Signature::LORENTZIAN;
    fn matrix<T: Real>(&self, q: &SVector<T, 4>) -> SMatrix<T, 4, 4> {
        let r = q[1];
        let f = T::one() - r.recip() * (2.0 * self.mass);
        let r2 = r * r;
        let s = q[2].sin();
        let (z, o) = (T::zero(), T::one());
        Matrix4::new(-f, o, z, z, o, z, z, z, z, z, r2, z, z, z, z, r2 * s * s)
    }
}

/// The chart change from Schwarzschild `(t, r, θ, φ)` to ingoing Eddington-Finkelstein
/// `(v, r, θ, φ)` coordinates outside the horizon: `v = t + r*`, with the tortoise coordinate
/// `r* = r + 2M ln(r/2M − 1)`. Pulling the Eddington-Finkelstein metric back by it gives the
/// Schwarzschild metric.
///
/// # Example
/// ```
/// use covariant_geom::{Metric, SmoothMap, Transition, metric::Pullback};
/// use covariant_geom::spaces::{EddingtonFinkelstein, Schwarzschild, SchwarzschildToEddingtonFinkelstein};
/// use nalgebra::Vector4;
/// let chart_change = SchwarzschildToEddingtonFinkelstein { mass: 1.0 };
/// let q = Vector4::new(0.5, 5.0, 1.2, 0.3);
/// let g = Pullback::new(chart_change, EddingtonFinkelstein::new(1.0)).at(&q).unwrap();
/// assert!((g - Schwarzschild::new(1.0).at(&q).unwrap()).amax() < 1e-14);
/// assert!((chart_change.inverse(&chart_change.value(&q)) - q).amax() < 1e-14);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SchwarzschildToEddingtonFinkelstein {
    /// The mass `M > 0`.
    pub mass: f64,
}

impl SchwarzschildToEddingtonFinkelstein {
    fn tortoise<T: Real>(&self, r: T) -> T {
        r + (r / (2.0 * self.mass) - 1.0).ln() * (2.0 * self.mass)
    }
}

impl SmoothMap<4, 4> for SchwarzschildToEddingtonFinkelstein {
    fn eval<T: Real>(&self, q: &SVector<T, 4>) -> SVector<T, 4> {
        Vector4::new(q[0] + self.tortoise(q[1]), q[1], q[2], q[3])
    }
}

impl Transition<4> for SchwarzschildToEddingtonFinkelstein {
    fn inverse<T: Real>(&self, p: &SVector<T, 4>) -> SVector<T, 4> {
        Vector4::new(p[0] - self.tortoise(p[1]), p[1], p[2], p[3])
    }
}

/// De Sitter space of Hubble rate `H` in flat slicing, coordinates `(t, x¹, …, x^{N−1})`:
/// `ds² = −dt² + e^{2Ht} |dx|²`. It has constant curvature: `Rᵢⱼₖₗ = H² (gᵢₖ gⱼₗ − gᵢₗ gⱼₖ)`,
/// sectional curvature `H²` on every nondegenerate plane, scalar curvature `N (N − 1) H²`.
///
/// # Example
/// ```
/// use covariant_geom::{Curvature, spaces::DeSitter};
/// use nalgebra::Vector4;
/// let k = Curvature::at(&DeSitter::<4>::new(0.5), &Vector4::new(0.3, 1.0, 2.0, 3.0)).unwrap();
/// assert!((k.scalar() - 12.0 * 0.25).abs() < 1e-12);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeSitter<const N: usize> {
    /// The Hubble rate `H > 0` (`H² = Λ/3` in four dimensions).
    pub hubble: f64,
}

impl<const N: usize> DeSitter<N> {
    /// De Sitter space of Hubble rate `hubble`.
    pub fn new(hubble: f64) -> Self {
        DeSitter { hubble }
    }
}

impl<const N: usize> Chart<N> for DeSitter<N> {
    fn name(&self) -> &'static str {
        "de Sitter (flat slicing)"
    }
    fn coordinates(&self) -> [Coordinate; N] {
        [Coordinate::Line; N]
    }
}

impl<const N: usize> Metric<N> for DeSitter<N> {
    const SIGNATURE: Signature = Signature::LORENTZIAN;
    fn matrix<T: Real>(&self, q: &SVector<T, N>) -> SMatrix<T, N, N> {
        let a2 = (q[0] * (2.0 * self.hubble)).exp();
        SMatrix::from_fn(|i, j| match (i, j) {
            (0, 0) => -T::one(),
            _ if i == j => a2,
            _ => T::zero(),
        })
    }
}
