//! Where the chain recursions keep their per-link scratch: Pinocchio's Model/Data split.
//!
//! The kernels of [`Chain`](crate::Chain) (the composite-rigid-body mass matrix and the
//! Newton-Euler bias forces, 3-D or planar; [`Chain::mass_matrix_in`] and
//! [`Chain::dynamics_in`]) are written once, over slices of per-link scratch that a
//! [`Workspace`] provides: [`Stack<N>`] gives stack arrays of the compile-time size `N` (what
//! [`Lagrangian<N>`](crate::Lagrangian) and [`KineticMetric<N>`](crate::KineticMetric) use, with
//! no allocation and loops the compiler sees with a constant length), [`Heap`] gives vectors of
//! the run-time size (what [`DynamicLagrangian`](crate::DynamicLagrangian) uses). Both sizes
//! therefore run the same arithmetic; the tests check that they agree to rounding on every
//! fixture.
//!
//! [`Chain::mass_matrix_in`]: crate::Chain::mass_matrix_in
//! [`Chain::dynamics_in`]: crate::Chain::dynamics_in
//!
//! # Example
//! ```
//! use covariant_mechanics::{sample_models::random_spatial, workspace::{Heap, Stack}};
//! let chain = random_spatial(3, 2);
//! let q = [0.3, -0.7, 1.1];
//! let (mut a, mut b) = ([0.0; 9], vec![0.0; 9]);
//! chain.mass_matrix_in::<Stack<3>, f64>(&q, &mut a);
//! chain.mass_matrix_in::<Heap, f64>(&q, &mut b);
//! assert_eq!(a.as_slice(), b.as_slice());
//! ```

/// A provider of per-link scratch buffers for the chain recursions: stack arrays for a size
/// fixed at compile time ([`Stack`]), vectors for a run-time size ([`Heap`]).
pub trait Workspace {
    /// A buffer of `E`s.
    type Buf<E: Copy>: AsMut<[E]> + AsRef<[E]>;

    /// The number of links the buffers hold for a chain with `dof` links: `N` for
    /// [`Stack<N>`] (a constant the compiler sees; `dof` must equal it), `dof` for [`Heap`].
    fn len(dof: usize) -> usize;

    /// A buffer of [`Workspace::len`]`(dof)` copies of `init`.
    fn buf<E: Copy>(dof: usize, init: E) -> Self::Buf<E>;
}

/// Stack arrays of `N` entries: the workspace of a size fixed at compile time. Never allocates.
#[derive(Clone, Copy, Debug)]
pub struct Stack<const N: usize>;

/// Vectors: the workspace of a size known only at run time.
#[derive(Clone, Copy, Debug)]
pub struct Heap;

impl<const N: usize> Workspace for Stack<N> {
    type Buf<E: Copy> = [E; N];

    #[inline(always)]
    fn len(dof: usize) -> usize {
        debug_assert_eq!(dof, N, "a Stack<{N}> workspace for a chain of {dof} links");
        N
    }

    #[inline(always)]
    fn buf<E: Copy>(_dof: usize, init: E) -> [E; N] {
        [init; N]
    }
}

impl Workspace for Heap {
    type Buf<E: Copy> = Vec<E>;

    #[inline(always)]
    fn len(dof: usize) -> usize {
        dof
    }

    #[inline(always)]
    fn buf<E: Copy>(dof: usize, init: E) -> Vec<E> {
        vec![init; dof]
    }
}
