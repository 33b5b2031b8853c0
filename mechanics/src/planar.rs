//! The planar specialization of the chain recursions, for chains whose motion stays in a plane:
//! every revolute axis is parallel to one world direction `n` and every prismatic axis is
//! perpendicular to it (checked once, when the chain is built; see [`Planar::detect`]).
//!
//! Then every link rotates about `n` only, and in plane coordinates (world axes `e₁, e₂, n`)
//! a link's pose is an angle `θ` and a point `p ∈ R²`, a joint's motion subspace is the planar
//! spatial vector `(ω, vₓ, v_y)` and the part of a spatial inertia that acts on such motions is
//! `(m, m c, I_O)` with `I_O = I_c + m |c|²` its moment about the `n`-axis through the origin.
//! Offsets along `n`, the other components of the inertia tensor and the component of gravity
//! along `n` produce forces and moments that no joint can feel (their power on every planar
//! motion subspace is zero), so the mass matrix and the bias torque of the 3-D recursions equal
//! those of the planar ones (to rounding; the tests check it on random planar chains).
//!
//! Each link's plane axes are carried in its own frame as `Bₖ = R_placeᵀ B₍ₖ₋₁₎` (`B₀` the world
//! plane axes), so that `world_from_linkₖ Bₖ = B₀ Rz(θₖ)` with `θₖ = Σ_{revolute i ≤ k} sᵢ qᵢ`
//! (`sᵢ = ±1` the direction of axis `i` along `n`): no constant angle offsets remain.

use crate::body::RigidBody;
use crate::joint::Joint;
use crate::joint::JointKind;
use crate::spatial::aligning_rotation;
use crate::workspace::Workspace;
use covariant_geom::Real;
use nalgebra::{Matrix3, Vector3};

/// How far (as a component of the unit axis, in radians) an axis may be from parallel to the
/// plane normal (revolute) or from perpendicular to it (prismatic) for the chain to be planar.
const AXIS_TOL: f64 = 1e-12;

/// The joint of a planar link.
#[derive(Clone, Copy, Debug)]
enum PlanarJoint {
    /// A rotation about `s n`, `s = ±1`.
    Revolute(f64),
    /// A translation along the unit direction given in the link's plane coordinates.
    Prismatic([f64; 2]),
}

/// The constants of one link of a planar chain, in plane coordinates.
#[derive(Clone, Copy, Debug)]
struct PlanarLink {
    joint: PlanarJoint,
    /// Origin of the joint frame in the parent link's plane coordinates.
    translation: [f64; 2],
    /// Body mass.
    mass: f64,
    /// Total mass of this link and the ones after it (the composite mass, constant).
    suffix_mass: f64,
    /// Centre of mass in the link's plane coordinates.
    com: [f64; 2],
    /// Moment of inertia about the `n`-axis through the centre of mass.
    inertia: f64,
}

/// A planar chain: the plane axes and the links' planar constants.
#[derive(Clone, Debug)]
pub(crate) struct Planar {
    /// World axes of the plane coordinates: columns `e₁, e₂, n`.
    axes: Matrix3<f64>,
    links: Vec<PlanarLink>,
}

/// `R(c, s) x` for the plane rotation with cosine `c` and sine `s` and a constant `x`.
#[inline(always)]
fn rot<T: Real>(c: T, s: T, x: &[f64; 2]) -> [T; 2] {
    [c * x[0] - s * x[1], s * x[0] + c * x[1]]
}

/// The planar kinematics of one link at a configuration.
#[derive(Clone, Copy)]
struct PlanarKin<T: Real> {
    /// Motion subspace `(ω, vₓ, v_y)` (world plane coordinates, at the origin).
    subspace: [T; 3],
    /// Centre of mass in world plane coordinates.
    com: [T; 2],
}

impl<T: Real> PlanarKin<T> {
    #[inline(always)]
    fn zero() -> Self {
        let z = T::zero();
        PlanarKin {
            subspace: [z; 3],
            com: [z; 2],
        }
    }
}

/// `⟨s, f⟩` for a planar motion `s` and force `f = (n, fₓ, f_y)`.
#[inline(always)]
fn dot<T: Real>(s: &[T; 3], f: &[T; 3]) -> T {
    s[0] * f[0] + s[1] * f[1] + s[2] * f[2]
}

impl Planar {
    /// The planar structure of a chain, or `None` if its motion is not planar (or it has no
    /// revolute joint, which would leave the plane undetermined). The normal `n` is the world
    /// axis of the first revolute joint at `q = 0`.
    pub(crate) fn detect<'a, I>(links: I) -> Option<Planar>
    where
        I: Iterator<Item = (&'a Joint, &'a RigidBody)> + Clone,
    {
        // Prismatic joints do not rotate, so the frames before the first revolute joint have
        // their `q = 0` orientation at every `q`.
        let mut r = Matrix3::<f64>::identity();
        let mut normal = None;
        for (joint, _) in links.clone() {
            let rj = r * joint.rotation;
            if joint.kind == JointKind::Revolute {
                normal = Some((rj * joint.axis).normalize());
                break;
            }
            r = rj;
        }
        let axes = aligning_rotation(&normal?);
        // The plane axes in the parent link's frame.
        let mut b = axes;
        let mut out = Vec::new();
        for (joint, body) in links {
            let t = b.transpose() * joint.translation;
            // The plane axes in the joint frame, which is the link frame at `q = 0` and, since
            // the joint moves along or about them, carries the same plane axes at every `q`.
            let bk = joint.rotation.transpose() * b;
            let a = bk.transpose() * joint.axis;
            let planar_joint = match joint.kind {
                JointKind::Revolute => {
                    if a[0].abs() > AXIS_TOL || a[1].abs() > AXIS_TOL {
                        return None;
                    }
                    PlanarJoint::Revolute(1f64.copysign(a[2]))
                }
                JointKind::Prismatic => {
                    if a[2].abs() > AXIS_TOL {
                        return None;
                    }
                    let d = Vector3::new(a[0], a[1], 0.0).normalize();
                    PlanarJoint::Prismatic([d[0], d[1]])
                }
            };
            let c = bk.transpose() * body.com;
            let nk = bk.column(2).into_owned();
            out.push(PlanarLink {
                joint: planar_joint,
                translation: [t[0], t[1]],
                mass: body.mass,
                suffix_mass: 0.0,
                com: [c[0], c[1]],
                inertia: nk.dot(&(body.inertia * nk)),
            });
            b = bk;
        }
        let mut total = 0.0;
        for l in out.iter_mut().rev() {
            total += l.mass;
            l.suffix_mass = total;
        }
        Some(Planar { axes, links: out })
    }

    /// The links' planar kinematics at `q`, into `out` (one entry per link).
    #[inline(always)]
    fn kinematics<T: Real>(&self, q: &[T], out: &mut [PlanarKin<T>]) {
        let n = out.len();
        debug_assert!(self.links.len() == n && q.len() == n);
        let (links, q) = (&self.links[..n], &q[..n]);
        let (mut c, mut s) = (T::one(), T::zero());
        let mut theta = T::zero();
        let mut p = [T::zero(); 2];
        for k in 0..n {
            let l = &links[k];
            // The joint frame's origin; the parent is the world frame for k = 0.
            let pj = if k == 0 {
                [T::from(l.translation[0]), T::from(l.translation[1])]
            } else {
                let t = rot(c, s, &l.translation);
                [p[0] + t[0], p[1] + t[1]]
            };
            let subspace = match l.joint {
                PlanarJoint::Revolute(sign) => {
                    theta = if k == 0 {
                        q[k] * sign
                    } else {
                        theta + q[k] * sign
                    };
                    (s, c) = theta.sin_cos();
                    p = pj;
                    // S = (z, p × z) with z = sign n.
                    [T::from(sign), pj[1] * sign, pj[0] * (-sign)]
                }
                PlanarJoint::Prismatic(d) => {
                    let d = rot(c, s, &d);
                    p = [pj[0] + d[0] * q[k], pj[1] + d[1] * q[k]];
                    [T::zero(), d[0], d[1]]
                }
            };
            let cl = rot(c, s, &l.com);
            out[k] = PlanarKin {
                subspace,
                com: [p[0] + cl[0], p[1] + cl[1]],
            };
        }
    }

    /// The mass matrix (into `m`, `n × n`, either storage order) by the planar
    /// composite-rigid-body algorithm, on the scratch of the workspace `W`.
    #[inline]
    pub(crate) fn mass_matrix<W: Workspace, T: Real>(&self, q: &[T], m: &mut [T]) {
        let n = W::len(self.links.len());
        let mut kin = W::buf(n, PlanarKin::zero());
        let kin = &mut kin.as_mut()[..n];
        self.kinematics(q, kin);
        let (links, m) = (&self.links[..n], &mut m[..n * n]);
        let mut comp = Composite::zero();
        for j in (0..n).rev() {
            comp.add(&links[j], &kin[j].com);
            column(&comp, &links[j], j, kin, m);
        }
    }

    /// The torque `M(q) a + C(q, v) v + dU(q)` of gravity `gravity` (world, into `tau`; `a =
    /// None` for zero acceleration) by the planar Newton-Euler recursion and, if `m` is given,
    /// the mass matrix into it by the planar composite-rigid-body algorithm, on the scratch of
    /// the workspace `W` ([`crate::Chain::dynamics_in`]).
    #[inline(always)]
    pub(crate) fn dynamics<W: Workspace, T: Real>(
        &self,
        q: &[T],
        v: &[T],
        a: Option<&[T]>,
        gravity: &Vector3<f64>,
        m: Option<&mut [T]>,
        tau: &mut [T],
    ) {
        let n = W::len(self.links.len());
        let mut kin = W::buf(n, PlanarKin::zero());
        let kin = &mut kin.as_mut()[..n];
        self.kinematics(q, kin);
        let (links, v, tau) = (&self.links[..n], &v[..n], &mut tau[..n]);
        let a = a.map(|a| &a[..n]);
        let m = m.map(|m| &mut m[..n * n]);
        let g = [
            self.axes.column(0).dot(gravity),
            self.axes.column(1).dot(gravity),
        ];
        // Newton-Euler about the centres of mass, base acceleration −gravity.
        let z = T::zero();
        let mut vel = [z; 3];
        let mut acc = [z, T::from(-g[0]), T::from(-g[1])];
        let mut forces = W::buf(n, [z; 3]);
        let forces = &mut forces.as_mut()[..n];
        for k in 0..n {
            let (l, s) = (&links[k], &kin[k].subspace);
            let sv = [s[0] * v[k], s[1] * v[k], s[2] * v[k]];
            if k == 0 {
                vel = sv;
            } else {
                vel = [vel[0] + sv[0], vel[1] + sv[1], vel[2] + sv[2]];
                // acc += vel × sv (planar motion cross product: no angular part).
                acc[1] += sv[0] * vel[2] - vel[0] * sv[2];
                acc[2] += vel[0] * sv[1] - sv[0] * vel[1];
            }
            if let Some(a) = a {
                acc = [
                    acc[0] + s[0] * a[k],
                    acc[1] + s[1] * a[k],
                    acc[2] + s[2] * a[k],
                ];
            }
            let [w, vx, vy] = vel;
            let [alpha, ax, ay] = acc;
            let [cx, cy] = kin[k].com;
            // Velocity and acceleration of the centre of mass.
            let vcx = vx - w * cy;
            let vcy = vy + w * cx;
            let fx = (ax - alpha * cy - w * vcy) * l.mass;
            let fy = (ay + alpha * cx + w * vcx) * l.mass;
            forces[k] = [alpha * l.inertia + cx * fy - cy * fx, fx, fy];
        }
        let mut comp = Composite::zero();
        let mut fc = [z; 3];
        let mut back = |j: usize| {
            fc = [
                fc[0] + forces[j][0],
                fc[1] + forces[j][1],
                fc[2] + forces[j][2],
            ];
            tau[j] = dot(&kin[j].subspace, &fc);
        };
        // the branch on `m` outside the loops
        match m {
            Some(m) => {
                for j in (0..n).rev() {
                    back(j);
                    comp.add(&links[j], &kin[j].com);
                    column(&comp, &links[j], j, kin, m);
                }
            }
            None => (0..n).rev().for_each(back),
        }
    }
}

/// Column (and row) `j` of the planar mass matrix from the composite `comp` of links `j..n`
/// (`l` link `j`): `Mᵢⱼ = Mⱼᵢ = Sᵢ · (Iᶜⱼ Sⱼ)` for `i ≤ j`, `n = kin.len()`.
#[inline(always)]
fn column<T: Real>(
    comp: &Composite<T>,
    l: &PlanarLink,
    j: usize,
    kin: &[PlanarKin<T>],
    m: &mut [T],
) {
    let n = kin.len();
    let f = comp.apply(l, &kin[j].subspace);
    for i in 0..=j {
        let mij = dot(&kin[i].subspace, &f);
        m[i * n + j] = mij;
        m[j * n + i] = mij;
    }
}

/// A composite planar inertia about the origin without its mass, which is the constant
/// [`PlanarLink::suffix_mass`]: first moment `h = Σ m c` and moment `J = Σ (I_c + m |c|²)`.
#[derive(Clone, Copy)]
struct Composite<T: Real> {
    h: [T; 2],
    j: T,
}

impl<T: Real> Composite<T> {
    #[inline(always)]
    fn zero() -> Self {
        Composite {
            h: [T::zero(); 2],
            j: T::zero(),
        }
    }

    /// Adds link `l` with centre of mass `c` (world plane coordinates).
    #[inline(always)]
    fn add(&mut self, l: &PlanarLink, c: &[T; 2]) {
        let (hx, hy) = (c[0] * l.mass, c[1] * l.mass);
        self.j += hx * c[0] + hy * c[1] + l.inertia;
        self.h = [self.h[0] + hx, self.h[1] + hy];
    }

    /// The momentum `I s` of a motion `s`, with `l` the first link of the composite.
    #[inline(always)]
    fn apply(&self, l: &PlanarLink, s: &[T; 3]) -> [T; 3] {
        let [w, vx, vy] = *s;
        let [hx, hy] = self.h;
        [
            self.j * w + hx * vy - hy * vx,
            vx * l.suffix_mass - hy * w,
            vy * l.suffix_mass + hx * w,
        ]
    }
}

#[cfg(test)]
mod tests {
    use crate::body::RigidBody;
    use crate::chain::Chain;
    use crate::joint::{Joint, JointKind};
    use crate::sample_models::paper_arm;
    use crate::spatial::rpy;
    use crate::workspace::{Heap, Stack};
    use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
    use num_dual::Dual64;

    /// Uniform numbers in `[lo, hi)`, reproducible in `seed`.
    fn rng(seed: u64) -> impl FnMut(f64, f64) -> f64 {
        let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        move |lo, hi| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            lo + (hi - lo) * ((s >> 11) as f64 / (1u64 << 53) as f64)
        }
    }

    /// A random planar chain with joints of the given kinds: random placement rotations (the
    /// plane normal in each frame follows them), revolute axes along `±n`, prismatic axes
    /// perpendicular to it, offsets and centres of mass with components along `n`, full
    /// inertia tensors.
    fn random_planar(kinds: &[JointKind], seed: u64) -> Chain {
        let mut u = rng(seed);
        let mut chain = Chain::new("base");
        // The plane normal in the parent frame (the world for the first joint).
        let mut n = Vector3::new(u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0)).normalize();
        for (k, &kind) in kinds.iter().enumerate() {
            let rot = rpy(u(-3.0, 3.0), u(-1.5, 1.5), u(-3.0, 3.0));
            let nj = rot.transpose() * n;
            let axis = match kind {
                JointKind::Revolute => nj * if u(0.0, 1.0) < 0.5 { -1.0 } else { 1.0 },
                JointKind::Prismatic => {
                    let r = Vector3::new(u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0));
                    (r - nj * nj.dot(&r)).normalize()
                }
            };
            let t = Vector3::new(u(-0.5, 0.5), u(-0.5, 0.5), u(-0.5, 0.5));
            let joint = Joint::new(&format!("j{k}"), kind, rot, t, axis).unwrap();
            let r = rpy(u(-3.0, 3.0), u(-1.5, 1.5), u(-3.0, 3.0));
            let (a, b) = (u(0.002, 0.02), u(0.002, 0.02));
            let c = u((a - b).abs() + 1e-4, a + b);
            let inertia = r * Matrix3::from_diagonal(&Vector3::new(a, b, c)) * r.transpose();
            let inertia = (inertia + inertia.transpose()) * 0.5;
            let com = Vector3::new(u(-0.3, 0.3), u(-0.3, 0.3), u(-0.3, 0.3));
            let body = RigidBody::new(&format!("l{k}"), u(0.5, 3.0), com, inertia).unwrap();
            chain.push(&format!("l{k}"), joint, body);
            n = nj;
        }
        chain
    }

    fn close<const R: usize, const C: usize>(a: &SMatrix<f64, R, C>, b: &SMatrix<f64, R, C>) {
        let scale = b.amax().max(1.0);
        assert!((a - b).amax() <= 1e-12 * scale, "{a} vs {b}");
    }

    /// The planar and 3-D recursions agree on `M`, the bias torque and (through dual numbers)
    /// the directional derivative of `M`.
    fn check<const N: usize>(chain: &Chain, seed: u64) {
        assert!(chain.is_planar());
        let mut u = rng(seed);
        for _ in 0..8 {
            let q = SVector::<f64, N>::from_fn(|_, _| u(-3.0, 3.0));
            let v = SVector::<f64, N>::from_fn(|_, _| u(-2.0, 2.0));
            let dq = SVector::<f64, N>::from_fn(|_, _| u(-1.0, 1.0));
            let g = Vector3::new(u(-10.0, 10.0), u(-10.0, 10.0), u(-10.0, 10.0));
            let (q, v) = (q.as_slice(), v.as_slice());
            let mut m = [SMatrix::<f64, N, N>::zeros(); 2];
            let mut bias = [SVector::<f64, N>::zeros(); 2];
            let (m0, m1) = m.split_at_mut(1);
            let (b0, b1) = bias.split_at_mut(1);
            let m0 = Some(m0[0].as_mut_slice());
            let m1 = Some(m1[0].as_mut_slice());
            chain.dynamics_in::<Stack<N>, f64>(q, v, None, &g, m0, b0[0].as_mut_slice());
            chain.dynamics_spatial::<Heap, f64>(q, v, None, &g, m1, b1[0].as_mut_slice());
            close(&m[0], &m[1]);
            close(&bias[0], &bias[1]);
            // inverse dynamics: planar and 3-D agree, and τ = M a + bias
            let a = SVector::<f64, N>::from_fn(|_, _| u(-2.0, 2.0));
            let mut tau = [SVector::<f64, N>::zeros(); 2];
            chain.dynamics_in::<Stack<N>, f64>(
                q,
                v,
                Some(a.as_slice()),
                &g,
                None,
                tau[0].as_mut_slice(),
            );
            chain.dynamics_spatial::<Heap, f64>(
                q,
                v,
                Some(a.as_slice()),
                &g,
                None,
                tau[1].as_mut_slice(),
            );
            close(&tau[0], &tau[1]);
            close(&tau[0], &(m[1] * a + bias[1]));
            let mut mm = [SMatrix::<f64, N, N>::zeros(); 2];
            chain.mass_matrix_in::<Stack<N>, f64>(q, mm[0].as_mut_slice());
            chain.mass_matrix_spatial::<Stack<N>, f64>(q, mm[1].as_mut_slice());
            assert_eq!(mm[0], m[0]);
            close(&mm[0], &mm[1]);
            let qd: Vec<Dual64> = (0..N).map(|i| Dual64::new(q[i], dq[i])).collect();
            let mut md = [SMatrix::<Dual64, N, N>::zeros(); 2];
            chain.mass_matrix_in::<Heap, Dual64>(&qd, md[0].as_mut_slice());
            chain.mass_matrix_spatial::<Stack<N>, Dual64>(&qd, md[1].as_mut_slice());
            close(&md[0].map(|x| x.re), &md[1].map(|x| x.re));
            close(&md[0].map(|x| x.eps), &md[1].map(|x| x.eps));
            assert!(md[1].map(|x| x.eps).amax() > 1e-6 || N == 1);
        }
    }

    #[test]
    fn planar_recursions_match_the_spatial_ones_on_random_planar_chains() {
        use JointKind::{Prismatic as P, Revolute as R};
        for seed in 1..6 {
            check::<1>(&random_planar(&[R], seed), seed);
            check::<2>(&random_planar(&[R, R], seed), seed);
            check::<3>(&random_planar(&[P, R, R], seed), seed);
            check::<5>(&random_planar(&[R, P, R, R, P], seed), seed);
            check::<7>(&random_planar(&[R; 7], seed), seed);
        }
        check::<2>(&paper_arm(), 9);
    }

    #[cfg(feature = "urdf")]
    #[test]
    fn planarity_is_detected_exactly() {
        use crate::urdf::chain_from_urdf_str;
        use JointKind::{Prismatic as P, Revolute as R};
        let fixture = |name: &str| {
            let path = format!(
                "{}/tests/data/pinocchio/{name}.urdf",
                env!("CARGO_MANIFEST_DIR")
            );
            chain_from_urdf_str(&std::fs::read_to_string(path).unwrap()).unwrap()
        };
        assert!(fixture("planar2").is_planar());
        assert!(fixture("planar3").is_planar());
        check::<2>(&fixture("planar2"), 3);
        check::<3>(&fixture("planar3"), 4);
        assert!(!fixture("spatial6").is_planar());
        assert!(!crate::sample_models::random_spatial(3, 1).is_planar());
        // no revolute joint: the plane is undetermined, the 3-D path runs
        assert!(!random_planar(&[P, P], 2).is_planar());
        // tilting one axis out of the plane's normal, or a slide out of the plane
        for kinds in [[R, R, R], [R, P, R]] {
            let chain = random_planar(&kinds, 7);
            assert!(chain.is_planar());
            let mut tilted = Chain::new("base");
            for (k, l) in chain.links().iter().enumerate() {
                let mut j = l.joint.clone();
                if k == 1 {
                    j = Joint::new(
                        &j.name,
                        j.kind,
                        j.rotation,
                        j.translation,
                        j.axis + Vector3::new(1e-7, -1e-7, 1e-7),
                    )
                    .unwrap();
                }
                tilted.push(&l.name, j, l.body.clone());
            }
            assert!(!tilted.is_planar());
        }
    }
}
