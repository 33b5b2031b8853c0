//! Charts of the configuration space of planar revolute arms: relative joint angles (the
//! default, `qₖ` measured from the previous link) and the paper's absolute link angles
//! (`θₖ` measured from the horizontal, `θₖ = q₁ + … + qₖ`).

use covariant_geom::{Real, SmoothMap, Transition};
use nalgebra::SVector;

/// The chart change from relative joint angles `q` to absolute link angles
/// `θₖ = q₁ + … + qₖ`.
///
/// # Example
/// ```
/// use covariant_geom::{SmoothMap, Transition};
/// use covariant_mechanics::AbsoluteFromRelative;
/// use nalgebra::Vector2;
/// let theta = AbsoluteFromRelative::<2>.value(&Vector2::new(0.3, 0.4));
/// assert!((theta - Vector2::new(0.3, 0.7)).norm() < 1e-15);
/// assert!((AbsoluteFromRelative::<2>.inverse(&theta) - Vector2::new(0.3, 0.4)).norm() < 1e-15);
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AbsoluteFromRelative<const N: usize>;

/// The chart change from absolute link angles to relative joint angles, `qₖ = θₖ − θₖ₋₁`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RelativeFromAbsolute<const N: usize>;

fn cumulative<T: Real, const N: usize>(q: &SVector<T, N>) -> SVector<T, N> {
    let mut out = *q;
    for k in 1..N {
        out[k] = out[k - 1] + q[k];
    }
    out
}

fn differences<T: Real, const N: usize>(theta: &SVector<T, N>) -> SVector<T, N> {
    let mut out = *theta;
    for k in 1..N {
        out[k] = theta[k] - theta[k - 1];
    }
    out
}

impl<const N: usize> SmoothMap<N, N> for AbsoluteFromRelative<N> {
    fn eval<T: Real>(&self, q: &SVector<T, N>) -> SVector<T, N> {
        cumulative(q)
    }
}

impl<const N: usize> Transition<N> for AbsoluteFromRelative<N> {
    fn inverse<T: Real>(&self, p: &SVector<T, N>) -> SVector<T, N> {
        differences(p)
    }
}

impl<const N: usize> SmoothMap<N, N> for RelativeFromAbsolute<N> {
    fn eval<T: Real>(&self, q: &SVector<T, N>) -> SVector<T, N> {
        differences(q)
    }
}

impl<const N: usize> Transition<N> for RelativeFromAbsolute<N> {
    fn inverse<T: Real>(&self, p: &SVector<T, N>) -> SVector<T, N> {
        cumulative(p)
    }
}
