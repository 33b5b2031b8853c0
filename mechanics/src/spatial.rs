//! Spatial (6-D) vectors in the world frame, at the world origin (Featherstone's "absolute"
//! formulation): motions `(ω, v_O)` with `v_O` the velocity of the body point passing through
//! the origin, forces `(n_O, f)` with `n_O` the moment about the origin. Generic over the scalar.

use covariant_geom::Real;
use nalgebra::{Matrix3, Vector3};

/// A spatial motion vector `(ω, v_O)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion<T: Real> {
    /// Angular part.
    pub w: Vector3<T>,
    /// Linear part: velocity of the body point at the world origin.
    pub v: Vector3<T>,
}

/// A spatial force vector `(n_O, f)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Force<T: Real> {
    /// Moment about the world origin.
    pub n: Vector3<T>,
    /// Resultant force.
    pub f: Vector3<T>,
}

/// The spatial inertia of a body about the world origin: mass `m`, first moment `h = m c`, and
/// rotational inertia `I_O = I_c + m (|c|² 1 − c cᵀ)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpatialInertia<T: Real> {
    /// Mass.
    pub m: T,
    /// First moment of mass `m c`.
    pub h: Vector3<T>,
    /// Rotational inertia about the world origin.
    pub i: Matrix3<T>,
}

/// The zero vector, built from its entries (`Vector3::zeros` goes through an iterator, which
/// leaves scalar stores that the copies of a zero-filled scratch array then fail to forward).
#[inline(always)]
fn zero3<T: Real>() -> Vector3<T> {
    let z = T::zero();
    Vector3::new(z, z, z)
}

impl<T: Real> Motion<T> {
    /// The zero motion.
    #[inline(always)]
    pub fn zero() -> Self {
        Motion {
            w: zero3(),
            v: zero3(),
        }
    }
    /// `self × m` (motion cross motion).
    #[inline]
    pub fn cross(&self, m: &Motion<T>) -> Motion<T> {
        Motion {
            w: self.w.cross(&m.w),
            v: self.w.cross(&m.v) + self.v.cross(&m.w),
        }
    }
    /// `self ×* f` (motion cross force).
    #[inline]
    pub fn cross_force(&self, f: &Force<T>) -> Force<T> {
        Force {
            n: self.w.cross(&f.n) + self.v.cross(&f.f),
            f: self.w.cross(&f.f),
        }
    }
    /// The pairing `⟨m, f⟩ = ω·n + v·f` (power).
    #[inline]
    pub fn dot(&self, f: &Force<T>) -> T {
        self.w.dot(&f.n) + self.v.dot(&f.f)
    }
    /// `self + s m`.
    #[inline]
    pub fn add_scaled(&self, m: &Motion<T>, s: T) -> Motion<T> {
        Motion {
            w: self.w + m.w * s,
            v: self.v + m.v * s,
        }
    }
}

impl<T: Real> Force<T> {
    /// The zero force.
    #[inline(always)]
    pub fn zero() -> Self {
        Force {
            n: zero3(),
            f: zero3(),
        }
    }
    /// Sum of two forces.
    #[inline]
    pub fn add(&self, o: &Force<T>) -> Force<T> {
        Force {
            n: self.n + o.n,
            f: self.f + o.f,
        }
    }
}

impl<T: Real> SpatialInertia<T> {
    /// The zero inertia.
    #[inline(always)]
    pub fn zero() -> Self {
        let z = T::zero();
        SpatialInertia {
            m: z,
            h: zero3(),
            i: Matrix3::new(z, z, z, z, z, z, z, z, z),
        }
    }
    /// The inertia of a body of mass `m` with centre of mass `c` (world) and rotational inertia
    /// `i_c` about it (world axes).
    #[inline]
    pub fn from_body(m: T, c: &Vector3<T>, i_c: &Matrix3<T>) -> Self {
        let cc = c.dot(c);
        let mut i = *i_c - (c * c.transpose()) * m;
        for k in 0..3 {
            i[(k, k)] += cc * m;
        }
        SpatialInertia { m, h: c * m, i }
    }
    /// The momentum `I x` of a motion.
    #[inline]
    pub fn apply(&self, x: &Motion<T>) -> Force<T> {
        Force {
            n: self.i * x.w + self.h.cross(&x.v),
            f: x.v * self.m - self.h.cross(&x.w),
        }
    }
    /// Sum of two inertias (composite body).
    #[inline]
    pub fn add(&self, o: &SpatialInertia<T>) -> SpatialInertia<T> {
        SpatialInertia {
            m: self.m + o.m,
            h: self.h + o.h,
            i: self.i + o.i,
        }
    }
}

/// The rotation by angle `q` about the unit axis with cross-product matrix `k` (Rodrigues):
/// `I + sin q K + (1 − cos q) K²`.
#[inline]
pub fn axis_rotation<T: Real>(k: &Matrix3<f64>, k2: &Matrix3<f64>, q: T) -> Matrix3<T> {
    let (s, c) = q.sin_cos();
    let one_c = T::one() - c;
    Matrix3::from_fn(|i, j| {
        let id = if i == j { T::one() } else { T::zero() };
        id + s * k[(i, j)] + one_c * k2[(i, j)]
    })
}

/// The cross-product matrix `[a]ₓ` with `[a]ₓ b = a × b`.
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a[2], a[1], a[2], 0.0, -a[0], -a[1], a[0], 0.0)
}

/// The rotation `Rz(yaw) Ry(pitch) Rx(roll)` of URDF's `rpy` (fixed axes).
pub fn rpy(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sy, cy) = yaw.sin_cos();
    let rx = Matrix3::new(1.0, 0.0, 0.0, 0.0, cr, -sr, 0.0, sr, cr);
    let ry = Matrix3::new(cp, 0.0, sp, 0.0, 1.0, 0.0, -sp, 0.0, cp);
    let rz = Matrix3::new(cy, -sy, 0.0, sy, cy, 0.0, 0.0, 0.0, 1.0);
    rz * ry * rx
}

/// A rotation `U` with third column the unit vector `a` (`U e_z = a`), the identity for
/// `a = e_z` (Duff et al., "Building an orthonormal basis, revisited", 2017).
pub(crate) fn aligning_rotation(a: &Vector3<f64>) -> Matrix3<f64> {
    let sign = 1f64.copysign(a[2]);
    let p = -1.0 / (sign + a[2]);
    let b = a[0] * a[1] * p;
    let x = Vector3::new(1.0 + sign * a[0] * a[0] * p, sign * b, -sign * a[0]);
    let y = Vector3::new(b, sign + a[1] * a[1] * p, -a[1]);
    Matrix3::from_columns(&[x, y, *a])
}
