//! The tool as a frame: regulation of a pointing direction (a map `M → S²`) and of a full pose
//! (`M → R³ × SO(3)`) by the intrinsic law of Theorem 3.2, `u = −grad_g V − k v` (written once,
//! [`IntrinsicRegulator`]).
//!
//! **The orientation potential.** With `R(q)` the tool's orientation (world axes, see
//! [`ToolOf::frame`]) and `R_d` the target, this module uses the weighted trace form
//!
//! ```text
//! V_R(R) = tr(K (I − R_dᵀ R)) = Σᵢ kᵢ (1 − dᵢ · R eᵢ),     K = diag(k₁, k₂, k₃),  dᵢ = R_d eᵢ,
//! ```
//!
//! a sum of pointing potentials `kᵢ (1 − d · a)` on the tool's axes `a = R eᵢ` (the sphere's
//! `1 − cos` of the geodesic angle). A single pointing task (a screwdriver's axis `a = R e`
//! towards `d ∈ S²`) is the one-term case. Why this form and not `½ k_R |log(R_dᵀ R)|²`:
//! - it is smooth (polynomial in `R`) on all of SO(3); `|log|²` is not differentiable at the cut
//!   locus, the rotations by π, where `log` jumps: the gradient field would be discontinuous and
//!   LaSalle's principle (which needs a C¹ potential) would not apply;
//! - its differential has a closed form with no transcendental function: with `ω = J_ω q'` the
//!   world angular velocity (`R' Rᵀ = hat(ω)`), `d(R eᵢ)/dt = ω × R eᵢ`, so
//!
//!   ```text
//!   dV_R = J_ωᵀ Σᵢ kᵢ (dᵢ × R eᵢ) = J_ωᵀ vee(R K R_dᵀ − R_d K Rᵀ);
//!   ```
//! - near the target, `R = exp(hat θ) R_d`: `V_R ≈ ½ θᵀ (tr K · I − K) θ`; for `K = k_R I` this is
//!   `k_R |θ|²`, the log form with stiffness `2 k_R`.
//!
//! **Its critical set** (Theorem 3.2's LaSalle set, on the target manifold). On SO(3), with
//! `E = R_dᵀ R`, `dV_R = 0` iff `K E` is symmetric. With distinct weights this holds exactly at
//! `E = I` and the three rotations by π about the axes of `R_d`, `E = diag(±1, ±1, ±1)`,
//! `det E = 1`. In the body-frame chart `E₀ exp(hat ξ)` the Hessian at such `E₀` is
//! `tr(K E₀) I − K E₀`; for `k₁ > k₂ > k₃` the indices are 0 (`E = I`, the minimum), 1 (π about
//! `e₁`), 2 (π about `e₂`) and 3 (π about `e₃`, the maximum, `V_R = 2 (k₁ + k₂)`); see
//! [`Orientation::critical_hessian`]. With equal weights (`K = k_R I`, the plain trace form)
//! every rotation by π is critical: a projective plane `RP²` of degenerate maxima (`V_R = 4 k_R`,
//! Hessian of index 1 and nullity 2), a Morse-Bott, not a Morse, function. On the pointing
//! sphere, `1 − d · a` has the minimum `a = d` and the maximum `a = −d`.
//!
//! Composed with the tool map, `V = V_x + V_R` has further critical points where `J_ωᵀ` (or the
//! stacked Jacobian `[J_v; J_ω]ᵀ`) annihilates the task's covector: the singular
//! configurations of the chain, as for the point tool ([`crate::equilibria`]).

use crate::equilibria::TaskField;
use crate::error::ControlError;
use crate::regulator::{
    IntrinsicRegulator, PostureOf, TaskPotential, TaskSecondJet, ToolRegulatorOf,
};
use crate::tool::ToolOf;
use covariant_geom::{Real, ScalarField};
use covariant_mechanics::model::JointAllocator;
use covariant_mechanics::{Kinematics, KineticMetric};
use nalgebra::{Const, DefaultAllocator, Dim, Dyn, Matrix3, OMatrix, OVector, SVector, Vector3};

/// How far a vector may be from unit length, or a matrix from a rotation, to be accepted.
const UNIT_TOL: f64 = 1e-9;

/// An orientation target for the tool frame and its potential `V_R = Σᵢ kᵢ (1 − dᵢ · R eᵢ)`
/// (see the [module documentation](self)): a pointing direction (one term) or a full rotation
/// (three terms, the weighted trace form).
///
/// # Example
/// ```
/// use covariant_control::pose::Orientation;
/// use nalgebra::{Matrix3, Rotation3, Vector3};
/// // the tool's z axis to point along world x
/// let point = Orientation::pointing(Vector3::z(), Vector3::x(), 2.0).unwrap();
/// assert_eq!(point.value::<f64>(&Matrix3::identity()), 2.0); // 90° off: k (1 − cos 90°)
/// let r_d = *Rotation3::from_euler_angles(0.1, 0.2, 0.3).matrix();
/// let pose = Orientation::rotation(r_d, 1.0).unwrap();
/// assert!(pose.value::<f64>(&r_d).abs() < 1e-15 && pose.error(&r_d) < 1e-7);
/// // a vector that is not unit, or a matrix that is not a rotation, is an error
/// assert!(Orientation::pointing(Vector3::new(1.0, 1.0, 0.0), Vector3::x(), 1.0).is_err());
/// assert!(Orientation::rotation(Matrix3::identity() * 2.0, 1.0).is_err());
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Orientation {
    /// Tool axes `eᵢ` (link frame), targets `dᵢ` (world) and weights `kᵢ`; `terms` are used.
    axes: [Vector3<f64>; 3],
    targets: [Vector3<f64>; 3],
    gains: [f64; 3],
    terms: usize,
}

fn check_unit(name: &'static str, v: &Vector3<f64>) -> Result<(), ControlError> {
    let n = v.norm();
    if !(v.iter().all(|x| x.is_finite()) && (n - 1.0).abs() <= UNIT_TOL) {
        return Err(ControlError::InvalidParameter {
            name,
            reason: format!(
                "must be a unit vector, got [{}, {}, {}] of norm {n}",
                v[0], v[1], v[2]
            ),
        });
    }
    Ok(())
}

fn check_gain(name: &'static str, k: f64) -> Result<(), ControlError> {
    if !(k.is_finite() && k > 0.0) {
        return Err(ControlError::InvalidParameter {
            name,
            reason: format!("must be positive, got {k}"),
        });
    }
    Ok(())
}

/// `Ok` if `r` is a rotation matrix (orthonormal within `UNIT_TOL`, determinant +1).
pub(crate) fn check_rotation(name: &'static str, r: &Matrix3<f64>) -> Result<(), ControlError> {
    let finite = r.iter().all(|x| x.is_finite());
    let off = (r.transpose() * r - Matrix3::identity()).abs().max();
    if !(finite && off <= UNIT_TOL && r.determinant() > 0.0) {
        return Err(ControlError::InvalidParameter {
            name,
            reason: format!(
                "must be a rotation matrix (RᵀR = I, det R = +1); |RᵀR − I| = {off:.3e}, det R = {:.6}",
                r.determinant()
            ),
        });
    }
    Ok(())
}

impl Orientation {
    /// Point the tool axis `axis` (unit, in the frame of the tool's link) along `target` (unit,
    /// world): `V_R = k_r (1 − target · R axis)`, a potential on the sphere S².
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] naming `axis` or `target` if it is not a unit vector
    /// (within 1e-9), `k_r` if it is not positive and finite.
    pub fn pointing(
        axis: Vector3<f64>,
        target: Vector3<f64>,
        k_r: f64,
    ) -> Result<Self, ControlError> {
        check_unit("axis", &axis)?;
        check_unit("target", &target)?;
        check_gain("k_r", k_r)?;
        Ok(Orientation {
            axes: [axis, Vector3::zeros(), Vector3::zeros()],
            targets: [target, Vector3::zeros(), Vector3::zeros()],
            gains: [k_r, 0.0, 0.0],
            terms: 1,
        })
    }

    /// The full orientation `R_d` with the trace form `V_R = k_r (3 − tr(R_dᵀ R))`.
    ///
    /// # Errors
    /// As [`Orientation::rotation_weighted`].
    pub fn rotation(target: Matrix3<f64>, k_r: f64) -> Result<Self, ControlError> {
        check_gain("k_r", k_r)?;
        Self::rotation_weighted(target, Vector3::repeat(k_r))
    }

    /// The full orientation `R_d` with the weighted trace form `V_R = tr(K (I − R_dᵀ R))`,
    /// `K = diag(gains)`. Distinct weights make the critical points on SO(3) isolated (see the
    /// [module documentation](self)).
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] naming `rotation` if `target` is not a rotation matrix
    /// (within 1e-9), `k_r` if a weight is not positive and finite.
    pub fn rotation_weighted(
        target: Matrix3<f64>,
        gains: Vector3<f64>,
    ) -> Result<Self, ControlError> {
        check_rotation("rotation", &target)?;
        for &k in gains.iter() {
            check_gain("k_r", k)?;
        }
        Ok(Orientation {
            axes: [Vector3::x(), Vector3::y(), Vector3::z()],
            targets: [
                target.column(0).into_owned(),
                target.column(1).into_owned(),
                target.column(2).into_owned(),
            ],
            gains: [gains[0], gains[1], gains[2]],
            terms: 3,
        })
    }

    /// Whether this is a pointing target (one axis) rather than a full rotation.
    pub fn is_pointing(&self) -> bool {
        self.terms == 1
    }

    /// The target rotation `R_d` (`None` for a pointing target).
    pub fn target_rotation(&self) -> Option<Matrix3<f64>> {
        (self.terms == 3).then(|| Matrix3::from_columns(&self.targets))
    }

    /// The weights `kᵢ` of the terms in use.
    pub fn gains(&self) -> &[f64] {
        &self.gains[..self.terms]
    }

    /// `V_R(R) = Σᵢ kᵢ (1 − dᵢ · R eᵢ)`, generic over the scalar (for Hessians by automatic
    /// differentiation).
    pub fn value<T: Real>(&self, r: &Matrix3<T>) -> T {
        let mut v = T::zero();
        for i in 0..self.terms {
            let a = r * self.axes[i].map(T::from);
            let c =
                a[0] * self.targets[i][0] + a[1] * self.targets[i][1] + a[2] * self.targets[i][2];
            v += (T::one() - c) * self.gains[i];
        }
        v
    }

    /// The covector of `V_R` in the world angular velocity: `∂V_R/∂ω = Σᵢ kᵢ (dᵢ × R eᵢ)`, so
    /// that `dV_R = J_ωᵀ (∂V_R/∂ω)` and `d/dt V_R = ω · ∂V_R/∂ω`.
    #[inline]
    pub fn covector(&self, r: &Matrix3<f64>) -> Vector3<f64> {
        let mut w = Vector3::zeros();
        for i in 0..self.terms {
            w += self.targets[i].cross(&(r * self.axes[i])) * self.gains[i];
        }
        w
    }

    /// The geodesic error, rad: the angle between `R e` and `d` for a pointing target (the
    /// distance on S²), the angle of `R_dᵀ R` for a rotation (the bi-invariant distance on
    /// SO(3), `|log(R_dᵀ R)|`), by `atan2` (accurate near 0 and π).
    pub fn error(&self, r: &Matrix3<f64>) -> f64 {
        if self.terms == 1 {
            let a = r * self.axes[0];
            let d = &self.targets[0];
            return a.cross(d).norm().atan2(a.dot(d));
        }
        let e = Matrix3::from_columns(&self.targets).transpose() * r;
        let s = Vector3::new(
            e[(2, 1)] - e[(1, 2)],
            e[(0, 2)] - e[(2, 0)],
            e[(1, 0)] - e[(0, 1)],
        );
        (0.5 * s.norm()).atan2(0.5 * (e.trace() - 1.0))
    }

    /// The Hessian of the (full-rotation) potential on SO(3) at a critical point `E₀ = R_dᵀ R`
    /// that is diagonal (the identity or a rotation by π about an axis of `R_d`), in the body
    /// chart `R = R_d E₀ exp(hat ξ)`: `tr(K E₀) I − K E₀` (from
    /// `exp(hat ξ) = I + hat ξ + ½ (ξ ξᵀ − |ξ|² I) + O(|ξ|³)`). `None` for a pointing target.
    pub fn critical_hessian(&self, e0: &Matrix3<f64>) -> Option<Matrix3<f64>> {
        (self.terms == 3).then(|| {
            let ke = Matrix3::from_diagonal(&Vector3::from(self.gains)) * e0;
            let ke = (ke + ke.transpose()) * 0.5;
            Matrix3::identity() * ke.trace() - ke
        })
    }
}

/// The tool-frame regulator: a tool point regulated to `x_d` (the point regulator of
/// Theorem 3.2, with its damping and posture term) and the tool's orientation regulated to an
/// [`Orientation`] target, by the one intrinsic law of [`IntrinsicRegulator`] with
///
/// ```text
/// V = k₁/2 |x(q) − x_d|² + V_p(q) + V_R(R(q)),
/// dV = k₁ J_vᵀ (x − x_d) + dV_p + J_ωᵀ Σᵢ kᵢ (dᵢ × R eᵢ).
/// ```
///
/// With a pointing target this regulates `M → R³ × S²` (five coordinates: a screwdriver's tip
/// and axis); with a rotation, the full pose `M → R³ × SO(3)` (six). `Q` is the joint dimension:
/// see the aliases [`PoseRegulator`] and [`DynPoseRegulator`]; `D` the tool point's world
/// coordinates (3, or 2 for a planar arm, whose orientation turns about z).
///
/// # Example
/// ```
/// use covariant_control::pose::{Orientation, PoseRegulator};
/// use covariant_control::{IntrinsicRegulator, SimOptions, Tool, ToolRegulator, simulate};
/// use covariant_mechanics::{Lagrangian, sample_models::random_spatial};
/// use nalgebra::{SVector, Vector3};
/// let arm = Lagrangian::<7>::new(random_spatial(7, 11), Vector3::new(0.0, 0.0, -9.81)).unwrap();
/// let tool = Tool::<7, 3>::new(arm.chain(), 6, Vector3::new(0.0, 0.0, 0.05)).unwrap();
/// // a pose the chain reaches: the frame at q₁
/// let q1 = SVector::<f64, 7>::from_column_slice(&[1.18, -0.22, 1.01, 1.06, 0.97, -1.08, 0.22]);
/// let f = tool.frame(&arm, &q1).unwrap();
/// let point = ToolRegulator::new(tool, f.position, 200.0, 8.0).unwrap();
/// let reg = PoseRegulator::new(point, Orientation::rotation(f.rotation, 5.0).unwrap());
/// let q0 = SVector::<f64, 7>::from_column_slice(&[1.48, -0.52, 1.31, 0.76, 1.27, -1.38, 0.52]);
/// let sim = simulate(&arm, &reg, &q0, &SVector::zeros(), 10.0, &SimOptions::default()).unwrap();
/// let q = sim.last().q;
/// assert!(sim.energy_monotone());
/// assert!(reg.point.tool_error(&arm, &q).unwrap() < 1e-4);
/// assert!(reg.orientation_error(&arm, &q).unwrap() < 1e-4);
/// # assert!(reg.energy(&arm, &q, &sim.last().v).unwrap() <= reg.energy(&arm, &q0, &SVector::zeros()).unwrap());
/// ```
pub struct PoseRegulatorOf<Q: Dim, const D: usize = 3>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    /// The position part: the tool point, `x_d`, `k₁`, the damping `k` and the posture term
    /// (`D = 3` world coordinates, or `D = 2` for a planar arm).
    pub point: ToolRegulatorOf<Q, D>,
    /// The orientation target of the tool's frame (the axes of the point's link).
    pub orientation: Orientation,
}

/// The tool-frame regulator of a chain whose size `N` is fixed at compile time.
pub type PoseRegulator<const N: usize, const D: usize = 3> = PoseRegulatorOf<Const<N>, D>;
/// The tool-frame regulator of a chain whose size is known at run time.
pub type DynPoseRegulator<const D: usize = 3> = PoseRegulatorOf<Dyn, D>;

impl<Q: Dim, const D: usize> Clone for PoseRegulatorOf<Q, D>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    fn clone(&self) -> Self {
        PoseRegulatorOf {
            point: self.point.clone(),
            orientation: self.orientation,
        }
    }
}
impl<Q: Dim, const D: usize> std::fmt::Debug for PoseRegulatorOf<Q, D>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PoseRegulator")
            .field("point", &self.point)
            .field("orientation", &self.orientation)
            .finish()
    }
}
impl<Q: Dim, const D: usize> PartialEq for PoseRegulatorOf<Q, D>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    fn eq(&self, other: &Self) -> bool {
        self.point == other.point && self.orientation == other.orientation
    }
}

impl<Q: Dim, const D: usize> PoseRegulatorOf<Q, D>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    /// The regulator of `point`'s tool frame: its position and damping from `point`, its
    /// orientation to `orientation`.
    pub fn new(point: ToolRegulatorOf<Q, D>, orientation: Orientation) -> Self {
        PoseRegulatorOf { point, orientation }
    }

    /// The orientation alone, with no position target: `V = V_R` (a screwdriver's axis with its
    /// tip free; plus `V_p` with [`PoseRegulatorOf::with_posture`]), damping `k`. The point part
    /// has `k₁ = 0`, so its term `k₁/2 |x − x_d|²` and its target play no part (the target is
    /// set to 0; [`PoseRegulatorOf::regulates_position`] is `false`). LaSalle's principle gives
    /// convergence to the critical points of `V`: for a pointing target without a posture
    /// term, the axis aligned with the target direction (the minima) or anti-aligned (the
    /// maxima), and singular configurations of the pointing map (see
    /// [`analyze_pose`](crate::equilibria::analyze_pose)).
    ///
    /// # Example
    /// ```
    /// use covariant_control::pose::{Orientation, PoseRegulator};
    /// use covariant_control::{SimOptions, Tool, simulate};
    /// use covariant_mechanics::{Lagrangian, sample_models::random_spatial};
    /// use nalgebra::{SVector, Vector3};
    /// let arm = Lagrangian::<6>::new(random_spatial(6, 3), Vector3::new(0.0, 0.0, -9.81)).unwrap();
    /// let tool = Tool::<6, 3>::new(arm.chain(), 5, Vector3::zeros()).unwrap();
    /// // the link's z axis to point along world x, wherever the tool point ends up
    /// let aim = Orientation::pointing(Vector3::z(), Vector3::x(), 4.0).unwrap();
    /// let reg = PoseRegulator::orientation_only(tool, aim, 4.0).unwrap();
    /// assert!(!reg.regulates_position());
    /// let q0 = SVector::<f64, 6>::from_element(0.3);
    /// let sim = simulate(&arm, &reg, &q0, &SVector::zeros(), 12.0, &SimOptions::default()).unwrap();
    /// assert!(sim.energy_monotone());
    /// assert!(reg.orientation_error(&arm, &sim.last().q).unwrap() < 1e-4);
    /// ```
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] naming `k` if the damping is not positive and finite.
    pub fn orientation_only(
        tool: ToolOf<Q, D>,
        orientation: Orientation,
        k: f64,
    ) -> Result<Self, ControlError> {
        let point = ToolRegulatorOf::damping_only(tool, k)?;
        Ok(PoseRegulatorOf { point, orientation })
    }

    /// Adds the posture term `V_p` to the potential (it makes the equilibria of a redundant
    /// chain isolated).
    pub fn with_posture(mut self, posture: PostureOf<Q>) -> Self {
        self.point.posture = Some(posture);
        self
    }

    /// Whether the tool point is regulated (`k₁ > 0`); `false` for
    /// [`PoseRegulatorOf::orientation_only`].
    pub fn regulates_position(&self) -> bool {
        self.point.k1 > 0.0
    }

    /// The tool frame this regulates.
    pub fn tool(&self) -> &ToolOf<Q, D> {
        &self.point.tool
    }

    /// The orientation error (rad, geodesic: see [`Orientation::error`]) at `q`.
    ///
    /// # Errors
    /// If `q` does not fit `model`.
    pub fn orientation_error<K: Kinematics<Dim = Q>>(
        &self,
        model: &K,
        q: &OVector<f64, Q>,
    ) -> Result<f64, ControlError> {
        Ok(self.orientation.error(&self.point.tool.rotation(model, q)?))
    }
}

impl<Q: Dim, const D: usize> PoseRegulatorOf<Q, D>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    /// `V`, `dV` and the coordinate Hessian `∂²V` at `q`, in closed form, for the equilibrium
    /// analysis of any size: the point part from
    /// [`ToolRegulatorOf::potential_second_jet`], and for the orientation, with `zⱼ` the
    /// world axis of joint `j` (column `j` of `J_ω`, zero for a prismatic joint) and `aᵢ = R eᵢ`,
    ///
    /// ```text
    /// ∂ⱼ aᵢ = zⱼ × aᵢ,   ∂ₖ zⱼ = zₖ × zⱼ (k < j), 0 (k ≥ j),
    /// ∂ₖ∂ⱼ V_R = −Σᵢ kᵢ dᵢ · (z_min(j,k) × (z_max(j,k) × aᵢ))
    /// ```
    ///
    /// (by the Jacobi identity for `k < j`: `(zₖ × zⱼ) × a + zⱼ × (zₖ × a) = zₖ × (zⱼ × a)`).
    ///
    /// # Errors
    /// If `q` does not fit `model` (or the posture term).
    #[allow(clippy::type_complexity)]
    pub fn potential_second_jet<K: Kinematics<Dim = Q>>(
        &self,
        model: &K,
        q: &OVector<f64, Q>,
    ) -> Result<(f64, OVector<f64, Q>, OMatrix<f64, Q, Q>), ControlError> {
        let (mut value, mut dv, mut h) = self.point.potential_second_jet(model, q)?;
        let f = self.point.tool.frame(model, q)?;
        let o = &self.orientation;
        value += o.value(&f.rotation);
        dv += f.angular_jacobian.tr_mul(&o.covector(&f.rotation));
        let n = q.len();
        let z = |j: usize| f.angular_jacobian.column(j).into_owned();
        for i in 0..o.terms {
            let a = f.rotation * o.axes[i];
            let d = o.targets[i] * o.gains[i];
            for j in 0..n {
                let zj = z(j);
                for k in j..n {
                    let hjk = -d.dot(&zj.cross(&z(k).cross(&a)));
                    h[(j, k)] += hjk;
                    if k != j {
                        h[(k, j)] += hjk;
                    }
                }
            }
        }
        Ok((value, dv, h))
    }

    /// The potential on `model` as a [`CriticalField`](crate::equilibria::CriticalField) for
    /// [`analyze_field`](crate::equilibria::analyze_field), any size.
    pub fn field<'a, K: Kinematics<Dim = Q>>(&'a self, model: &'a K) -> PoseField<'a, Q, D, K> {
        TaskField {
            regulator: self,
            model,
        }
    }
}

/// The tool-frame regulator's potential on a model, any size, as a
/// [`CriticalField`](crate::equilibria::CriticalField) (closed-form second jet,
/// [`PoseRegulatorOf::potential_second_jet`]): made by [`PoseRegulatorOf::field`].
pub type PoseField<'a, Q, const D: usize, K> = TaskField<'a, PoseRegulatorOf<Q, D>, K>;

impl<Q: Dim, const D: usize> TaskSecondJet<Q> for PoseRegulatorOf<Q, D>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    fn task_second_jet<K: Kinematics<Dim = Q>>(
        &self,
        model: &K,
        q: &OVector<f64, Q>,
    ) -> Result<(f64, OVector<f64, Q>, OMatrix<f64, Q, Q>), ControlError> {
        self.potential_second_jet(model, q)
    }
}

impl<Q: Dim, const D: usize> TaskPotential<Q> for PoseRegulatorOf<Q, D>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    fn task_potential<K: Kinematics<Dim = Q>>(
        &self,
        model: &K,
        q: &OVector<f64, Q>,
    ) -> Result<f64, ControlError> {
        let vx = self.point.potential(model, q)?;
        Ok(vx + self.orientation.value(&self.point.tool.rotation(model, q)?))
    }

    #[inline]
    fn task_differential<K: Kinematics<Dim = Q>>(
        &self,
        model: &K,
        q: &OVector<f64, Q>,
    ) -> Result<OVector<f64, Q>, ControlError> {
        let f = self.point.tool.frame(model, q)?;
        // the tool point's first D world coordinates (all three in space, x-y for planar arms)
        let x = f.position.fixed_rows::<D>(0).into_owned();
        let j = f.jacobian.fixed_rows::<D>(0).into_owned();
        let dv = self.point.differential_at(q, &x, &j)?;
        Ok(dv
            + f.angular_jacobian
                .tr_mul(&self.orientation.covector(&f.rotation)))
    }
}

impl<Q: Dim, const D: usize> IntrinsicRegulator<Q> for PoseRegulatorOf<Q, D>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    fn damping(&self) -> f64 {
        self.point.k
    }
}

impl<const N: usize, const D: usize> PoseRegulatorOf<Const<N>, D> {
    /// The potential `V` on `model` as a scalar field generic over the scalar (for gradients,
    /// Hessians and the equilibrium analysis).
    pub fn potential_on<'a>(&'a self, model: &'a KineticMetric<N>) -> PosePotential<'a, N, D> {
        PosePotential {
            regulator: self,
            model,
        }
    }
}

/// The tool-frame regulator's potential `V = V_x + V_p + V_R` on a model as a scalar field:
/// made by [`PoseRegulator::potential_on`].
#[derive(Clone, Copy, Debug)]
pub struct PosePotential<'a, const N: usize, const D: usize = 3> {
    /// The regulator.
    pub regulator: &'a PoseRegulator<N, D>,
    /// The model the tool is evaluated on.
    pub model: &'a KineticMetric<N>,
}

impl<const N: usize, const D: usize> ScalarField<N> for PosePotential<'_, N, D> {
    fn eval<T: Real>(&self, q: &SVector<T, N>) -> T {
        let reg = self.regulator;
        let point = reg.point.potential_on(self.model).eval(q);
        let r = self.model.links(q)[reg.point.tool.link()].rotation
            * reg.point.tool.link_from_tool().map(T::from);
        point + reg.orientation.value(&r)
    }
}
