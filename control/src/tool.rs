//! The tool function `x: M → R^D` of a chain (the paper's Section 2.B) and its singularities.
//!
//! The tool is a point fixed on one link. For planar arms (`D = 2`) its first two world
//! coordinates are used; for spatial chains (`D = 3`) all three. A configuration `q` is a
//! *singular point* when `dx_q` is not onto (rank < D).

use crate::error::ControlError;
use covariant_geom::{Real, SmoothMap};
use covariant_mechanics::{Chain, KineticMetric, LinkState, MechanicsError};
use nalgebra::{SMatrix, SVector, Vector3};

/// The first jet of the tool map at `q` along a joint velocity `v`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ToolJet<const N: usize, const D: usize> {
    /// The tool position `x(q)`.
    pub position: SVector<f64, D>,
    /// The Jacobian `dx_q` (D × N).
    pub jacobian: SMatrix<f64, D, N>,
    /// Its rate along `v`, `D_v(dx) = Σₖ vₖ ∂ₖ(dx)` (D × N).
    pub jacobian_rate: SMatrix<f64, D, N>,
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
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tool<const N: usize, const D: usize> {
    link: usize,
    offset: Vector3<f64>,
}

impl<const N: usize, const D: usize> Tool<N, D> {
    /// The point `offset` (in the frame of link `link`, by index from the base) of `chain`.
    ///
    /// # Errors
    /// If the chain does not have `N` joints, `link` is out of range
    /// ([`MechanicsError::LinkIndexOutOfRange`]), the offset is not finite, or `D` is not 2 or 3.
    pub fn new(chain: &Chain, link: usize, offset: Vector3<f64>) -> Result<Self, ControlError> {
        if !(D == 2 || D == 3) {
            return Err(ControlError::InvalidParameter {
                name: "D",
                reason: format!("tool dimension must be 2 (planar) or 3, got {D}"),
            });
        }
        if chain.dof() != N {
            return Err(MechanicsError::Dimension {
                what: "chain",
                expected: N,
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
        Ok(Tool { link, offset })
    }

    /// The point `offset` in the frame of the chain link called `name`.
    ///
    /// # Errors
    /// [`MechanicsError::UnknownLink`] if no link has that name; otherwise as [`Tool::new`].
    pub fn at_link(chain: &Chain, name: &str, offset: Vector3<f64>) -> Result<Self, ControlError> {
        Tool::new(chain, chain.link_index(name)?, offset)
    }

    /// The point `offset` in the frame of the URDF link `name` of an imported model, in one call:
    /// a moving link, or a link merged into one by fixed joints (a tool flange, an end effector),
    /// at its composed placement.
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
    ///   <joint name="f" type="fixed"><parent link="arm"/><child link="flange"/><origin xyz="0.5 0 0"/></joint>
    /// </robot>"#;
    /// let model = UrdfModel::from_urdf_str(urdf).unwrap();
    /// let tool = Tool::<1, 3>::at_frame(&model, "flange", Vector3::zeros()).unwrap();
    /// assert_eq!(tool.offset(), Vector3::new(0.5, 0.0, 0.0));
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
        Tool::new(&model.chain, link, point)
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
        Tool::new(chain, last, Vector3::new(l, 0.0, 0.0))
    }

    /// The link the tool is fixed to (index from the base).
    pub fn link(&self) -> usize {
        self.link
    }

    /// The tool point in the frame of its link.
    pub fn offset(&self) -> Vector3<f64> {
        self.offset
    }

    /// The tool map `x: M → R^D` of this frame on `model`.
    pub fn on<'a>(&'a self, model: &'a KineticMetric<N>) -> ToolMap<'a, N, D> {
        ToolMap { tool: self, model }
    }

    /// Value and Jacobian `dx_q` (D × N) from link states of `chain` already computed at `q`.
    pub fn value_and_jacobian_from(
        &self,
        chain: &Chain,
        links: &[LinkState<f64>; N],
    ) -> (SVector<f64, D>, SMatrix<f64, D, N>) {
        let p = chain.point_position(links, self.link, &self.offset);
        let mut jac = [[0.0; N]; 3];
        let jac = jac.as_flattened_mut();
        chain.point_jacobian(links, self.link, &self.offset, jac);
        let j = SMatrix::<f64, D, N>::from_fn(|r, c| jac[r * N + c]);
        (SVector::from_fn(|r, _| p[r]), j)
    }

    /// The tool's first jet along `v` from link states of `chain` already computed at `q` (by
    /// [`KineticMetric::links`]), to share one kinematics pass with the dynamics.
    pub fn jet_from(
        &self,
        chain: &Chain,
        links: &[LinkState<f64>; N],
        v: &SVector<f64, N>,
    ) -> ToolJet<N, D> {
        let mut jet = ToolJet {
            position: SVector::zeros(),
            jacobian: SMatrix::zeros(),
            jacobian_rate: SMatrix::zeros(),
        };
        // 3 × N row-major scratch on the stack (`[[f64; N]; 3]` flattened)
        let mut jac = [[0.0; N]; 3];
        let mut jac_dot = [[0.0; N]; 3];
        let (jac, jac_dot) = (jac.as_flattened_mut(), jac_dot.as_flattened_mut());
        let x =
            chain.point_jacobian_rate(links, self.link, &self.offset, v.as_slice(), jac, jac_dot);
        for r in 0..D {
            jet.position[r] = x[r];
            for c in 0..N {
                jet.jacobian[(r, c)] = jac[r * N + c];
                jet.jacobian_rate[(r, c)] = jac_dot[r * N + c];
            }
        }
        jet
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
        // SVD of J itself (not the eigenvalues of J Jᵀ, which square the condition number and
        // lose half the digits of the small singular values near a singularity)
        let svd = nalgebra::DMatrix::from_column_slice(D, N, j.as_slice()).svd(false, false);
        let mut s: Vec<f64> = svd.singular_values.iter().copied().collect();
        s.resize(D, 0.0); // a chain with fewer joints than tool coordinates
        s.sort_by(|a, b| b.total_cmp(a));
        SVector::from_vec(s)
    }

    /// Yoshikawa's manipulability `sqrt(det(J Jᵀ))`, the product of the singular values (for the
    /// two-link arm `l₁ l₂ |sin(θ₂ − θ₁)|`).
    pub fn manipulability(&self, q: &SVector<f64, N>) -> f64 {
        self.singular_values(q).iter().product()
    }

    /// The rank of `dx_q`: the number of singular values above `tol` times the largest.
    pub fn rank(&self, q: &SVector<f64, N>, tol: f64) -> usize {
        let s = self.singular_values(q);
        let smax = s[0];
        s.iter()
            .filter(|&&x| x > tol * smax.max(f64::MIN_POSITIVE))
            .count()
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
