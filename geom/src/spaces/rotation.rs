//! The rotation group SO(3) with its bi-invariant metric, in closed form: the exponential map
//! (Rodrigues' formula), the logarithm (robust up to and at a half-turn), the distance, and the
//! left and right Jacobians of the exponential with their inverses.
//!
//! Tangent vectors are rotation vectors `ω ∈ R³` (axis times angle), identified with
//! skew matrices by `hat`: `hat(ω) x = ω × x`. At a rotation `R` the body-frame convention is
//! used: `exp_R(ω) = R exp(ω)`, `log_R(S) = log(Rᵀ S)`. With `θ = |ω|`, `W = hat(ω)`:
//!
//! ```text
//! exp(ω)   = I + (sin θ/θ) W + ((1 − cos θ)/θ²) W²,
//! J_r(ω)   = I − ((1 − cos θ)/θ²) W + ((θ − sin θ)/θ³) W²,    J_l(ω) = J_r(−ω) = J_r(ω)ᵀ,
//! J_r⁻¹(ω) = I + ½ W + (1/θ² − 1/(2θ tan(θ/2))) W²,
//! exp(ω + δ) ≈ exp(ω) exp(J_r(ω) δ) ≈ exp(J_l(ω) δ) exp(ω).
//! ```

use crate::scalar::Real;
use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, Vector3};

/// SO(3) in closed form (see the module docs).
///
/// # Example
/// ```
/// use covariant_geom::spaces::SO3;
/// use nalgebra::Vector3;
/// let w = Vector3::new(0.3, -1.2, 2.0);
/// let r = SO3::exp(&w);
/// assert!((SO3::log(&r) - w).norm() < 1e-14);
/// assert!((SO3::distance(&r, &SO3::exp(&Vector3::zeros())) - w.norm()).abs() < 1e-14);
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SO3;

/// `(sin θ/θ, (1 − cos θ)/θ², (θ − sin θ)/θ³)` from `θ²`, with their series near 0.
#[inline]
fn coefficients<T: Real>(th2: T) -> (T, T, T) {
    if th2.re() < 1e-8 {
        (
            T::one() - th2 / 6.0 + th2 * th2 / 120.0,
            T::from(0.5) - th2 / 24.0 + th2 * th2 / 720.0,
            T::from(1.0 / 6.0) - th2 / 120.0 + th2 * th2 / 5040.0,
        )
    } else {
        let th = th2.sqrt();
        let s = th.sin();
        // 1 − cos θ = 2 sin²(θ/2), without the cancellation at small θ
        let h = (th * 0.5).sin();
        (s / th, h * h * 2.0 / th2, (th - s) / (th2 * th))
    }
}

impl SO3 {
    /// The skew matrix `hat(ω)` with `hat(ω) x = ω × x`.
    ///
    /// # Example
    /// ```
    /// use covariant_geom::spaces::SO3;
    /// use nalgebra::Vector3;
    /// let (w, x) = (Vector3::new(1.0, 2.0, 3.0), Vector3::new(-1.0, 0.5, 2.0));
    /// assert_eq!(SO3::hat(&w) * x, w.cross(&x));
    /// assert_eq!(SO3::vee(&SO3::hat(&w)), w);
    /// ```
    #[inline]
    pub fn hat<T: Real>(w: &SVector<T, 3>) -> SMatrix<T, 3, 3> {
        let z = T::zero();
        SMatrix::<T, 3, 3>::new(z, -w[2], w[1], w[2], z, -w[0], -w[1], w[0], z)
    }

    /// The rotation vector of a skew matrix (the inverse of [`SO3::hat`]; of a general matrix,
    /// that of its skew part).
    #[inline]
    pub fn vee(m: &Matrix3<f64>) -> Vector3<f64> {
        Vector3::new(
            m[(2, 1)] - m[(1, 2)],
            m[(0, 2)] - m[(2, 0)],
            m[(1, 0)] - m[(0, 1)],
        ) * 0.5
    }

    /// Rodrigues' formula as a matrix, generic over the scalar (so it can be differentiated).
    #[inline]
    pub fn exp_matrix<T: Real>(w: &SVector<T, 3>) -> SMatrix<T, 3, 3> {
        let (a, b, _) = coefficients(w.dot(w));
        let h = Self::hat(w);
        SMatrix::<T, 3, 3>::identity() + h * a + h * h * b
    }

    /// `exp(ω)`: the rotation by angle `|ω|` about `ω`.
    ///
    /// # Example
    /// ```
    /// use covariant_geom::spaces::SO3;
    /// use nalgebra::{Rotation3, Vector3};
    /// let w = Vector3::new(0.1, 0.2, -0.3);
    /// assert!((SO3::exp(&w).matrix() - Rotation3::new(w).matrix()).norm() < 1e-15);
    /// ```
    #[inline]
    pub fn exp(w: &Vector3<f64>) -> Rotation3<f64> {
        Rotation3::from_matrix_unchecked(Self::exp_matrix(w))
    }

    /// `log(R)`: the rotation vector of angle `θ ∈ [0, π]` with `exp(log R) = R`. The angle is
    /// `atan2(|vee(R − Rᵀ)|, (tr R − 1)/2)`, accurate at every angle. The axis is
    /// `vee(R − Rᵀ) / sin θ` except within `0.1` of a half-turn, where that quotient loses digits
    /// (`eps / sin θ`) and the axis is read instead from the symmetric part
    /// `(R + Rᵀ)/2 − cos θ I = (1 − cos θ) n nᵀ`, its sign from `vee(R − Rᵀ)`
    /// (at exactly `π` both `±n` are logarithms; the one with a nonnegative largest component
    /// is returned).
    ///
    /// # Example
    /// ```
    /// use covariant_geom::spaces::SO3;
    /// use nalgebra::Vector3;
    /// let w = Vector3::new(0.0, std::f64::consts::PI, 0.0); // a half-turn
    /// assert!((SO3::exp(&SO3::log(&SO3::exp(&w))).matrix() - SO3::exp(&w).matrix()).norm() < 1e-14);
    /// ```
    pub fn log(r: &Rotation3<f64>) -> Vector3<f64> {
        let m = r.matrix();
        let s = Self::vee(m); // sin θ · n
        let c = 0.5 * (m.trace() - 1.0); // cos θ
        let sn = s.norm();
        let th = sn.atan2(c);
        if th < std::f64::consts::PI - 0.1 {
            // θ / sin θ, by its series near 0
            let k = if th < 1e-4 {
                1.0 + th * th / 6.0
            } else {
                th / sn
            };
            return s * k;
        }
        let b = (m + m.transpose()) * 0.5 - Matrix3::identity() * c;
        let k = (0..3)
            .max_by(|&i, &j| b[(i, i)].total_cmp(&b[(j, j)]))
            .unwrap_or(0);
        let mut n = b.column(k).into_owned() / (b[(k, k)] * (1.0 - c)).sqrt();
        if n.dot(&s) < 0.0 || (sn == 0.0 && n[k] < 0.0) {
            n = -n;
        }
        n.normalize() * th
    }

    /// The body-frame exponential at `R`: `R exp(ω)`.
    pub fn exp_at(r: &Rotation3<f64>, w: &Vector3<f64>) -> Rotation3<f64> {
        r * Self::exp(w)
    }

    /// The body-frame logarithm at `R`: `log(Rᵀ S)`, the rotation vector taking `R` to `S`.
    ///
    /// # Example
    /// ```
    /// use covariant_geom::spaces::SO3;
    /// use nalgebra::Vector3;
    /// let r = SO3::exp(&Vector3::new(0.4, 0.1, -0.7));
    /// let w = Vector3::new(-0.2, 0.9, 0.3);
    /// assert!((SO3::log_at(&r, &SO3::exp_at(&r, &w)) - w).norm() < 1e-14);
    /// ```
    pub fn log_at(r: &Rotation3<f64>, s: &Rotation3<f64>) -> Vector3<f64> {
        Self::log(&(r.inverse() * s))
    }

    /// The bi-invariant distance `|log(Rᵀ S)|`: the angle of the relative rotation, in `[0, π]`.
    pub fn distance(r: &Rotation3<f64>, s: &Rotation3<f64>) -> f64 {
        Self::log_at(r, s).norm()
    }

    /// The right Jacobian `J_r(ω)`: `exp(ω + δ) = exp(ω) exp(J_r(ω) δ + O(δ²))`.
    ///
    /// # Example
    /// ```
    /// use covariant_geom::spaces::SO3;
    /// use nalgebra::{Matrix3, Vector3};
    /// let w = Vector3::new(0.5, -0.3, 1.1);
    /// let j = SO3::right_jacobian(&w);
    /// assert!((j * SO3::right_jacobian_inverse(&w) - Matrix3::identity()).norm() < 1e-14);
    /// assert!((j * w - w).norm() < 1e-15); // J ω = ω
    /// ```
    pub fn right_jacobian(w: &Vector3<f64>) -> Matrix3<f64> {
        let (_, b, c) = coefficients(w.norm_squared());
        let h = Self::hat(w);
        Matrix3::identity() - h * b + h * h * c
    }

    /// The left Jacobian `J_l(ω) = J_r(−ω)`: `exp(ω + δ) = exp(J_l(ω) δ + O(δ²)) exp(ω)`.
    pub fn left_jacobian(w: &Vector3<f64>) -> Matrix3<f64> {
        Self::right_jacobian(&-w)
    }

    /// `J_r(ω)⁻¹ = I + ½ W + (1/θ² − 1/(2θ tan(θ/2))) W²`, for `|ω| < 2π` (the differential of
    /// the logarithm: `log(exp(ω) exp(ε)) = ω + J_r⁻¹(ω) ε + O(ε²)`).
    pub fn right_jacobian_inverse(w: &Vector3<f64>) -> Matrix3<f64> {
        let th2 = w.norm_squared();
        let e = if th2 < 1e-8 {
            1.0 / 12.0 + th2 / 720.0
        } else {
            let th = th2.sqrt();
            1.0 / th2 - 1.0 / (2.0 * th * (0.5 * th).tan())
        };
        let h = Self::hat(w);
        Matrix3::identity() + h * 0.5 + h * h * e
    }

    /// `J_l(ω)⁻¹ = J_r(−ω)⁻¹`.
    pub fn left_jacobian_inverse(w: &Vector3<f64>) -> Matrix3<f64> {
        Self::right_jacobian_inverse(&-w)
    }
}
