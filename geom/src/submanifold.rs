//! Level-set submanifolds `N = Ψ⁻¹(0)` of a Riemannian manifold, for `Ψ: M → Rᶜ` a submersion
//! along `N` (the paper uses `c = 1` with `Ψ = Φ ∘ x`, Section 3.4).
//!
//! At `q ∈ N` the normal space is spanned by the gradients `grad_g Ψₐ = G⁻¹ dΨₐᵀ`, and the
//! g-orthogonal projection onto `T_q N` is
//!
//! ```text
//! P = I − G⁻¹ DΨᵀ (DΨ G⁻¹ DΨᵀ)⁻¹ DΨ.
//! ```
//!
//! The induced (Levi-Civita) connection of `N` is `D^N = P D`; the second fundamental form is the
//! normal part `II(X, Y) = (∇_X Y)^⊥ = −Σₐᵦ grad Ψₐ (A⁻¹)ₐᵦ Hess Ψᵦ(X, Y)` for `X, Y ∈ T_q N`,
//! with `A = DΨ G⁻¹ DΨᵀ` the Gram matrix of the normal gradients.
//!
//! A point where `DΨ` loses rank (a normal gradient vanishes or the gradients become dependent) is
//! a [`GeomError::RankDeficient`], never a division by a small epsilon.

use crate::chart::{SmoothMap, second_jet};
use crate::connection::LeviCivita;
use crate::error::GeomError;
use crate::integrate::{Holonomic, Projection};
use crate::metric::Metric;
use crate::scalar::{MetricFactor, cholesky_solve};
use nalgebra::{SMatrix, SVector};

/// The normal frame of a level set at one point: `DΨ`, the normal gradients and the factored
/// Gram matrix.
#[derive(Clone, Debug)]
pub struct NormalSpace<const N: usize, const C: usize> {
    /// `Ψ(q)`.
    pub value: SVector<f64, C>,
    /// The differential `DΨ(q)` (c × N).
    pub differential: SMatrix<f64, C, N>,
    /// The normal gradients as columns: `gradients.column(a) = grad_g Ψₐ = G⁻¹ DΨₐᵀ`.
    pub gradients: SMatrix<f64, N, C>,
    /// Cholesky factor of the Gram matrix `A = DΨ G⁻¹ DΨᵀ` (`Aₐᵦ = g(grad Ψₐ, grad Ψᵦ)`).
    gram_chol: SMatrix<f64, C, C>,
}

impl<const N: usize, const C: usize> NormalSpace<N, C> {
    /// The Gram matrix `A = DΨ G⁻¹ DΨᵀ`; for `c = 1`, `|grad_g Ψ|²_g`.
    pub fn gram(&self) -> SMatrix<f64, C, C> {
        self.gram_chol * self.gram_chol.transpose()
    }

    /// Coefficients `μ = A⁻¹ DΨ v` of the normal part `v^⊥ = Σ μₐ grad Ψₐ` of a vector.
    pub fn normal_coefficients(&self, v: &SVector<f64, N>) -> SVector<f64, C> {
        cholesky_solve(&self.gram_chol, &(self.differential * v))
    }

    /// The normal part `v^⊥ = (I − P) v`.
    pub fn normal_part(&self, v: &SVector<f64, N>) -> SVector<f64, N> {
        self.gradients * self.normal_coefficients(v)
    }

    /// The tangent part `P v` (g-orthogonal projection onto `T_q N`).
    pub fn tangent_part(&self, v: &SVector<f64, N>) -> SVector<f64, N> {
        v - self.normal_part(v)
    }

    /// The projector `P = I − G⁻¹ DΨᵀ A⁻¹ DΨ` as a matrix.
    pub fn projector(&self) -> SMatrix<f64, N, N> {
        let a_inv_dpsi = cholesky_solve(&self.gram_chol, &self.differential);
        SMatrix::<f64, N, N>::identity() - self.gradients * a_inv_dpsi
    }

    /// Solves `A x = b` with the Gram matrix.
    pub fn solve_gram(&self, b: &SVector<f64, C>) -> SVector<f64, C> {
        cholesky_solve(&self.gram_chol, b)
    }
}

/// The Cholesky factor `L` (`A = L Lᵀ`) of the Gram matrix `Aₐᵦ = g(grad Ψₐ, grad Ψᵦ)` of `c`
/// constraint gradients, or the index of the first constraint that makes `A` rank deficient:
/// the one home of that test, used by [`LevelSet`] and by the contact force of several
/// constraints in `covariant-control`.
///
/// Constraint `a` is rejected when its gradient vanishes, `Aₐₐ ≤ gradient_tol²`, or when it
/// depends on the constraints before it: the squared g-norm of the part of `grad Ψₐ`
/// g-orthogonal to `grad Ψ₀, …, grad Ψₐ₋₁` (the Schur pivot `Aₐₐ − Σₖ Lₐₖ²`) is at most
/// `rank_tol · Aₐₐ`. The factorization runs in the constraints' own order rather than with
/// diagonal pivoting: `A` is symmetric positive semi-definite, so Cholesky needs no pivoting
/// for stability, and the order makes the reported index mean "the first constraint that lies
/// in the span of the earlier ones" (for two identical constraints, index 1). `NaN` entries
/// are rejected at their index.
///
/// # Example
/// ```
/// use covariant_geom::submanifold::gram_cholesky;
/// use nalgebra::Matrix2;
/// // grad Ψ₀ = (1, 0), grad Ψ₁ = (2, 0) in the flat plane: Ψ₁ depends on Ψ₀
/// let a = Matrix2::new(1.0, 2.0, 2.0, 4.0);
/// assert_eq!(gram_cholesky(&a, 1e-10, 1e-12), Err(1));
/// let l = gram_cholesky(&Matrix2::new(4.0, 2.0, 2.0, 5.0), 1e-10, 1e-12).unwrap();
/// assert!((l * l.transpose() - Matrix2::new(4.0, 2.0, 2.0, 5.0)).norm() < 1e-15);
/// ```
///
/// # Errors
/// The index of the first vanishing or dependent constraint.
pub fn gram_cholesky<const C: usize>(
    gram: &SMatrix<f64, C, C>,
    gradient_tol: f64,
    rank_tol: f64,
) -> Result<SMatrix<f64, C, C>, usize> {
    for a in 0..C {
        if gram[(a, a)].is_nan() || gram[(a, a)] <= gradient_tol * gradient_tol {
            return Err(a);
        }
    }
    let mut lg = SMatrix::<f64, C, C>::zeros();
    for j in 0..C {
        let mut d = gram[(j, j)];
        for k in 0..j {
            d -= lg[(j, k)] * lg[(j, k)];
        }
        if d.is_nan() || d <= rank_tol * gram[(j, j)] {
            return Err(j);
        }
        lg[(j, j)] = d.sqrt();
        for i in (j + 1)..C {
            let mut s = gram[(i, j)];
            for k in 0..j {
                s -= lg[(i, k)] * lg[(j, k)];
            }
            lg[(i, j)] = s / lg[(j, j)];
        }
    }
    Ok(lg)
}

/// A level set `Ψ⁻¹(0)` of a constraint `Ψ: Rᴺ → Rᶜ` in a chart with a metric.
///
/// # Example
/// ```
/// use covariant_geom::{Real, SmoothMap, metric::Flat, submanifold::LevelSet};
/// use nalgebra::{SVector, Vector1, Vector2};
/// /// The unit circle in the plane.
/// struct Circle;
/// impl SmoothMap<2, 1> for Circle {
///     fn eval<T: Real>(&self, q: &SVector<T, 2>) -> SVector<T, 1> {
///         Vector1::new(q[0] * q[0] + q[1] * q[1] - T::one())
///     }
/// }
/// let n = LevelSet::new(&Flat, &Circle);
/// let q = n.project_point(&Vector2::new(1.1, 0.2)).unwrap();
/// assert!((q.norm() - 1.0).abs() < 1e-12);
/// // The projector kills the normal (radial) direction.
/// let p = n.projector(&q).unwrap();
/// assert!((p * q).norm() < 1e-12);
/// ```
#[derive(Clone, Copy, Debug)]
pub struct LevelSet<'a, G: ?Sized, F: ?Sized, const N: usize, const C: usize> {
    /// The ambient metric.
    pub metric: &'a G,
    /// The constraint function `Ψ`.
    pub constraint: &'a F,
    /// Relative rank tolerance: constraint `a` counts as dependent when the squared norm of the
    /// part of `grad Ψₐ` orthogonal to the previous gradients is below `rank_tol · |grad Ψₐ|²`.
    pub rank_tol: f64,
    /// Absolute tolerance on `|grad_g Ψₐ|_g` below which a gradient counts as vanishing.
    pub gradient_tol: f64,
    /// Tolerance on `|Ψ|` for [`LevelSet::project_point`].
    pub projection_tol: f64,
    /// Iteration limit of [`LevelSet::project_point`].
    pub max_iterations: usize,
}

impl<'a, G, F, const N: usize, const C: usize> LevelSet<'a, G, F, N, C>
where
    G: Metric<N> + ?Sized,
    F: SmoothMap<N, C> + ?Sized,
{
    /// The level set `constraint⁻¹(0)` with default tolerances (`rank_tol = 1e-12`,
    /// `gradient_tol = 1e-10`, `projection_tol = 1e-12`, 50 Newton iterations).
    pub fn new(metric: &'a G, constraint: &'a F) -> Self {
        LevelSet {
            metric,
            constraint,
            rank_tol: 1e-12,
            gradient_tol: 1e-10,
            projection_tol: 1e-12,
            max_iterations: 50,
        }
    }

    /// `Ψ(q)`.
    pub fn value(&self, q: &SVector<f64, N>) -> SVector<f64, C> {
        self.constraint.value(q)
    }

    /// The normal space at `q` (which need not lie exactly on `N`).
    ///
    /// # Errors
    /// [`GeomError::RankDeficient`] where `DΨ` loses rank; metric errors.
    pub fn normal_space(&self, q: &SVector<f64, N>) -> Result<NormalSpace<N, C>, GeomError> {
        let (_, factor) = self.metric.factor(q)?;
        let (value, differential) = self.constraint.jacobian(q);
        self.normal_space_from(q, &factor, value, differential)
    }

    fn normal_space_from(
        &self,
        q: &SVector<f64, N>,
        metric_factor: &MetricFactor<N>,
        value: SVector<f64, C>,
        differential: SMatrix<f64, C, N>,
    ) -> Result<NormalSpace<N, C>, GeomError> {
        if !(value
            .iter()
            .chain(differential.iter())
            .all(|x| x.is_finite()))
        {
            return Err(GeomError::NonFinite {
                what: "constraint or its differential",
                q: q.iter().copied().collect(),
            });
        }
        let gradients = metric_factor.solve_columns(&differential.transpose());
        let gram = differential * gradients;
        let lg = gram_cholesky(&gram, self.gradient_tol, self.rank_tol).map_err(|a| {
            GeomError::RankDeficient {
                q: q.iter().copied().collect(),
                constraint: a,
            }
        })?;
        Ok(NormalSpace {
            value,
            differential,
            gradients,
            gram_chol: lg,
        })
    }

    /// The g-orthogonal projector `P` onto `T_q N`.
    ///
    /// # Errors
    /// As [`LevelSet::normal_space`].
    pub fn projector(&self, q: &SVector<f64, N>) -> Result<SMatrix<f64, N, N>, GeomError> {
        Ok(self.normal_space(q)?.projector())
    }

    /// The tangent part `P v` of a vector at `q`.
    ///
    /// # Errors
    /// As [`LevelSet::normal_space`].
    pub fn project_tangent(
        &self,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, GeomError> {
        Ok(self.normal_space(q)?.tangent_part(v))
    }

    /// The covariant derivative of the induced connection along a curve in `N`:
    /// `D^N W/dt = P (W' + Γ(c', W))`.
    ///
    /// # Errors
    /// As [`LevelSet::normal_space`].
    pub fn covariant_derivative_along(
        &self,
        q: &SVector<f64, N>,
        dq: &SVector<f64, N>,
        w: &SVector<f64, N>,
        dw: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, GeomError> {
        let lc = LeviCivita::at(self.metric, q)?;
        let (value, differential) = self.constraint.jacobian(q);
        let ns = self.normal_space_from(q, lc.factor(), value, differential)?;
        Ok(ns.tangent_part(&(dw + lc.gamma(dq, w))))
    }

    /// The second fundamental form `II(X, Y) = (∇_X Y)^⊥` for `X, Y ∈ T_q N`, a normal vector:
    /// `−Σ grad Ψₐ (A⁻¹)ₐᵦ Hess Ψᵦ(X, Y)`.
    ///
    /// # Errors
    /// As [`LevelSet::normal_space`].
    pub fn second_fundamental_form(
        &self,
        q: &SVector<f64, N>,
        x: &SVector<f64, N>,
        y: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, GeomError> {
        let lc = LeviCivita::at(self.metric, q)?;
        let (value, differential, hess) = second_jet(self.constraint, q);
        let ns = self.normal_space_from(q, lc.factor(), value, differential)?;
        let gxy = lc.gamma(x, y);
        let h = SVector::<f64, C>::from_fn(|b, _| {
            (hess[b] * y).dot(x) - (differential.row(b) * gxy)[0]
        });
        Ok(-(ns.gradients * ns.solve_gram(&h)))
    }

    /// Projects a nearby point onto `N` by Newton's method with the minimum-g-norm correction
    /// `δq = −G⁻¹ DΨᵀ A⁻¹ Ψ(q)`, until `|Ψ| ≤ projection_tol`.
    ///
    /// # Errors
    /// [`GeomError::NotConverged`] with the best estimate after `max_iterations`;
    /// [`GeomError::RankDeficient`] if `DΨ` loses rank on the way.
    pub fn project_point(&self, q0: &SVector<f64, N>) -> Result<SVector<f64, N>, GeomError> {
        let mut q = *q0;
        let mut best = (f64::INFINITY, q);
        for it in 0..=self.max_iterations {
            let ns = self.normal_space(&q)?;
            let r = ns.value.norm();
            if r < best.0 {
                best = (r, q);
            }
            if r <= self.projection_tol {
                return Ok(q);
            }
            if it == self.max_iterations {
                break;
            }
            q -= ns.gradients * ns.solve_gram(&ns.value);
        }
        Err(GeomError::NotConverged {
            what: "projection onto the level set",
            iterations: self.max_iterations,
            residual: best.0,
            estimate: best.1.iter().copied().collect(),
        })
    }
}

impl<G, F, const N: usize, const C: usize> Projection<SVector<f64, N>> for LevelSet<'_, G, F, N, C>
where
    G: Metric<N> + ?Sized,
    F: SmoothMap<N, C> + ?Sized,
{
    /// Newton projection of `q` onto `N`, then g-orthogonal projection of `v` onto `T_q N`.
    fn project(&self, q: &mut SVector<f64, N>, v: &mut SVector<f64, N>) -> Result<(), GeomError> {
        *q = self.project_point(q)?;
        *v = self.project_tangent(q, v)?;
        Ok(())
    }
}

impl<G, F, const N: usize, const C: usize> Holonomic<SVector<f64, N>> for LevelSet<'_, G, F, N, C>
where
    G: Metric<N> + ?Sized,
    F: SmoothMap<N, C> + ?Sized,
{
    fn count(&self) -> usize {
        C
    }

    fn jet(&self, q: &SVector<f64, N>) -> (SVector<f64, N>, SMatrix<f64, N, N>) {
        let (value, jac) = self.constraint.jacobian(q);
        let mut v = SVector::<f64, N>::zeros();
        let mut j = SMatrix::<f64, N, N>::zeros();
        for a in 0..C.min(N) {
            v[a] = value[a];
            j.set_row(a, &jac.row(a));
        }
        (v, j)
    }
}
