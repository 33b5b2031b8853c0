//! Ready-made chains: the paper's two-link arm, planar n-link arms of uniform rods, and
//! random spatial chains for tests and benchmarks (Pinocchio's `sample-models` is the model).

use crate::body::RigidBody;
use crate::chain::Chain;
use crate::error::MechanicsError;
use crate::joint::{Joint, JointKind};
use crate::spatial::rpy;
use nalgebra::{Matrix3, Vector3};

/// A planar arm of uniform rods in the x-y plane, revolute joints about z. Link `k` lies along its
/// local +x with its centre of mass at mid-rod and inertia `J = m l² / 12` about it; joint `k + 1`
/// sits at the far end of rod `k`. `q = 0` is the arm stretched along +x; coordinates are
/// relative joint angles (see [`crate::AbsoluteFromRelative`] for the paper's absolute angles).
///
/// # Errors
/// If the slices differ in length or are empty, or a mass or length is not positive.
pub fn planar_rods(masses: &[f64], lengths: &[f64]) -> Result<Chain, MechanicsError> {
    if masses.len() != lengths.len() || masses.is_empty() {
        return Err(MechanicsError::Dimension {
            what: "planar arm lengths",
            expected: masses.len(),
            found: lengths.len(),
        });
    }
    let mut chain = Chain::new("base_link");
    let mut offset = 0.0;
    for (k, (&m, &l)) in masses.iter().zip(lengths).enumerate() {
        let name = format!("link{}", k + 1);
        let joint = Joint::revolute_z(&format!("joint{}", k + 1), Vector3::new(offset, 0.0, 0.0));
        chain.push(&name, joint, RigidBody::rod(&name, m, l)?);
        offset = l;
    }
    Ok(chain)
}

/// The paper's two-link arm with the parameters this project uses (the paper gives none):
/// `l₁ = l₂ = 0.5 m`, `m₁ = m₂ = 1 kg`, uniform rods (`J = m l² / 12`).
pub fn paper_arm() -> Chain {
    planar_rods(&[1.0, 1.0], &[0.5, 0.5]).expect("valid parameters")
}

/// A cart: one body of mass `mass` on a prismatic joint `slide` along the world x axis from
/// the origin (centre of mass on the joint, inertia `0.1 · 1`), so `M = mass` and, with
/// no gravity along x, `mass q'' = τ`: the simplest exactly solvable plant.
///
/// # Errors
/// If `mass` is not positive and finite.
///
/// # Example
/// ```
/// use covariant_mechanics::sample_models::cart;
/// assert_eq!(cart(2.5).unwrap().mass_matrix_dyn(&[0.3]).unwrap()[(0, 0)], 2.5);
/// ```
pub fn cart(mass: f64) -> Result<Chain, MechanicsError> {
    let joint = Joint::new(
        "slide",
        JointKind::Prismatic,
        Matrix3::identity(),
        Vector3::zeros(),
        Vector3::x(),
    )?;
    let body = RigidBody::new("cart", mass, Vector3::zeros(), Matrix3::identity() * 0.1)?;
    Ok(Chain::new("ground").with("cart", joint, body))
}

/// A reproducible random spatial chain of `n` revolute joints with general axes, random
/// placements, masses, centre-of-mass offsets and full inertia tensors (deterministic in `seed`).
pub fn random_spatial(n: usize, seed: u64) -> Chain {
    let mut state = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut uniform = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((state >> 11) as f64) / ((1u64 << 53) as f64)
    };
    let mut chain = Chain::new("base_link");
    for k in 0..n {
        let mut u = |lo: f64, hi: f64| lo + (hi - lo) * uniform();
        let rot = rpy(u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0));
        let t = Vector3::new(u(-0.1, 0.1), u(-0.1, 0.1), u(0.1, 0.25));
        let axis = Vector3::new(u(-1.0, 1.0), u(-1.0, 1.0), u(-1.0, 1.0) + 1.5);
        let joint = Joint::new(
            &format!("joint{}", k + 1),
            JointKind::Revolute,
            rot,
            t,
            axis,
        )
        .expect("random joint is valid");
        let mass = u(0.5, 3.0);
        let com = Vector3::new(u(-0.08, 0.08), u(-0.08, 0.08), u(0.0, 0.1));
        let r = rpy(u(-3.0, 3.0), u(-1.5, 1.5), u(-3.0, 3.0));
        let (a, b) = (u(0.002, 0.02), u(0.002, 0.02));
        let c = u((a - b).abs() + 1e-4, a + b);
        let inertia = r * Matrix3::from_diagonal(&Vector3::new(a, b, c)) * r.transpose();
        let inertia = (inertia + inertia.transpose()) * 0.5;
        let name = format!("link{}", k + 1);
        let body = RigidBody::new(&name, mass, com, inertia).expect("random body is valid");
        chain.push(&name, joint, body);
    }
    chain
}
