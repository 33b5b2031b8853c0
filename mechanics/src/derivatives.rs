//! Analytic partial derivatives of the mass matrix of a kinematic tree, `∂ₖM(q)`, in `O(n³)`
//! six-dimensional operations, used by [`KineticMetric`](crate::KineticMetric) in place of `n`
//! dual-number passes of the composite-rigid-body algorithm.
//!
//! Write `a ⪯ b` when link `a` is `b` or one of its ancestors ([`Chain::supports`]; in a serial
//! chain `a ⪯ b` is `a ≤ b`). With world-frame motion subspaces `Sᵢ`, composite inertias
//! `Iᶜⱼ = Σ_{j ⪯ l} I_l` of the subtrees and `Fⱼ = Iᶜⱼ Sⱼ`, the mass matrix is `Mᵢⱼ = Sᵢ · Fⱼ`
//! for `i ⪯ j` and zero for links on different branches. Joint `k` moves the bodies of its
//! subtree rigidly, so a quantity attached to them changes by the spatial cross product with
//! `S_k` (`∂ₖ m = S_k × m` for motions, `∂ₖ f = S_k ×* f` for forces,
//! `∂ₖ I = S_k ×* I − I S_k×` for inertias), while the others do not change. Hence, for `i ⪯ j`:
//!
//! ```text
//! k ⪯ i:       ∂ₖ Mᵢⱼ = 0                                   (the whole product moves rigidly)
//! i ≺ k ⪯ j:   ∂ₖ Mᵢⱼ = Sᵢ · (S_k ×* Fⱼ)
//! j ≺ k:       ∂ₖ Mᵢⱼ = Sᵢ · (S_k ×* (Iᶜ_k Sⱼ) − Iᶜ_k (S_k × Sⱼ))
//! otherwise:   ∂ₖ Mᵢⱼ = 0                                   (k on another branch)
//! ```
//!
//! and `∂ₖ Mⱼᵢ = ∂ₖ Mᵢⱼ`. One kernel ([`mass_matrix_partials_into`]) serves both sizes. The
//! tests check these against the automatic-differentiation path and the Pinocchio fixtures
//! (serial chains and trees).
//!
//! [`Chain::supports`]: crate::Chain::supports

use crate::chain::{Chain, LinkState};
use crate::spatial::{Force, Motion, SpatialInertia};
use nalgebra::{SMatrix, Vector3};

/// The composite inertias `Iᶜⱼ = Σ_{j ⪯ l} I_l` into `composite`, `Fⱼ = Iᶜⱼ Sⱼ` into `forces`
/// and the mass matrix `Mᵢⱼ = Sᵢ · Fⱼ` into `m` (both triangles, zeros between branches): the
/// first half of [`mass_matrix_partials_into`] and of [`christoffel_first_kind_packed_into`].
#[inline(always)]
fn composite_and_mass_matrix<Mat>(
    chain: &Chain,
    links: &[LinkState<f64>],
    composite: &mut [SpatialInertia<f64>],
    forces: &mut [Force<f64>],
    m: &mut Mat,
) where
    Mat: std::ops::IndexMut<(usize, usize), Output = f64>,
{
    let n = links.len();
    let (composite, forces) = (&mut composite[..n], &mut forces[..n]);
    for (c, l) in composite.iter_mut().zip(links) {
        *c = l.inertia;
    }
    // children (of larger index) are complete before they are added to their parent
    for j in (0..n).rev() {
        if let Some(p) = chain.parent(j) {
            composite[p] = composite[p].add(&composite[j]);
        }
    }
    if !chain.is_serial() {
        zero(m, n);
    }
    for j in 0..n {
        forces[j] = composite[j].apply(&links[j].subspace);
        chain.each_support(j, |i| {
            let mij = links[i].subspace.dot(&forces[j]);
            m[(i, j)] = mij;
            m[(j, i)] = mij;
        });
    }
}

/// Every entry of the `n × n` matrix `m` set to zero.
fn zero<Mat>(m: &mut Mat, n: usize)
where
    Mat: std::ops::IndexMut<(usize, usize), Output = f64>,
{
    for j in 0..n {
        for i in 0..n {
            m[(i, j)] = 0.0;
        }
    }
}

/// `M(q)` and its partials `∂ₖM(q)` from link states of [`Chain::forward_kinematics`]
/// (`f64` only), for a size fixed at compile time: [`mass_matrix_partials_into`] on stack
/// arrays.
///
/// [`Chain::forward_kinematics`]: crate::Chain::forward_kinematics
#[inline]
pub fn mass_matrix_partials<const N: usize>(
    chain: &Chain,
    links: &[LinkState<f64>; N],
) -> (SMatrix<f64, N, N>, [SMatrix<f64, N, N>; N]) {
    let mut composite = [SpatialInertia::<f64>::zero(); N];
    let mut forces = [Force::<f64>::zero(); N];
    let mut m = SMatrix::<f64, N, N>::zeros();
    let mut dm = [SMatrix::<f64, N, N>::zeros(); N];
    mass_matrix_partials_into(chain, links, &mut composite, &mut forces, &mut m, &mut dm);
    (m, dm)
}

/// The kernel of the mass matrix and its partials over a workspace (the Model/Data split):
/// `links` from [`Chain::forward_kinematics`], scratch `composite` and `forces` of `n` entries
/// each, and outputs `m` (`n × n`) and `dm` (`n` matrices `∂ₖM`), of any matrix storage:
/// stack arrays for a fixed size ([`mass_matrix_partials`]), vectors and `DMatrix` at run time
/// ([`DynamicLagrangian::mass_matrix_partials`](crate::DynamicLagrangian::mass_matrix_partials)).
/// The composite inertias, then the three cases of the module documentation. Every entry of
/// `m` and `dm` is written.
///
/// [`Chain::forward_kinematics`]: crate::Chain::forward_kinematics
#[inline(always)]
pub fn mass_matrix_partials_into<Mat>(
    chain: &Chain,
    links: &[LinkState<f64>],
    composite: &mut [SpatialInertia<f64>],
    forces: &mut [Force<f64>],
    m: &mut Mat,
    dm: &mut [Mat],
) where
    Mat: std::ops::IndexMut<(usize, usize), Output = f64>,
{
    let n = links.len();
    debug_assert!(composite.len() == n && forces.len() == n && dm.len() == n);
    let (composite, forces, dm) = (&mut composite[..n], &mut forces[..n], &mut dm[..n]);
    composite_and_mass_matrix(chain, links, composite, forces, m);
    let serial = chain.is_serial();
    for (k, dmk) in dm.iter_mut().enumerate() {
        let sk = &links[k].subspace;
        if !serial {
            // the entries between branches, and those of joints on other branches
            zero(dmk, n);
        }
        for j in 0..n {
            if chain.supports(k, j) {
                // i ⪯ j: zero for k ⪯ i, Sᵢ · (S_k ×* Fⱼ) for i ≺ k
                let f = sk.cross_force(&forces[j]);
                chain.each_support(j, |i| {
                    let d = if chain.supports(k, i) {
                        0.0
                    } else {
                        links[i].subspace.dot(&f)
                    };
                    dmk[(i, j)] = d;
                    dmk[(j, i)] = d;
                });
            } else if chain.supports(j, k) {
                // j ≺ k, all i ⪯ j
                let sj = &links[j].subspace;
                let a = sk.cross_force(&composite[k].apply(sj));
                let b = composite[k].apply(&sk.cross(sj));
                let f = Force {
                    n: a.n - b.n,
                    f: a.f - b.f,
                };
                chain.each_support(j, |i| {
                    let d = links[i].subspace.dot(&f);
                    dmk[(i, j)] = d;
                    dmk[(j, i)] = d;
                });
            }
        }
    }
}

/// The motion `(ω, v)` as the six numbers `[ωx, ωy, ωz, vx, vy, vz]`.
#[inline(always)]
fn motion6(m: &Motion<f64>) -> [f64; 6] {
    [m.w.x, m.w.y, m.w.z, m.v.x, m.v.y, m.v.z]
}

/// The force `(n, f)` as the six numbers `[nx, ny, nz, fx, fy, fz]`, so that the pairing
/// `⟨m, f⟩` is the plain dot product with [`motion6`].
#[inline(always)]
fn force6(f: &Force<f64>) -> [f64; 6] {
    [f.n.x, f.n.y, f.n.z, f.f.x, f.f.y, f.f.z]
}

/// The two 3-vector halves of the unit 6-vector with a one in component `e` (`e < 6`), in the
/// order of [`motion6`] and [`force6`].
#[inline(always)]
fn unit_halves(e: usize) -> (Vector3<f64>, Vector3<f64>) {
    let (mut top, mut bottom) = (Vector3::zeros(), Vector3::zeros());
    if e < 3 {
        top[e] = 1.0;
    } else {
        bottom[e - 3] = 1.0;
    }
    (top, bottom)
}

/// `out[k] = Σ_d coef[d] planes[d][k]` for every `k` of `out`: the six-term dot products of the
/// first-kind kernel, one plane per spatial component, laid out so that the loop over `k`
/// runs over contiguous memory (and vectorizes).
/// `FMA` selects fused multiply-adds (only where the CPU has them, else `mul_add` would be a slow
/// library call).
#[inline(always)]
fn combine6<const FMA: bool>(out: &mut [f64], planes: [&[f64]; 6], coef: [f64; 6]) {
    #[inline(always)]
    fn madd<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
        if FMA { a.mul_add(b, c) } else { a * b + c }
    }
    let len = out.len();
    let [p0, p1, p2, p3, p4, p5] = planes;
    let (p0, p1, p2, p3, p4, p5) = (
        &p0[..len],
        &p1[..len],
        &p2[..len],
        &p3[..len],
        &p4[..len],
        &p5[..len],
    );
    let [c0, c1, c2, c3, c4, c5] = coef;
    for k in 0..len {
        let x = madd::<FMA>(c1, p1[k], c0 * p0[k]);
        let x = madd::<FMA>(c2, p2[k], x);
        let x = madd::<FMA>(c3, p3[k], x);
        let x = madd::<FMA>(c4, p4[k], x);
        out[k] = madd::<FMA>(c5, p5[k], x);
    }
}

/// The six planes `v[d · stride + offset..]` (written out: `std::array::from_fn` is not
/// always inlined into the AVX2 kernel, and it runs per symmetric pair).
#[inline(always)]
fn planes6(v: &[f64], stride: usize, offset: usize) -> [&[f64]; 6] {
    [
        &v[offset..],
        &v[stride + offset..],
        &v[2 * stride + offset..],
        &v[3 * stride + offset..],
        &v[4 * stride + offset..],
        &v[5 * stride + offset..],
    ]
}

/// The six numbers `scale · v[d · stride + index]`.
#[inline(always)]
fn gather6(v: &[f64], stride: usize, index: usize, scale: f64) -> [f64; 6] {
    [
        scale * v[index],
        scale * v[stride + index],
        scale * v[2 * stride + index],
        scale * v[3 * stride + index],
        scale * v[4 * stride + index],
        scale * v[5 * stride + index],
    ]
}

/// Reusable scratch of [`christoffel_first_kind_packed_into`] (vectors, grown to the chain's
/// size on first use and reused after: about `12 n²` doubles, 240 kB at `n = 50`).
///
/// # Example
/// ```
/// use covariant_mechanics::derivatives::{christoffel_first_kind_packed_into, FirstKindWork};
/// use covariant_mechanics::{sample_models::random_spatial, DynamicLagrangian, LinkState};
/// use nalgebra::{DMatrix, Vector3};
/// let (chain, q) = (random_spatial(4, 7), [0.3, -0.5, 1.1, 0.2]);
/// let mut links = vec![LinkState::zero(); 4];
/// chain.forward_kinematics(&q, &mut links);
/// let mut work = FirstKindWork::default(); // empty until the kernel sizes it
/// let (mut m, mut first) = (DMatrix::zeros(4, 4), vec![0.0; 4 * 10]);
/// christoffel_first_kind_packed_into(&chain, &links, &mut work, &mut m, &mut first);
/// let system = DynamicLagrangian::new(chain, Vector3::zeros()).unwrap();
/// assert!((m - system.mass_matrix(&q).unwrap()).amax() < 1e-12);
/// assert_eq!(first.as_slice(), system.christoffel(&q).unwrap().packed_first().as_slice());
/// ```
#[derive(Clone, Debug, Default)]
pub struct FirstKindWork {
    composite: Vec<SpatialInertia<f64>>,
    forces: Vec<Force<f64>>,
    /// The forces `F_b = Iᶜ_b S_b` as six planes of `n`: component `d` of `F_b` at `d n + b`.
    f: Vec<f64>,
    /// The subspaces `S_k` as six planes of `n`: component `d` of `S_k` at `d n + k`.
    s: Vec<f64>,
    /// `X(c, b)` (module documentation of the kernel) as six planes of `n²`: component `d` at
    /// `d n² + c n + b`.
    x: Vec<f64>,
    /// The same, transposed: component `d` of `X(c, b)` at `d n² + b n + c`.
    xt: Vec<f64>,
    /// `X(j, k) − X(k, j)` for the current `j`, six planes of `n`.
    w: Vec<f64>,
}

impl FirstKindWork {
    fn size_for(&mut self, n: usize) {
        self.composite.resize(n, SpatialInertia::zero());
        self.forces.resize(n, Force::zero());
        self.f.resize(6 * n, 0.0);
        self.s.resize(6 * n, 0.0);
        self.x.resize(6 * n * n, 0.0);
        self.xt.resize(6 * n * n, 0.0);
        self.w.resize(6 * n, 0.0);
    }
}

/// `M(q)` and the Christoffel symbols of the first kind of the kinetic-energy metric, packed
/// (`out`, `n × n(n+1)/2` column-major: column `p(i, j) = j (j + 1) / 2 + i` for `i ≤ j` holds
/// `Γₖᵢⱼ = ½ (∂ᵢ Mⱼₖ + ∂ⱼ Mᵢₖ − ∂ₖ Mᵢⱼ)` over `k`, the layout of
/// [`covariant_geom::connection::christoffel_first_kind_packed`]), straight from the spatial
/// quantities of one kinematics pass, without forming the `n³` partials `∂ₖM`.
///
/// With the partials of the module documentation written as `∂_c M_ab = [c > a] S_a · X(c, b)`
/// for `a ≤ b`, where `X(c, b) = S_c ×* F_b` for `c ≤ b` and
/// `X(c, b) = S_c ×* (Iᶜ_c S_b) − Iᶜ_c (S_c × S_b)` for `c > b` (an `n × n` table of forces),
/// the three partials of `Γₖᵢⱼ` (`i ≤ j`) collapse to one pairing each way:
///
/// ```text
/// k < i:   Γₖᵢⱼ = S_k · ½ (X(i, j) + X(j, i))          (∂ₖ Mᵢⱼ = 0)
/// k ≥ i:   Γₖᵢⱼ = ½ Sᵢ · ([j > i] X(j, k) − [k > i] X(k, j))   (∂ᵢ Mⱼₖ = 0)
/// ```
///
/// (for `k < i ≤ j` the smaller index of both pairs `(j, k)` and `(i, k)` is `k`; for `k ≥ i`
/// the derivative by `qᵢ` of `Mⱼₖ` vanishes because `i ≤ min(j, k)`). In a tree the same
/// formulas hold with `<` read as "is an ancestor of" and `X(c, b) = 0` for links on different
/// branches: `Γₖᵢⱼ = 0` unless `i ⪯ j` (else `Mᵢⱼ ≡ 0` and the other two partials vanish too),
/// and, for `i ⪯ j`, unless `k ≺ i`, `k = i` or `i ≺ k`; the kernel computes the serial
/// formulas and then writes these structural zeros. The cost is the table
/// (`n²` spatial products) plus `n · n(n+1)/2` six-term dot products that run over contiguous
/// memory, against `n³` stored partials and a strided gather for the assembly from `∂ₖM`. Every
/// entry of `m` and `out` is written. The tests check it against that assembly
/// ([`mass_matrix_partials_into`] and `christoffel_first_kind_packed`), the fixed size and the
/// Pinocchio fixtures.
///
/// On x86-64 CPUs with AVX2 and FMA (detected at run time) the kernel is compiled for them, as
/// `covariant_geom::connection::raise_index` is; elsewhere it uses the baseline instruction set.
///
/// # Panics
/// If `out` does not have `n · n(n+1)/2` entries.
pub fn christoffel_first_kind_packed_into<Mat>(
    chain: &Chain,
    links: &[LinkState<f64>],
    work: &mut FirstKindWork,
    m: &mut Mat,
    out: &mut [f64],
) where
    Mat: std::ops::IndexMut<(usize, usize), Output = f64>,
{
    let n = links.len();
    assert_eq!(
        out.len(),
        n * n * (n + 1) / 2,
        "christoffel_first_kind_packed_into: an n × n(n+1)/2 output"
    );
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports AVX2 and FMA, checked just above.
        unsafe { first_kind_avx2_fma(chain, links, work, m, out) };
        return;
    }
    first_kind_kernel::<Mat, false>(chain, links, work, m, out);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn first_kind_avx2_fma<Mat>(
    chain: &Chain,
    links: &[LinkState<f64>],
    work: &mut FirstKindWork,
    m: &mut Mat,
    out: &mut [f64],
) where
    Mat: std::ops::IndexMut<(usize, usize), Output = f64>,
{
    first_kind_kernel::<Mat, true>(chain, links, work, m, out);
}

/// The kernel of [`christoffel_first_kind_packed_into`] (`out` has the right length).
#[inline(always)]
fn first_kind_kernel<Mat, const FMA: bool>(
    chain: &Chain,
    links: &[LinkState<f64>],
    work: &mut FirstKindWork,
    m: &mut Mat,
    out: &mut [f64],
) where
    Mat: std::ops::IndexMut<(usize, usize), Output = f64>,
{
    let n = links.len();
    work.size_for(n);
    let FirstKindWork {
        composite,
        forces,
        f,
        s,
        x,
        xt,
        w,
    } = work;
    composite_and_mass_matrix(chain, links, composite, forces, m);
    let serial = chain.is_serial();
    let nn = n * n;
    for (k, link) in links.iter().enumerate() {
        for (d, sd) in motion6(&link.subspace).into_iter().enumerate() {
            s[d * n + k] = sd;
        }
    }
    for (b, fb) in forces.iter().enumerate() {
        for (d, fd) in force6(fb).into_iter().enumerate() {
            f[d * n + b] = fd;
        }
    }
    // The table X(c, ·) is linear in the second argument's F_b (b ≥ c) or S_b (b < c): with
    // the 6 × 6 matrices of `f ↦ S_c ×* f` and `x ↦ S_c ×* (Iᶜ_c x) − Iᶜ_c (S_c × x)` (their
    // columns from the spatial products of unit vectors), each row of the table is six
    // contiguous dot products with the planes of F or S.
    for c in 0..n {
        let sc = &links[c].subspace;
        let ic = &composite[c];
        let cross: [[f64; 6]; 6] = std::array::from_fn(|e| {
            let (n, f) = unit_halves(e);
            force6(&sc.cross_force(&Force { n, f }))
        });
        let lifted: [[f64; 6]; 6] = std::array::from_fn(|e| {
            let (w, v) = unit_halves(e);
            let u = Motion { w, v };
            let a = sc.cross_force(&ic.apply(&u));
            let b = ic.apply(&sc.cross(&u));
            force6(&Force {
                n: a.n - b.n,
                f: a.f - b.f,
            })
        });
        for d in 0..6 {
            let row = &mut x[d * nn + c * n..][..n];
            let (before, after) = row.split_at_mut(c);
            combine6::<FMA>(
                before,
                planes6(s, n, 0),
                [
                    lifted[0][d],
                    lifted[1][d],
                    lifted[2][d],
                    lifted[3][d],
                    lifted[4][d],
                    lifted[5][d],
                ],
            );
            combine6::<FMA>(
                after,
                planes6(f, n, c),
                [
                    cross[0][d],
                    cross[1][d],
                    cross[2][d],
                    cross[3][d],
                    cross[4][d],
                    cross[5][d],
                ],
            );
        }
    }
    if !serial {
        // In a tree, X(c, b) is defined for related links only (c ⪯ b or b ≺ c); the partials
        // it enters vanish for links on different branches.
        for c in 0..n {
            for b in (0..n).filter(|&b| !chain.supports(c, b) && !chain.supports(b, c)) {
                for d in 0..6 {
                    x[d * nn + c * n + b] = 0.0;
                }
            }
        }
    }
    for d in 0..6 {
        let (xd, xtd) = (&x[d * nn..][..nn], &mut xt[d * nn..][..nn]);
        for c in 0..n {
            for b in 0..n {
                xtd[b * n + c] = xd[c * n + b];
            }
        }
    }
    for j in 0..n {
        // w = X(j, ·) − X(·, j)
        for d in 0..6 {
            let (row, col) = (&x[d * nn + j * n..][..n], &xt[d * nn + j * n..][..n]);
            for ((wk, &a), &b) in w[d * n..(d + 1) * n].iter_mut().zip(row).zip(col) {
                *wk = a - b;
            }
        }
        for i in 0..=j {
            let p = j * (j + 1) / 2 + i;
            if !serial && !chain.supports(i, j) {
                // Mᵢⱼ ≡ 0 between branches, and so are its Christoffel symbols
                out[p * n..(p + 1) * n].fill(0.0);
                continue;
            }
            let (below, rest) = out[p * n..(p + 1) * n].split_at_mut(i);
            let (at, above) = rest.split_first_mut().expect("k = i is a row");
            // k < i: S_k · ½ (X(i, j) + X(j, i))
            let (xij, xji) = (
                gather6(x, nn, i * n + j, 0.5),
                gather6(x, nn, j * n + i, 0.5),
            );
            let v = [
                xij[0] + xji[0],
                xij[1] + xji[1],
                xij[2] + xji[2],
                xij[3] + xji[3],
                xij[4] + xji[4],
                xij[5] + xji[5],
            ];
            combine6::<FMA>(below, planes6(s, n, 0), v);
            if j > i {
                // k = i: ½ Sᵢ · X(j, i); k > i: ½ Sᵢ · (X(j, k) − X(k, j))
                let si = gather6(s, n, i, 0.5);
                // ½ Sᵢ · X(j, i) = 2 (½ Sᵢ) · (½ X(j, i)), exactly
                *at = 2.0
                    * (si[0] * xji[0]
                        + si[1] * xji[1]
                        + si[2] * xji[2]
                        + si[3] * xji[3]
                        + si[4] * xji[4]
                        + si[5] * xji[5]);
                combine6::<FMA>(above, planes6(w, n, i + 1), si);
            } else {
                // i = j: k = i gives 0; k > i: −½ Sᵢ · X(k, j)
                *at = 0.0;
                combine6::<FMA>(
                    above,
                    planes6(xt, nn, j * n + i + 1),
                    gather6(s, n, i, -0.5),
                );
            }
            if !serial {
                // In a tree only the ancestors k ≺ i and the descendants i ≺ k of i contribute
                // (module documentation of the kernel).
                for (k, g) in below.iter_mut().enumerate() {
                    if !chain.supports(k, i) {
                        *g = 0.0;
                    }
                }
                for (k, g) in above.iter_mut().enumerate() {
                    if !chain.supports(i, i + 1 + k) {
                        *g = 0.0;
                    }
                }
            }
        }
    }
}
