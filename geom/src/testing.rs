//! Conformance checks that users can run on their own metrics.
//!
//! A metric written generically can still be wrong in ways the type system does not see: a
//! branch on a real part that drops derivatives, a matrix that is not symmetric, a formula that
//! is not smooth. [`check_metric`] evaluates the identities every Levi-Civita connection must
//! satisfy and compares AD against central finite differences, and reports the worst errors.

use crate::connection::{LeviCivita, metric_partials};
use crate::curvature::Curvature;
use crate::error::GeomError;
use crate::metric::Metric;
use nalgebra::{SMatrix, SVector};

/// The worst errors found by [`check_metric`] at one point (all absolute, in the metric's units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MetricReport {
    /// `max |G(q)| ` (entry-wise), for scale.
    pub scale: f64,
    /// `max |G(q) − G(q)ᵀ|`.
    pub asymmetry: f64,
    /// `max |G_f64(q) − re G_dual(q)|`: the generic code gives the same value on every scalar.
    pub scalar_mismatch: f64,
    /// `max |∂G by AD − ∂G by central differences|`, and against [`Metric::partials`] if the
    /// metric overrides it.
    pub derivative_error: f64,
    /// `max |Γᵏᵢⱼ − Γᵏⱼᵢ|`.
    pub torsion: f64,
    /// `max |∂ₖ gᵢⱼ − Γᵢₖⱼ − Γⱼₖᵢ|`.
    pub compatibility: f64,
    /// `max` over the Riemann symmetries and the first Bianchi identity.
    pub curvature_identities: f64,
    /// `|Metric::gamma_vv − LeviCivita::gamma_vv|_∞ / (1 + |LeviCivita::gamma_vv|_∞)` at the
    /// velocity `vₗ = 1 / (l + 1)`: an overridden [`Metric::gamma_vv`] agrees with the
    /// connection (relative, so unitless).
    pub geodesic_mismatch: f64,
    /// The finite-difference step used.
    pub step: f64,
}

impl MetricReport {
    /// Whether every error is below `tol` times the metric's scale (derivative errors are
    /// allowed the finite-difference truncation `1e3 · step²` on top).
    pub fn passed(&self, tol: f64) -> bool {
        let s = self.scale.max(1.0);
        self.asymmetry <= tol * s
            && self.scalar_mismatch <= tol * s
            && self.derivative_error <= (tol + 1e3 * self.step * self.step) * s
            && self.torsion <= tol * s
            && self.compatibility <= tol * s
            && self.curvature_identities <= tol * s * s
            && self.geodesic_mismatch <= tol
    }
}

/// Runs the conformance checks on `metric` at `q`, with finite-difference step `step`
/// (`1e-5` is a good default for metrics of unit scale).
///
/// # Example
/// ```
/// use covariant_geom::{spaces::EmbeddedTorus, testing::check_metric};
/// use nalgebra::Vector2;
/// let report = check_metric(&EmbeddedTorus::new(2.0, 1.0), &Vector2::new(0.3, 1.1), 1e-5).unwrap();
/// assert!(report.passed(1e-10), "{report:?}");
/// ```
///
/// # Errors
/// If the metric is not a valid metric at `q` (not finite or not positive definite).
pub fn check_metric<G: Metric<N> + ?Sized, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
    step: f64,
) -> Result<MetricReport, GeomError> {
    let g = metric.matrix(q);
    let asymmetry = (g - g.transpose()).amax();
    let lc = LeviCivita::at(metric, q)?;
    let (g_dual, dg) = metric_partials(metric, q);
    // an overridden `Metric::partials` must agree with the AD default
    let (g_own, dg_own) = metric.partials(q);
    let scalar_mismatch = (g - g_dual).amax().max((g - g_own).amax());
    let mut derivative_error = 0.0f64;
    for (l, dgl) in dg.iter().enumerate() {
        let mut e = SVector::<f64, N>::zeros();
        e[l] = step;
        let fd: SMatrix<f64, N, N> =
            (metric.matrix(&(q + e)) - metric.matrix(&(q - e))) / (2.0 * step);
        derivative_error = derivative_error
            .max((fd - dgl).amax())
            .max((dg_own[l] - dgl).amax());
    }
    let gamma = lc.christoffel();
    let mut torsion = 0.0f64;
    let mut compatibility = 0.0f64;
    for (k, dgk) in dg.iter().enumerate() {
        torsion = torsion.max((gamma.second[k] - gamma.second[k].transpose()).amax());
        for i in 0..N {
            for j in 0..N {
                let lhs = dgk[(i, j)];
                let rhs = gamma.first[i][(k, j)] + gamma.first[j][(k, i)];
                compatibility = compatibility.max((lhs - rhs).abs());
            }
        }
    }
    let curv = Curvature::at(metric, q)?;
    let mut curvature_identities = 0.0f64;
    for i in 0..N {
        for j in 0..N {
            for k in 0..N {
                for l in 0..N {
                    let r = curv.lowered(i, j, k, l);
                    let bianchi = r + curv.lowered(i, k, l, j) + curv.lowered(i, l, j, k);
                    for e in [
                        r + curv.lowered(j, i, k, l),
                        r + curv.lowered(i, j, l, k),
                        r - curv.lowered(k, l, i, j),
                        bianchi,
                    ] {
                        curvature_identities = curvature_identities.max(e.abs());
                    }
                }
            }
        }
    }
    let v = SVector::<f64, N>::from_fn(|l, _| 1.0 / (l as f64 + 1.0));
    let reference = lc.gamma_vv(&v);
    let geodesic_mismatch = (metric.gamma_vv(q, &v)? - reference).amax() / (1.0 + reference.amax());
    Ok(MetricReport {
        scale: g.amax(),
        asymmetry,
        scalar_mismatch,
        derivative_error,
        torsion,
        compatibility,
        curvature_identities,
        geodesic_mismatch,
        step,
    })
}
