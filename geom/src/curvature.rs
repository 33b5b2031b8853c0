//! Curvature of a metric: the Riemann tensor, Ricci tensor, scalar, sectional and Gaussian
//! curvature, from the second jet of the metric by second-order dual numbers.
//!
//! Sign convention (see the notation page): `R(X, Y)Z = ∇_X∇_Y Z − ∇_Y∇_X Z − ∇_[X,Y] Z`,
//! `R(∂ₖ, ∂ₗ)∂ⱼ = Rⁱⱼₖₗ ∂ᵢ`, `Rᵢⱼₖₗ = gᵢₐ Rᵃⱼₖₗ`, so that the sectional curvature is
//!
//! ```text
//! K(u, v) = Rᵢⱼₖₗ uⁱ vʲ uᵏ vˡ / (g(u,u) g(v,v) − g(u,v)²)
//! ```
//!
//! and the round sphere has `K > 0`. In coordinates,
//!
//! ```text
//! Rᵢⱼₖₗ = ½ (∂ₖ∂ⱼ gᵢₗ + ∂ₗ∂ᵢ gₖⱼ − ∂ₖ∂ᵢ gₗⱼ − ∂ₗ∂ⱼ gᵢₖ) + Γₐₗᵢ Γᵃₖⱼ − Γₐₖᵢ Γᵃₗⱼ.
//! ```

use crate::connection::Christoffel;
use crate::error::GeomError;
use crate::metric::{Metric, check_metric_factor, metric_second_jet};
use nalgebra::{SMatrix, SVector};

/// The curvature of a metric at one point.
///
/// # Example
/// ```
/// use covariant_geom::{Curvature, spaces::SphereSpherical};
/// use nalgebra::Vector2;
/// let k = Curvature::at(&SphereSpherical::new(2.0), &Vector2::new(1.0, 0.3)).unwrap();
/// assert!((k.gaussian() - 0.25).abs() < 1e-12);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Curvature<const N: usize> {
    g: SMatrix<f64, N, N>,
    g_inv: SMatrix<f64, N, N>,
    christoffel: Christoffel<N>,
    /// All-lower Riemann tensor `Rᵢⱼₖₗ`, row-major in `(i, j, k, l)`.
    lowered: Vec<f64>,
}

impl<const N: usize> Curvature<N> {
    /// Evaluates the metric with its first and second derivatives at `q` (one pass of
    /// second-order vector duals) and assembles the Riemann tensor.
    ///
    /// # Errors
    /// If the metric is not a valid metric of its declared signature at `q` (see
    /// [`crate::LeviCivita::at`]) or its derivatives are not finite.
    pub fn at<G: Metric<N> + ?Sized>(metric: &G, q: &SVector<f64, N>) -> Result<Self, GeomError> {
        let (g, dg, ddg) = metric_second_jet(metric, q);
        let factor = check_metric_factor(&g, q, G::SIGNATURE)?;
        if !(dg
            .iter()
            .chain(ddg.iter().flatten())
            .all(|mat| mat.iter().all(|v| v.is_finite())))
        {
            return Err(GeomError::NonFinite {
                what: "metric derivatives",
                q: q.iter().copied().collect(),
            });
        }
        let g_inv = factor.inverse();
        let first: [SMatrix<f64, N, N>; N] = std::array::from_fn(|k| {
            SMatrix::from_fn(|i, j| 0.5 * (dg[i][(k, j)] + dg[j][(k, i)] - dg[k][(i, j)]))
        });
        let second: [SMatrix<f64, N, N>; N] = std::array::from_fn(|k| {
            let mut s = SMatrix::<f64, N, N>::zeros();
            for a in 0..N {
                s += first[a] * g_inv[(k, a)];
            }
            s
        });
        let d2 = |a: usize, b: usize, i: usize, j: usize| ddg[a][b][(i, j)];
        let mut lowered = vec![0.0; N * N * N * N];
        for i in 0..N {
            for j in 0..N {
                for k in 0..N {
                    for ll in 0..N {
                        let mut r = 0.5
                            * (d2(k, j, i, ll) + d2(ll, i, k, j)
                                - d2(k, i, ll, j)
                                - d2(ll, j, i, k));
                        for a in 0..N {
                            r += first[a][(ll, i)] * second[a][(k, j)]
                                - first[a][(k, i)] * second[a][(ll, j)];
                        }
                        lowered[((i * N + j) * N + k) * N + ll] = r;
                    }
                }
            }
        }
        Ok(Curvature {
            g,
            g_inv,
            christoffel: Christoffel { first, second },
            lowered,
        })
    }

    /// The metric matrix at the point.
    pub fn metric(&self) -> &SMatrix<f64, N, N> {
        &self.g
    }

    /// The Christoffel symbols at the point (a by-product).
    pub fn christoffel(&self) -> &Christoffel<N> {
        &self.christoffel
    }

    /// The all-lower Riemann tensor `Rᵢⱼₖₗ = g(R(∂ₖ, ∂ₗ)∂ⱼ, ∂ᵢ)`.
    pub fn lowered(&self, i: usize, j: usize, k: usize, l: usize) -> f64 {
        self.lowered[((i * N + j) * N + k) * N + l]
    }

    /// The Riemann tensor `Rⁱⱼₖₗ`: `R(∂ₖ, ∂ₗ)∂ⱼ = Rⁱⱼₖₗ ∂ᵢ`.
    pub fn riemann(&self, i: usize, j: usize, k: usize, l: usize) -> f64 {
        (0..N)
            .map(|a| self.g_inv[(i, a)] * self.lowered(a, j, k, l))
            .sum()
    }

    /// `R(u, v)w`, the curvature endomorphism applied to vectors.
    pub fn apply(
        &self,
        u: &SVector<f64, N>,
        v: &SVector<f64, N>,
        w: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        let low = SVector::<f64, N>::from_fn(|i, _| {
            let mut s = 0.0;
            for j in 0..N {
                for k in 0..N {
                    for l in 0..N {
                        s += self.lowered(i, j, k, l) * w[j] * u[k] * v[l];
                    }
                }
            }
            s
        });
        self.g_inv * low
    }

    /// The Ricci tensor `Ricⱼₗ = Rⁱⱼᵢₗ`.
    pub fn ricci(&self) -> SMatrix<f64, N, N> {
        SMatrix::from_fn(|j, l| (0..N).map(|i| self.riemann(i, j, i, l)).sum())
    }

    /// The scalar curvature `S = gʲˡ Ricⱼₗ`.
    pub fn scalar(&self) -> f64 {
        (self.g_inv.component_mul(&self.ricci())).sum()
    }

    /// The sectional curvature `K(u, v) = Rᵢⱼₖₗ uⁱ vʲ uᵏ vˡ / Q(u, v)` of the plane spanned by `u`
    /// and `v`, `Q = g(u,u) g(v,v) − g(u,v)²`.
    ///
    /// For a Riemannian metric `Q > 0` is the squared area of the parallelogram. For a metric
    /// with negative directions `Q` can have either sign: `Q > 0` for a spacelike plane,
    /// `Q < 0` for a timelike plane (one containing a timelike vector); the formula is the same
    /// and `K` is independent of the basis of the plane either way (de Sitter space of Hubble
    /// rate `H` has `K = H²` on every nondegenerate plane). On a null (degenerate) plane
    /// `Q = 0` and `K` is undefined.
    ///
    /// # Errors
    /// [`GeomError::InvalidArgument`] if `u` and `v` are (numerically) parallel, or span a
    /// degenerate (null) plane: `|Q| ≤ 1e-14 · |u|²|v|²` in the coordinate norms.
    pub fn sectional(&self, u: &SVector<f64, N>, v: &SVector<f64, N>) -> Result<f64, GeomError> {
        let (uu, vv, uv) = (
            (self.g * u).dot(u),
            (self.g * v).dot(v),
            (self.g * v).dot(u),
        );
        let area2 = uu * vv - uv * uv;
        let scale = (self.g * u).norm() * (self.g * v).norm() * u.norm() * v.norm();
        if area2.is_nan() || area2.abs() <= 1e-14 * scale {
            return Err(GeomError::InvalidArgument {
                name: "u, v",
                reason: "sectional curvature needs two linearly independent vectors spanning a \
                         nondegenerate plane"
                    .into(),
            });
        }
        let mut num = 0.0;
        for i in 0..N {
            for j in 0..N {
                for k in 0..N {
                    for l in 0..N {
                        num += self.lowered(i, j, k, l) * u[i] * v[j] * u[k] * v[l];
                    }
                }
            }
        }
        Ok(num / area2)
    }
}

impl<const N: usize> Curvature<N> {
    /// The Kretschmann scalar `Rᵢⱼₖₗ Rⁱʲᵏˡ`, a curvature invariant that does not vanish for a
    /// Ricci-flat metric (Schwarzschild: `48 M² / r⁶`).
    pub fn kretschmann(&self) -> f64 {
        // raise the four indices one at a time: N⁵ multiply-adds
        let n2 = N * N;
        let mut up = self.lowered.clone();
        for axis in 0..4 {
            let stride = [n2 * N, n2, N, 1][axis];
            let mut next = vec![0.0; up.len()];
            for (idx, out) in next.iter_mut().enumerate() {
                let i = (idx / stride) % N;
                let base = idx - i * stride;
                let mut s = 0.0;
                for a in 0..N {
                    s += self.g_inv[(i, a)] * up[base + a * stride];
                }
                *out = s;
            }
            up = next;
        }
        up.iter().zip(self.lowered.iter()).map(|(a, b)| a * b).sum()
    }
}

impl<const N: usize> approx::AbsDiffEq for Curvature<N> {
    type Epsilon = f64;
    fn default_epsilon() -> f64 {
        f64::EPSILON
    }
    /// Entry-wise on the metric, its inverse, the Christoffel symbols and the Riemann tensor.
    fn abs_diff_eq(&self, other: &Self, epsilon: f64) -> bool {
        self.g.abs_diff_eq(&other.g, epsilon)
            && self.g_inv.abs_diff_eq(&other.g_inv, epsilon)
            && self.christoffel.abs_diff_eq(&other.christoffel, epsilon)
            && self
                .lowered
                .iter()
                .zip(other.lowered.iter())
                .all(|(a, b)| a.abs_diff_eq(b, epsilon))
    }
}

impl<const N: usize> approx::RelativeEq for Curvature<N> {
    fn default_max_relative() -> f64 {
        f64::EPSILON
    }
    fn relative_eq(&self, other: &Self, epsilon: f64, max_relative: f64) -> bool {
        self.g.relative_eq(&other.g, epsilon, max_relative)
            && self.g_inv.relative_eq(&other.g_inv, epsilon, max_relative)
            && self
                .christoffel
                .relative_eq(&other.christoffel, epsilon, max_relative)
            && self
                .lowered
                .iter()
                .zip(other.lowered.iter())
                .all(|(a, b)| a.relative_eq(b, epsilon, max_relative))
    }
}

impl<const N: usize> approx::UlpsEq for Curvature<N> {
    fn default_max_ulps() -> u32 {
        4
    }
    fn ulps_eq(&self, other: &Self, epsilon: f64, max_ulps: u32) -> bool {
        self.g.ulps_eq(&other.g, epsilon, max_ulps)
            && self.g_inv.ulps_eq(&other.g_inv, epsilon, max_ulps)
            && self
                .christoffel
                .ulps_eq(&other.christoffel, epsilon, max_ulps)
            && self
                .lowered
                .iter()
                .zip(other.lowered.iter())
                .all(|(a, b)| a.ulps_eq(b, epsilon, max_ulps))
    }
}

impl Curvature<2> {
    /// The Gaussian curvature of a surface, `K = R₁₂₁₂ / det G`.
    pub fn gaussian(&self) -> f64 {
        self.lowered(0, 1, 0, 1) / self.g.determinant()
    }
}
