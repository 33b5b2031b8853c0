use crate::chart::{Chart, Coordinate, SmoothMap, Transition};
use crate::error::GeomError;
use crate::metric::Metric;
use crate::scalar::Real;
use nalgebra::{Matrix2, Matrix3, SMatrix, SVector, Vector2, Vector3};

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
    /// [`SphereSpherical::log`], for `q` and `p` in the chart (off the poles) and not
    /// antipodal.
    fn closed_form_log(
        &self,
        q: &SVector<f64, 2>,
        p: &SVector<f64, 2>,
    ) -> Option<Result<SVector<f64, 2>, crate::GeomError>> {
        Some(
            self.check_point(q)
                .and_then(|()| self.check_point(p))
                .and_then(|()| self.log(q, p)),
        )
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

impl SphereSpherical {
    /// The geodesic distance `r · ∠(x(q), x(p))` between two points of the chart, in closed
    /// form through the embedding (the angle by `atan2(|x × y|, x · y)`, accurate at all
    /// separations).
    ///
    /// # Example
    /// ```
    /// use covariant_geom::spaces::SphereSpherical;
    /// use nalgebra::Vector2;
    /// let s = SphereSpherical::new(2.0);
    /// let d = s.distance(&Vector2::new(0.5, 0.0), &Vector2::new(1.5, 0.0));
    /// assert!((d - 2.0).abs() < 1e-14); // along a meridian: r Δθ
    /// ```
    pub fn distance(&self, q: &SVector<f64, 2>, p: &SVector<f64, 2>) -> f64 {
        let (x, y) = (self.unit_point(q), self.unit_point(p));
        S2::distance(&x, &y) * self.radius
    }

    /// `log_q(p)` in the chart, in closed form: the logarithm on S² ([`S2::log`]) of the
    /// embedded points, pulled back to the chart by the embedding's differential,
    /// `v = (DFᵀ DF)⁻¹ DFᵀ w`.
    ///
    /// # Example
    /// ```
    /// use covariant_geom::{connection::exp, spaces::SphereSpherical};
    /// use nalgebra::Vector2;
    /// let s = SphereSpherical::unit();
    /// let (q, p) = (Vector2::new(1.0, 0.2), Vector2::new(1.9, -0.4));
    /// let v = s.log(&q, &p).unwrap();
    /// assert!((exp(&s, &q, &v, 1e-12).unwrap() - p).norm() < 1e-9);
    /// ```
    ///
    /// # Errors
    /// [`GeomError::InvalidArgument`] for antipodal points, [`GeomError::NotPositiveDefinite`]
    /// at a pole (the chart is singular there).
    pub fn log(
        &self,
        q: &SVector<f64, 2>,
        p: &SVector<f64, 2>,
    ) -> Result<SVector<f64, 2>, GeomError> {
        let w = S2::log(&self.unit_point(q), &self.unit_point(p))? * self.radius;
        let (_, df) = self.jacobian(q);
        let (_, factor) = self.factor(q)?;
        Ok(factor.solve(&(df.transpose() * w)))
    }

    fn unit_point(&self, q: &SVector<f64, 2>) -> Vector3<f64> {
        let (st, ct) = q[0].sin_cos();
        let (sp, cp) = q[1].sin_cos();
        Vector3::new(st * cp, st * sp, ct)
    }
}

/// The unit sphere S² ⊂ R³ with points as unit vectors and tangent vectors at `p` as vectors
/// of R³ orthogonal to `p`: the exponential map, logarithm, distance and the differential of
/// the exponential, in closed form (no chart, no pole).
///
/// ```text
/// exp_p(v) = cos|v| p + sin|v| v/|v|,   log_p(q) = θ (q − (p·q) p) / |q − (p·q) p|,
/// d(p, q) = θ = atan2(|p × q|, p · q).
/// ```
///
/// # Example
/// ```
/// use covariant_geom::spaces::S2;
/// use nalgebra::Vector3;
/// let (p, q) = (Vector3::z(), Vector3::new(0.6, 0.0, 0.8));
/// let v = S2::log(&p, &q).unwrap();
/// assert!((S2::exp(&p, &v) - q).norm() < 1e-15);
/// assert!((v.norm() - S2::distance(&p, &q)).abs() < 1e-15);
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct S2;

impl S2 {
    /// `exp_p(v) = cos|v| p + (sin|v| / |v|) v`, generic over the scalar (so it can be
    /// differentiated); `v` should be tangent (`p · v = 0`).
    #[inline]
    pub fn exp_generic<T: Real>(p: &SVector<T, 3>, v: &SVector<T, 3>) -> SVector<T, 3> {
        let th2 = v.dot(v);
        let (c, sinc) = if th2.re() < 1e-8 {
            (
                T::one() - th2 * 0.5 + th2 * th2 / 24.0,
                T::one() - th2 / 6.0 + th2 * th2 / 120.0,
            )
        } else {
            let th = th2.sqrt();
            let (s, c) = th.sin_cos();
            (c, s / th)
        };
        p * c + v * sinc
    }

    /// `exp_p(v)` at `f64`.
    ///
    /// # Example
    /// ```
    /// use covariant_geom::spaces::S2;
    /// use nalgebra::Vector3;
    /// let q = S2::exp(&Vector3::z(), &(Vector3::x() * std::f64::consts::FRAC_PI_2));
    /// assert!((q - Vector3::x()).norm() < 1e-15);
    /// ```
    #[inline]
    pub fn exp(p: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
        Self::exp_generic(p, v)
    }

    /// `log_p(q)`: the tangent vector at `p` of length `d(p, q)` pointing along the shorter
    /// great circle to `q`.
    ///
    /// # Example
    /// ```
    /// use covariant_geom::spaces::S2;
    /// use nalgebra::Vector3;
    /// let v = S2::log(&Vector3::z(), &Vector3::x()).unwrap();
    /// assert!((v - Vector3::x() * std::f64::consts::FRAC_PI_2).norm() < 1e-15);
    /// assert!(S2::log(&Vector3::z(), &-Vector3::z()).is_err()); // antipodal
    /// ```
    ///
    /// # Errors
    /// [`GeomError::InvalidArgument`] if `q = −p` (to `1e-12`): every half great circle joins
    /// them, so the logarithm is not unique.
    #[inline]
    pub fn log(p: &Vector3<f64>, q: &Vector3<f64>) -> Result<Vector3<f64>, GeomError> {
        let c = p.dot(q);
        let w = q - p * c;
        // once more against p: near the antipode, where θ / sin θ is large, the first pass
        // leaves a normal component of the order of the rounding of |p|² = 1
        let w = w - p * p.dot(&w);
        let s = w.norm();
        if c < 0.0 && s < 1e-12 {
            return Err(antipodal());
        }
        let th = s.atan2(c);
        // θ / sin θ, by its series near 0
        let k = if th < 1e-4 {
            1.0 + th * th / 6.0
        } else {
            th / s
        };
        Ok(w * k)
    }

    /// The great-circle distance `atan2(|p × q|, p · q)`.
    ///
    /// # Example
    /// ```
    /// use covariant_geom::spaces::S2;
    /// use nalgebra::Vector3;
    /// assert!((S2::distance(&Vector3::z(), &-Vector3::z()) - std::f64::consts::PI).abs() < 1e-15);
    /// ```
    #[inline]
    pub fn distance(p: &Vector3<f64>, q: &Vector3<f64>) -> f64 {
        p.cross(q).norm().atan2(p.dot(q))
    }

    /// The differential of `v ↦ exp_p(v)` in R³ coordinates (3 × 3, to be applied to tangent
    /// vectors at `p`): with `θ = |v|`,
    /// `D = (sin θ/θ) I − (sin θ/θ) p vᵀ + ((θ cos θ − sin θ)/θ³) v vᵀ`.
    ///
    /// # Example
    /// ```
    /// use covariant_geom::spaces::S2;
    /// use nalgebra::{Matrix3, Vector3};
    /// // at v = 0 the differential is the identity on the tangent plane
    /// let d = S2::exp_differential(&Vector3::z(), &Vector3::zeros());
    /// assert!((d - Matrix3::identity()).norm() < 1e-15);
    /// ```
    pub fn exp_differential(p: &Vector3<f64>, v: &Vector3<f64>) -> Matrix3<f64> {
        let th2 = v.norm_squared();
        let (sinc, c2) = if th2 < 1e-8 {
            (1.0 - th2 / 6.0, -1.0 / 3.0 + th2 / 30.0)
        } else {
            let th = th2.sqrt();
            let (s, c) = th.sin_cos();
            (s / th, (th * c - s) / (th2 * th))
        };
        Matrix3::identity() * sinc - p * v.transpose() * sinc + v * v.transpose() * c2
    }

    /// The orthogonal projection `v − (p·v) p` of a vector of R³ onto the tangent plane at `p`.
    pub fn project_tangent(p: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
        v - p * p.dot(v)
    }
}

#[cold]
fn antipodal() -> GeomError {
    GeomError::InvalidArgument {
        name: "q",
        reason: "antipodal to p: the logarithm on the sphere is not unique".into(),
    }
}
