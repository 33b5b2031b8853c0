//! Serial chains of rigid bodies and their kinematics and recursive dynamics, generic over the
//! scalar so that automatic differentiation runs through every algorithm.
//!
//! All recursions work in the world frame with spatial vectors at the world origin. They read
//! joint values from slices and write into caller-provided slices, so a fixed-size caller keeps
//! everything on the stack and the run-time-sized path (the command line) uses the same code.

use crate::body::RigidBody;
use crate::error::MechanicsError;
use crate::joint::{Joint, JointKind};
use crate::spatial::{Force, Motion, SpatialInertia, axis_rotation};
use covariant_geom::Real;
use nalgebra::{Matrix3, Vector3};

/// One link of a chain: the joint that moves it and its rigid body.
#[derive(Clone, Debug, PartialEq)]
pub struct Link {
    /// Link name.
    pub name: String,
    /// The joint between the previous link (or the base) and this one.
    pub joint: Joint,
    /// The link's rigid body (inertial parameters in the link frame).
    pub body: RigidBody,
}

/// A serial chain: links `1..n` from the base, each moved by one joint.
///
/// # Example
/// ```
/// use covariant_mechanics::sample_models::paper_arm;
/// let arm = paper_arm();
/// assert_eq!(arm.dof(), 2);
/// let m = arm.mass_matrix_dyn(&[0.0, 0.0]).unwrap();
/// // stretched arm: M₁₁ = J₁ + m₁ l₁²/4 + J₂ + m₂ (l₁ + l₂/2)²
/// let j = 0.25 / 12.0;
/// assert!((m[(0, 0)] - (j + 0.0625 + j + 0.5625)).abs() < 1e-12);
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Chain {
    links: Vec<Link>,
    /// Name of the base (world) frame.
    pub base: String,
}

/// The kinematic state of one link at a configuration: its world pose, the world motion subspace
/// of its joint and its world spatial inertia.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkState<T: Real> {
    /// `world_from_link` rotation.
    pub rotation: Matrix3<T>,
    /// `world_from_link` translation (the link frame's origin in the world).
    pub position: Vector3<T>,
    /// The joint's motion subspace `S` in world coordinates at the origin.
    pub subspace: Motion<T>,
    /// The link's spatial inertia about the world origin.
    pub inertia: SpatialInertia<T>,
    /// The link's centre of mass in the world.
    pub com: Vector3<T>,
}

impl<T: Real> LinkState<T> {
    /// A zeroed state (scratch initializer).
    pub fn zero() -> Self {
        LinkState {
            rotation: Matrix3::zeros(),
            position: Vector3::zeros(),
            subspace: Motion::zero(),
            inertia: SpatialInertia::zero(),
            com: Vector3::zeros(),
        }
    }
}

#[inline]
fn lift3<T: Real>(m: &Matrix3<f64>) -> Matrix3<T> {
    m.map(T::from)
}

impl Chain {
    /// An empty chain on the base frame `base`.
    pub fn new(base: &str) -> Self {
        Chain {
            links: Vec::new(),
            base: base.into(),
        }
    }

    /// Appends a link moved by `joint`.
    pub fn push(&mut self, name: &str, joint: Joint, body: RigidBody) -> &mut Self {
        self.links.push(Link {
            name: name.into(),
            joint,
            body,
        });
        self
    }

    /// Builder form of [`Chain::push`].
    pub fn with(mut self, name: &str, joint: Joint, body: RigidBody) -> Self {
        self.push(name, joint, body);
        self
    }

    /// The number of degrees of freedom (one per link).
    pub fn dof(&self) -> usize {
        self.links.len()
    }

    /// The links, from the base.
    pub fn links(&self) -> &[Link] {
        &self.links
    }

    /// Index of the link called `name`.
    ///
    /// # Errors
    /// [`MechanicsError::UnknownLink`].
    pub fn link_index(&self, name: &str) -> Result<usize, MechanicsError> {
        self.links
            .iter()
            .position(|l| l.name == name)
            .ok_or_else(|| MechanicsError::UnknownLink(name.into()))
    }

    /// Checks that a slice has `dof` finite entries.
    ///
    /// # Errors
    /// [`MechanicsError::Dimension`] or [`MechanicsError::NonFinite`].
    pub fn check_state(&self, what: &'static str, x: &[f64]) -> Result<(), MechanicsError> {
        if x.len() != self.dof() {
            return Err(MechanicsError::Dimension {
                what,
                expected: self.dof(),
                found: x.len(),
            });
        }
        if !x.iter().all(|v| v.is_finite()) {
            return Err(MechanicsError::NonFinite { what });
        }
        Ok(())
    }

    /// Forward kinematics: fills `out[k]` with the state of link `k` at configuration `q`.
    /// `q` and `out` must have `dof` entries.
    pub fn forward_kinematics<T: Real>(&self, q: &[T], out: &mut [LinkState<T>]) {
        debug_assert_eq!(q.len(), self.dof());
        debug_assert_eq!(out.len(), self.dof());
        let mut rot = Matrix3::<T>::identity();
        let mut pos = Vector3::<T>::zeros();
        for (k, link) in self.links.iter().enumerate() {
            let j = &link.joint;
            let r_joint = rot * lift3::<T>(&j.rotation);
            let p_joint = pos + rot * j.translation.map(T::from);
            let z = r_joint * j.axis.map(T::from);
            let (r_link, p_link, s) = match j.kind {
                JointKind::Revolute => (
                    r_joint * axis_rotation(&j.axis_skew, &j.axis_skew2, q[k]),
                    p_joint,
                    Motion {
                        w: z,
                        v: p_joint.cross(&z),
                    },
                ),
                JointKind::Prismatic => (
                    r_joint,
                    p_joint + z * q[k],
                    Motion {
                        w: Vector3::zeros(),
                        v: z,
                    },
                ),
            };
            let b = &link.body;
            let com = p_link + r_link * b.com.map(T::from);
            let i_c = r_link * lift3::<T>(&b.inertia) * r_link.transpose();
            out[k] = LinkState {
                rotation: r_link,
                position: p_link,
                subspace: s,
                inertia: SpatialInertia::from_body(T::from(b.mass), &com, &i_c),
                com,
            };
            rot = r_link;
            pos = p_link;
        }
    }

    /// The mass matrix (kinetic-energy metric) by the composite-rigid-body algorithm, from link
    /// states computed by [`Chain::forward_kinematics`]. Writes the symmetric `n × n` matrix into
    /// `m` (either storage order). `composite` is scratch of `dof` entries.
    pub fn crba<T: Real>(
        &self,
        links: &[LinkState<T>],
        composite: &mut [SpatialInertia<T>],
        m: &mut [T],
    ) {
        let n = self.dof();
        debug_assert!(links.len() == n && composite.len() == n && m.len() == n * n);
        let mut acc = SpatialInertia::zero();
        for j in (0..n).rev() {
            acc = acc.add(&links[j].inertia);
            composite[j] = acc;
        }
        for j in 0..n {
            let f = composite[j].apply(&links[j].subspace);
            for i in 0..=j {
                let mij = links[i].subspace.dot(&f);
                m[i * n + j] = mij;
                m[j * n + i] = mij;
            }
        }
    }

    /// Inverse dynamics by the recursive Newton-Euler algorithm: the joint forces
    /// `τ = M(q) a + C(q, v) v + dU(q)` for uniform gravity `gravity` (world), written into `tau`.
    /// `links` from [`Chain::forward_kinematics`] at `q`; `forces` is scratch of `dof` entries.
    pub fn rnea<T: Real>(
        &self,
        links: &[LinkState<T>],
        v: &[T],
        a: Option<&[T]>,
        gravity: &Vector3<f64>,
        forces: &mut [Force<T>],
        tau: &mut [T],
    ) {
        let n = self.dof();
        debug_assert!(links.len() == n && v.len() == n && forces.len() == n && tau.len() == n);
        let mut vel = Motion::<T>::zero();
        let mut acc = Motion {
            w: Vector3::zeros(),
            v: -gravity.map(T::from),
        };
        for k in 0..n {
            let s = &links[k].subspace;
            let sv = Motion {
                w: s.w * v[k],
                v: s.v * v[k],
            };
            vel = Motion {
                w: vel.w + sv.w,
                v: vel.v + sv.v,
            };
            let mut a_k = Motion { w: acc.w, v: acc.v };
            if let Some(a) = a {
                a_k = a_k.add_scaled(s, a[k]);
            }
            let c = vel.cross(&sv);
            acc = Motion {
                w: a_k.w + c.w,
                v: a_k.v + c.v,
            };
            let inertia = &links[k].inertia;
            let h = inertia.apply(&vel);
            forces[k] = inertia.apply(&acc).add(&vel.cross_force(&h));
        }
        let mut fc = Force::<T>::zero();
        for k in (0..n).rev() {
            fc = fc.add(&forces[k]);
            tau[k] = links[k].subspace.dot(&fc);
        }
    }

    /// The potential energy of uniform gravity, `U(q) = −Σ mₖ gravity · cₖ(q)`.
    pub fn gravity_potential<T: Real>(&self, links: &[LinkState<T>], gravity: &Vector3<f64>) -> T {
        let g = gravity.map(T::from);
        let mut u = T::zero();
        for (k, l) in links.iter().enumerate() {
            u -= g.dot(&l.com) * self.links[k].body.mass;
        }
        u
    }

    /// World position of the point with coordinates `offset` in the frame of link `link`.
    pub fn point_position<T: Real>(
        &self,
        links: &[LinkState<T>],
        link: usize,
        offset: &Vector3<f64>,
    ) -> Vector3<T> {
        links[link].position + links[link].rotation * offset.map(T::from)
    }

    /// The translational Jacobian (3 × n, row-major into `jac`) of the point `offset` fixed on
    /// link `link`: column `i ≤ link` is `zᵢ × (x − pᵢ)` for a revolute joint, `zᵢ` for a
    /// prismatic one; later columns are zero.
    pub fn point_jacobian<T: Real>(
        &self,
        links: &[LinkState<T>],
        link: usize,
        offset: &Vector3<f64>,
        jac: &mut [T],
    ) {
        let n = self.dof();
        debug_assert_eq!(jac.len(), 3 * n);
        let x = self.point_position(links, link, offset);
        for i in 0..n {
            let col = if i > link {
                Vector3::zeros()
            } else {
                // S = (z, p × z): the velocity of x is ω × x + v_O = z × x + p × z = z × (x − p).
                let s = &links[i].subspace;
                s.w.cross(&x) + s.v
            };
            for r in 0..3 {
                jac[r * n + i] = col[r];
            }
        }
    }

    /// The angular velocity of link `link` in world axes: `Σ_{i ≤ link} Sᵢ.ω vᵢ`.
    pub fn angular_velocity<T: Real>(
        &self,
        links: &[LinkState<T>],
        link: usize,
        v: &[T],
    ) -> Vector3<T> {
        let mut w = Vector3::zeros();
        for i in 0..=link {
            w += links[i].subspace.w * v[i];
        }
        w
    }

    /// Mass matrix at `q` on the run-time-sized path.
    ///
    /// # Errors
    /// If `q` does not have `dof` finite entries.
    pub fn mass_matrix_dyn(&self, q: &[f64]) -> Result<nalgebra::DMatrix<f64>, MechanicsError> {
        self.check_state("q", q)?;
        let n = self.dof();
        let mut links = vec![LinkState::zero(); n];
        let mut comp = vec![SpatialInertia::zero(); n];
        let mut m = nalgebra::DMatrix::zeros(n, n);
        self.forward_kinematics(q, &mut links);
        self.crba(&links, &mut comp, m.as_mut_slice());
        Ok(m)
    }
}
