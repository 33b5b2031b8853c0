//! The Levi-Civita connection of a metric: Christoffel symbols, covariant derivatives, geodesics,
//! the exponential map and parallel transport.
//!
//! Index order (see the notation page): `first[k][(i, j)] = Γₖᵢⱼ` (first kind) and
//! `second[k][(i, j)] = Γᵏᵢⱼ` (second kind), with
//!
//! ```text
//! Γₖᵢⱼ = ½ (∂ᵢ gₖⱼ + ∂ⱼ gₖᵢ − ∂ₖ gᵢⱼ),      Γᵏᵢⱼ = gᵏˡ Γₗᵢⱼ,
//! ∇_X Y = (X(Yᵏ) + Γᵏᵢⱼ Xⁱ Yʲ) ∂ₖ.
//! ```
//!
//! Everything here starts from the first jet of the metric at a point, `(G, ∂₁G, …, ∂_N G)`,
//! obtained by `N` directional dual-number evaluations of the user's metric
//! ([`LeviCivita::at`]). The contraction `Γ(v, w)` is computed from that jet directly, without
//! building the `N³` tensor:
//!
//! ```text
//! Γ(v, w) = G⁻¹ · ½ [ (D_v G) w + (D_w G) v − ∇_q (vᵀ G w) ].
//! ```

use crate::chart::SmoothMap;
use crate::error::GeomError;
use crate::integrate::{
    self, IntegrateError, IntegrateOptions, Method, Projection, SecondOrderSystem, Trajectory,
};
pub use crate::metric::metric_partials;
use crate::metric::{
    CausalCharacter, Metric, Signature, check_jet, gamma_lowered, gamma_vv_lowered,
};
use crate::scalar::{MetricFactor, all_finite_fold};
use nalgebra::{SMatrix, SVector};

/// The Christoffel symbols at a point, both kinds.
#[derive(Clone, Debug, PartialEq)]
pub struct Christoffel<const N: usize> {
    /// First kind: `first[k][(i, j)] = Γₖᵢⱼ`.
    pub first: [SMatrix<f64, N, N>; N],
    /// Second kind: `second[k][(i, j)] = Γᵏᵢⱼ`.
    pub second: [SMatrix<f64, N, N>; N],
}

impl<const N: usize> Christoffel<N> {
    /// All symbols zero (the flat connection of Cartesian coordinates); a buffer for
    /// [`LeviCivita::christoffel_into`].
    pub fn zeros() -> Self {
        Christoffel {
            first: [SMatrix::zeros(); N],
            second: [SMatrix::zeros(); N],
        }
    }

    /// The contraction `Γ(v, w)ᵏ = Γᵏᵢⱼ vⁱ wʲ` from the stored tensor.
    pub fn contract(&self, v: &SVector<f64, N>, w: &SVector<f64, N>) -> SVector<f64, N> {
        SVector::from_fn(|k, _| (self.second[k] * w).dot(v))
    }
}

impl<const N: usize> approx::AbsDiffEq for Christoffel<N> {
    type Epsilon = f64;
    fn default_epsilon() -> f64 {
        f64::EPSILON
    }
    /// Entry-wise on both kinds.
    fn abs_diff_eq(&self, other: &Self, epsilon: f64) -> bool {
        self.first
            .iter()
            .zip(other.first.iter())
            .chain(self.second.iter().zip(other.second.iter()))
            .all(|(a, b)| a.abs_diff_eq(b, epsilon))
    }
}

impl<const N: usize> approx::RelativeEq for Christoffel<N> {
    fn default_max_relative() -> f64 {
        f64::EPSILON
    }
    fn relative_eq(&self, other: &Self, epsilon: f64, max_relative: f64) -> bool {
        self.first
            .iter()
            .zip(other.first.iter())
            .chain(self.second.iter().zip(other.second.iter()))
            .all(|(a, b)| a.relative_eq(b, epsilon, max_relative))
    }
}

impl<const N: usize> approx::UlpsEq for Christoffel<N> {
    fn default_max_ulps() -> u32 {
        4
    }
    fn ulps_eq(&self, other: &Self, epsilon: f64, max_ulps: u32) -> bool {
        self.first
            .iter()
            .zip(other.first.iter())
            .chain(self.second.iter().zip(other.second.iter()))
            .all(|(a, b)| a.ulps_eq(b, epsilon, max_ulps))
    }
}

/// The Levi-Civita connection of a metric at one point `q`: the metric matrix, its coordinate
/// partial derivatives and its factorization (of any signature: see [`Metric::SIGNATURE`]).
///
/// # Example
/// ```
/// use covariant_geom::{LeviCivita, spaces::SphereSpherical};
/// use nalgebra::Vector2;
/// // Unit sphere in (θ, φ): Γᶿ_φφ = −sin θ cos θ, Γᵠ_θφ = cot θ.
/// let q = Vector2::new(0.8, 0.0);
/// let lc = LeviCivita::at(&SphereSpherical::unit(), &q).unwrap();
/// let gamma = lc.christoffel();
/// assert!((gamma.second[0][(1, 1)] + 0.8f64.sin() * 0.8f64.cos()).abs() < 1e-14);
/// assert!((gamma.second[1][(0, 1)] - 1.0 / 0.8f64.tan()).abs() < 1e-14);
/// ```
#[derive(Clone, Debug)]
pub struct LeviCivita<const N: usize> {
    q: SVector<f64, N>,
    g: SMatrix<f64, N, N>,
    dg: [SMatrix<f64, N, N>; N],
    factor: MetricFactor<N>,
}

impl<const N: usize> LeviCivita<N> {
    /// Evaluates the metric and its first derivatives at `q` and factors it.
    ///
    /// # Errors
    /// [`GeomError::NotPositiveDefinite`] (Riemannian), [`GeomError::Degenerate`] or
    /// [`GeomError::WrongSignature`] (other signatures) or [`GeomError::NonFinite`], naming `q`,
    /// if the metric is not a valid metric of its declared signature there.
    #[inline(always)]
    pub fn at<G: Metric<N> + ?Sized>(metric: &G, q: &SVector<f64, N>) -> Result<Self, GeomError> {
        let (g, dg) = metric.partials(q);
        Self::from_partials_signed(q, g, dg, G::SIGNATURE)
    }

    /// The connection at `q` from the metric's first jet `(G(q), ∂₁G(q), …, ∂_N G(q))` computed
    /// by the caller (e.g. with other quantities from one kinematics pass), with the checks of
    /// [`LeviCivita::at`].
    ///
    /// The metric is taken to be Riemannian; [`LeviCivita::from_partials_signed`] takes any
    /// signature.
    ///
    /// # Errors
    /// As [`LeviCivita::at`].
    #[inline]
    pub fn from_partials(
        q: &SVector<f64, N>,
        g: SMatrix<f64, N, N>,
        dg: [SMatrix<f64, N, N>; N],
    ) -> Result<Self, GeomError> {
        Self::from_partials_signed(q, g, dg, Signature::RIEMANNIAN)
    }

    /// [`LeviCivita::from_partials`] for a metric of signature `signature`.
    ///
    /// # Errors
    /// As [`LeviCivita::at`].
    #[inline(always)]
    pub fn from_partials_signed(
        q: &SVector<f64, N>,
        g: SMatrix<f64, N, N>,
        dg: [SMatrix<f64, N, N>; N],
        signature: Signature,
    ) -> Result<Self, GeomError> {
        let factor = check_jet(q, &g, &dg, signature)?;
        Ok(LeviCivita {
            q: *q,
            g,
            dg,
            factor,
        })
    }

    /// The point.
    pub fn point(&self) -> &SVector<f64, N> {
        &self.q
    }

    /// The metric matrix `G(q)`.
    pub fn metric(&self) -> &SMatrix<f64, N, N> {
        &self.g
    }

    /// The partial derivatives: `partials()[l] = ∂ₗG(q)`.
    pub fn partials(&self) -> &[SMatrix<f64, N, N>; N] {
        &self.dg
    }

    /// The lower Cholesky factor `L` of `G(q) = L Lᵀ`, for a Riemannian metric; `None` for a
    /// metric with negative directions, which has none (solve with [`LeviCivita::factor`],
    /// which works for every signature).
    ///
    /// # Example
    /// ```
    /// use covariant_geom::{LeviCivita, spaces::{Minkowski, SphereSpherical}};
    /// use nalgebra::{Vector2, Vector4};
    /// let lc = LeviCivita::at(&SphereSpherical::unit(), &Vector2::new(0.5, 0.0)).unwrap();
    /// let l = lc.cholesky().unwrap();
    /// assert!((l * l.transpose() - lc.metric()).amax() < 1e-15);
    /// assert!(LeviCivita::at(&Minkowski::<4>, &Vector4::zeros()).unwrap().cholesky().is_none());
    /// ```
    pub fn cholesky(&self) -> Option<SMatrix<f64, N, N>> {
        self.factor.cholesky()
    }

    /// The factorization of `G(q)`: positive definite ([`crate::scalar::SpdFactor`], with
    /// division-free solves) or indefinite ([`crate::scalar::SymFactor`]).
    pub fn factor(&self) -> &MetricFactor<N> {
        &self.factor
    }

    /// The sharp map `ω ↦ ω♯ = G⁻¹ ω`: the vector (acceleration) of a covector (force, torque).
    #[inline]
    pub fn sharp(&self, omega: &SVector<f64, N>) -> SVector<f64, N> {
        self.factor.solve(omega)
    }

    /// The flat map `v ↦ v♭ = G v`: the covector of a vector.
    pub fn flat(&self, v: &SVector<f64, N>) -> SVector<f64, N> {
        self.g * v
    }

    /// The first-kind contraction `Γₖ(v, w) = Γₖᵢⱼ vⁱ wʲ`, computed from the jet without the
    /// tensor: `½ [(D_v G) w + (D_w G) v − ∇(vᵀ G w)]`.
    #[inline]
    pub fn gamma_first(&self, v: &SVector<f64, N>, w: &SVector<f64, N>) -> SVector<f64, N> {
        gamma_lowered(&self.dg, v, w)
    }

    /// The contraction `Γ(v, w)ᵏ = Γᵏᵢⱼ vⁱ wʲ` (second kind), tensor-free.
    #[inline]
    pub fn gamma(&self, v: &SVector<f64, N>, w: &SVector<f64, N>) -> SVector<f64, N> {
        self.sharp(&self.gamma_first(v, w))
    }

    /// `Γ(v, v)`, the quadratic term of the geodesic equation: `G⁻¹[(D_v G) v − ½ ∇(vᵀ G v)]`.
    #[inline]
    pub fn gamma_vv(&self, v: &SVector<f64, N>) -> SVector<f64, N> {
        self.sharp(&gamma_vv_lowered(&self.dg, v))
    }

    /// The Christoffel symbols of the first kind, `first[k][(i, j)] = Γₖᵢⱼ`.
    pub fn christoffel_first(&self) -> [SMatrix<f64, N, N>; N] {
        let mut first = [SMatrix::<f64, N, N>::zeros(); N];
        self.christoffel_first_into(&mut first);
        first
    }

    /// [`LeviCivita::christoffel_first`] into a caller's buffer (at large `N` the tensor is
    /// large: `N³` numbers, 64 KB at `N = 20`, and writing in place saves copying it).
    #[inline]
    pub fn christoffel_first_into(&self, first: &mut [SMatrix<f64, N, N>; N]) {
        christoffel_first_kind(&self.dg, first);
    }

    /// Both kinds of Christoffel symbols.
    ///
    /// The second kind is `Γᵏᵢⱼ = Σₗ gᵏˡ Γₗᵢⱼ`: one matrix product of `G⁻¹` with the first
    /// kind ([`raise_index`]).
    #[inline]
    pub fn christoffel(&self) -> Christoffel<N> {
        let mut out = Christoffel::zeros();
        self.christoffel_into(&mut out);
        out
    }

    /// [`LeviCivita::christoffel`] into a caller's buffer, overwriting it.
    #[inline]
    pub fn christoffel_into(&self, out: &mut Christoffel<N>) {
        self.christoffel_first_into(&mut out.first);
        raise_index(&self.factor.inverse(), &out.first, &mut out.second);
    }
}

/// The Christoffel symbols of the first kind from the partial derivatives of the metric,
/// `first[k][(i, j)] = Γₖᵢⱼ = ½ (∂ᵢ gⱼₖ + ∂ⱼ gᵢₖ − ∂ₖ gᵢⱼ)` with `dg[k] = ∂ₖ G`, for matrices
/// of any storage (stack `SMatrix` for a fixed size, `DMatrix` at run time): the one home of
/// this assembly. `dg` and `first` hold `n` matrices of `n × n`.
///
/// # Example
/// ```
/// use covariant_geom::connection::christoffel_first_kind;
/// use nalgebra::DMatrix;
/// // G(q) = diag(1, q₀²) at q₀ = 2: ∂₀G = diag(0, 4), ∂₁G = 0, so Γ₁₀₁ = Γ₁₁₀ = 2, Γ₀₁₁ = −2
/// let dg = [DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, 4.0]), DMatrix::zeros(2, 2)];
/// let mut first = vec![DMatrix::zeros(2, 2); 2];
/// christoffel_first_kind(&dg, &mut first);
/// assert_eq!((first[1][(0, 1)], first[1][(1, 0)], first[0][(1, 1)]), (2.0, 2.0, -2.0));
/// ```
#[inline]
pub fn christoffel_first_kind<M, O>(dg: &[M], first: &mut [O])
where
    M: std::ops::Index<(usize, usize), Output = f64>,
    O: std::ops::IndexMut<(usize, usize), Output = f64>,
{
    let n = dg.len();
    debug_assert_eq!(first.len(), n);
    for (k, fk) in first.iter_mut().enumerate() {
        // symmetric in (i, j): fill j ≥ i, mirror
        for j in 0..n {
            for i in 0..=j {
                let x = first_kind(dg[i][(j, k)], dg[j][(i, k)], dg[k][(i, j)]);
                fk[(i, j)] = x;
                fk[(j, i)] = x;
            }
        }
    }
}

/// `Γₖᵢⱼ = ½ (∂ᵢ gⱼₖ + ∂ⱼ gᵢₖ − ∂ₖ gᵢⱼ)` from its three partials: the one home of the
/// formula, for [`christoffel_first_kind`] and [`christoffel_first_kind_packed`].
#[inline(always)]
fn first_kind(di_gjk: f64, dj_gik: f64, dk_gij: f64) -> f64 {
    0.5 * (di_gjk + dj_gik - dk_gij)
}

/// [`christoffel_first_kind`] into the packed layout of a run-time-sized tensor: `dg[k]` is
/// `∂ₖG` (`n × n`, column-major, symmetric) and `out` (`n × n(n+1)/2`, column-major) gets
/// one column per symmetric pair `i ≤ j`, `p(i, j) = j (j + 1) / 2 + i`, holding `Γₖᵢⱼ` over
/// `k` (`Γₖᵢⱼ = Γₖⱼᵢ`). That is the block of right-hand sides that raises the index
/// (`Γᵏᵢⱼ = Σₗ gᵏˡ Γₗᵢⱼ` is `G⁻¹` times it), so it is assembled straight there, a column
/// at a time: by the symmetry of `∂G`, `∂ᵢ gⱼₖ` and `∂ⱼ gᵢₖ` are columns `j` of `∂ᵢG` and
/// `i` of `∂ⱼG`.
///
/// # Example
/// ```
/// use covariant_geom::connection::christoffel_first_kind_packed;
/// // G(q) = diag(1, q₀²) at q₀ = 2: ∂₀G = diag(0, 4), ∂₁G = 0
/// let (d0, d1) = ([0.0, 0.0, 0.0, 4.0], [0.0; 4]);
/// let mut out = [0.0; 6]; // 2 × 3: pairs (0, 0), (0, 1), (1, 1)
/// christoffel_first_kind_packed(&[&d0, &d1], &mut out);
/// // Γ₁₀₁ = 2 (pair (0, 1), row 1) and Γ₀₁₁ = −2 (pair (1, 1), row 0)
/// assert_eq!(out, [0.0, 0.0, 0.0, 2.0, -2.0, 0.0]);
/// ```
pub fn christoffel_first_kind_packed(dg: &[&[f64]], out: &mut [f64]) {
    let n = dg.len();
    assert!(
        dg.iter().all(|d| d.len() == n * n) && out.len() == n * n * (n + 1) / 2,
        "christoffel_first_kind_packed: n partials of n × n and an n × n(n+1)/2 output"
    );
    for j in 0..n {
        for i in 0..=j {
            let p = j * (j + 1) / 2 + i;
            let col = &mut out[p * n..(p + 1) * n];
            let (di, dj) = (&dg[i][j * n..(j + 1) * n], &dg[j][i * n..(i + 1) * n]);
            let ij = i + n * j;
            for (k, ((x, &a), &b)) in col.iter_mut().zip(di).zip(dj).enumerate() {
                *x = first_kind(a, b, dg[k][ij]);
            }
        }
    }
}

/// `second[k] = Σₗ ginv[(k, l)] first[l]`: raises the first index of a tensor stored as `N`
/// matrices (the second-kind Christoffel symbols from the first kind), `N⁴` multiply-adds.
///
/// It is a matrix product `(N × N) · (N × N²)`. Below `N = 6` it is one axpy of the `N × N`
/// matrices per nonzero `gᵏˡ` (zeros skipped: `N³` for a diagonal metric); from `N = 6` a
/// register-blocked kernel (4 rows of `ginv` by 8 consecutive entries of the matrices at a time). On x86-64 CPUs with AVX2 and FMA
/// (detected at run time) the kernel is compiled for them; elsewhere it uses the baseline
/// instruction set.
#[inline]
pub fn raise_index<const N: usize>(
    ginv: &SMatrix<f64, N, N>,
    first: &[SMatrix<f64, N, N>; N],
    second: &mut [SMatrix<f64, N, N>; N],
) {
    if N < 6 {
        // small: an axpy of the N × N matrices per nonzero gᵏˡ (a diagonal metric, as most
        // built-in spaces have, costs N³ instead of N⁴), inlined into the caller
        for (k, sk) in second.iter_mut().enumerate() {
            *sk = SMatrix::zeros();
            for (l, fl) in first.iter().enumerate() {
                let a = ginv[(k, l)];
                if a != 0.0 {
                    *sk += fl * a;
                }
            }
        }
        return;
    }
    raise_index_blocked(ginv, first, second);
}

/// [`raise_index`] from `N = 6`: the register-blocked kernel, compiled for AVX2 and FMA where
/// the CPU has them (out of line: it is large).
#[inline(never)]
fn raise_index_blocked<const N: usize>(
    ginv: &SMatrix<f64, N, N>,
    first: &[SMatrix<f64, N, N>; N],
    second: &mut [SMatrix<f64, N, N>; N],
) {
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma") {
        // SAFETY: the CPU supports AVX2 and FMA, checked just above.
        unsafe { raise_index_avx2_fma(ginv, first, second) };
        return;
    }
    raise_index_kernel::<N, false>(ginv, first, second);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn raise_index_avx2_fma<const N: usize>(
    ginv: &SMatrix<f64, N, N>,
    first: &[SMatrix<f64, N, N>; N],
    second: &mut [SMatrix<f64, N, N>; N],
) {
    raise_index_kernel::<N, true>(ginv, first, second);
}

/// The kernel of [`raise_index`]; `FMA` selects fused multiply-adds (only where the CPU has them,
/// else `mul_add` would be a slow library call).
#[inline(always)]
fn raise_index_kernel<const N: usize, const FMA: bool>(
    ginv: &SMatrix<f64, N, N>,
    first: &[SMatrix<f64, N, N>; N],
    second: &mut [SMatrix<f64, N, N>; N],
) {
    const W: usize = 8; // entries per block
    const R: usize = 4; // rows of ginv per block
    #[inline(always)]
    fn madd<const FMA: bool>(a: f64, b: f64, c: f64) -> f64 {
        if FMA { a.mul_add(b, c) } else { a * b + c }
    }
    let nn = N * N;
    let full = nn - nn % W;
    let rows = N - N % R;
    for p in (0..full).step_by(W) {
        for k0 in (0..rows).step_by(R) {
            let mut acc = [[0.0f64; W]; R];
            for (l, fl) in first.iter().enumerate() {
                let f: &[f64; W] = fl.as_slice()[p..p + W].try_into().expect("block");
                for (r, acc_r) in acc.iter_mut().enumerate() {
                    let a = ginv[(k0 + r, l)];
                    for w in 0..W {
                        acc_r[w] = madd::<FMA>(a, f[w], acc_r[w]);
                    }
                }
            }
            for (r, acc_r) in acc.iter().enumerate() {
                second[k0 + r].as_mut_slice()[p..p + W].copy_from_slice(acc_r);
            }
        }
        for k in rows..N {
            let mut acc = [0.0f64; W];
            for (l, fl) in first.iter().enumerate() {
                let a = ginv[(k, l)];
                let f = &fl.as_slice()[p..p + W];
                for w in 0..W {
                    acc[w] = madd::<FMA>(a, f[w], acc[w]);
                }
            }
            second[k].as_mut_slice()[p..p + W].copy_from_slice(&acc);
        }
    }
    for p in full..nn {
        for (k, sk) in second.iter_mut().enumerate() {
            let mut s = 0.0;
            for (l, fl) in first.iter().enumerate() {
                s = madd::<FMA>(ginv[(k, l)], fl.as_slice()[p], s);
            }
            sk.as_mut_slice()[p] = s;
        }
    }
}

/// The Christoffel symbols of `metric` at `q` (both kinds).
///
/// # Errors
/// If the metric is not positive definite or not finite at `q`.
pub fn christoffel<G: Metric<N> + ?Sized, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
) -> Result<Christoffel<N>, GeomError> {
    Ok(LeviCivita::at(metric, q)?.christoffel())
}

/// The covariant derivative of a vector field `W(t)` along a curve `c(t)`:
/// `D W / dt = W' + Γ(c', W)`, given `c(t) = q`, `c'(t) = dq`, `W(t) = w`, `W'(t) = dw`.
///
/// # Errors
/// If the metric is invalid at `q`.
pub fn covariant_derivative_along<G: Metric<N> + ?Sized, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
    dq: &SVector<f64, N>,
    w: &SVector<f64, N>,
    dw: &SVector<f64, N>,
) -> Result<SVector<f64, N>, GeomError> {
    Ok(dw + LeviCivita::at(metric, q)?.gamma(dq, w))
}

/// The covariant derivative `∇_X Y` of the vector field `Y` along the vector field `X` at `q`:
/// `DY(q) X(q) + Γ(X, Y)` (the derivative of `Y` by one directional AD pass).
///
/// # Errors
/// If the metric is invalid at `q`.
pub fn covariant_derivative<G, X, Y, const N: usize>(
    metric: &G,
    x: &X,
    y: &Y,
    q: &SVector<f64, N>,
) -> Result<SVector<f64, N>, GeomError>
where
    G: Metric<N> + ?Sized,
    X: SmoothMap<N, N> + ?Sized,
    Y: SmoothMap<N, N> + ?Sized,
{
    let xv = x.value(q);
    let (yv, dy_x) = y.push_forward(q, &xv);
    Ok(dy_x + LeviCivita::at(metric, q)?.gamma(&xv, &yv))
}

/// The geodesic equation `q'' = −Γ(q', q')` of a metric as a [`SecondOrderSystem`].
#[derive(Clone, Copy, Debug)]
pub struct Geodesic<'a, G: ?Sized>(pub &'a G);

impl<G: Metric<N> + ?Sized, const N: usize> SecondOrderSystem<SVector<f64, N>> for Geodesic<'_, G> {
    type Error = GeomError;
    #[inline]
    fn acceleration(
        &self,
        _t: f64,
        q: &SVector<f64, N>,
        v: &SVector<f64, N>,
    ) -> Result<SVector<f64, N>, GeomError> {
        Ok(-self.0.gamma_vv(q, v)?)
    }
    fn check_domain(&self, q: &SVector<f64, N>) -> Result<(), GeomError> {
        self.0.check_domain(q)
    }
    fn hamiltonian(
        &self,
    ) -> Option<&dyn crate::hamiltonian::HamiltonianSystem<SVector<f64, N>, Error = GeomError>>
    {
        Some(self)
    }
}

/// The geodesic with `c(0) = q`, `c'(0) = v` over `t ∈ [0, t1]`, sampled every `sample_dt`.
///
/// # Errors
/// If the integration fails (see [`IntegrateError`]).
pub fn geodesic<G: Metric<N> + ?Sized, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
    v: &SVector<f64, N>,
    t1: f64,
    method: &Method,
    sample_dt: Option<f64>,
) -> Result<Trajectory<SVector<f64, N>>, IntegrateError<GeomError>> {
    let opts = IntegrateOptions::new(*method, t1).sampling(sample_dt);
    integrate::integrate(&Geodesic(metric), q, v, &opts)
}

/// A [`Projection`] that keeps `g(v, v)` at `value` along a geodesic (the first integral every
/// geodesic has, whatever the signature): after each step the velocity is moved along
/// `G v`, the coordinate gradient of `v ↦ g(v, v)`, by Newton's method on the scalar equation
/// `g(v − s G v, v − s G v) = value` (the smallest such correction in the coordinate norm, to
/// first order). It keeps a null geodesic null and a timelike one in proper time, as
/// [`crate::LevelSet`] keeps a constrained motion on its constraint.
///
/// # Example
/// ```
/// use covariant_geom::{Metric, connection::ConstantSpeed, integrate::Projection, spaces::Minkowski};
/// use nalgebra::Vector4;
/// let mut q = Vector4::zeros();
/// let mut v = Vector4::new(1.0, 0.999, 0.0, 0.0); // almost null
/// ConstantSpeed { metric: &Minkowski::<4>, value: 0.0 }.project(&mut q, &mut v).unwrap();
/// assert!(Minkowski::<4>.inner(&q, &v, &v).abs() < 1e-15);
/// ```
#[derive(Clone, Copy, Debug)]
pub struct ConstantSpeed<'a, G: ?Sized> {
    /// The metric.
    pub metric: &'a G,
    /// The value `g(v, v)` to keep (`−1` for proper time, `0` for light, `1` for arc length).
    pub value: f64,
}

impl<G: Metric<N> + ?Sized, const N: usize> Projection<SVector<f64, N>> for ConstantSpeed<'_, G> {
    fn project(&self, q: &mut SVector<f64, N>, v: &mut SVector<f64, N>) -> Result<(), GeomError> {
        let g = self.metric.matrix(q);
        for _ in 0..4 {
            let gv = g * *v;
            let residual = gv.dot(v) - self.value;
            let gg = gv.norm_squared();
            if residual.abs() <= 4.0 * f64::EPSILON * gg.sqrt() * v.norm() || gg == 0.0 {
                break;
            }
            *v -= gv * (residual / (2.0 * gg));
        }
        if all_finite_fold(v.as_slice()) {
            Ok(())
        } else {
            Err(GeomError::NonFinite {
                what: "velocity after the constant-speed projection",
                q: q.iter().copied().collect(),
            })
        }
    }
}

/// A geodesic with `c(0) = q`, `c'(0) = v`, classified by its causal character and integrated
/// with the first integral `g(c', c')` held at its initial value by [`ConstantSpeed`]. For a
/// Lorentzian metric: timelike (`g(v, v) < 0`, a massive particle), null (light) or spacelike;
/// a Riemannian metric's geodesics are all spacelike.
///
/// # Example
/// ```
/// use covariant_geom::{connection::geodesic_with_character, integrate::Method};
/// use covariant_geom::{metric::CausalCharacter, spaces::Minkowski};
/// use nalgebra::Vector4;
/// let (kind, traj) = geodesic_with_character(&Minkowski::<4>, &Vector4::zeros(),
///     &Vector4::new(1.0, 1.0, 0.0, 0.0), 2.0, &Method::dopri5(1e-10), None, 1e-12).unwrap();
/// assert_eq!(kind, CausalCharacter::Null);
/// assert!((traj.last().1 - Vector4::new(2.0, 2.0, 0.0, 0.0)).norm() < 1e-12);
/// ```
///
/// # Errors
/// If the integration fails (see [`IntegrateError`]).
#[allow(clippy::type_complexity)]
pub fn geodesic_with_character<G: Metric<N> + ?Sized, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
    v: &SVector<f64, N>,
    t1: f64,
    method: &Method,
    sample_dt: Option<f64>,
    null_tol: f64,
) -> Result<(CausalCharacter, Trajectory<SVector<f64, N>>), IntegrateError<GeomError>> {
    let gvv = metric.inner(q, v, v);
    let kind = CausalCharacter::of(gvv, v.norm_squared(), null_tol);
    let value = if kind == CausalCharacter::Null {
        0.0
    } else {
        gvv
    };
    let projection = ConstantSpeed { metric, value };
    let opts = IntegrateOptions::new(*method, t1)
        .sampling(sample_dt)
        .projected_by(&projection);
    let traj = integrate::integrate(&Geodesic(metric), q, v, &opts)?;
    Ok((kind, traj))
}

/// The exponential map `exp_q(v) = c(1)` for the geodesic with `c(0) = q`, `c'(0) = v`,
/// integrated at relative tolerance `rtol` by the adaptive method [`Method::adaptive`] picks
/// (DOP853 from `rtol ≤ 1e-7`, where it needs fewer evaluations, else Dormand-Prince 5(4)).
///
/// # Example
/// ```
/// use covariant_geom::{connection::exp, spaces::SphereSpherical};
/// use nalgebra::Vector2;
/// use std::f64::consts::FRAC_PI_2;
/// // From the equator, the geodesic heading north reaches the pole after π/2.
/// let p = exp(&SphereSpherical::unit(), &Vector2::new(FRAC_PI_2, 0.0), &Vector2::new(-1.0, 0.0), 1e-10).unwrap();
/// assert!((p[0] - (FRAC_PI_2 - 1.0)).abs() < 1e-9);
/// ```
///
/// # Errors
/// If the integration fails (see [`IntegrateError`]).
pub fn exp<G: Metric<N> + ?Sized, const N: usize>(
    metric: &G,
    q: &SVector<f64, N>,
    v: &SVector<f64, N>,
    rtol: f64,
) -> Result<SVector<f64, N>, IntegrateError<GeomError>> {
    let mut end = *q;
    let opts = IntegrateOptions::new(Method::adaptive(rtol), 1.0);
    integrate::integrate_with(&Geodesic(metric), q, v, &opts, &mut |s| {
        end = *s.q1;
    })?;
    Ok(end)
}

/// Parallel transport of `w0` along a curve `t ↦ (c(t), c'(t))` from `t0` to `t1`: solves
/// `W' = −Γ(c', W)` with classical RK4 in `steps` steps. The curve can be a closure or a sampled
/// [`Trajectory`] (through [`Trajectory::at`]).
///
/// # Errors
/// If the metric is invalid somewhere on the curve, or `steps == 0`.
pub fn parallel_transport<G, C, const N: usize>(
    metric: &G,
    curve: C,
    t0: f64,
    t1: f64,
    w0: &SVector<f64, N>,
    steps: usize,
) -> Result<SVector<f64, N>, GeomError>
where
    G: Metric<N> + ?Sized,
    C: Fn(f64) -> (SVector<f64, N>, SVector<f64, N>),
{
    if steps == 0 {
        return Err(GeomError::InvalidArgument {
            name: "steps",
            reason: "must be positive".into(),
        });
    }
    let mut rhs = |t: f64, w: &SVector<f64, N>| -> Result<SVector<f64, N>, GeomError> {
        let (q, dq) = curve(t);
        metric.check_domain(&q)?;
        Ok(-LeviCivita::at(metric, &q)?.gamma(&dq, w))
    };
    let h = (t1 - t0) / steps as f64;
    let mut w = *w0;
    for k in 0..steps {
        w = integrate::rk4_first_order_step(&mut rhs, t0 + h * k as f64, &w, h)?;
    }
    Ok(w)
}
