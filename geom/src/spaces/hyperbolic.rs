use crate::chart::{Chart, Coordinate};
use crate::metric::Metric;
use crate::scalar::Real;
use nalgebra::{Matrix2, SMatrix, SVector};

/// The Poincaré half-plane `{(x, y) : y > 0}` with `G = I / y²`: the hyperbolic plane, of
/// constant curvature −1.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PoincareHalfPlane;

impl Chart<2> for PoincareHalfPlane {
    fn name(&self) -> &'static str {
        "Poincaré half-plane"
    }
    fn coordinates(&self) -> [Coordinate; 2] {
        [Coordinate::Line, Coordinate::POSITIVE]
    }
}

impl Metric<2> for PoincareHalfPlane {
    fn check_domain(&self, q: &SVector<f64, 2>) -> Result<(), crate::GeomError> {
        self.check_point(q)
    }
    fn matrix<T: Real>(&self, q: &SVector<T, 2>) -> SMatrix<T, 2, 2> {
        let w = (q[1] * q[1]).recip();
        Matrix2::new(w, T::zero(), T::zero(), w)
    }
}
