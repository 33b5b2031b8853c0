//! Rigid bodies: mass, centre of mass and inertia tensor.

use crate::error::MechanicsError;
use nalgebra::{Matrix3, Vector3};

/// A rigid body: its mass, the centre of mass in the body (link) frame and the inertia tensor
/// about the centre of mass, in the body frame's axes. SI units.
#[derive(Clone, Debug, PartialEq)]
pub struct RigidBody {
    /// Mass `m > 0`, kg.
    pub mass: f64,
    /// Centre of mass in the body frame, m.
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass, body-frame axes, kg m².
    pub inertia: Matrix3<f64>,
}

impl RigidBody {
    /// A validated rigid body. `name` is used in errors.
    ///
    /// # Errors
    /// [`MechanicsError::NonPositiveMass`] for a mass that is not positive and finite;
    /// [`MechanicsError::InvalidInertia`] for an inertia that is not symmetric, not positive
    /// definite, or whose principal moments break the triangle inequality (no rigid mass
    /// distribution has them).
    ///
    /// # Example
    /// ```
    /// use covariant_mechanics::RigidBody;
    /// use nalgebra::{Matrix3, Vector3};
    /// let rod = RigidBody::new("rod", 1.0, Vector3::new(0.25, 0.0, 0.0),
    ///     Matrix3::from_diagonal(&Vector3::new(1e-6, 0.5 / 24.0, 0.5 / 24.0))).unwrap();
    /// assert_eq!(rod.mass, 1.0);
    /// // I = diag(1, 1, 3) breaks I₁ + I₂ ≥ I₃.
    /// assert!(RigidBody::new("bad", 1.0, Vector3::zeros(), Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, 3.0))).is_err());
    /// ```
    pub fn new(
        name: &str,
        mass: f64,
        com: Vector3<f64>,
        inertia: Matrix3<f64>,
    ) -> Result<Self, MechanicsError> {
        if !(mass.is_finite() && mass > 0.0) {
            return Err(MechanicsError::NonPositiveMass {
                body: name.into(),
                mass,
            });
        }
        let bad = |reason: String| MechanicsError::InvalidInertia {
            body: name.into(),
            reason,
        };
        if !(com.iter().all(|x| x.is_finite()) && inertia.iter().all(|x| x.is_finite())) {
            return Err(bad("centre of mass or inertia is not finite".into()));
        }
        let scale = inertia.amax().max(f64::MIN_POSITIVE);
        if (inertia - inertia.transpose()).amax() > 1e-9 * scale {
            return Err(bad(format!("not symmetric: {inertia:?}")));
        }
        let eig = inertia.symmetric_eigen().eigenvalues;
        let mut p = [eig[0], eig[1], eig[2]];
        p.sort_by(f64::total_cmp);
        if p[0] <= 0.0 {
            return Err(bad(format!(
                "not positive definite (principal moments {:.6e}, {:.6e}, {:.6e})",
                p[0], p[1], p[2]
            )));
        }
        if p[0] + p[1] < p[2] * (1.0 - 1e-9) {
            return Err(bad(format!(
                "principal moments {:.6e}, {:.6e}, {:.6e} break the triangle inequality I1 + I2 >= I3",
                p[0], p[1], p[2]
            )));
        }
        Ok(RigidBody { mass, com, inertia })
    }

    /// A uniform slender rod of mass `m` and length `l` along the body's local +x, from the origin:
    /// centre of mass at `(l/2, 0, 0)` and inertia `diag(ε, J, J)` about it with `J = m l² / 12`
    /// (ε = 1e-6 J keeps the tensor positive definite; it is irrelevant to planar motion).
    ///
    /// # Errors
    /// If `m` or `l` is not positive and finite.
    pub fn rod(name: &str, m: f64, l: f64) -> Result<Self, MechanicsError> {
        if !(l.is_finite() && l > 0.0) {
            return Err(MechanicsError::InvalidInertia {
                body: name.into(),
                reason: format!("rod length must be positive, got {l}"),
            });
        }
        let j = m * l * l / 12.0;
        RigidBody::new(
            name,
            m,
            Vector3::new(0.5 * l, 0.0, 0.0),
            Matrix3::from_diagonal(&Vector3::new(1e-6 * j, j, j)),
        )
    }
}
