use crate::chart::{Chart, Coordinate, SmoothMap};
use crate::metric::Metric;
use crate::scalar::Real;
use nalgebra::{Matrix2, SMatrix, SVector, Vector3};

/// The circle S¹ with its angle chart and the flat metric `dθ²`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Circle;

impl Chart<1> for Circle {
    fn name(&self) -> &'static str {
        "circle"
    }
    fn coordinates(&self) -> [Coordinate; 1] {
        [Coordinate::Angle]
    }
}

impl Metric<1> for Circle {
    /// The angle difference the short way round, in `(−π, π]`.
    fn closed_form_log(
        &self,
        q: &SVector<f64, 1>,
        p: &SVector<f64, 1>,
    ) -> Option<Result<SVector<f64, 1>, crate::GeomError>> {
        Some(finite_pair(q, p).map(|()| self.difference(p, q)))
    }
    fn matrix<T: Real>(&self, _q: &SVector<T, 1>) -> SMatrix<T, 1, 1> {
        SMatrix::identity()
    }
}

/// The torus Tⁿ = S¹ × … × S¹ with its angle chart and the flat metric. Its chart is the
/// configuration space chart of an n-joint revolute arm; the arm's own metric is the kinetic
/// energy (see the mechanics crate).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FlatTorus<const N: usize>;

impl<const N: usize> Chart<N> for FlatTorus<N> {
    fn name(&self) -> &'static str {
        "torus"
    }
    fn coordinates(&self) -> [Coordinate; N] {
        [Coordinate::Angle; N]
    }
}

impl<const N: usize> Metric<N> for FlatTorus<N> {
    /// [`FlatTorus::log`].
    fn closed_form_log(
        &self,
        q: &SVector<f64, N>,
        p: &SVector<f64, N>,
    ) -> Option<Result<SVector<f64, N>, crate::GeomError>> {
        Some(finite_pair(q, p).map(|()| self.log(q, p)))
    }
    fn matrix<T: Real>(&self, _q: &SVector<T, N>) -> SMatrix<T, N, N> {
        SMatrix::identity()
    }
}

/// The torus embedded in R³ as a surface of revolution ("donut"): angles `(u, v)`,
/// `((R + r cos v) cos u, (R + r cos v) sin u, r sin v)` with `R > r > 0`. Induced metric
/// `diag((R + r cos v)², r²)`, Gaussian curvature `cos v / (r (R + r cos v))`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EmbeddedTorus {
    /// Distance `R` from the axis to the centre of the tube.
    pub major: f64,
    /// Radius `r` of the tube.
    pub minor: f64,
}

impl EmbeddedTorus {
    /// The torus with major radius `major` and tube radius `minor`.
    pub fn new(major: f64, minor: f64) -> Self {
        EmbeddedTorus { major, minor }
    }
}

impl Chart<2> for EmbeddedTorus {
    fn name(&self) -> &'static str {
        "embedded torus"
    }
    fn coordinates(&self) -> [Coordinate; 2] {
        [Coordinate::Angle; 2]
    }
}

impl Metric<2> for EmbeddedTorus {
    fn matrix<T: Real>(&self, q: &SVector<T, 2>) -> SMatrix<T, 2, 2> {
        let w = q[1].cos() * self.minor + self.major;
        Matrix2::new(
            w * w,
            T::zero(),
            T::zero(),
            T::from(self.minor * self.minor),
        )
    }
}

impl SmoothMap<2, 3> for EmbeddedTorus {
    fn eval<T: Real>(&self, q: &SVector<T, 2>) -> SVector<T, 3> {
        let (su, cu) = q[0].sin_cos();
        let (sv, cv) = q[1].sin_cos();
        let w = cv * self.minor + self.major;
        Vector3::new(w * cu, w * su, sv * self.minor)
    }
}

impl<const N: usize> FlatTorus<N> {
    /// `log_q(p)` on the flat torus: the coordinate difference with each angle taken the short
    /// way round, in `(−π, π]` (unique except at a half-turn, where `π` is chosen).
    ///
    /// # Example
    /// ```
    /// use covariant_geom::spaces::FlatTorus;
    /// use nalgebra::Vector2;
    /// let v = FlatTorus::<2>.log(&Vector2::new(3.0, 0.0), &Vector2::new(-3.0, 1.0));
    /// assert!((v - Vector2::new(2.0 * std::f64::consts::PI - 6.0, 1.0)).norm() < 1e-15);
    /// ```
    pub fn log(&self, q: &SVector<f64, N>, p: &SVector<f64, N>) -> SVector<f64, N> {
        self.difference(p, q)
    }

    /// The distance `|log_q(p)|` on the flat torus.
    pub fn distance(&self, q: &SVector<f64, N>, p: &SVector<f64, N>) -> f64 {
        self.log(q, p).norm()
    }
}

/// `Ok` if both points are finite.
pub(crate) fn finite_pair<const N: usize>(
    q: &SVector<f64, N>,
    p: &SVector<f64, N>,
) -> Result<(), crate::GeomError> {
    if q.iter().chain(p.iter()).all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(crate::GeomError::NonFinite {
            what: "logarithm arguments",
            q: q.iter().copied().collect(),
        })
    }
}
