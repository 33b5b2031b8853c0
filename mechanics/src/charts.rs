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

/// Absolute link angles from relative joint angles in place, `θₖ = q₁ + … + qₖ`, for a chain of
/// any size (the chart change [`AbsoluteFromRelative`] on a slice).
///
/// # Example
/// ```
/// let mut q: Vec<f64> = vec![0.3, 0.4, -0.2];
/// covariant_mechanics::charts::absolute_from_relative(&mut q);
/// assert!((q[2] - 0.5).abs() < 1e-15);
/// covariant_mechanics::charts::relative_from_absolute(&mut q);
/// assert!((q[1] - 0.4).abs() < 1e-15 && (q[2] + 0.2).abs() < 1e-15);
/// ```
pub fn absolute_from_relative<T: Real>(q: &mut [T]) {
    for k in 1..q.len() {
        q[k] = q[k - 1] + q[k];
    }
}

/// Relative joint angles from absolute link angles in place, `qₖ = θₖ − θₖ₋₁` (the chart
/// change [`RelativeFromAbsolute`] on a slice).
pub fn relative_from_absolute<T: Real>(theta: &mut [T]) {
    for k in (1..theta.len()).rev() {
        let previous = theta[k - 1];
        theta[k] -= previous;
    }
}

fn cumulative<T: Real, const N: usize>(q: &SVector<T, N>) -> SVector<T, N> {
    let mut out = *q;
    absolute_from_relative(out.as_mut_slice());
    out
}

fn differences<T: Real, const N: usize>(theta: &SVector<T, N>) -> SVector<T, N> {
    let mut out = *theta;
    relative_from_absolute(out.as_mut_slice());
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
