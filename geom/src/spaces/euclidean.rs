use crate::chart::{Chart, Coordinate, SmoothMap, Transition};
use crate::metric::Metric;
use crate::scalar::Real;
use nalgebra::{Matrix2, SMatrix, SVector, Vector2};

/// Euclidean space Rᴺ in Cartesian coordinates, with the flat metric `G = I`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Euclidean<const N: usize>;

impl<const N: usize> Chart<N> for Euclidean<N> {
    fn name(&self) -> &'static str {
        "Euclidean"
    }
    fn coordinates(&self) -> [Coordinate; N] {
        [Coordinate::Line; N]
    }
}

impl<const N: usize> Metric<N> for Euclidean<N> {
    /// `p − q`.
    fn closed_form_log(
        &self,
        q: &SVector<f64, N>,
        p: &SVector<f64, N>,
    ) -> Option<Result<SVector<f64, N>, crate::GeomError>> {
        Some(super::torus::finite_pair(q, p).map(|()| p - q))
    }
    #[inline]
    fn matrix<T: Real>(&self, _q: &SVector<T, N>) -> SMatrix<T, N, N> {
        SMatrix::identity()
    }
}

/// Polar coordinates `(r, θ)` on the punctured plane R² ∖ {0}: `r > 0`, `θ` an angle, metric
/// `diag(1, r²)`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Polar;

impl Chart<2> for Polar {
    fn name(&self) -> &'static str {
        "polar"
    }
    fn coordinates(&self) -> [Coordinate; 2] {
        [Coordinate::POSITIVE, Coordinate::Angle]
    }
}

impl Metric<2> for Polar {
    fn check_domain(&self, q: &SVector<f64, 2>) -> Result<(), crate::GeomError> {
        self.check_point(q)
    }
    fn matrix<T: Real>(&self, q: &SVector<T, 2>) -> SMatrix<T, 2, 2> {
        Matrix2::new(T::one(), T::zero(), T::zero(), q[0] * q[0])
    }
}

/// The chart change from polar `(r, θ)` to Cartesian `(x, y) = (r cos θ, r sin θ)`.
///
/// # Example
/// ```
/// use covariant_geom::{SmoothMap, Transition, spaces::PolarToCartesian};
/// use nalgebra::Vector2;
/// let p = PolarToCartesian.value(&Vector2::new(2.0, std::f64::consts::FRAC_PI_2));
/// assert!((p - Vector2::new(0.0, 2.0)).norm() < 1e-15);
/// let back = PolarToCartesian.inverse(&p);
/// assert!((back - Vector2::new(2.0, std::f64::consts::FRAC_PI_2)).norm() < 1e-15);
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PolarToCartesian;

impl SmoothMap<2, 2> for PolarToCartesian {
    fn eval<T: Real>(&self, q: &SVector<T, 2>) -> SVector<T, 2> {
        let (s, c) = q[1].sin_cos();
        Vector2::new(q[0] * c, q[0] * s)
    }
}

impl Transition<2> for PolarToCartesian {
    fn inverse<T: Real>(&self, p: &SVector<T, 2>) -> SVector<T, 2> {
        Vector2::new((p[0] * p[0] + p[1] * p[1]).sqrt(), p[1].atan2(p[0]))
    }
}
