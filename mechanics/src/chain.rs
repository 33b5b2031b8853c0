//! Serial chains of rigid bodies and their kinematics and recursive dynamics, generic over the
//! scalar so that automatic differentiation runs through every algorithm.
//!
//! All recursions work in the world frame with spatial vectors at the world origin. They read
//! joint values from slices and write into caller-provided slices, so a fixed-size caller keeps
//! everything on the stack and the run-time-sized path (the command line) uses the same code.

use crate::body::RigidBody;
use crate::error::MechanicsError;
use crate::joint::{Joint, JointKind, JointLimits, JointLosses};
use crate::planar::Planar;
use crate::spatial::{Force, Motion, SpatialInertia, aligning_rotation};
use crate::workspace::{Heap, Workspace};
use covariant_geom::Real;
use nalgebra::{Matrix3, Vector3};

/// One link of a kinematic tree: the joint that moves it and its rigid body.
#[derive(Clone, Debug, PartialEq)]
pub struct Link {
    /// Link name.
    pub name: String,
    /// The joint between the previous link (or the base) and this one.
    pub joint: Joint,
    /// The link's rigid body (inertial parameters in the link frame).
    pub body: RigidBody,
}

/// A kinematic tree of rigid bodies on a fixed base, each link moved by one joint: Featherstone's
/// parent array `λ(k)` ([`Chain::parent`]) says which link (or the base) joint `k` is mounted on,
/// with `λ(k) < k`, so every recursion runs from the base in index order and back. A serial
/// chain is the tree with `λ(k) = k − 1` ([`Chain::push`]); branches are added with
/// [`Chain::push_child`] (two arms on a torso, the legs of a walking robot, the fingers of a
/// hand). The joint coordinates `q` are indexed like the links.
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
#[derive(Clone)]
pub struct Chain {
    links: Vec<Link>,
    /// Per-link constants of the recursions, derived from `links` when a link is pushed.
    consts: Vec<LinkConst>,
    /// The ancestry of every link: bit `a` of `ancestry[b]` is set when link `a` is `b` or one of
    /// its ancestors (`a ⪯ b`; derived from the parents, `b + 1` bits per row).
    ancestry: Vec<Vec<u64>>,
    /// Whether every link is mounted on the one before it (`λ(k) = k − 1`): a serial chain.
    serial: bool,
    /// The planar specialization, if the chain is serial and its motion planar (derived from
    /// `links`).
    planar: Option<Planar>,
    /// Name of the base (world) frame.
    pub base: String,
}

impl std::fmt::Debug for Chain {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Chain")
            .field("links", &self.links)
            .field("base", &self.base)
            .finish()
    }
}

impl PartialEq for Chain {
    fn eq(&self, other: &Self) -> bool {
        // `consts` and `planar` are functions of `links`.
        self.links == other.links && self.base == other.base
    }
}

/// The constant data of one link that the recursions use, precomputed in `f64` when the link is
/// pushed, so that the per-call work is only what depends on `q` (constants enter products as
/// `T * f64`, which for dual numbers is also cheaper than lifting them first).
///
/// The recursion carries, for each link, the *aligned* frame `Gₖ = world_from_linkₖ · Uₖ`, where
/// the constant rotation `Uₖ` maps `e_z` to the joint axis (`Uₖ e_z = axis`). In it the joint
/// rotation is a rotation about `z`: with `Jₖ = G₍ₖ₋₁₎ Cₖ` the aligned frame before the joint
/// moves (`Cₖ = U₍ₖ₋₁₎ᵀ R_place Uₖ`), `Gₖ = Jₖ Rz(qₖ)` costs a few products and the world joint
/// axis is simply the third column of `Jₖ`. Body data are stored in the aligned axes.
#[derive(Clone, Debug)]
struct LinkConst {
    kind: JointKind,
    /// The parent link `λ(k)` (`None`: the joint is mounted on the base).
    parent: Option<usize>,
    /// `Cₖ = U₍ₖ₋₁₎ᵀ R_place Uₖ` (`U₋₁ = 1`).
    placement: Matrix3<f64>,
    /// Origin of the joint frame in the previous link's aligned axes, `U₍ₖ₋₁₎ᵀ translation`.
    translation: Vector3<f64>,
    /// `Uₖᵀ`, to recover `world_from_link = Gₖ Uₖᵀ`.
    unalign: Matrix3<f64>,
    /// Body mass.
    mass: f64,
    /// Total mass of this link and its descendants: the composite mass of its subtree (filled in
    /// as links are pushed).
    subtree_mass: f64,
    /// Centre of mass in the link's aligned axes, `Uₖᵀ com`.
    com: Vector3<f64>,
    /// Inertia tensor about the centre of mass in the aligned axes, `Uₖᵀ I Uₖ`, whose x-y
    /// block is diagonal (`Uₖ` is chosen so, see [`LinkConst::new`]).
    inertia: Matrix3<f64>,
    /// Its lower Cholesky factor `L` (`L Lᵀ = Uₖᵀ I Uₖ`), if the tensor is positive definite
    /// (as [`RigidBody::new`] ensures): `G I Gᵀ = (G L)(G L)ᵀ` is then cheaper to form.
    inertia_factor: Option<Matrix3<f64>>,
}

/// The lower Cholesky factor of a symmetric positive-definite `3 × 3` matrix, or `None`.
fn cholesky3(a: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let mut l = Matrix3::zeros();
    for j in 0..3 {
        let mut d = a[(j, j)];
        for k in 0..j {
            d -= l[(j, k)] * l[(j, k)];
        }
        if !(d > 0.0 && d.is_finite()) {
            return None;
        }
        let ljj = d.sqrt();
        l[(j, j)] = ljj;
        for i in (j + 1)..3 {
            let mut s = a[(i, j)];
            for k in 0..j {
                s -= l[(i, k)] * l[(j, k)];
            }
            l[(i, j)] = s / ljj;
        }
    }
    Some(l)
}

/// The kinematic quantities of one link that the recursions carry and use.
#[derive(Clone, Copy)]
struct Kinematics<T: Real> {
    /// The aligned frame `Gₖ = world_from_linkₖ Uₖ`.
    aligned: Matrix3<T>,
    /// The link frame's origin in the world.
    position: Vector3<T>,
    /// The joint's motion subspace (world, at the origin).
    subspace: Motion<T>,
    /// The link's spatial inertia about the world origin, without its (constant) mass.
    inertia: Inertia<T>,
    /// The link's centre of mass in the world.
    com: Vector3<T>,
    /// The rotational inertia about the centre of mass in world axes, upper triangle
    /// `(0,0), (0,1), (0,2), (1,1), (1,2), (2,2)`.
    central: [T; 6],
}

impl LinkConst {
    /// The constants of a link mounted on `parent`, whose aligning rotation is `prev_align`
    /// (`U_λ`, the identity at the base).
    fn new(
        parent: Option<usize>,
        prev_align: &Matrix3<f64>,
        joint: &Joint,
        body: &RigidBody,
    ) -> Self {
        // The aligning rotation is free up to a rotation about the axis: choose it so that the
        // inertia tensor's x-y block is diagonal, which makes its Cholesky factor sparser.
        let u0 = aligning_rotation(&joint.axis);
        let i0 = u0.transpose() * body.inertia * u0;
        let phi = 0.5 * (i0[(0, 1)] + i0[(1, 0)]).atan2(i0[(0, 0)] - i0[(1, 1)]);
        let (s, c) = phi.sin_cos();
        let u = u0 * Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
        let ut = u.transpose();
        let mut inertia = ut * body.inertia * u;
        inertia = (inertia + inertia.transpose()) * 0.5;
        // (0, 1) is zero up to rounding.
        inertia[(0, 1)] = 0.0;
        inertia[(1, 0)] = 0.0;
        LinkConst {
            kind: joint.kind,
            parent,
            placement: prev_align.transpose() * joint.rotation * u,
            translation: prev_align.transpose() * joint.translation,
            unalign: ut,
            mass: body.mass,
            subtree_mass: body.mass,
            com: ut * body.com,
            inertia,
            inertia_factor: cholesky3(&inertia),
        }
    }

    /// `Uₖ`.
    fn align(&self) -> Matrix3<f64> {
        self.unalign.transpose()
    }

    /// `(sin q, cos q)` for a revolute joint (what [`LinkConst::kinematics`] takes), anything
    /// for a prismatic one.
    #[inline(always)]
    fn sin_cos<T: Real>(&self, q: T) -> (T, T) {
        match self.kind {
            JointKind::Revolute => q.sin_cos(),
            JointKind::Prismatic => (T::zero(), T::one()),
        }
    }

    /// The kinematics of this link from its parent's aligned frame and position `(g, pos)`
    /// at joint value `q` with `sc = self.sin_cos(q)`; `None` for a joint on the base (the
    /// world frame itself, `g = 1`, `pos = 0`), which skips the products with the identity.
    #[inline(always)]
    fn kinematics<T: Real>(
        &self,
        parent: Option<(&Matrix3<T>, &Vector3<T>)>,
        q: T,
        sc: (T, T),
    ) -> Kinematics<T> {
        let (j, p_joint) = match parent {
            None => (self.placement.map(T::from), self.translation.map(T::from)),
            Some((g, pos)) => (
                mul_mc(g, &self.placement),
                pos + mul_vc(g, &self.translation),
            ),
        };
        let z = Vector3::new(j[(0, 2)], j[(1, 2)], j[(2, 2)]);
        let (aligned, position, subspace) = match self.kind {
            JointKind::Revolute => {
                // G = J Rz(q): the first two columns rotate, the axis column stays.
                let (s, c) = sc;
                let x = Vector3::new(j[(0, 0)], j[(1, 0)], j[(2, 0)]);
                let y = Vector3::new(j[(0, 1)], j[(1, 1)], j[(2, 1)]);
                let g = Matrix3::from_columns(&[x * c + y * s, y * c - x * s, z]);
                let v = p_joint.cross(&z);
                (g, p_joint, Motion { w: z, v })
            }
            JointKind::Prismatic => (
                j,
                p_joint + z * q,
                Motion {
                    w: Vector3::zeros(),
                    v: z,
                },
            ),
        };
        // Spatial inertia about the world origin: I_O = G I' Gᵀ + m (|c|² 1 − c cᵀ), h = m c,
        // assembled on the upper triangle and mirrored.
        let com = position + mul_vc(&aligned, &self.com);
        let h = com.map(|x| x * self.mass);
        let hc = h.dot(&com);
        let g = &aligned;
        // The upper triangle of G I' Gᵀ, entries (0,0), (0,1), (0,2), (1,1), (1,2), (2,2).
        let rot = match &self.inertia_factor {
            Some(l) => {
                // B = G L (L lower triangular), G I' Gᵀ = B Bᵀ.
                // L₁₀ = 0: the x-y block of the aligned inertia is diagonal.
                let b0 = Vector3::from_fn(|r, _| g[(r, 0)] * l[(0, 0)] + g[(r, 2)] * l[(2, 0)]);
                let b1 = Vector3::from_fn(|r, _| g[(r, 1)] * l[(1, 1)] + g[(r, 2)] * l[(2, 1)]);
                let b2 = Vector3::from_fn(|r, _| g[(r, 2)] * l[(2, 2)]);
                let e = |r: usize, c: usize| b0[r] * b0[c] + b1[r] * b1[c] + b2[r] * b2[c];
                [e(0, 0), e(0, 1), e(0, 2), e(1, 1), e(1, 2), e(2, 2)]
            }
            None => {
                let a = mul_mc(g, &self.inertia);
                let e = |r: usize, c: usize| {
                    a[(r, 0)] * g[(c, 0)] + a[(r, 1)] * g[(c, 1)] + a[(r, 2)] * g[(c, 2)]
                };
                [e(0, 0), e(0, 1), e(0, 2), e(1, 1), e(1, 2), e(2, 2)]
            }
        };
        let i00 = rot[0] - h[0] * com[0] + hc;
        let i01 = rot[1] - h[0] * com[1];
        let i02 = rot[2] - h[0] * com[2];
        let i11 = rot[3] - h[1] * com[1] + hc;
        let i12 = rot[4] - h[1] * com[2];
        let i22 = rot[5] - h[2] * com[2] + hc;
        Kinematics {
            aligned,
            position,
            subspace,
            inertia: Inertia {
                h,
                i: [i00, i01, i02, i11, i12, i22],
            },
            com,
            central: rot,
        }
    }
}

/// A spatial inertia about the world origin without its mass, which the recursions take from
/// the constants (a link's mass, or a composite's [`LinkConst::subtree_mass`]): first moment
/// `h = m c` and the upper triangle `(0,0), (0,1), (0,2), (1,1), (1,2), (2,2)` of the
/// rotational inertia `I_O`.
#[derive(Clone, Copy)]
struct Inertia<T: Real> {
    h: Vector3<T>,
    i: [T; 6],
}

impl<T: Real> Inertia<T> {
    #[inline(always)]
    fn zero() -> Self {
        let z = T::zero();
        Inertia {
            h: Vector3::new(z, z, z),
            i: [z; 6],
        }
    }

    #[inline(always)]
    fn add(&self, o: &Inertia<T>) -> Inertia<T> {
        let (a, b) = (&self.i, &o.i);
        Inertia {
            h: self.h + o.h,
            i: [
                a[0] + b[0],
                a[1] + b[1],
                a[2] + b[2],
                a[3] + b[3],
                a[4] + b[4],
                a[5] + b[5],
            ],
        }
    }

    /// The momentum `I x` for the inertia with mass `m`.
    #[inline(always)]
    fn apply(&self, m: f64, x: &Motion<T>) -> Force<T> {
        let (i, w) = (&self.i, &x.w);
        let iw = Vector3::new(
            i[0] * w[0] + i[1] * w[1] + i[2] * w[2],
            i[1] * w[0] + i[3] * w[1] + i[4] * w[2],
            i[2] * w[0] + i[4] * w[1] + i[5] * w[2],
        );
        Force {
            n: iw + self.h.cross(&x.v),
            f: x.v.map(|x| x * m) - self.h.cross(w),
        }
    }

    /// The full spatial inertia with mass `m`.
    #[inline(always)]
    fn spatial(&self, m: f64) -> SpatialInertia<T> {
        let i = &self.i;
        SpatialInertia {
            m: T::from(m),
            h: self.h,
            i: Matrix3::new(i[0], i[1], i[2], i[1], i[3], i[4], i[2], i[4], i[5]),
        }
    }
}

/// Column (and row) `j` of the mass matrix from the composite inertia `composite` of the subtree
/// of link `j` (mass `mass`): `Mᵢⱼ = Mⱼᵢ = Sᵢ · (Iᶜⱼ Sⱼ)` for every `i ⪯ j` (`j` and its
/// ancestors), with `n = sub.len()`. The other entries of the column are zero and not written.
#[inline(always)]
fn crba_column<T: Real>(
    chain: &Chain,
    composite: &Inertia<T>,
    mass: f64,
    j: usize,
    sub: &[Motion<T>],
    m: &mut [T],
) {
    let n = sub.len();
    let f = composite.apply(mass, &sub[j]);
    chain.each_support(j, |i| {
        let mij = sub[i].dot(&f);
        m[i * n + j] = mij;
        m[j * n + i] = mij;
    });
}

/// `sc[k] = consts[k].sin_cos(q[k])` for every link.
#[inline(always)]
fn sines_cosines<T: Real>(consts: &[LinkConst], q: &[T], sc: &mut [(T, T)]) {
    for ((x, c), &qk) in sc.iter_mut().zip(consts).zip(q) {
        *x = c.sin_cos(qk);
    }
}

/// `a b` for a scalar matrix `a` and a constant `b`.
#[inline(always)]
fn mul_mc<T: Real>(a: &Matrix3<T>, b: &Matrix3<f64>) -> Matrix3<T> {
    Matrix3::from_fn(|i, j| a[(i, 0)] * b[(0, j)] + a[(i, 1)] * b[(1, j)] + a[(i, 2)] * b[(2, j)])
}

/// `a v` for a scalar matrix `a` and a constant `v`.
#[inline(always)]
fn mul_vc<T: Real>(a: &Matrix3<T>, v: &Vector3<f64>) -> Vector3<T> {
    Vector3::from_fn(|i, _| a[(i, 0)] * v[0] + a[(i, 1)] * v[1] + a[(i, 2)] * v[2])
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
    /// The aligned frame `Gₖ = world_from_linkₖ Uₖ` (see `LinkConst`), which the link's children
    /// start from.
    aligned: Matrix3<T>,
}

impl<T: Real> LinkState<T> {
    /// A zeroed state (scratch initializer).
    #[inline(always)]
    pub fn zero() -> Self {
        LinkState {
            rotation: Matrix3::zeros(),
            position: Vector3::zeros(),
            subspace: Motion::zero(),
            inertia: SpatialInertia::zero(),
            com: Vector3::zeros(),
            aligned: Matrix3::zeros(),
        }
    }
}

/// The base acceleration of the Newton-Euler recursion: `−gravity` (gravity as a fictitious
/// upward acceleration of the base).
#[inline(always)]
fn gravity_acceleration<T: Real>(gravity: &Vector3<f64>) -> Motion<T> {
    Motion {
        w: Vector3::zeros(),
        v: -gravity.map(T::from),
    }
}

/// One forward step of the Newton-Euler recursion for a link with kinematics `kin` (subspace
/// `S`, centre of mass `c`, central rotational inertia `I_c` in world axes) and mass `mass`, at
/// joint velocity `qd` and acceleration `qdd` (`None` for zero): updates the link velocity
/// `vel = v_λ + S q̇` and acceleration `acc = a_λ + v × S q̇ + S q̈` from the parent's and
/// returns the link's net force `I a + v ×* I v`, computed about the centre of mass (cheaper
/// than applying the spatial inertia at the origin twice):
/// `f = m a_c`, `n_O = I_c α + ω × I_c ω + c × f`, with `a_c = a_O + α × c + ω × (v_O + ω × c)`
/// the classical acceleration of the centre of mass. `base` (the parent is the fixed world, at
/// rest) skips the velocity product `v × S q̇`, which is then exactly zero.
#[inline(always)]
fn rnea_step<T: Real>(
    kin: &Kinematics<T>,
    mass: f64,
    qd: T,
    qdd: Option<T>,
    base: bool,
    vel: &mut Motion<T>,
    acc: &mut Motion<T>,
) -> Force<T> {
    let s = &kin.subspace;
    let sv = Motion {
        w: s.w * qd,
        v: s.v * qd,
    };
    if base {
        *vel = sv;
    } else {
        *vel = Motion {
            w: vel.w + sv.w,
            v: vel.v + sv.v,
        };
        let c = vel.cross(&sv);
        *acc = Motion {
            w: acc.w + c.w,
            v: acc.v + c.v,
        };
    }
    if let Some(qdd) = qdd {
        *acc = acc.add_scaled(s, qdd);
    }
    let (w, alpha, c) = (&vel.w, &acc.w, &kin.com);
    let v_c = vel.v + w.cross(c);
    let a_c = acc.v + alpha.cross(c) + w.cross(&v_c);
    let f = a_c.map(|x| x * mass);
    let i = &kin.central;
    let ic = |x: &Vector3<T>| {
        Vector3::new(
            i[0] * x[0] + i[1] * x[1] + i[2] * x[2],
            i[1] * x[0] + i[3] * x[1] + i[4] * x[2],
            i[2] * x[0] + i[4] * x[1] + i[5] * x[2],
        )
    };
    let n = ic(alpha) + w.cross(&ic(w)) + c.cross(&f);
    Force { n, f }
}

/// Factors by which [`Chain::scaled`] multiplies a chain's inertial and geometric parameters:
/// the controller's model of a robot whose masses, inertias and lengths are known with errors.
///
/// `mass` multiplies every body mass, `inertia` every inertia tensor about its centre of mass,
/// `length` every joint placement (`translation`) and centre-of-mass offset. A geometrically
/// similar model of the same density has `inertia = mass · length²`; the factors are independent
/// so that each error can be studied alone.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ChainScale {
    /// Factor on the masses.
    pub mass: f64,
    /// Factor on the inertia tensors about the centres of mass.
    pub inertia: f64,
    /// Factor on the lengths: joint placements and centre-of-mass offsets.
    pub length: f64,
}

impl ChainScale {
    /// All factors 1: the exact model.
    pub const EXACT: ChainScale = ChainScale {
        mass: 1.0,
        inertia: 1.0,
        length: 1.0,
    };
}

impl Default for ChainScale {
    fn default() -> Self {
        ChainScale::EXACT
    }
}

impl Chain {
    /// An empty chain on the base frame `base`.
    pub fn new(base: &str) -> Self {
        Chain {
            links: Vec::new(),
            consts: Vec::new(),
            ancestry: Vec::new(),
            serial: true,
            planar: None,
            base: base.into(),
        }
    }

    /// Appends a link moved by `joint`, mounted on the last link (on the base for the first):
    /// a serial chain.
    pub fn push(&mut self, name: &str, joint: Joint, body: RigidBody) -> &mut Self {
        let parent = self.links.len().checked_sub(1);
        self.attach(parent, name, joint, body)
    }

    /// Appends a link moved by `joint`, mounted on link `parent` (by index, `None` for the
    /// base): a branch of a kinematic tree. The new link's index is the old [`Chain::dof`], so
    /// every parent comes before its children, as the recursions need.
    ///
    /// # Errors
    /// [`MechanicsError::LinkIndexOutOfRange`] if `parent` is not an existing link.
    ///
    /// # Example
    /// ```
    /// use covariant_mechanics::{sample_models::paper_arm, Chain};
    /// // two copies of the paper's arm on one base: a tree with two branches
    /// let arm = paper_arm();
    /// let mut tree = Chain::new("base");
    /// for l in arm.links() {
    ///     tree.push(&format!("a_{}", l.name), l.joint.clone(), l.body.clone());
    /// }
    /// tree.push_child(None, "b_1", arm.links()[0].joint.clone(), arm.links()[0].body.clone()).unwrap();
    /// tree.push_child(Some(2), "b_2", arm.links()[1].joint.clone(), arm.links()[1].body.clone()).unwrap();
    /// assert_eq!(tree.parents(), vec![None, Some(0), None, Some(2)]);
    /// // the branches do not couple: M is block diagonal, each block the arm's own
    /// let m = tree.mass_matrix_dyn(&[0.3, 0.5, 0.3, 0.5]).unwrap();
    /// let a = arm.mass_matrix_dyn(&[0.3, 0.5]).unwrap();
    /// assert_eq!(m[(0, 2)], 0.0);
    /// assert!((m.view((2, 2), (2, 2)) - &a).amax() < 1e-15);
    /// assert!(tree.push_child(Some(9), "c", arm.links()[0].joint.clone(), arm.links()[0].body.clone()).is_err());
    /// ```
    pub fn push_child(
        &mut self,
        parent: Option<usize>,
        name: &str,
        joint: Joint,
        body: RigidBody,
    ) -> Result<&mut Self, MechanicsError> {
        if let Some(p) = parent
            && p >= self.links.len()
        {
            return Err(MechanicsError::LinkIndexOutOfRange {
                index: p,
                links: self.links.len(),
            });
        }
        Ok(self.attach(parent, name, joint, body))
    }

    /// Builder form of [`Chain::push_child`].
    ///
    /// # Errors
    /// As [`Chain::push_child`].
    pub fn with_child(
        mut self,
        parent: Option<usize>,
        name: &str,
        joint: Joint,
        body: RigidBody,
    ) -> Result<Self, MechanicsError> {
        self.push_child(parent, name, joint, body)?;
        Ok(self)
    }

    /// [`Chain::push_child`] with a checked parent.
    fn attach(
        &mut self,
        parent: Option<usize>,
        name: &str,
        joint: Joint,
        body: RigidBody,
    ) -> &mut Self {
        let k = self.links.len();
        let prev_align = parent.map_or_else(Matrix3::identity, |p| self.consts[p].align());
        let mut a = parent;
        while let Some(p) = a {
            self.consts[p].subtree_mass += body.mass;
            a = self.consts[p].parent;
        }
        let mut row = parent.map_or_else(Vec::new, |p| self.ancestry[p].clone());
        row.resize(k / 64 + 1, 0);
        row[k / 64] |= 1 << (k % 64);
        self.ancestry.push(row);
        self.serial &= parent == k.checked_sub(1);
        self.consts
            .push(LinkConst::new(parent, &prev_align, &joint, &body));
        self.links.push(Link {
            name: name.into(),
            joint,
            body,
        });
        self.planar = if self.serial {
            Planar::detect(self.links.iter().map(|l| (&l.joint, &l.body)))
        } else {
            None
        };
        self
    }

    /// The parent `λ(k)` of link `k` (`None` for a link mounted on the base, or an index past
    /// the end).
    pub fn parent(&self, k: usize) -> Option<usize> {
        self.consts.get(k).and_then(|c| c.parent)
    }

    /// Featherstone's parent array: `λ(k)` for every link, `None` for the base.
    pub fn parents(&self) -> Vec<Option<usize>> {
        self.consts.iter().map(|c| c.parent).collect()
    }

    /// Whether link `a` is link `b` or one of its ancestors (`a ⪯ b`: joint `a` moves link
    /// `b`). Out-of-range indices are never related.
    #[inline]
    pub fn supports(&self, a: usize, b: usize) -> bool {
        let n = self.ancestry.len();
        if self.serial {
            return a <= b && b < n;
        }
        a <= b && b < n && (self.ancestry[b][a / 64] >> (a % 64)) & 1 == 1
    }

    /// Whether every link is mounted on the one before it (`λ(k) = k − 1`): a serial chain.
    pub fn is_serial(&self) -> bool {
        self.serial
    }

    /// Calls `f(i)` for link `j` and each of its ancestors (every `i ⪯ j`): `0..=j` in a serial
    /// chain, the path to the base in a tree.
    #[inline(always)]
    pub(crate) fn each_support(&self, j: usize, mut f: impl FnMut(usize)) {
        if self.serial {
            (0..=j).for_each(f);
        } else {
            let mut i = Some(j);
            while let Some(a) = i {
                f(a);
                i = self.consts[a].parent;
            }
        }
    }

    /// The chain with its parameters scaled by `scale` (see [`ChainScale`]); joint kinds, axes,
    /// rotations, limits and losses are kept. This is how a controller's model with parameter
    /// errors is built from the true chain.
    ///
    /// # Errors
    /// [`MechanicsError::InvalidScale`] for a factor that is not positive and finite.
    ///
    /// # Example
    /// ```
    /// use covariant_mechanics::{ChainScale, sample_models::{paper_arm, planar_rods}};
    /// // Rods of mass m l and inertia m l²/12: scaling masses by 1.2 and lengths by 0.9 (so
    /// // inertias by 1.2 · 0.81) gives the arm built with those masses and lengths.
    /// let scale = ChainScale { mass: 1.2, inertia: 1.2 * 0.81, length: 0.9 };
    /// let model = paper_arm().scaled(&scale).unwrap();
    /// let want = planar_rods(&[1.2, 1.2], &[0.45, 0.45]).unwrap();
    /// let (a, b) = (model.mass_matrix_dyn(&[0.3, 1.0]).unwrap(), want.mass_matrix_dyn(&[0.3, 1.0]).unwrap());
    /// assert!((a - b).amax() < 1e-12);
    /// assert!(paper_arm().scaled(&ChainScale { mass: 0.0, ..ChainScale::EXACT }).is_err());
    /// ```
    pub fn scaled(&self, scale: &ChainScale) -> Result<Chain, MechanicsError> {
        for (what, factor) in [
            ("mass", scale.mass),
            ("inertia", scale.inertia),
            ("length", scale.length),
        ] {
            if !(factor.is_finite() && factor > 0.0) {
                return Err(MechanicsError::InvalidScale { what, factor });
            }
        }
        let mut out = Chain::new(&self.base);
        for (link, c) in self.links.iter().zip(&self.consts) {
            let mut joint = link.joint.clone();
            joint.translation *= scale.length;
            let b = &link.body;
            let body = RigidBody::new(
                &link.name,
                b.mass * scale.mass,
                b.com * scale.length,
                b.inertia * scale.inertia,
            )?;
            out.attach(c.parent, &link.name, joint, body);
        }
        Ok(out)
    }

    /// Sets the limits of joint `joint` (by index from the base).
    ///
    /// # Errors
    /// [`MechanicsError::LinkIndexOutOfRange`] for an index past the end.
    pub fn set_limits(&mut self, joint: usize, limits: JointLimits) -> Result<(), MechanicsError> {
        self.joint_mut(joint)?.limits = limits;
        Ok(())
    }

    /// Sets the losses (damping, friction) of joint `joint` (by index from the base).
    ///
    /// # Errors
    /// [`MechanicsError::LinkIndexOutOfRange`] for an index past the end.
    pub fn set_losses(&mut self, joint: usize, losses: JointLosses) -> Result<(), MechanicsError> {
        self.joint_mut(joint)?.losses = losses;
        Ok(())
    }

    fn joint_mut(&mut self, joint: usize) -> Result<&mut Joint, MechanicsError> {
        let links = self.links.len();
        self.links
            .get_mut(joint)
            .map(|l| &mut l.joint)
            .ok_or(MechanicsError::LinkIndexOutOfRange {
                index: joint,
                links,
            })
    }

    /// Whether some joint has damping or friction.
    pub fn has_losses(&self) -> bool {
        self.links.iter().any(|l| !l.joint.losses.is_none())
    }

    /// The joint loss torques `τ_loss,i = −bᵢ vᵢ − fᵢ tanh(vᵢ / εᵢ)` ([`JointLosses::torque`])
    /// at joint velocity `v`, written into `tau` (both of `dof` entries). Returns the power they
    /// dissipate, `−τ_loss · v ≥ 0`.
    pub fn loss_torque(&self, v: &[f64], tau: &mut [f64]) -> f64 {
        debug_assert!(v.len() == self.dof() && tau.len() == self.dof());
        let mut power = 0.0;
        for ((l, &vi), ti) in self.links.iter().zip(v).zip(tau.iter_mut()) {
            *ti = l.joint.losses.torque(vi);
            power -= *ti * vi;
        }
        power
    }

    /// Whether the chain is serial and its motion planar (every revolute axis parallel to one
    /// world direction, every prismatic axis perpendicular to it, at least one revolute joint):
    /// its mass matrix and bias forces then run the cheaper planar recursions. (A planar tree
    /// runs the 3-D ones.)
    pub fn is_planar(&self) -> bool {
        self.planar.is_some()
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
            .ok_or_else(|| MechanicsError::UnknownLink {
                name: name.into(),
                known: self.links.iter().map(|l| l.name.clone()).collect(),
            })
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
        let n = self.consts.len().min(q.len()).min(out.len());
        for (k, (c, &qk)) in self.consts[..n].iter().zip(q).enumerate() {
            let (done, rest) = out.split_at_mut(k);
            let parent = c.parent.map(|p| (&done[p].aligned, &done[p].position));
            let kin = c.kinematics(parent, qk, c.sin_cos(qk));
            rest[0] = LinkState {
                rotation: mul_mc(&kin.aligned, &c.unalign),
                position: kin.position,
                subspace: kin.subspace,
                inertia: kin.inertia.spatial(c.mass),
                com: kin.com,
                aligned: kin.aligned,
            };
        }
    }

    /// The mass matrix (kinetic-energy metric) `M(q)` by the composite-rigid-body algorithm,
    /// written into `m` (`n × n`, symmetric, so either storage order), with the per-link
    /// scratch of the workspace `W` ([`Stack<N>`](crate::workspace::Stack) for a size fixed at
    /// compile time, [`Heap`] at run time). The one mass-matrix kernel of
    /// both sizes: the planar recursions for a planar chain ([`Chain::is_planar`]), the 3-D ones
    /// otherwise. Generic over the scalar, so dual numbers give derivatives of `M`.
    /// Unchecked: `q` must have `dof` entries and `m` `dof²` (see [`Chain::mass_matrix_dyn`] for
    /// a validated call).
    ///
    /// # Example
    /// ```
    /// use covariant_mechanics::{sample_models::paper_arm, workspace::Stack};
    /// let mut m = [0.0; 4];
    /// paper_arm().mass_matrix_in::<Stack<2>, f64>(&[0.0, 0.0], &mut m);
    /// // stretched rod arm: M₂₂ = J₂ + m₂ (l₂/2)²
    /// assert!((m[3] - (0.25 / 12.0 + 0.0625)).abs() < 1e-14);
    /// ```
    #[inline]
    pub fn mass_matrix_in<W: Workspace, T: Real>(&self, q: &[T], m: &mut [T]) {
        match &self.planar {
            Some(p) => p.mass_matrix::<W, T>(q, m),
            None => self.mass_matrix_spatial::<W, T>(q, m),
        }
    }

    /// [`Chain::mass_matrix_in`] by the 3-D recursions, whether or not the chain is planar.
    #[inline]
    pub(crate) fn mass_matrix_spatial<W: Workspace, T: Real>(&self, q: &[T], m: &mut [T]) {
        let n = W::len(self.dof());
        debug_assert!(m.len() == n * n);
        let m = &mut m[..n * n];
        let (mut sub, mut inertia) = (W::buf(n, Motion::zero()), W::buf(n, Inertia::zero()));
        let (sub, inertia) = (&mut sub.as_mut()[..n], &mut inertia.as_mut()[..n]);
        self.kinematics_pass::<W, T>(q, sub, inertia, |_, _| {});
        if !self.serial {
            m.fill(T::zero());
        }
        // `inertia[j]` becomes the composite inertia of the subtree of `j` (its children, of
        // larger index, have been added to it) before it is added to its parent's.
        for j in (0..n).rev() {
            let composite = inertia[j];
            crba_column(self, &composite, self.consts[j].subtree_mass, j, sub, m);
            if let Some(p) = self.consts[j].parent {
                inertia[p] = inertia[p].add(&composite);
            }
        }
    }

    /// The forward kinematics pass of the 3-D recursions on the scratch of `W`: calls
    /// `each(k, kinematics of link k)` from the base and writes the joints' motion subspaces
    /// into `sub` and the links' inertias (about the world origin, without their masses) into
    /// `inertia`.
    #[inline(always)]
    fn kinematics_pass<W: Workspace, T: Real>(
        &self,
        q: &[T],
        sub: &mut [Motion<T>],
        inertia: &mut [Inertia<T>],
        mut each: impl FnMut(usize, &Kinematics<T>),
    ) {
        let n = W::len(self.dof());
        debug_assert!(self.consts.len() == n && q.len() == n);
        let (sub, inertia) = (&mut sub[..n], &mut inertia[..n]);
        let (consts, q) = (&self.consts[..n], &q[..n]);
        // The (opaque) sine and cosine calls first, so that the recursion keeps its registers.
        let mut sc = W::buf(n, (T::zero(), T::one()));
        let sc = &mut sc.as_mut()[..n];
        sines_cosines(consts, q, sc);
        if self.serial {
            // The parent is the link just done: keep its frame in registers.
            let (mut g, mut pos) = (Matrix3::<T>::identity(), Vector3::<T>::zeros());
            for k in 0..n {
                let parent = (k > 0).then_some((&g, &pos));
                let state = consts[k].kinematics(parent, q[k], sc[k]);
                (g, pos) = (state.aligned, state.position);
                each(k, &state);
                sub[k] = state.subspace;
                inertia[k] = state.inertia;
            }
        } else {
            let mut frames = W::buf(n, (Matrix3::<T>::zeros(), Vector3::<T>::zeros()));
            let frames = &mut frames.as_mut()[..n];
            for k in 0..n {
                let parent = consts[k].parent.map(|p| (&frames[p].0, &frames[p].1));
                let state = consts[k].kinematics(parent, q[k], sc[k]);
                frames[k] = (state.aligned, state.position);
                each(k, &state);
                sub[k] = state.subspace;
                inertia[k] = state.inertia;
            }
        }
    }

    /// Inverse dynamics by the recursive Newton-Euler algorithm, optionally fused with the
    /// composite-rigid-body mass matrix: writes `τ = M(q) a + C(q, v) v + dU(q)` for uniform
    /// gravity `gravity` (world) into `tau` (`a = None` for zero acceleration: the bias torque
    /// `C(q, v) v + dU(q)`; zero `v` and `a` give the gravity torque, zero `gravity` and `a` the
    /// Coriolis and centrifugal torque) and, if `m` is given, `M(q)` into it, from one
    /// kinematics pass. The one Newton-Euler and bias kernel of both sizes, over the scratch of
    /// the workspace `W` as [`Chain::mass_matrix_in`]; the planar recursions for a planar chain
    /// (to rounding the same numbers: the forces out of the plane do no work on any joint).
    /// Unchecked: `q`, `v`, `a` and `tau` must have `dof` entries and `m` `dof²`.
    ///
    /// # Example
    /// ```
    /// use covariant_mechanics::{sample_models::random_spatial, workspace::Heap};
    /// use nalgebra::{DMatrix, DVector, Vector3};
    /// let chain = random_spatial(4, 3);
    /// let (q, v, a) = ([0.1, -0.5, 0.8, 0.3], [0.4, 0.2, -0.3, 1.0], [1.0, -2.0, 0.5, 0.0]);
    /// let g = Vector3::new(0.0, 0.0, -9.81);
    /// let (mut m, mut bias, mut tau) = (DMatrix::zeros(4, 4), DVector::zeros(4), DVector::zeros(4));
    /// chain.dynamics_in::<Heap, f64>(&q, &v, None, &g, Some(m.as_mut_slice()), bias.as_mut_slice());
    /// chain.dynamics_in::<Heap, f64>(&q, &v, Some(&a), &g, None, tau.as_mut_slice());
    /// // τ = M a + (C v + g)
    /// assert!((tau - (&m * DVector::from_row_slice(&a) + bias)).amax() < 1e-12);
    /// ```
    #[inline(always)]
    pub fn dynamics_in<W: Workspace, T: Real>(
        &self,
        q: &[T],
        v: &[T],
        a: Option<&[T]>,
        gravity: &Vector3<f64>,
        m: Option<&mut [T]>,
        tau: &mut [T],
    ) {
        match &self.planar {
            Some(p) => p.dynamics::<W, T>(q, v, a, gravity, m, tau),
            None => self.dynamics_spatial::<W, T>(q, v, a, gravity, m, tau),
        }
    }

    /// [`Chain::dynamics_in`] by the 3-D recursions, whether or not the chain is planar.
    #[inline(always)]
    pub(crate) fn dynamics_spatial<W: Workspace, T: Real>(
        &self,
        q: &[T],
        v: &[T],
        a: Option<&[T]>,
        gravity: &Vector3<f64>,
        m: Option<&mut [T]>,
        tau: &mut [T],
    ) {
        let n = W::len(self.dof());
        debug_assert!(self.consts.len() == n && q.len() == n && v.len() == n);
        debug_assert!(tau.len() == n && a.is_none_or(|a| a.len() == n));
        debug_assert!(m.as_ref().is_none_or(|m| m.len() == n * n));
        let (consts, v, tau) = (&self.consts[..n], &v[..n], &mut tau[..n]);
        let a = a.map(|a| &a[..n]);
        let m = m.map(|m| &mut m[..n * n]);
        let mut forces = W::buf(n, Force::<T>::zero());
        let forces = &mut forces.as_mut()[..n];
        let base = gravity_acceleration(gravity);
        let (mut sub, mut inertia) = (W::buf(n, Motion::zero()), W::buf(n, Inertia::zero()));
        let (sub, inertia) = (&mut sub.as_mut()[..n], &mut inertia.as_mut()[..n]);
        let qdd = |k: usize| a.map(|a| a[k]);
        if self.serial {
            // The parent is the link just done: carry its velocity and acceleration.
            let (mut vel, mut acc) = (Motion::<T>::zero(), base);
            self.kinematics_pass::<W, T>(q, sub, inertia, |k, state| {
                let m = consts[k].mass;
                forces[k] = rnea_step(state, m, v[k], qdd(k), k == 0, &mut vel, &mut acc);
            });
        } else {
            // Each link's velocity and acceleration, which its children start from.
            let mut motion = W::buf(n, (Motion::<T>::zero(), Motion::<T>::zero()));
            let motion = &mut motion.as_mut()[..n];
            self.kinematics_pass::<W, T>(q, sub, inertia, |k, state| {
                let parent = consts[k].parent;
                let (mut vel, mut acc) = parent.map_or((Motion::zero(), base), |p| motion[p]);
                let (m, root) = (consts[k].mass, parent.is_none());
                forces[k] = rnea_step(state, m, v[k], qdd(k), root, &mut vel, &mut acc);
                motion[k] = (vel, acc);
            });
        }
        // Backwards, `forces[j]` becomes the force that link `j`'s joint transmits (its own net
        // force and its children's, of larger index, added before) and `inertia[j]` the
        // composite inertia of its subtree; each is then added to the parent's.
        let mut back = |j: usize| {
            let f = forces[j];
            tau[j] = sub[j].dot(&f);
            if let Some(p) = consts[j].parent {
                forces[p] = forces[p].add(&f);
            }
        };
        // the branch on `m` outside the loops
        match m {
            Some(m) => {
                if !self.serial {
                    m.fill(T::zero());
                }
                for j in (0..n).rev() {
                    back(j);
                    let composite = inertia[j];
                    crba_column(self, &composite, consts[j].subtree_mass, j, sub, m);
                    if let Some(p) = consts[j].parent {
                        inertia[p] = inertia[p].add(&composite);
                    }
                }
            }
            None => (0..n).rev().for_each(back),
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
    /// link `link`: column `i` of a joint that moves the link (`i ⪯ link`, [`Chain::supports`])
    /// is `zᵢ × (x − pᵢ)` for a revolute joint, `zᵢ` for a prismatic one; the other columns are
    /// zero.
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
            let col = if !self.supports(i, link) {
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

    /// The angular velocity of link `link` in world axes: `Σ_{i ⪯ link} Sᵢ.ω vᵢ`.
    pub fn angular_velocity<T: Real>(
        &self,
        links: &[LinkState<T>],
        link: usize,
        v: &[T],
    ) -> Vector3<T> {
        let mut w = Vector3::zeros();
        for i in (0..=link).filter(|&i| self.supports(i, link)) {
            w += links[i].subspace.w * v[i];
        }
        w
    }

    /// The orientation Jacobian (3 × n, row-major into `jac`) of link `link`, in **world** axes:
    /// the link's angular velocity is `ω = J_ω q'` with `R'(q) Rᵀ(q) = hat(ω)`, `R` its
    /// `world_from_link` rotation. Column `i ⪯ link` is the joint axis `zᵢ` (world) of a revolute
    /// joint and zero for a prismatic one (the angular part `Sᵢ.ω` of the joint's motion
    /// subspace); the columns of joints that do not move the link are zero. The body-frame Jacobian is `Rᵀ J_ω`.
    ///
    /// # Example
    /// ```
    /// use covariant_mechanics::{LinkState, sample_models::paper_arm};
    /// let arm = paper_arm();
    /// let mut links = [LinkState::zero(); 2];
    /// arm.forward_kinematics(&[0.3, -1.1], &mut links);
    /// let mut j = [0.0; 6];
    /// arm.angular_jacobian(&links, 1, &mut j);
    /// // a planar arm turns about z: ω = (0, 0, q'₁ + q'₂)
    /// assert_eq!(j, [0.0, 0.0, 0.0, 0.0, 1.0, 1.0]);
    /// ```
    pub fn angular_jacobian<T: Real>(&self, links: &[LinkState<T>], link: usize, jac: &mut [T]) {
        let n = self.dof();
        debug_assert_eq!(jac.len(), 3 * n);
        for i in 0..n {
            let col = if !self.supports(i, link) {
                Vector3::zeros()
            } else {
                links[i].subspace.w
            };
            for r in 0..3 {
                jac[r * n + i] = col[r];
            }
        }
    }

    /// Mass matrix at `q` on the run-time-sized path: [`Chain::mass_matrix_in`] on a
    /// [`Heap`] workspace, validated.
    ///
    /// # Errors
    /// If `q` does not have `dof` finite entries.
    pub fn mass_matrix_dyn(&self, q: &[f64]) -> Result<nalgebra::DMatrix<f64>, MechanicsError> {
        self.check_state("q", q)?;
        let n = self.dof();
        let mut m = nalgebra::DMatrix::zeros(n, n);
        self.mass_matrix_in::<Heap, f64>(q, m.as_mut_slice());
        Ok(m)
    }
}

impl Chain {
    /// The kinematics of link `k` at joint value `qk` from its parent's aligned frame and origin
    /// (`None` for a joint on the base): the link's aligned frame and origin (what its children
    /// start from), its joint's motion subspace and its spatial inertia about the world origin.
    /// What the articulated-body algorithm needs, without link states.
    #[inline(always)]
    pub(crate) fn link_motion<T: Real>(
        &self,
        k: usize,
        parent: Option<(&Matrix3<T>, &Vector3<T>)>,
        qk: T,
    ) -> (Matrix3<T>, Vector3<T>, Motion<T>, SpatialInertia<T>) {
        let c = &self.consts[k];
        let kin = c.kinematics(parent, qk, c.sin_cos(qk));
        (
            kin.aligned,
            kin.position,
            kin.subspace,
            kin.inertia.spatial(c.mass),
        )
    }
}
