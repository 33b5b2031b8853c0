//! One-sided contact: a surface `S = Φ⁻¹(0)` that the tool may touch and leave but not cross
//! (`Φ(x) ≥ 0` is the admissible side), with lift-off, touchdown and the plastic impact.
//!
//! The actuators apply any feedback law `τ(q, v)` (a [`Controller`]); its closed loop without
//! the surface is the *free* dynamics `a_free = M⁻¹(τ − C v − dU)`. In *contact* the surface
//! adds the reaction `f dΨ` (a covector; `f ≥ 0` pushes towards `Φ > 0`), and
//!
//! ```text
//! D q'/dt = u_free + f grad_g Ψ,      f = −(Hess Ψ(v, v) + dΨ(u_free) + 2α Ψ' + β² Ψ) / |grad_g Ψ|²,
//! ```
//!
//! which is Theorem 3.3's multiplier for the motion `u_free` wants, i.e. the Lagrange multiplier
//! of the KKT system `[M Jᵀ; J 0][a; −f] = [τ − b; −J̇ v]` (computed by the one home of that
//! formula, [`crate::contact`](mod@crate::contact), with the spray replaced by the free acceleration). The Cartesian
//! normal force on the tool is `f ∇Φ(x)`, of size `f |∇Φ|` newtons.
//!
//! A surface can only push (Signorini's condition, frictionless): the motion is hybrid.
//! - **Lift-off**: in contact, when `f` falls through 0 the tool leaves the surface with its
//!   velocity unchanged (`Φ = Φ' = 0` there, and `Φ'' = f |grad Ψ|²` changes sign with `f`).
//! - **Touchdown**: in free motion, when `Φ(x(q))` falls through 0.
//! - **Plastic impact** at touchdown: the velocity is projected g-orthogonally onto `T_q N`,
//!   `v⁺ = v⁻ − grad Ψ dΨ(v⁻) / |grad Ψ|²`, the impulse `−dΨ(v⁻)/|grad Ψ|² dΨ` that stops the
//!   normal motion (the geometric impulse: the nearest admissible velocity in the kinetic-energy
//!   norm). By Pythagoras in `g` the kinetic energy lost is `½ |v⁻_⊥|²_g = ½ dΨ(v⁻)² / |grad Ψ|²`,
//!   which each [`Impact`] reports (with the kinetic energies either side, which the tests check
//!   against it). After the impact the tool stays in contact if `f(q, v⁺) > 0`, and otherwise
//!   leaves at once.
//!
//! Both events are located by root finding on the integrator's dense output
//! ([`covariant_geom::integrate::integrate_until`]), so to the integrator's accuracy.
//!
//! Where it fails: only sign changes visible at step ends are found (a graze within one step is
//! missed); an accumulation of impacts in finite time (Zeno, a ball bouncing to rest — a
//! plastic impact has none, but an immediate lift-off after every impact could chatter) stops
//! at [`HybridOptions::max_events`] with a typed error; and `f` is the frictionless reaction
//! only.
//!
//! # Example
//! ```
//! use covariant_control::hybrid::{HybridOptions, simulate_unilateral};
//! use covariant_control::{Plane, Tool, ToolRegulator};
//! use covariant_mechanics::{Lagrangian, sample_models::paper_arm};
//! use nalgebra::{Vector2, Vector3};
//! let arm = Lagrangian::<2>::new(paper_arm(), Vector3::new(0.0, -9.81, 0.0)).unwrap();
//! let tool = Tool::<2, 2>::end_of_planar_arm(arm.chain()).unwrap();
//! // a table y ≥ −0.3 under the tool, and a target 10 cm beneath it: the regulator presses on it
//! let table = Plane::new(Vector2::new(0.0, 1.0), -0.3).unwrap();
//! let reg = ToolRegulator::new(tool, Vector2::new(0.6, -0.4), 100.0, 10.0).unwrap();
//! let q0 = Vector2::new(-0.2, 0.3);
//! let run = simulate_unilateral(&arm, &reg, &table, &q0, &Vector2::zeros(), 3.0, &HybridOptions::default()).unwrap();
//! assert_eq!(run.impacts.len(), 1); // it lands once, plastically, and stays
//! assert!(run.impacts[0].energy_lost > 0.0);
//! // resting on the table at the end, pressed with the force k₁ · 0.1 m = 10 N
//! let last = run.samples.last().unwrap();
//! assert!(last.in_contact && (last.normal_force - 10.0).abs() < 1e-3);
//! assert!((last.sample.tool.y + 0.3).abs() < 1e-9);
//! ```

use crate::contact::{ContactOf, Stabilization, normal_contact};
use crate::error::ControlError;
use crate::simulation::{Controller, SampleOf, SimulationOf};
use crate::surface::{Surface, constraint_jet};
use covariant_geom::integrate::{
    IntegrateOptions, Method, SecondOrderSystem, Stats, Step, integrate_until,
};
use covariant_mechanics::Model;
use covariant_mechanics::model::JointAllocator;
use nalgebra::{Const, DefaultAllocator, Dim, Dyn, OVector, SVector};

/// Options of [`simulate_unilateral`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HybridOptions {
    /// The integration method: an explicit one ([`Method::Dopri5`] or [`Method::Rk4`]), whose
    /// dense output locates the events.
    pub method: Method,
    /// The output sampling interval, s (the event instants are sampled too).
    pub sample_dt: f64,
    /// Tolerance on `|Φ(x(q₀))|` and `|dΨ(v₀)|` for a start in contact.
    pub start_tol: f64,
    /// The most mode switches (lift-offs and touchdowns) a run may have: more is reported as
    /// an accumulation of events ([`ControlError::InvalidParameter`] naming `max_events`).
    pub max_events: usize,
    /// Baumgarte stabilization of the contact constraint in contact phases.
    pub stabilization: Stabilization,
}

impl Default for HybridOptions {
    /// Dormand-Prince at `rtol = 1e-10`, samples every 10 ms, start tolerance `1e-9`, at most
    /// 1000 events, no stabilization.
    fn default() -> Self {
        HybridOptions {
            method: Method::dopri5(1e-10),
            sample_dt: 0.01,
            start_tol: 1e-9,
            max_events: 1000,
            stabilization: Stabilization::default(),
        }
    }
}

/// One output sample of a hybrid run, for `Q` joints: the closed-loop sample (with
/// `psi = Φ(x(q))`, the tool's clearance, `0` in contact) and the contact's state.
#[derive(Clone, Debug, PartialEq)]
pub struct HybridSampleOf<Q: Dim, const D: usize>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    /// Time, state, tool position, `V`, `E`, `Φ(x(q))` as `psi`, and the control size.
    pub sample: SampleOf<Q, D>,
    /// Whether the tool is on the surface (the contact phase).
    pub in_contact: bool,
    /// The multiplier `f` of the reaction `f dΨ` (`0` in free motion).
    pub lambda: f64,
    /// The size of the Cartesian normal force on the tool, `f |∇Φ(x)|`, N (`0` in free motion).
    pub normal_force: f64,
}

/// A hybrid-run sample of a chain whose size `N` is fixed at compile time.
pub type HybridSample<const N: usize, const D: usize> = HybridSampleOf<Const<N>, D>;

/// A touchdown and its plastic impact.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Impact {
    /// The touchdown time, s.
    pub t: f64,
    /// The normal speed `|v⁻_⊥|_g = |dΨ(v⁻)| / |grad Ψ|_g` the impact removed.
    pub normal_speed: f64,
    /// The kinetic energy lost, `½ |v⁻_⊥|²_g`, J.
    pub energy_lost: f64,
    /// `½ |v⁻|²_g` just before.
    pub kinetic_before: f64,
    /// `½ |v⁺|²_g` just after.
    pub kinetic_after: f64,
}

/// A hybrid run: samples, the event times and the impacts, for `Q` joints.
#[derive(Clone, Debug, PartialEq)]
pub struct HybridSimulationOf<Q: Dim, const D: usize>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    /// The samples (on the sampling grid, plus one at each event).
    pub samples: Vec<HybridSampleOf<Q, D>>,
    /// The lift-off times, s.
    pub liftoffs: Vec<f64>,
    /// The touchdowns, with their impacts.
    pub impacts: Vec<Impact>,
    /// The target `x_d` of the controller.
    pub target: SVector<f64, D>,
    /// Integrator counters, summed over the phases.
    pub stats: Stats,
}

/// A hybrid run of a chain whose size `N` is fixed at compile time.
pub type HybridSimulation<const N: usize, const D: usize> = HybridSimulationOf<Const<N>, D>;
/// A hybrid run of a chain whose size is known at run time.
pub type DynHybridSimulation<const D: usize> = HybridSimulationOf<Dyn, D>;

impl<Q: Dim, const D: usize> HybridSimulationOf<Q, D>
where
    DefaultAllocator: JointAllocator<Q, D>,
{
    /// `|x − x_d|` at the end.
    pub fn final_error(&self) -> f64 {
        self.samples
            .last()
            .map_or(f64::NAN, |s| (s.sample.tool - self.target).norm())
    }

    /// The touchdown times, s.
    pub fn touchdowns(&self) -> Vec<f64> {
        self.impacts.iter().map(|i| i.t).collect()
    }

    /// The energy lost at each impact, J.
    pub fn energy_lost(&self) -> Vec<f64> {
        self.impacts.iter().map(|i| i.energy_lost).collect()
    }

    /// The run as a [`SimulationOf`] (its samples with `psi = Φ(x(q))`, for the reports that
    /// read one), with the settling tolerance `settle_tol`. It is not a constrained run: the
    /// tool leaves the surface, so no constraint drift is reported.
    pub fn simulation(&self, settle_tol: f64) -> SimulationOf<Q, D> {
        SimulationOf {
            samples: self.samples.iter().map(|s| s.sample.clone()).collect(),
            target: self.target,
            constrained: false,
            stats: self.stats,
            record: crate::simulation::Record::Full,
            settle_tol,
        }
    }

    /// The intervals `[t_lift-off, t_touchdown]` of free motion that follow a contact phase
    /// (the last one open-ended at the horizon), for the figure's shading.
    pub fn liftoff_intervals(&self) -> Vec<(f64, f64)> {
        let end = self.samples.last().map_or(0.0, |s| s.sample.t);
        self.liftoffs
            .iter()
            .map(|&t0| {
                let t1 = self
                    .impacts
                    .iter()
                    .map(|i| i.t)
                    .find(|&t| t >= t0)
                    .unwrap_or(end);
                (t0, t1)
            })
            .collect()
    }
}

/// The free closed loop: the controller's own acceleration.
struct Free<'a, M, C, const D: usize> {
    system: &'a M,
    controller: &'a C,
}

impl<M: Model, C: Controller<M, D>, const D: usize> SecondOrderSystem<OVector<f64, M::Dim>>
    for Free<'_, M, C, D>
where
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    type Error = ControlError;
    fn acceleration(
        &self,
        _t: f64,
        q: &OVector<f64, M::Dim>,
        v: &OVector<f64, M::Dim>,
    ) -> Result<OVector<f64, M::Dim>, ControlError> {
        self.controller.acceleration(self.system, q, v)
    }
}

/// The closed loop in contact: the free acceleration plus the surface's reaction.
struct InContact<'a, M, C, S, const D: usize> {
    system: &'a M,
    controller: &'a C,
    surface: &'a S,
    stabilization: Stabilization,
}

impl<M: Model, C: Controller<M, D>, S: Surface<D>, const D: usize> InContact<'_, M, C, S, D>
where
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    /// The acceleration `a_free + f grad Ψ` and the contact terms.
    #[allow(clippy::type_complexity)]
    fn reaction(
        &self,
        q: &OVector<f64, M::Dim>,
        v: &OVector<f64, M::Dim>,
    ) -> Result<(OVector<f64, M::Dim>, ContactOf<M::Dim>), ControlError> {
        let a_free = self.controller.acceleration(self.system, q, v)?;
        let tool = self.controller.regulator().tool.jet(self.system, q, v)?;
        let jet = constraint_jet(self.surface, &tool, v);
        let gradient = self.system.sharp(q, &jet.differential)?;
        // Ψ'' = vᵀ∇²Ψ v + dΨ(a) = 0 with a = a_free + f grad Ψ: Theorem 3.3's multiplier with
        // the spray Γ(v, v) replaced by −a_free
        let c = normal_contact(
            q,
            &jet,
            v,
            gradient,
            &(-&a_free),
            &self.stabilization,
            f64::INFINITY,
        )?;
        Ok((a_free + &c.normal_force, c))
    }
}

impl<M: Model, C: Controller<M, D>, S: Surface<D>, const D: usize>
    SecondOrderSystem<OVector<f64, M::Dim>> for InContact<'_, M, C, S, D>
where
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    type Error = ControlError;
    fn acceleration(
        &self,
        _t: f64,
        q: &OVector<f64, M::Dim>,
        v: &OVector<f64, M::Dim>,
    ) -> Result<OVector<f64, M::Dim>, ControlError> {
        Ok(self.reaction(q, v)?.0)
    }
}

/// Simulates `system` under `controller` with the tool kept on the side `Φ ≥ 0` of `surface`
/// by a one-sided, frictionless contact (see the [module docs](self)), from `(q0, v0)` over
/// `[0, horizon]`.
///
/// A start with `|Φ(x(q₀))| ≤ start_tol` and `|dΨ(v₀)| ≤ start_tol` is in contact if the
/// reaction there pushes (`f > 0`), and free otherwise; a start with `Φ > start_tol` is free.
///
/// # Errors
/// [`ControlError::InvalidParameter`] for a non-finite or ill-sized initial state, a start on
/// the wrong side of the surface (`Φ(x(q₀)) < −start_tol`) or on it with a normal velocity, an
/// implicit or constrained method (`method`), a non-positive `sample_dt`, or more than
/// `max_events` events; [`ControlError::Integration`] when a phase's integration fails; the
/// controller's and the contact force's errors (a vanishing `grad Ψ` is
/// [`covariant_geom::GeomError::RankDeficient`]).
pub fn simulate_unilateral<M, C, S, const D: usize>(
    system: &M,
    controller: &C,
    surface: &S,
    q0: &OVector<f64, M::Dim>,
    v0: &OVector<f64, M::Dim>,
    horizon: f64,
    options: &HybridOptions,
) -> Result<HybridSimulationOf<M::Dim, D>, ControlError>
where
    M: Model,
    C: Controller<M, D>,
    S: Surface<D>,
    DefaultAllocator: JointAllocator<M::Dim, D>,
{
    let invalid =
        |name: &'static str, reason: String| ControlError::InvalidParameter { name, reason };
    if !matches!(options.method, Method::Dopri5(_) | Method::Rk4 { .. }) {
        return Err(invalid(
            "method",
            format!(
                "a hybrid run needs an explicit method with dense output (dopri5 or rk4), got {}",
                options.method.name()
            ),
        ));
    }
    if !(options.sample_dt.is_finite() && options.sample_dt > 0.0) {
        return Err(invalid(
            "sample_dt",
            format!("must be positive, got {}", options.sample_dt),
        ));
    }
    for (what, x) in [("q0", q0), ("v0", v0)] {
        system
            .check_vector(what, x)
            .map_err(|e| invalid("initial state", e.to_string()))?;
    }
    let free = Free::<M, C, D> { system, controller };
    let contact = InContact::<M, C, S, D> {
        system,
        controller,
        surface,
        stabilization: options.stabilization,
    };
    let tool = &controller.regulator().tool;
    let phi = |q: &OVector<f64, M::Dim>| -> Result<f64, ControlError> {
        Ok(surface.phi(&tool.position(system, q)?))
    };
    let (mut q, mut v) = (q0.clone(), v0.clone());
    let mut liftoffs = Vec::new();
    let mut impacts = Vec::new();
    // (t, q, v, in contact) of every sample, evaluated once the run is done
    #[allow(clippy::type_complexity)]
    let mut raw: Vec<(f64, OVector<f64, M::Dim>, OVector<f64, M::Dim>, bool)> = Vec::new();
    let mut stats = Stats::default();

    let phi0 = phi(&q)?;
    let mut in_contact = if phi0.is_nan() || phi0 < -options.start_tol {
        return Err(invalid(
            "initial state",
            format!("the tool starts beyond the one-sided surface: Phi(x(q0)) = {phi0:.3e}"),
        ));
    } else if phi0 <= options.start_tol {
        let tool_jet = tool.jet(system, &q, &v)?;
        let rate = constraint_jet(surface, &tool_jet, &v).differential.dot(&v);
        if rate.abs() > options.start_tol {
            return Err(invalid(
                "initial state",
                format!(
                    "the tool starts on the one-sided surface with a normal velocity: \
                     dPsi(v0) = {rate:.3e}"
                ),
            ));
        }
        contact.reaction(&q, &v)?.1.lambda > 0.0
    } else {
        false
    };
    raw.push((0.0, q.clone(), v.clone(), in_contact));

    let mut t = 0.0;
    let mut next_sample = 1usize;
    let mut events = 0usize;
    while t < horizon {
        let opts = IntegrateOptions::new(options.method, horizon).starting_at(t);
        let mode = in_contact;
        let start_len = raw.len();
        let mut record = |step: Step<'_, OVector<f64, M::Dim>>| {
            loop {
                let ts = next_sample as f64 * options.sample_dt;
                if ts > step.t1 + 1e-12 * (1.0 + step.t1.abs()) || ts > horizon {
                    break;
                }
                let (qs, vs) = step.interpolate(ts.min(step.t1));
                raw.push((ts, qs, vs, mode));
                next_sample += 1;
            }
        };
        let (phase, crossing) = if in_contact {
            integrate_until(
                &contact,
                &q,
                &v,
                &opts,
                &mut |_t, q, v| Ok(contact.reaction(q, v)?.1.lambda),
                &mut record,
            )
        } else {
            integrate_until(&free, &q, &v, &opts, &mut |_t, q, _v| phi(q), &mut record)
        }
        .map_err(ControlError::from)?;
        stats.accepted += phase.accepted;
        stats.rejected += phase.rejected;
        stats.evaluations += phase.evaluations;
        let Some(c) = crossing else {
            break;
        };
        // the samples the observer took past the event belong to the other phase: retake them
        while raw.len() > start_len && raw.last().is_some_and(|s| s.0 > c.t) {
            raw.pop();
            next_sample -= 1;
        }
        events += 1;
        if events > options.max_events {
            return Err(invalid(
                "max_events",
                format!(
                    "more than {} lift-offs and touchdowns by t = {:.6} s: an accumulation of \
                     events (chattering contact)",
                    options.max_events, c.t
                ),
            ));
        }
        t = c.t;
        q = c.q;
        v = c.v;
        if in_contact {
            liftoffs.push(t);
            raw.push((t, q.clone(), v.clone(), true));
            in_contact = false;
        } else {
            raw.push((t, q.clone(), v.clone(), false));
            let tool_jet = tool.jet(system, &q, &v)?;
            let jet = constraint_jet(surface, &tool_jet, &v);
            let gradient = system.sharp(&q, &jet.differential)?;
            let norm2 = jet.differential.dot(&gradient);
            let rate = jet.differential.dot(&v);
            let kinetic_before = system.kinetic_energy(&q, &v)?;
            // plastic impact: v⁺ = v⁻ − grad Ψ dΨ(v⁻) / |grad Ψ|², only if it is approaching
            if rate < 0.0 && norm2 > 0.0 {
                v.axpy(-rate / norm2, &gradient, 1.0);
            }
            let kinetic_after = system.kinetic_energy(&q, &v)?;
            let normal_speed = rate.abs() / norm2.sqrt();
            impacts.push(Impact {
                t,
                normal_speed,
                energy_lost: 0.5 * rate * rate / norm2,
                kinetic_before,
                kinetic_after,
            });
            in_contact = contact.reaction(&q, &v)?.1.lambda > 0.0;
            if !in_contact {
                liftoffs.push(t);
            }
            raw.push((t, q.clone(), v.clone(), in_contact));
        }
    }

    let reg = controller.regulator();
    let mut samples = Vec::with_capacity(raw.len());
    for (t, q, v, in_contact) in raw {
        let x = reg.tool.position(system, &q)?;
        let (lambda, normal_force) = if in_contact {
            let f = contact.reaction(&q, &v)?.1.lambda;
            (f, f * surface.jet(&x).1.norm())
        } else {
            (0.0, 0.0)
        };
        let potential = reg.potential(system, &q)?;
        let tau = controller.torque(system, &q, &v)?;
        let sample = crate::simulation::sample_at(
            system,
            potential,
            &reg.tool,
            t,
            &q,
            &v,
            &tau,
            surface.phi(&x),
        )?;
        samples.push(HybridSampleOf {
            sample,
            in_contact,
            lambda,
            normal_force,
        });
    }
    Ok(HybridSimulationOf {
        samples,
        liftoffs,
        impacts,
        target: reg.target,
        stats,
    })
}
