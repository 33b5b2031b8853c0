use crate::chart::{Chart, Coordinate};
use crate::metric::Metric;
use crate::scalar::Real;
use nalgebra::{Matrix2, SMatrix, SVector, Vector2};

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
    /// [`PoincareHalfPlane::log`], for `q` and `p` in the half-plane (the plane is complete and
    /// uniquely geodesic: every pair has one).
    fn closed_form_log(
        &self,
        q: &SVector<f64, 2>,
        p: &SVector<f64, 2>,
    ) -> Option<Result<SVector<f64, 2>, crate::GeomError>> {
        Some(
            self.check_point(q)
                .and_then(|()| self.check_point(p))
                .map(|()| self.log(q, p)),
        )
    }
    fn matrix<T: Real>(&self, q: &SVector<T, 2>) -> SMatrix<T, 2, 2> {
        let w = (q[1] * q[1]).recip();
        Matrix2::new(w, T::zero(), T::zero(), w)
    }
}

impl PoincareHalfPlane {
    /// The hyperbolic distance `arccosh(1 + |q − p|² / (2 y_q y_p))`.
    ///
    /// # Example
    /// ```
    /// use covariant_geom::spaces::PoincareHalfPlane;
    /// use nalgebra::Vector2;
    /// let d = PoincareHalfPlane.distance(&Vector2::new(0.0, 1.0), &Vector2::new(0.0, 3.0));
    /// assert!((d - 3f64.ln()).abs() < 1e-15); // vertical geodesic: ln(y'/y)
    /// ```
    pub fn distance(&self, q: &SVector<f64, 2>, p: &SVector<f64, 2>) -> f64 {
        let d2 = (q - p).norm_squared();
        // arccosh(1 + x) = ln(1 + x + sqrt(x (2 + x))), accurate for small x
        let x = d2 / (2.0 * q[1] * p[1]);
        (x + (x * (2.0 + x)).sqrt()).ln_1p()
    }

    /// `log_q(p)` in closed form. Geodesics are vertical lines and half-circles centred on the
    /// boundary `y = 0`: the velocity is tangent at `q` to the one through `q` and `p`, of
    /// Euclidean length `y_q · d(q, p)` (the metric is `|·|² / y²`).
    ///
    /// # Example
    /// ```
    /// use covariant_geom::{connection::exp, spaces::PoincareHalfPlane};
    /// use nalgebra::Vector2;
    /// let (q, p) = (Vector2::new(0.0, 1.0), Vector2::new(1.0, 2.0));
    /// let v = PoincareHalfPlane.log(&q, &p);
    /// assert!((exp(&PoincareHalfPlane, &q, &v, 1e-12).unwrap() - p).norm() < 1e-9);
    /// ```
    pub fn log(&self, q: &SVector<f64, 2>, p: &SVector<f64, 2>) -> SVector<f64, 2> {
        let d = self.distance(q, p);
        let dx = p[0] - q[0];
        if dx.abs() <= 1e-14 * (q[1] + p[1]) {
            return Vector2::new(0.0, q[1] * (p[1] / q[1]).ln());
        }
        // centre (c, 0) of the circle through q and p
        let c = (p.norm_squared() - q.norm_squared()) / (2.0 * dx);
        // tangent at q: the radius (x − c, y) turned by a right angle, heading towards p
        let t = Vector2::new(q[1], c - q[0]) * dx.signum();
        t * (q[1] * d / t.norm())
    }
}
