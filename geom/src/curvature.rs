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
use crate::metric::{Metric, check_spd};
use crate::scalar::cholesky_inverse;
use nalgebra::{Const, SMatrix, SVector, U1};
use num_dual::Dual2SVec64;

/// The curvature of a metric at one point.
///
/// # Example
/// ```
/// use covariant_geom::{Curvature, spaces::SphereSpherical};
/// use nalgebra::Vector2;
/// let k = Curvature::at(&SphereSpherical::new(2.0), &Vector2::new(1.0, 0.3)).unwrap();
/// assert!((k.gaussian() - 0.25).abs() < 1e-12);
/// ```
#[derive(Clone, Debug)]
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
    /// If the metric is not positive definite or not finite at `q`.
    pub fn at<G: Metric<N> + ?Sized>(metric: &G, q: &SVector<f64, N>) -> Result<Self, GeomError> {
        let x: SVector<Dual2SVec64<N>, N> =
            SVector::from_fn(|i, _| Dual2SVec64::from_re(q[i]).derivative(i));
        let m = metric.matrix(&x);
        let g = m.map(|d| d.re);
        let l = check_spd(&g, q)?;
        // dg[l][(i, j)] = ∂ₗ gᵢⱼ ; ddg[(l, m)][(i, j)] = ∂ₗ∂ₘ gᵢⱼ
        let mut dg = [SMatrix::<f64, N, N>::zeros(); N];
        let mut ddg = vec![SMatrix::<f64, N, N>::zeros(); N * N];
        for i in 0..N {
            for j in 0..N {
                let e = m[(i, j)];
                let grad = e.v1.unwrap_generic(U1, Const::<N>);
                let hess = e.v2.unwrap_generic(Const::<N>, Const::<N>);
                for l in 0..N {
                    dg[l][(i, j)] = grad[l];
                    for mm in 0..N {
                        ddg[l * N + mm][(i, j)] = hess[(l, mm)];
                    }
                }
            }
        }
        if !(dg
            .iter()
            .chain(ddg.iter())
            .all(|mat| mat.iter().all(|v| v.is_finite())))
        {
            return Err(GeomError::NonFinite {
                what: "metric derivatives",
                q: q.iter().copied().collect(),
            });
        }
        let g_inv = cholesky_inverse(&l);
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
        let d2 = |a: usize, b: usize, i: usize, j: usize| ddg[a * N + b][(i, j)];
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

    /// The sectional curvature `K(u, v)` of the plane spanned by `u` and `v`.
    ///
    /// # Errors
    /// [`GeomError::InvalidArgument`] if `u` and `v` are (numerically) parallel.
    pub fn sectional(&self, u: &SVector<f64, N>, v: &SVector<f64, N>) -> Result<f64, GeomError> {
        let (uu, vv, uv) = (
            (self.g * u).dot(u),
            (self.g * v).dot(v),
            (self.g * v).dot(u),
        );
        let area2 = uu * vv - uv * uv;
        if area2.is_nan() || area2 <= 1e-14 * uu * vv {
            return Err(GeomError::InvalidArgument {
                name: "u, v",
                reason: "sectional curvature needs two linearly independent vectors".into(),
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

impl Curvature<2> {
    /// The Gaussian curvature of a surface, `K = R₁₂₁₂ / det G`.
    pub fn gaussian(&self) -> f64 {
        self.lowered(0, 1, 0, 1) / self.g.determinant()
    }
}
