//! Joints: their kind, placement in the parent link and axis, and what a real joint adds to
//! the ideal one: its limits ([`JointLimits`]: position range, actuator effort, velocity) and its
//! losses ([`JointLosses`]: viscous damping and smoothed Coulomb friction), as URDF's `<limit>`
//! and `<dynamics>` elements describe them.

use crate::error::MechanicsError;
use crate::spatial::skew;
use nalgebra::{Matrix3, Vector3};

/// The kind of a one-degree-of-freedom joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation by `q` about the axis (an angle coordinate).
    Revolute,
    /// Translation by `q` along the axis.
    Prismatic,
}

/// A joint: `parent_from_joint` placement (rotation and translation of the joint frame in the
/// parent link's frame) and a unit axis in the joint frame. The child link's frame is the joint
/// frame moved by the joint: `parent_from_child = parent_from_joint · Rot(axis, q)` (or
/// `· Trans(axis q)`), as in URDF.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// Name (used in errors and output).
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Rotation of the joint frame in the parent frame.
    pub rotation: Matrix3<f64>,
    /// Origin of the joint frame in the parent frame, m.
    pub translation: Vector3<f64>,
    /// Unit axis in the joint frame.
    pub axis: Vector3<f64>,
    /// Position, effort and velocity limits (none by default).
    pub limits: JointLimits,
    /// Damping and friction (none by default).
    pub losses: JointLosses,
    pub(crate) axis_skew: Matrix3<f64>,
    pub(crate) axis_skew2: Matrix3<f64>,
}

impl Joint {
    /// A validated joint; the axis is normalized.
    ///
    /// # Errors
    /// [`MechanicsError::InvalidJoint`] for a zero or non-finite axis, a non-finite placement,
    /// or a rotation that is not orthonormal.
    pub fn new(
        name: &str,
        kind: JointKind,
        rotation: Matrix3<f64>,
        translation: Vector3<f64>,
        axis: Vector3<f64>,
    ) -> Result<Self, MechanicsError> {
        let bad = |reason: &str| MechanicsError::InvalidJoint {
            joint: name.into(),
            reason: reason.into(),
        };
        if !(rotation
            .iter()
            .chain(translation.iter())
            .all(|x| x.is_finite()))
        {
            return Err(bad("placement is not finite"));
        }
        if (rotation.transpose() * rotation - Matrix3::identity()).amax() > 1e-9
            || rotation.determinant() < 0.0
        {
            return Err(bad("placement rotation is not a rotation matrix"));
        }
        let n = axis.norm();
        if !(n.is_finite() && n > 1e-12) {
            return Err(bad("axis must be a non-zero finite vector"));
        }
        let axis = axis / n;
        let k = skew(&axis);
        Ok(Joint {
            name: name.into(),
            kind,
            rotation,
            translation,
            axis,
            limits: JointLimits::NONE,
            losses: JointLosses::NONE,
            axis_skew: k,
            axis_skew2: k * k,
        })
    }

    /// A revolute joint about the `z` axis of its frame, placed at `translation` with no rotation
    /// (the joints of a planar arm in the x-y plane).
    pub fn revolute_z(name: &str, translation: Vector3<f64>) -> Self {
        Joint::new(
            name,
            JointKind::Revolute,
            Matrix3::identity(),
            translation,
            Vector3::z(),
        )
        .expect("a z-axis joint at a finite translation is valid")
    }
}

/// The limits of a joint: a position range `[lower, upper]`, the actuator's effort bound
/// `|τ| ≤ effort` (N m or N) and a velocity bound `|v| ≤ velocity`, each optional (`None`: no
/// limit). A value of this type is always valid: finite, `lower ≤ upper`, bounds non-negative.
///
/// # Example
/// ```
/// use covariant_mechanics::JointLimits;
/// let l = JointLimits::new("elbow", Some((-2.0, 2.0)), Some(30.0), None).unwrap();
/// assert_eq!(l.effort(), Some(30.0));
/// assert!(l.crossed(2.5).is_some() && l.crossed(0.0).is_none());
/// // lower > upper names the joint
/// let e = JointLimits::new("elbow", Some((1.0, -1.0)), None, None).unwrap_err();
/// assert!(e.to_string().contains("elbow"));
/// ```
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct JointLimits {
    position: Option<(f64, f64)>,
    effort: Option<f64>,
    velocity: Option<f64>,
}

/// Which bound of a position range a coordinate is past.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Bound {
    /// Below `lower`.
    Lower,
    /// Above `upper`.
    Upper,
}

impl JointLimits {
    /// No limits at all.
    pub const NONE: JointLimits = JointLimits {
        position: None,
        effort: None,
        velocity: None,
    };

    /// Validated limits of the joint called `joint` (the name is used in errors).
    ///
    /// # Errors
    /// [`MechanicsError::InvalidLimit`] naming the joint and the value for a non-finite value,
    /// `lower > upper`, or a negative effort or velocity bound.
    pub fn new(
        joint: &str,
        position: Option<(f64, f64)>,
        effort: Option<f64>,
        velocity: Option<f64>,
    ) -> Result<Self, MechanicsError> {
        let bad = |what: &'static str, value: f64, reason: &str| MechanicsError::InvalidLimit {
            joint: joint.into(),
            what,
            value,
            reason: reason.into(),
        };
        if let Some((lower, upper)) = position {
            for (what, x) in [("lower", lower), ("upper", upper)] {
                if !x.is_finite() {
                    return Err(bad(what, x, "must be finite"));
                }
            }
            if lower > upper {
                return Err(bad(
                    "lower",
                    lower,
                    &format!("is above the upper limit {upper}"),
                ));
            }
        }
        for (what, x) in [("effort", effort), ("velocity", velocity)] {
            if let Some(x) = x
                && !(x.is_finite() && x >= 0.0)
            {
                return Err(bad(what, x, "must be finite and non-negative"));
            }
        }
        Ok(JointLimits {
            position,
            effort,
            velocity,
        })
    }

    /// The position range `(lower, upper)`, if any.
    pub fn position(&self) -> Option<(f64, f64)> {
        self.position
    }

    /// The effort bound: `|τ| ≤ effort`, if any.
    pub fn effort(&self) -> Option<f64> {
        self.effort
    }

    /// The velocity bound: `|v| ≤ velocity`, if any.
    pub fn velocity(&self) -> Option<f64> {
        self.velocity
    }

    /// Which bound the coordinate `q` is strictly past, if any.
    pub fn crossed(&self, q: f64) -> Option<Bound> {
        let (lower, upper) = self.position?;
        if q < lower {
            Some(Bound::Lower)
        } else if q > upper {
            Some(Bound::Upper)
        } else {
            None
        }
    }

    /// `τ` clamped to `[−effort, effort]` (unchanged without an effort bound).
    pub fn saturate(&self, tau: f64) -> f64 {
        match self.effort {
            Some(e) => tau.clamp(-e, e),
            None => tau,
        }
    }
}

/// The losses of a joint, as plant forces: viscous damping `b` (N m s/rad or N s/m) and Coulomb
/// friction `f` (N m or N), smoothed near zero velocity over a velocity scale `ε`:
///
/// ```text
/// τ_loss(v) = −b v − f tanh(v / ε),   ε = 10⁻³ rad/s (or m/s) unless set
/// ```
///
/// `tanh` makes the friction force a smooth (hence integrable) function that equals `∓f` to
/// within `2 e^{−2|v|/ε} f` once `|v| ≫ ε`; the dissipated power `−τ_loss v ≥ 0` for every `v`.
///
/// # Example
/// ```
/// use covariant_mechanics::JointLosses;
/// let l = JointLosses::new("knee", 0.5, 0.2).unwrap();
/// assert!((l.torque(2.0) - (-1.0 - 0.2 * (2.0f64 / 1e-3).tanh())).abs() < 1e-15);
/// assert_eq!(l.torque(0.0), 0.0);
/// assert!(JointLosses::new("knee", -0.1, 0.0).is_err());
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLosses {
    damping: f64,
    friction: f64,
    smoothing: f64,
}

impl Default for JointLosses {
    fn default() -> Self {
        JointLosses::NONE
    }
}

impl JointLosses {
    /// The default friction smoothing scale `ε`, rad/s (or m/s).
    pub const SMOOTHING: f64 = 1e-3;

    /// No losses.
    pub const NONE: JointLosses = JointLosses {
        damping: 0.0,
        friction: 0.0,
        smoothing: JointLosses::SMOOTHING,
    };

    /// Validated losses of the joint called `joint` (named in errors), with the default
    /// smoothing [`JointLosses::SMOOTHING`].
    ///
    /// # Errors
    /// [`MechanicsError::InvalidLimit`] for a negative or non-finite damping or friction.
    pub fn new(joint: &str, damping: f64, friction: f64) -> Result<Self, MechanicsError> {
        for (what, x) in [("damping", damping), ("friction", friction)] {
            if !(x.is_finite() && x >= 0.0) {
                return Err(MechanicsError::InvalidLimit {
                    joint: joint.into(),
                    what,
                    value: x,
                    reason: "must be finite and non-negative".into(),
                });
            }
        }
        Ok(JointLosses {
            damping,
            friction,
            smoothing: JointLosses::SMOOTHING,
        })
    }

    /// The same losses with friction smoothed over `epsilon` instead.
    ///
    /// # Errors
    /// [`MechanicsError::InvalidLimit`] (named `joint`) unless `epsilon` is positive and finite.
    pub fn with_smoothing(mut self, joint: &str, epsilon: f64) -> Result<Self, MechanicsError> {
        if !(epsilon.is_finite() && epsilon > 0.0) {
            return Err(MechanicsError::InvalidLimit {
                joint: joint.into(),
                what: "friction smoothing",
                value: epsilon,
                reason: "must be positive and finite".into(),
            });
        }
        self.smoothing = epsilon;
        Ok(self)
    }

    /// The viscous damping coefficient `b`.
    pub fn damping(&self) -> f64 {
        self.damping
    }

    /// The Coulomb friction level `f`.
    pub fn friction(&self) -> f64 {
        self.friction
    }

    /// The friction smoothing scale `ε`.
    pub fn smoothing(&self) -> f64 {
        self.smoothing
    }

    /// Whether the joint has no losses.
    pub fn is_none(&self) -> bool {
        self.damping == 0.0 && self.friction == 0.0
    }

    /// The loss torque `τ_loss(v) = −b v − f tanh(v / ε)`.
    #[inline]
    pub fn torque(&self, v: f64) -> f64 {
        let mut tau = -self.damping * v;
        if self.friction != 0.0 {
            tau -= self.friction * (v / self.smoothing).tanh();
        }
        tau
    }
}
