//! The Fréchet (Karcher) mean: the minimizer of `m ↦ Σᵢ wᵢ d(m, xᵢ)²`, found by the fixed-point
//! iteration `m ← exp_m(Σᵢ wᵢ log_m(xᵢ) / Σᵢ wᵢ)` (gradient descent with unit step on the
//! weighted sum of squared distances, whose gradient is `−2 Σᵢ wᵢ log_m(xᵢ)`).
//!
//! It is written against `exp` and `log` closures, so it runs on any representation of points
//! and tangent vectors with closed forms ([`crate::spaces::S2`], [`crate::spaces::SO3`]) or on
//! the general shooting solver ([`crate::log::log`] with [`crate::connection::exp`]).

use crate::error::GeomError;
use nalgebra::SVector;

/// Settings of [`frechet_mean`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeanOptions {
    /// Stop when the step `|Σ wᵢ log_m(xᵢ)| / Σ wᵢ` (Euclidean norm of its components) is below
    /// this.
    pub tol: f64,
    /// Most iterations.
    pub max_iterations: usize,
}

impl Default for MeanOptions {
    /// `tol = 1e-12`, 100 iterations.
    fn default() -> Self {
        MeanOptions {
            tol: 1e-12,
            max_iterations: 100,
        }
    }
}

/// The weighted Fréchet mean of `points` (weights `weights`, or equal if `None`) from `start`,
/// by the Karcher iteration on `exp(m, v)` and `log(m, x)`.
///
/// # Example
/// ```
/// use covariant_geom::{mean::{MeanOptions, frechet_mean}, spaces::S2};
/// use nalgebra::Vector3;
/// // Four points at colatitude 0.5 around the north pole, evenly spaced: the mean is the pole.
/// let pts: Vec<Vector3<f64>> = (0..4).map(|k| {
///     let phi = k as f64 * std::f64::consts::FRAC_PI_2;
///     Vector3::new(0.5f64.sin() * phi.cos(), 0.5f64.sin() * phi.sin(), 0.5f64.cos())
/// }).collect();
/// let m = frechet_mean(&pts, None, &pts[0], |p, v| Ok(S2::exp(p, v)), S2::log,
///     &MeanOptions::default()).unwrap();
/// assert!((m - Vector3::z()).norm() < 1e-12);
/// ```
///
/// # Errors
/// [`GeomError::InvalidArgument`] for no points, mismatched or non-positive weights; an error of
/// `exp` or `log`; [`GeomError::NotConverged`] (with the last step's size as the residual; the
/// estimate is not attached since points need not be vectors) when the budget is spent.
pub fn frechet_mean<P, const D: usize, E, L>(
    points: &[P],
    weights: Option<&[f64]>,
    start: &P,
    exp: E,
    log: L,
    options: &MeanOptions,
) -> Result<P, GeomError>
where
    P: Clone,
    E: Fn(&P, &SVector<f64, D>) -> Result<P, GeomError>,
    L: Fn(&P, &P) -> Result<SVector<f64, D>, GeomError>,
{
    if points.is_empty() {
        return Err(GeomError::InvalidArgument {
            name: "points",
            reason: "the mean of no points is undefined".into(),
        });
    }
    if let Some(w) = weights
        && (w.len() != points.len() || w.iter().any(|&x| !(x > 0.0 && x.is_finite())))
    {
        return Err(GeomError::InvalidArgument {
            name: "weights",
            reason: format!("need {} positive finite weights, got {:?}", points.len(), w),
        });
    }
    let total: f64 = weights.map_or(points.len() as f64, |w| w.iter().sum());
    let mut m = start.clone();
    let mut size = f64::INFINITY;
    for _ in 0..options.max_iterations {
        let mut step = SVector::<f64, D>::zeros();
        for (i, x) in points.iter().enumerate() {
            let w = weights.map_or(1.0, |w| w[i]);
            step += log(&m, x)? * w;
        }
        step /= total;
        size = step.norm();
        m = exp(&m, &step)?;
        if size <= options.tol {
            return Ok(m);
        }
    }
    Err(GeomError::NotConverged {
        what: "Fréchet mean (Karcher iteration)",
        iterations: options.max_iterations,
        residual: size,
        estimate: Vec::new(),
    })
}
