use crate::chart::{Chart, Coordinate, SmoothMap, Transition};
use crate::metric::Metric;
use crate::scalar::Real;
use nalgebra::{Matrix2, SMatrix, SVector, Vector2, Vector3};

/// The sphere of radius `radius` in spherical coordinates `(θ, φ)`: colatitude `θ ∈ (0, π)`,
/// longitude `φ` an angle. Metric `r² diag(1, sin²θ)`; embedding
/// `r (sin θ cos φ, sin θ sin φ, cos θ)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SphereSpherical {
    /// The radius `r > 0`.
    pub radius: f64,
}

impl SphereSpherical {
    /// The sphere of radius `radius`.
    pub fn new(radius: f64) -> Self {
        SphereSpherical { radius }
    }
    /// The unit sphere.
    pub fn unit() -> Self {
        SphereSpherical { radius: 1.0 }
    }
}

impl Chart<2> for SphereSpherical {
    fn name(&self) -> &'static str {
        "sphere (spherical)"
    }
    fn coordinates(&self) -> [Coordinate; 2] {
        [
            Coordinate::Interval {
                lo: 0.0,
                hi: std::f64::consts::PI,
            },
            Coordinate::Angle,
        ]
    }
}

impl Metric<2> for SphereSpherical {
    fn check_domain(&self, q: &SVector<f64, 2>) -> Result<(), crate::GeomError> {
        self.check_point(q)
    }
    fn matrix<T: Real>(&self, q: &SVector<T, 2>) -> SMatrix<T, 2, 2> {
        let r2 = T::from(self.radius * self.radius);
        let s = q[0].sin();
        Matrix2::new(r2, T::zero(), T::zero(), r2 * s * s)
    }
}

impl SmoothMap<2, 3> for SphereSpherical {
    fn eval<T: Real>(&self, q: &SVector<T, 2>) -> SVector<T, 3> {
        let r = T::from(self.radius);
        let (st, ct) = q[0].sin_cos();
        let (sp, cp) = q[1].sin_cos();
        Vector3::new(r * st * cp, r * st * sp, r * ct)
    }
}

/// The sphere of radius `radius` in stereographic coordinates `(x, y) ∈ R²` from the north pole
/// `(0, 0, r)` onto the equatorial plane. Metric `4r⁴ / (r² + x² + y²)² · I`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SphereStereographic {
    /// The radius `r > 0`.
    pub radius: f64,
}

impl SphereStereographic {
    /// The sphere of radius `radius`.
    pub fn new(radius: f64) -> Self {
        SphereStereographic { radius }
    }
}

impl Chart<2> for SphereStereographic {
    fn name(&self) -> &'static str {
        "sphere (stereographic)"
    }
    fn coordinates(&self) -> [Coordinate; 2] {
        [Coordinate::Line; 2]
    }
}

impl Metric<2> for SphereStereographic {
    fn matrix<T: Real>(&self, q: &SVector<T, 2>) -> SMatrix<T, 2, 2> {
        let r2 = self.radius * self.radius;
        let d = q[0] * q[0] + q[1] * q[1] + r2;
        let w = T::from(4.0 * r2 * r2) / (d * d);
        Matrix2::new(w, T::zero(), T::zero(), w)
    }
}

impl SmoothMap<2, 3> for SphereStereographic {
    fn eval<T: Real>(&self, q: &SVector<T, 2>) -> SVector<T, 3> {
        let r = self.radius;
        let s = q[0] * q[0] + q[1] * q[1];
        let d = (s + r * r).recip();
        Vector3::new(
            q[0] * (2.0 * r * r) * d,
            q[1] * (2.0 * r * r) * d,
            (s - r * r) * r * d,
        )
    }
}

/// The chart change from spherical `(θ, φ)` to stereographic coordinates (from the north pole)
/// on the sphere of radius `r`: `(θ, φ) ↦ r cot(θ/2) (cos φ, sin φ)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SphericalToStereographic {
    /// The radius `r > 0`.
    pub radius: f64,
}

impl SmoothMap<2, 2> for SphericalToStereographic {
    fn eval<T: Real>(&self, q: &SVector<T, 2>) -> SVector<T, 2> {
        let rho = (q[0] * 0.5).tan().recip() * self.radius;
        let (s, c) = q[1].sin_cos();
        Vector2::new(rho * c, rho * s)
    }
}

impl Transition<2> for SphericalToStereographic {
    fn inverse<T: Real>(&self, p: &SVector<T, 2>) -> SVector<T, 2> {
        let rho = (p[0] * p[0] + p[1] * p[1]).sqrt();
        Vector2::new(T::from(self.radius).atan2(rho) * 2.0, p[1].atan2(p[0]))
    }
}
