//! The tool function `x: M → R^D` of a chain (the paper's Section 2.B) and its singularities.
//!
//! The tool is a point fixed on one link. For planar arms (`D = 2`) its first two world
//! coordinates are used; for spatial chains (`D = 3`) all three. A configuration `q` is a
//! *singular point* when `dx_q` is not onto (rank < D).

use crate::error::ControlError;
use covariant_geom::{Real, SmoothMap};
use covariant_mechanics::model::JointAllocator;
use covariant_mechanics::{Chain, Kinematics, KineticMetric, LinkState, MechanicsError};
use nalgebra::allocator::Allocator;
use nalgebra::{
    Const, DefaultAllocator, Dim, Dyn, Matrix3, OMatrix, OVector, SMatrix, SVector, U3, Vector3,
};
use std::marker::PhantomData;

/// The first jet of the tool map at `q` along a joint velocity `v`, for `Q` joints
/// (`Const<N>` or `Dyn`): see the aliases [`ToolJet`] and [`DynToolJet`].
pub struct ToolJetOf<Q: Dim, const D: usize>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    /// The tool position `x(q)`.
    pub position: SVector<f64, D>,
    /// The Jacobian `dx_q` (D × N).
    pub jacobian: OMatrix<f64, Const<D>, Q>,
    /// Its rate along `v`, `D_v(dx) = Σₖ vₖ ∂ₖ(dx)` (D × N).
    pub jacobian_rate: OMatrix<f64, Const<D>, Q>,
}

/// The tool's Jacobian `dx_q`, `D × N` for `Q = N` joints.
pub type ToolJacobian<Q, const D: usize> = OMatrix<f64, Const<D>, Q>;

/// The tool's jet for a chain whose size `N` is fixed at compile time.
pub type ToolJet<const N: usize, const D: usize> = ToolJetOf<Const<N>, D>;
/// The tool's jet for a chain whose size is known at run time.
pub type DynToolJet<const D: usize> = ToolJetOf<Dyn, D>;

impl<Q: Dim, const D: usize> Clone for ToolJetOf<Q, D>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    fn clone(&self) -> Self {
        ToolJetOf {
            position: self.position,
            jacobian: self.jacobian.clone(),
            jacobian_rate: self.jacobian_rate.clone(),
        }
    }
}

impl<const N: usize, const D: usize> Copy for ToolJetOf<Const<N>, D> {}

impl<Q: Dim, const D: usize> std::fmt::Debug for ToolJetOf<Q, D>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ToolJet")
            .field("position", &self.position)
            .field("jacobian", &self.jacobian)
            .field("jacobian_rate", &self.jacobian_rate)
            .finish()
    }
}

impl<Q: Dim, const D: usize> PartialEq for ToolJetOf<Q, D>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    fn eq(&self, other: &Self) -> bool {
        self.position == other.position
            && self.jacobian == other.jacobian
            && self.jacobian_rate == other.jacobian_rate
    }
}

/// The tool as a frame at `q`, for `Q` joints: its origin `x(q)` (the tool point), its
/// orientation `R(q)` (`world_from_link` of the tool's link: the tool's axes are its link's), and
/// their Jacobians, both in **world** axes:
///
/// ```text
/// x' = J_v q',     R' Rᵀ = hat(ω),   ω = J_ω q'.
/// ```
///
/// The body-frame angular velocity is `Rᵀ ω`. Made by [`ToolOf::frame`] and [`ToolOf::frame_from`].
pub struct ToolFrameOf<Q: Dim>
where
    DefaultAllocator: Allocator<U3, Q>,
{
    /// The tool point `x(q)` in the world.
    pub position: Vector3<f64>,
    /// The tool's orientation `R(q) = world_from_link(q) · link_from_tool`
    /// ([`ToolOf::link_from_tool`]).
    pub rotation: Matrix3<f64>,
    /// The translational Jacobian `J_v` of the tool point (3 × N, world axes).
    pub jacobian: OMatrix<f64, U3, Q>,
    /// The orientation Jacobian `J_ω` (3 × N, world axes): `ω = J_ω q'`.
    pub angular_jacobian: OMatrix<f64, U3, Q>,
}

/// The tool frame of a chain whose size `N` is fixed at compile time.
pub type ToolFrame<const N: usize> = ToolFrameOf<Const<N>>;
/// The tool frame of a chain whose size is known at run time.
pub type DynToolFrame = ToolFrameOf<Dyn>;

impl<Q: Dim> Clone for ToolFrameOf<Q>
where
    DefaultAllocator: Allocator<U3, Q>,
{
    fn clone(&self) -> Self {
        ToolFrameOf {
            position: self.position,
            rotation: self.rotation,
            jacobian: self.jacobian.clone(),
            angular_jacobian: self.angular_jacobian.clone(),
        }
    }
}

impl<const N: usize> Copy for ToolFrameOf<Const<N>> {}

impl<Q: Dim> std::fmt::Debug for ToolFrameOf<Q>
where
    DefaultAllocator: Allocator<U3, Q>,
{
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ToolFrame")
            .field("position", &self.position)
            .field("rotation", &self.rotation)
            .field("jacobian", &self.jacobian)
            .field("angular_jacobian", &self.angular_jacobian)
            .finish()
    }
}

/// A point fixed on a link of a chain with `N` joints, seen in `D` world coordinates: a frame of
/// the robot's model (a link and an offset in its frame), not a copy of the model.
///
/// The tool is evaluated against the model it is given: [`Tool::on`] pairs it with a
/// [`KineticMetric`] (the plant's, or a controller's own model of it) as the map
/// `x: M → R^D` ([`ToolMap`]). One robot is stored once, in the system that owns it.
///
/// # Example
/// ```
/// use covariant_control::Tool;
/// use covariant_geom::SmoothMap;
/// use covariant_mechanics::{KineticMetric, sample_models::paper_arm};
/// use nalgebra::Vector2;
/// let arm = KineticMetric::<2>::new(paper_arm()).unwrap();
/// // The far end of the paper's arm: x(θ) = l₁ (cos θ₁, sin θ₁) + l₂ (cos θ₂, sin θ₂).
/// let tool = Tool::<2, 2>::end_of_planar_arm(arm.chain()).unwrap();
/// let x = tool.on(&arm).value(&Vector2::new(0.0, std::f64::consts::FRAC_PI_2));
/// assert!((x - Vector2::new(0.5, 0.5)).norm() < 1e-15);
/// ```
///
/// The same frame serves a chain whose size is known only at run time ([`DynTool`]): its
/// methods taking a [`Kinematics`] model ([`ToolOf::position`], [`ToolOf::position_and_jacobian`],
/// [`ToolOf::jet`]) are written once for both sizes.
///
/// ```
/// use covariant_control::DynTool;
/// use covariant_mechanics::{DynamicLagrangian, sample_models::planar_rods};
/// use nalgebra::{DVector, Vector3};
/// // a 12-link planar arm of unit rods, chosen at run time
/// let arm = DynamicLagrangian::new(planar_rods(&[1.0; 12], &[1.0; 12]).unwrap(), Vector3::zeros()).unwrap();
/// let tool = DynTool::<2>::end_of_planar_arm(arm.chain()).unwrap();
/// let x = tool.position(&arm, &DVector::zeros(12)).unwrap();
/// assert!((x[0] - 12.0).abs() < 1e-12 && x[1].abs() < 1e-12);
/// // a configuration of the wrong length is an error
/// assert!(tool.position(&arm, &DVector::zeros(3)).is_err());
/// ```
pub struct ToolOf<Q: Dim, const D: usize> {
    link: usize,
    offset: Vector3<f64>,
    /// The tool frame's orientation in its link's frame (a flange or `tool0` turned on its
    /// fixed joint); the identity for a point given by link and offset.
    link_from_tool: Matrix3<f64>,
    dim: PhantomData<Q>,
}

/// A tool on a chain whose size `N` is fixed at compile time.
pub type Tool<const N: usize, const D: usize> = ToolOf<Const<N>, D>;
/// A tool on a chain whose size is known at run time.
pub type DynTool<const D: usize> = ToolOf<Dyn, D>;

impl<Q: Dim, const D: usize> Clone for ToolOf<Q, D> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<Q: Dim, const D: usize> Copy for ToolOf<Q, D> {}
impl<Q: Dim, const D: usize> PartialEq for ToolOf<Q, D> {
    fn eq(&self, other: &Self) -> bool {
        self.link == other.link
            && self.offset == other.offset
            && self.link_from_tool == other.link_from_tool
    }
}
impl<Q: Dim, const D: usize> std::fmt::Debug for ToolOf<Q, D> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Tool")
            .field("link", &self.link)
            .field("offset", &self.offset)
            .field("link_from_tool", &self.link_from_tool)
            .finish()
    }
}

impl<Q: Dim, const D: usize> ToolOf<Q, D>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    /// The point `offset` (in the frame of link `link`, by index from the base) of `chain`.
    ///
    /// # Errors
    /// If the chain does not have `N` joints (for a size fixed at compile time), `link` is out
    /// of range ([`MechanicsError::LinkIndexOutOfRange`]), the offset is not finite, or `D` is
    /// not 2 or 3.
    pub fn new(chain: &Chain, link: usize, offset: Vector3<f64>) -> Result<Self, ControlError> {
        if !(D == 2 || D == 3) {
            return Err(ControlError::InvalidParameter {
                name: "D",
                reason: format!("tool dimension must be 2 (planar) or 3, got {D}"),
            });
        }
        if let Some(n) = Q::try_to_usize()
            && chain.dof() != n
        {
            return Err(MechanicsError::Dimension {
                what: "chain",
                expected: n,
                found: chain.dof(),
            }
            .into());
        }
        if link >= chain.dof() {
            return Err(MechanicsError::LinkIndexOutOfRange {
                index: link,
                links: chain.dof(),
            }
            .into());
        }
        if !offset.iter().all(|x| x.is_finite()) {
            return Err(ControlError::InvalidParameter {
                name: "offset",
                reason: "not finite".into(),
            });
        }
        Ok(ToolOf {
            link,
            offset,
            link_from_tool: Matrix3::identity(),
            dim: PhantomData,
        })
    }

    /// The same point with the tool frame turned by `link_from_tool` in its link's frame: the
    /// orientation a pose regulator aims and [`ToolOf::rotation`] reports is then
    /// `world_from_link(q) · link_from_tool`.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] unless `link_from_tool` is a rotation (finite,
    /// orthonormal to 1e-9, determinant +1).
    ///
    /// # Example
    /// ```
    /// use covariant_control::Tool;
    /// use covariant_mechanics::{KineticMetric, sample_models::paper_arm};
    /// use nalgebra::{Matrix3, Rotation3, Vector2, Vector3};
    /// let arm = KineticMetric::<2>::new(paper_arm()).unwrap();
    /// let turn = *Rotation3::from_axis_angle(&Vector3::x_axis(), 0.5).matrix();
    /// let tool = Tool::<2, 3>::end_of_planar_arm(arm.chain()).unwrap().with_rotation(turn).unwrap();
    /// let q = Vector2::new(0.4, 0.7);
    /// let link = *Rotation3::from_axis_angle(&Vector3::z_axis(), 1.1).matrix();
    /// assert!((tool.rotation(&arm, &q).unwrap() - link * turn).norm() < 1e-15);
    /// assert!(tool.with_rotation(Matrix3::identity() * 2.0).is_err());
    /// ```
    pub fn with_rotation(&self, link_from_tool: Matrix3<f64>) -> Result<Self, ControlError> {
        let orthonormal =
            (link_from_tool.transpose() * link_from_tool - Matrix3::identity()).amax() <= 1e-9;
        if !(link_from_tool.iter().all(|x| x.is_finite())
            && orthonormal
            && link_from_tool.determinant() > 0.0)
        {
            return Err(ControlError::InvalidParameter {
                name: "link_from_tool",
                reason: format!("not a rotation matrix: {link_from_tool}"),
            });
        }
        Ok(ToolOf {
            link_from_tool,
            ..*self
        })
    }

    /// The tool frame's orientation in its link's frame (the identity unless set by
    /// [`ToolOf::with_rotation`] or [`ToolOf::at_frame`]).
    pub fn link_from_tool(&self) -> Matrix3<f64> {
        self.link_from_tool
    }

    /// The point `offset` in the frame of the chain link called `name`.
    ///
    /// # Errors
    /// [`MechanicsError::UnknownLink`] if no link has that name; otherwise as [`Tool::new`].
    pub fn at_link(chain: &Chain, name: &str, offset: Vector3<f64>) -> Result<Self, ControlError> {
        Self::new(chain, chain.link_index(name)?, offset)
    }

    /// The frame of the URDF link `name` of an imported model, in one call: a moving link, or a
    /// link merged into one by fixed joints (a tool flange, an end effector), at its composed
    /// placement, rotation included. The tool point is `offset` in that frame, and the tool's
    /// orientation is the frame's (Pinocchio's frame placement `oMf`).
    ///
    /// # Errors
    /// [`MechanicsError::UnknownLink`] if the URDF has no such link,
    /// [`ControlError::InvalidParameter`] if the frame is fixed to the base (it does not move, so
    /// it is no tool); otherwise as [`Tool::new`].
    ///
    /// # Example
    /// ```
    /// use covariant_control::Tool;
    /// use covariant_mechanics::urdf::UrdfModel;
    /// use nalgebra::Vector3;
    /// let urdf = r#"<robot name="r"><link name="base"/>
    ///   <link name="arm"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
    ///   <link name="flange"/>
    ///   <joint name="j" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>
    ///     <limit effort="1" velocity="1" lower="-3" upper="3"/></joint>
    ///   <joint name="f" type="fixed"><parent link="arm"/><child link="flange"/><origin xyz="0.5 0 0" rpy="0 0 1.5707963267948966"/></joint>
    /// </robot>"#;
    /// let model = UrdfModel::from_urdf_str(urdf).unwrap();
    /// let tool = Tool::<1, 3>::at_frame(&model, "flange", Vector3::new(0.1, 0.0, 0.0)).unwrap();
    /// // the flange is turned a quarter turn about z: its x axis is the arm's y axis
    /// assert!((tool.offset() - Vector3::new(0.5, 0.1, 0.0)).norm() < 1e-15);
    /// assert!((tool.link_from_tool() * Vector3::x() - Vector3::y()).norm() < 1e-15);
    /// assert!(Tool::<1, 3>::at_frame(&model, "base", Vector3::zeros()).is_err());
    /// assert!(Tool::<1, 3>::at_frame(&model, "nowhere", Vector3::zeros()).is_err());
    /// ```
    #[cfg(feature = "urdf")]
    pub fn at_frame(
        model: &covariant_mechanics::urdf::UrdfModel,
        name: &str,
        offset: Vector3<f64>,
    ) -> Result<Self, ControlError> {
        let (link, point) = model.locate(name, &offset)?;
        let link = link.ok_or_else(|| ControlError::InvalidParameter {
            name: "tool frame",
            reason: format!("URDF link `{name}` is fixed to the base, so it does not move"),
        })?;
        let rotation = model
            .frame(name)
            .map_or(Matrix3::identity(), |f| f.rotation);
        Self::new(&model.chain, link, point)?.with_rotation(rotation)
    }

    /// The far end of the last rod of a planar arm built by
    /// [`planar_rods`](covariant_mechanics::sample_models::planar_rods): the point at
    /// `(l_N, 0, 0)` of the last link, where `l_N` is twice the last centre-of-mass offset.
    ///
    /// # Errors
    /// As [`Tool::new`].
    pub fn end_of_planar_arm(chain: &Chain) -> Result<Self, ControlError> {
        let last = chain
            .dof()
            .checked_sub(1)
            .ok_or(ControlError::InvalidParameter {
                name: "chain",
                reason: "empty chain".into(),
            })?;
        let l = 2.0 * chain.links()[last].body.com[0];
        Self::new(chain, last, Vector3::new(l, 0.0, 0.0))
    }

    /// The link the tool is fixed to (index from the base).
    pub fn link(&self) -> usize {
        self.link
    }

    /// The tool point in the frame of its link.
    pub fn offset(&self) -> Vector3<f64> {
        self.offset
    }

    /// The same link with its offset scaled by `factor`: a tool point known with a length
    /// error, for a controller's model (see [`crate::ModelError`]).
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] unless `factor` is positive and finite.
    ///
    /// # Example
    /// ```
    /// use covariant_control::Tool;
    /// use covariant_mechanics::sample_models::paper_arm;
    /// use nalgebra::Vector3;
    /// let tool = Tool::<2, 2>::end_of_planar_arm(&paper_arm()).unwrap();
    /// assert_eq!(tool.with_offset_scaled(1.1).unwrap().offset(), Vector3::new(0.55, 0.0, 0.0));
    /// assert!(tool.with_offset_scaled(0.0).is_err());
    /// ```
    pub fn with_offset_scaled(&self, factor: f64) -> Result<Self, ControlError> {
        if !(factor.is_finite() && factor > 0.0) {
            return Err(ControlError::InvalidParameter {
                name: "tool offset factor",
                reason: format!("must be positive and finite, got {factor}"),
            });
        }
        Ok(ToolOf {
            offset: self.offset * factor,
            ..*self
        })
    }

    /// Value and Jacobian `dx_q` (D × N) from link states of `chain` already computed at `q`.
    pub fn value_and_jacobian_from(
        &self,
        chain: &Chain,
        links: &[LinkState<f64>],
    ) -> (SVector<f64, D>, ToolJacobian<Q, D>) {
        let n = Q::from_usize(links.len());
        let p = chain.point_position(links, self.link, &self.offset);
        // the 3 × N row-major Jacobian is the N × 3 column-major matrix (stack for a fixed size)
        let mut jac = OMatrix::<f64, Q, U3>::zeros_generic(n, U3);
        chain.point_jacobian(links, self.link, &self.offset, jac.as_mut_slice());
        let j = OMatrix::<f64, Const<D>, Q>::from_fn_generic(Const::<D>, n, |r, c| jac[(c, r)]);
        (SVector::from_fn(|r, _| p[r]), j)
    }

    /// The tool's first jet along `v` from link states of `chain` already computed at `q` (by
    /// [`Kinematics::with_links`] or [`KineticMetric::links`]), to share one kinematics pass
    /// with the dynamics.
    pub fn jet_from(
        &self,
        chain: &Chain,
        links: &[LinkState<f64>],
        v: &OVector<f64, Q>,
    ) -> ToolJetOf<Q, D> {
        let n = Q::from_usize(links.len());
        // 3 × N row-major scratch = N × 3 column-major (on the stack for a fixed size)
        let mut jac = OMatrix::<f64, Q, U3>::zeros_generic(n, U3);
        let mut jac_dot = OMatrix::<f64, Q, U3>::zeros_generic(n, U3);
        let x = chain.point_jacobian_rate(
            links,
            self.link,
            &self.offset,
            v.as_slice(),
            jac.as_mut_slice(),
            jac_dot.as_mut_slice(),
        );
        ToolJetOf {
            position: SVector::from_fn(|r, _| x[r]),
            jacobian: OMatrix::from_fn_generic(Const::<D>, n, |r, c| jac[(c, r)]),
            jacobian_rate: OMatrix::from_fn_generic(Const::<D>, n, |r, c| jac_dot[(c, r)]),
        }
    }

    /// `Ok` if this frame fits `model`: its link exists there.
    ///
    /// # Errors
    /// [`MechanicsError::LinkIndexOutOfRange`] otherwise.
    pub fn check_model<K: Kinematics<Dim = Q>>(&self, model: &K) -> Result<(), ControlError> {
        let links = model.chain().dof();
        if self.link >= links {
            return Err(MechanicsError::LinkIndexOutOfRange {
                index: self.link,
                links,
            }
            .into());
        }
        Ok(())
    }

    /// The tool's second jet contracted with a covector `w` of the workspace, from link states
    /// of `chain` at `q`: the position `x(q)`, the Jacobian `dx_q` (D × N) and the symmetric
    /// `N × N` matrix `Σᵢ wᵢ ∂²xᵢ/∂q∂q`, the second-derivative term of the Hessian of any
    /// `f ∘ x`: `∂²(f ∘ x) = dxᵀ ∇²f dx + Σᵢ ∂ᵢf ∂²xᵢ` with `w = ∇f(x)`.
    ///
    /// Row `a` is `wᵀ ∂ₐ(dx)`, the Jacobian rate along the unit vector `eₐ`
    /// ([`Chain::point_jacobian_rate`]): `N` analytic passes of `O(N)`, no dual numbers, the
    /// same code for both sizes. The tests check it against a second-order dual-number Hessian.
    pub fn second_jet_from(
        &self,
        chain: &Chain,
        links: &[LinkState<f64>],
        w: &SVector<f64, D>,
    ) -> (SVector<f64, D>, ToolJacobian<Q, D>, OMatrix<f64, Q, Q>) {
        let n = links.len();
        debug_assert!(self.link < n && chain.dof() == n);
        let q_dim = Q::from_usize(n);
        let mut jac = OMatrix::<f64, Q, U3>::zeros_generic(q_dim, U3);
        let mut jac_dot = OMatrix::<f64, Q, U3>::zeros_generic(q_dim, U3);
        let mut e = OVector::<f64, Q>::zeros_generic(q_dim, Const::<1>);
        let mut h = OMatrix::<f64, Q, Q>::zeros_generic(q_dim, q_dim);
        let mut x = Vector3::zeros();
        // columns past the tool's link do not move it: their rows of the Hessian are zero
        for a in 0..=self.link {
            e[a] = 1.0;
            x = chain.point_jacobian_rate(
                links,
                self.link,
                &self.offset,
                e.as_slice(),
                jac.as_mut_slice(),
                jac_dot.as_mut_slice(),
            );
            e[a] = 0.0;
            // jac_dot (N × 3 column-major) is ∂ₐ(dx) transposed: entry (b, r) = ∂ₐ∂_b x_r
            for b in 0..n {
                let mut s = 0.0;
                for r in 0..D {
                    s += w[r] * jac_dot[(b, r)];
                }
                h[(a, b)] = s;
            }
        }
        // symmetrize (the analytic rows agree to round-off)
        let h = (&h + h.transpose()) * 0.5;
        let j = OMatrix::<f64, Const<D>, Q>::from_fn_generic(Const::<D>, q_dim, |r, c| jac[(c, r)]);
        (SVector::from_fn(|r, _| x[r]), j, h)
    }

    /// `Ok` if this frame's link exists on `model` and `q` fits it.
    fn check_on<K: Kinematics<Dim = Q>>(
        &self,
        model: &K,
        q: &OVector<f64, Q>,
    ) -> Result<(), ControlError> {
        self.check_model(model)?;
        Ok(model.check_vector("q", q)?)
    }

    /// The tool position `x(q)` on `model` (any size).
    ///
    /// # Errors
    /// If `q` does not fit the model or the frame's link is not on it.
    pub fn position<K: Kinematics<Dim = Q>>(
        &self,
        model: &K,
        q: &OVector<f64, Q>,
    ) -> Result<SVector<f64, D>, ControlError> {
        self.check_on(model, q)?;
        let p = model.with_links(q, |links| {
            model.chain().point_position(links, self.link, &self.offset)
        });
        Ok(SVector::from_fn(|r, _| p[r]))
    }

    /// The tool position and Jacobian `dx_q` (D × N) on `model` (any size).
    ///
    /// # Errors
    /// As [`ToolOf::position`].
    pub fn position_and_jacobian<K: Kinematics<Dim = Q>>(
        &self,
        model: &K,
        q: &OVector<f64, Q>,
    ) -> Result<(SVector<f64, D>, ToolJacobian<Q, D>), ControlError> {
        self.check_on(model, q)?;
        Ok(model.with_links(q, |links| {
            self.value_and_jacobian_from(model.chain(), links)
        }))
    }

    /// The tool's first jet along `v` on `model` (any size): position, Jacobian and Jacobian
    /// rate `D_v(dx)`, from one forward-kinematics pass.
    ///
    /// # Errors
    /// As [`ToolOf::position`], and if `v` does not fit the model.
    pub fn jet<K: Kinematics<Dim = Q>>(
        &self,
        model: &K,
        q: &OVector<f64, Q>,
        v: &OVector<f64, Q>,
    ) -> Result<ToolJetOf<Q, D>, ControlError> {
        self.check_on(model, q)?;
        model.check_vector("v", v)?;
        Ok(model.with_links(q, |links| self.jet_from(model.chain(), links, v)))
    }

    /// The tool's frame (origin, orientation and both Jacobians, world axes) from link states of
    /// `chain` already computed at `q`.
    pub fn frame_from(&self, chain: &Chain, links: &[LinkState<f64>]) -> ToolFrameOf<Q> {
        let n = Q::from_usize(links.len());
        // 3 × N row-major scratch = N × 3 column-major (on the stack for a fixed size)
        let mut jac = OMatrix::<f64, Q, U3>::zeros_generic(n, U3);
        let mut ang = OMatrix::<f64, Q, U3>::zeros_generic(n, U3);
        chain.point_jacobian(links, self.link, &self.offset, jac.as_mut_slice());
        chain.angular_jacobian(links, self.link, ang.as_mut_slice());
        ToolFrameOf {
            position: chain.point_position(links, self.link, &self.offset),
            rotation: links[self.link].rotation * self.link_from_tool,
            jacobian: jac.transpose(),
            angular_jacobian: ang.transpose(),
        }
    }

    /// The tool's orientation `R(q)` on `model` (any size): the `world_from_link` rotation of
    /// its link times [`ToolOf::link_from_tool`].
    ///
    /// # Errors
    /// As [`ToolOf::position`].
    pub fn rotation<K: Kinematics<Dim = Q>>(
        &self,
        model: &K,
        q: &OVector<f64, Q>,
    ) -> Result<Matrix3<f64>, ControlError> {
        self.check_on(model, q)?;
        Ok(model.with_links(q, |links| links[self.link].rotation * self.link_from_tool))
    }

    /// The tool's frame on `model` (any size): origin `x(q)`, orientation `R(q)`, and the
    /// Jacobians `J_v`, `J_ω` in world axes, from one forward-kinematics pass.
    ///
    /// # Errors
    /// As [`ToolOf::position`].
    ///
    /// # Example
    /// ```
    /// use covariant_control::Tool;
    /// use covariant_mechanics::{KineticMetric, sample_models::paper_arm};
    /// use nalgebra::{Rotation3, Vector2, Vector3};
    /// let arm = KineticMetric::<2>::new(paper_arm()).unwrap();
    /// let tool = Tool::<2, 3>::end_of_planar_arm(arm.chain()).unwrap();
    /// let f = tool.frame(&arm, &Vector2::new(0.4, 0.7)).unwrap();
    /// // a planar arm's last link is turned about z by the sum of the relative angles
    /// let r = Rotation3::from_axis_angle(&Vector3::z_axis(), 1.1);
    /// assert!((f.rotation - r.matrix()).norm() < 1e-15);
    /// assert_eq!(f.angular_jacobian.row(2).iter().copied().collect::<Vec<_>>(), [1.0, 1.0]);
    /// ```
    pub fn frame<K: Kinematics<Dim = Q>>(
        &self,
        model: &K,
        q: &OVector<f64, Q>,
    ) -> Result<ToolFrameOf<Q>, ControlError> {
        self.check_on(model, q)?;
        Ok(model.with_links(q, |links| self.frame_from(model.chain(), links)))
    }
}

impl<const N: usize, const D: usize> ToolOf<Const<N>, D> {
    /// The tool map `x: M → R^D` of this frame on `model`.
    pub fn on<'a>(&'a self, model: &'a KineticMetric<N>) -> ToolMap<'a, N, D> {
        ToolMap { tool: self, model }
    }
}

/// A [`Tool`] frame evaluated on a model: the tool map `x: M → R^D`, with its Jacobian, jet and
/// singular values. Made by [`Tool::on`]; cheap to copy (two references).
#[derive(Clone, Copy, Debug)]
pub struct ToolMap<'a, const N: usize, const D: usize> {
    /// The frame.
    pub tool: &'a Tool<N, D>,
    /// The model it is evaluated on.
    pub model: &'a KineticMetric<N>,
}

impl<const N: usize, const D: usize> ToolMap<'_, N, D> {
    /// Value and Jacobian `dx_q` (D × N) by the chain's analytic point Jacobian.
    pub fn value_and_jacobian(&self, q: &SVector<f64, N>) -> (SVector<f64, D>, SMatrix<f64, D, N>) {
        self.tool
            .value_and_jacobian_from(self.model.chain(), &self.model.links(q))
    }

    /// The tool's first jet along a joint velocity: position, Jacobian and Jacobian rate
    /// `D_v(dx)`, from one forward-kinematics pass (see [`covariant_mechanics::point`]).
    ///
    /// `jacobian_rate · v` is the tool acceleration at `q'' = 0`; the second derivative of any
    /// `f ∘ x` along `v` follows from it without second-order dual numbers.
    pub fn jet(&self, q: &SVector<f64, N>, v: &SVector<f64, N>) -> ToolJet<N, D> {
        self.tool
            .jet_from(self.model.chain(), &self.model.links(q), v)
    }

    /// The singular values of `dx_q`, largest first.
    pub fn singular_values(&self, q: &SVector<f64, N>) -> SVector<f64, D> {
        let (_, j) = self.value_and_jacobian(q);
        singular_values_of::<D>(j.as_slice())
    }

    /// Yoshikawa's manipulability `sqrt(det(J Jᵀ))`, the product of the singular values (for the
    /// two-link arm `l₁ l₂ |sin(θ₂ − θ₁)|`).
    pub fn manipulability(&self, q: &SVector<f64, N>) -> f64 {
        self.singular_values(q).iter().product()
    }

    /// The rank of `dx_q`: the number of singular values above `tol` times the largest.
    pub fn rank(&self, q: &SVector<f64, N>, tol: f64) -> usize {
        rank_of(&self.singular_values(q), tol)
    }

    /// Whether `q` is a singular point (`rank dx_q < D`, relative tolerance `tol`).
    pub fn is_singular(&self, q: &SVector<f64, N>, tol: f64) -> bool {
        self.rank(q, tol) < D
    }
}

impl<const N: usize, const D: usize> SmoothMap<N, D> for ToolMap<'_, N, D> {
    fn eval<T: Real>(&self, q: &SVector<T, N>) -> SVector<T, D> {
        let links = self.model.links(q);
        let p = self
            .model
            .chain()
            .point_position(&links, self.tool.link, &self.tool.offset);
        SVector::from_fn(|r, _| p[r])
    }
}

/// The singular values of a tool Jacobian `dx_q` (D × N column-major in `j`, any `N`),
/// largest first, padded with zeros when `N < D`.
fn singular_values_of<const D: usize>(j: &[f64]) -> SVector<f64, D> {
    // SVD of J itself (not the eigenvalues of J Jᵀ, which square the condition number and
    // lose half the digits of the small singular values near a singularity)
    let svd = nalgebra::DMatrix::from_column_slice(D, j.len() / D, j).svd(false, false);
    let mut s: Vec<f64> = svd.singular_values.iter().copied().collect();
    s.resize(D, 0.0); // a chain with fewer joints than tool coordinates
    s.sort_by(|a, b| b.total_cmp(a));
    SVector::from_fn(|i, _| s[i])
}

/// The number of singular values above `tol` times the largest.
fn rank_of<const D: usize>(s: &SVector<f64, D>, tol: f64) -> usize {
    let smax = s[0];
    s.iter()
        .filter(|&&x| x > tol * smax.max(f64::MIN_POSITIVE))
        .count()
}

/// Whether a tool Jacobian has rank below `D` (relative singular-value tolerance `tol`): the
/// singular-point test of [`ToolMap::is_singular`], for any size.
pub(crate) fn is_rank_deficient<Q: Dim, const D: usize>(
    j: &OMatrix<f64, Const<D>, Q>,
    tol: f64,
) -> bool
where
    DefaultAllocator: nalgebra::allocator::Allocator<Const<D>, Q>,
{
    rank_of(&singular_values_of::<D>(j.as_slice()), tol) < D
}
