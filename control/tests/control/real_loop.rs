//! The real loop against independent truths: the energy dissipated by damping and friction
//! against the energy drop of a free swing, a saturated regulator against the motion under the
//! hand-computed torque, the zero-order hold against the exact discretization of a linear
//! system, the model-error controller's offset against the static equilibrium, the divergence
//! bound against the closed-form time a pushed cart reaches it, and the sensor noise's
//! specified stream.

use approx::{assert_abs_diff_eq, assert_relative_eq};
use covariant_control::noise::{Gaussian, SplitMix64, portable_ln};
use covariant_control::{
    Bounds, ControlError, DivergenceReason, ModelError, RealLoop, RealPlant, Record, Saturation,
    SensorNoise, SimOptions, Tool, ToolRegulator, simulate, simulate_real,
};
use covariant_geom::integrate::Method;
use covariant_mechanics::sample_models::{self, paper_arm, planar_rods};
use covariant_mechanics::{Bound, ChainScale, JointLimits, JointLosses, Lagrangian};
use nalgebra::{SVector, Vector1, Vector2, Vector3};

const GRAVITY: Vector3<f64> = Vector3::new(0.0, -9.81, 0.0);

/// A cart of mass `m` on a prismatic joint along world x with viscous damping `b`, no gravity:
/// `m q'' = τ − b q'`. Its tool is the cart's origin, so `x(q) = (q, 0)`.
fn cart(m: f64, b: f64) -> (Lagrangian<1>, Tool<1, 2>) {
    let mut chain = sample_models::cart(m).unwrap();
    if b > 0.0 {
        chain
            .set_losses(0, JointLosses::new("slide", b, 0.0).unwrap())
            .unwrap();
    }
    let tool = Tool::<1, 2>::new(&chain, 0, Vector3::zeros()).unwrap();
    let sys = Lagrangian::<1>::new(chain, Vector3::zeros())
        .unwrap()
        .with_losses(b > 0.0);
    (sys, tool)
}

fn options(sample_dt: f64) -> SimOptions {
    SimOptions {
        method: Method::dopri5(1e-11),
        sample_dt,
        ..SimOptions::default()
    }
}

/// No control (every actuator limited to zero torque): the plant's energy drop is the work its
/// damping and friction dissipate.
#[test]
fn dissipated_work_equals_the_energy_drop_of_a_free_swing() {
    let mut chain = paper_arm();
    for (i, (b, f)) in [(0.05, 0.02), (0.03, 0.01)].into_iter().enumerate() {
        let name = chain.links()[i].joint.name.clone();
        chain
            .set_losses(i, JointLosses::new(&name, b, f).unwrap())
            .unwrap();
    }
    let plant_sys = Lagrangian::<2>::new(chain, GRAVITY)
        .unwrap()
        .with_losses(true);
    let tool = Tool::<2, 2>::end_of_planar_arm(plant_sys.chain()).unwrap();
    let reg = ToolRegulator::new(tool, Vector2::new(0.0, 0.6), 200.0, 30.0).unwrap();
    let plant = RealPlant {
        system: &plant_sys,
        tool,
    };
    let (q0, v0) = (Vector2::new(1.0, -0.5), Vector2::zeros());
    for rate in [None, Some(50.0)] {
        let real = RealLoop {
            options: options(0.01),
            rate,
            saturation: Saturation::Given(vec![0.0, 0.0]),
            ..RealLoop::default()
        };
        let run = simulate_real(&plant, &plant_sys, &reg, &q0, &v0, 3.0, &real).unwrap();
        let e = run.energy;
        assert_eq!(e.actuator_work, 0.0);
        assert!(e.dissipated > 0.1, "the swing dissipates: {}", e.dissipated);
        assert_relative_eq!(e.initial - e.last, e.dissipated, max_relative = 1e-7);
        assert_relative_eq!(run.saturated_fraction, 1.0, max_relative = 1e-14);
        // the energy at the samples only falls
        let last = run.simulation.last();
        assert_relative_eq!(
            plant_sys.total_energy(&last.q, &last.v),
            e.last,
            max_relative = 1e-12
        );
    }
    // under control, the balance still closes: E(T) − E(0) = W_act − W_loss
    for rate in [None, Some(100.0)] {
        let real = RealLoop {
            options: options(0.01),
            rate,
            ..RealLoop::default()
        };
        let run = simulate_real(&plant, &plant_sys, &reg, &q0, &v0, 3.0, &real).unwrap();
        let e = run.energy;
        assert!(e.actuator_work.abs() > 0.1 && e.dissipated > 0.0);
        assert_abs_diff_eq!(e.residual(), 0.0, epsilon = 1e-7 * e.actuator_work.abs());
    }
}

/// A cart pushed to `x_d = 1` from rest by the PD law `τ = −k₁ (q − x_d) − k m v` through an
/// actuator of effort `e < k₁`: saturated, the torque is `e`, so `q(t) = e t² / (2m)` until the
/// law asks for less than `e`, at the root `t_s` of `k₁ (1 − e t²/2m) − k e t = e`; with these
/// gains the law then stays within `±e` (its least value is about `−0.69 e`).
#[test]
fn a_saturated_regulator_moves_under_the_hand_computed_torque() {
    let (m, k1, k, e) = (2.0, 10.0, 4.0, 2.0);
    let (sys, tool) = cart(m, 0.0);
    let reg = ToolRegulator::new(tool, Vector2::new(1.0, 0.0), k1, k).unwrap();
    let plant = RealPlant { system: &sys, tool };
    // k₁ e/(2m) t² + k e t + e − k₁ = 0
    let (a, b, c) = (k1 * e / (2.0 * m), k * e, e - k1);
    let t_s = (-b + (b * b - 4.0 * a * c).sqrt()) / (2.0 * a);
    assert!(t_s > 0.6 && t_s < 0.8);
    let horizon = 4.0;
    for rate in [None, Some(100.0)] {
        let real = RealLoop {
            options: options(0.01),
            rate,
            saturation: Saturation::Given(vec![e]),
            ..RealLoop::default()
        };
        let run = simulate_real(
            &plant,
            &sys,
            &reg,
            &Vector1::zeros(),
            &Vector1::zeros(),
            horizon,
            &real,
        )
        .unwrap();
        let samples = &run.simulation.samples;
        // |u|_g = |τ − dU| / √m with τ = e at the start
        assert_relative_eq!(samples[0].control, e / m.sqrt(), max_relative = 1e-14);
        let mut checked = 0;
        for s in samples.iter().filter(|s| s.t < t_s - 0.02) {
            assert_relative_eq!(s.q[0], e * s.t * s.t / (2.0 * m), epsilon = 1e-9);
            assert_relative_eq!(s.v[0], e * s.t / m, epsilon = 1e-9);
            checked += 1;
        }
        assert!(checked > 30);
        match rate {
            // saturated on the periods whose first instant lies before t_s
            Some(f) => assert_relative_eq!(
                run.saturated_fraction,
                (t_s * f).ceil() / (f * horizon),
                max_relative = 1e-12
            ),
            // the continuous law: t_s to within the steps around it
            None => assert_abs_diff_eq!(run.saturated_fraction, t_s / horizon, epsilon = 5e-3),
        }
        assert_eq!(run.joint_saturated_fraction[0], run.saturated_fraction);
    }
}

/// The zero-order hold on `m q'' = τ − b q'` with `τ_k = −k₁ (q_k − x_d) − k m v_k` computed
/// from the state `d` samples earlier: over a period `T` the exact flow of the linear system
/// (its matrix exponential, `a = b/m`) is
/// `v⁺ = v e^{−aT} + τ/b (1 − e^{−aT})`,
/// `q⁺ = q + v (1 − e^{−aT})/a + τ/b (T − (1 − e^{−aT})/a)`.
#[test]
fn the_zero_order_hold_matches_the_exact_discretization() {
    let (m, b, k1, k) = (1.5, 0.6, 30.0, 4.0);
    let (sys, tool) = cart(m, b);
    let reg = ToolRegulator::new(tool, Vector2::new(0.5, 0.0), k1, k).unwrap();
    let plant = RealPlant { system: &sys, tool };
    let (q0, v0) = (-0.2, 0.3);
    for (f, delay) in [(20.0, 0usize), (7.0, 0), (20.0, 2)] {
        let period = 1.0 / f;
        let real = RealLoop {
            options: options(period),
            rate: Some(f),
            delay,
            ..RealLoop::default()
        };
        let horizon = 3.0;
        let run = simulate_real(
            &plant,
            &sys,
            &reg,
            &Vector1::new(q0),
            &Vector1::new(v0),
            horizon,
            &real,
        )
        .unwrap();
        let a = b / m;
        let ex = (-a * period).exp();
        let mut states = vec![(q0, v0)];
        let n = (horizon * f).floor() as usize;
        for j in 0..n {
            let (q, v) = states[j];
            let (mq, mv) = states[j.saturating_sub(delay)];
            let tau = -k1 * (mq - 0.5) - k * m * mv;
            states.push((
                q + v * (1.0 - ex) / a + tau / b * (period - (1.0 - ex) / a),
                v * ex + tau / b * (1.0 - ex),
            ));
        }
        let samples = &run.simulation.samples;
        assert_eq!(run.control_samples, n);
        for (j, &(q, v)) in states.iter().enumerate() {
            let s = &samples[j];
            assert_relative_eq!(s.t, j as f64 * period, epsilon = 1e-12);
            assert_abs_diff_eq!(s.q[0], q, epsilon = 1e-9);
            assert_abs_diff_eq!(s.v[0], v, epsilon = 1e-9);
        }
        // the hold's energy balance closes with the damping's work
        assert_abs_diff_eq!(run.energy.residual(), 0.0, epsilon = 1e-9);
    }
}

/// A pendulum whose controller believes every mass (and inertia) is `α` times the true one:
/// its gravity compensation is `α dU`, so the arm comes to rest where the PD spring balances
/// the error, `(α − 1) m g (l/2) cos q = k₁ l² sin(q − θ_d)` for a target at angle `θ_d` on the
/// circle of radius `l`.
#[test]
fn model_error_offset_is_the_static_equilibrium() {
    let (m, l) = (1.0, 0.5);
    let plant_sys = Lagrangian::<1>::new(planar_rods(&[m], &[l]).unwrap(), GRAVITY).unwrap();
    let tool = Tool::<1, 2>::end_of_planar_arm(plant_sys.chain()).unwrap();
    let theta_d: f64 = 0.4;
    let target = Vector2::new(l * theta_d.cos(), l * theta_d.sin());
    let (k1, k) = (40.0, 8.0);
    let reg = ToolRegulator::new(tool, target, k1, k).unwrap();
    for alpha in [0.8, 1.2] {
        let error = ModelError {
            chain: ChainScale {
                mass: alpha,
                inertia: alpha,
                length: 1.0,
            },
            tool: 1.0,
        };
        let model = error.model(&plant_sys).unwrap();
        let plant = RealPlant {
            system: &plant_sys,
            tool,
        };
        let real = RealLoop {
            options: options(0.05),
            ..RealLoop::default()
        };
        let run = simulate_real(
            &plant,
            &model,
            &reg,
            &Vector1::zeros(),
            &Vector1::zeros(),
            20.0,
            &real,
        )
        .unwrap();
        // the equilibrium by bisection of g(q) = (α − 1) m g l/2 cos q − k₁ l² sin(q − θ_d)
        let g = |q: f64| {
            (alpha - 1.0) * m * 9.81 * l / 2.0 * q.cos() - k1 * l * l * (q - theta_d).sin()
        };
        let (mut lo, mut hi) = (theta_d - 0.5, theta_d + 0.5);
        assert!(g(lo) * g(hi) < 0.0);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if g(lo) * g(mid) <= 0.0 {
                hi = mid
            } else {
                lo = mid
            }
        }
        let q_star = 0.5 * (lo + hi);
        let last = run.simulation.last();
        assert_abs_diff_eq!(last.q[0], q_star, epsilon = 1e-8);
        assert_abs_diff_eq!(
            run.simulation.final_error(),
            2.0 * l * ((q_star - theta_d) / 2.0).sin().abs(),
            epsilon = 1e-8
        );
        assert!(
            run.simulation.final_error() > 1e-3,
            "the error leaves an offset"
        );
    }
    // the exact model has none
    let exact = ModelError::EXACT.model(&plant_sys).unwrap();
    let run = simulate_real(
        &RealPlant {
            system: &plant_sys,
            tool,
        },
        &exact,
        &reg,
        &Vector1::zeros(),
        &Vector1::zeros(),
        20.0,
        &RealLoop {
            options: options(0.05),
            ..RealLoop::default()
        },
    )
    .unwrap();
    assert!(run.simulation.final_error() < 1e-9);
}

/// The ideal loop is the real loop with nothing added: `simulate` and `simulate_real` with the
/// default `RealLoop` and the plant as model give the same trajectory.
#[test]
fn the_ideal_loop_is_the_special_case() {
    let arm = Lagrangian::<2>::new(paper_arm(), GRAVITY).unwrap();
    let tool = Tool::<2, 2>::end_of_planar_arm(arm.chain()).unwrap();
    let reg = ToolRegulator::new(tool, Vector2::new(0.0, 0.6), 200.0, 30.0).unwrap();
    let opts = options(0.05);
    let ideal = simulate(&arm, &reg, &Vector2::zeros(), &Vector2::zeros(), 3.0, &opts).unwrap();
    let real = RealLoop {
        options: opts,
        ..RealLoop::default()
    };
    let plant = RealPlant { system: &arm, tool };
    let run = simulate_real(
        &plant,
        &arm,
        &reg,
        &Vector2::zeros(),
        &Vector2::zeros(),
        3.0,
        &real,
    )
    .unwrap();
    assert_eq!(run.simulation.samples.len(), ideal.samples.len());
    for (a, b) in run.simulation.samples.iter().zip(&ideal.samples) {
        assert_eq!(a.t, b.t);
        assert_relative_eq!(a.q, b.q, epsilon = 1e-9);
        assert_relative_eq!(a.energy, b.energy, epsilon = 1e-9);
    }
    assert_eq!(run.saturated_fraction, 0.0);
    assert!(run.crossings.is_empty());
    assert_abs_diff_eq!(run.energy.residual(), 0.0, epsilon = 1e-7);
}

/// Recording the tool only ([`Record::Tool`], what a sweep's row needs) changes nothing of the
/// trajectory, the tool positions, `Ψ` or the real loop's books: the full recording, less the
/// energy and control size, which are not computed (NaN), and less the actuator work of a
/// continuous law without limits (NaN: its quadrature is skipped).
#[test]
fn recording_the_tool_only_keeps_the_trajectory_and_the_books() {
    let arm = Lagrangian::<2>::new(paper_arm(), GRAVITY).unwrap();
    let tool = Tool::<2, 2>::end_of_planar_arm(arm.chain()).unwrap();
    let reg = ToolRegulator::new(tool, Vector2::new(0.0, 0.6), 200.0, 30.0).unwrap();
    let model = ModelError {
        chain: ChainScale {
            mass: 1.2,
            ..ChainScale::EXACT
        },
        tool: 1.0,
    }
    .model(&arm)
    .unwrap();
    let plant = RealPlant { system: &arm, tool };
    let (q0, v0) = (Vector2::zeros(), Vector2::zeros());
    let tool_only = SimOptions {
        record: Record::Tool,
        ..options(0.05)
    };
    let a = simulate(&arm, &reg, &q0, &v0, 3.0, &options(0.05)).unwrap();
    let b = simulate(&arm, &reg, &q0, &v0, 3.0, &tool_only).unwrap();
    let mut runs = vec![(a, b)];
    for rate in [None, Some(100.0)] {
        let real = |options| RealLoop {
            options,
            rate,
            saturation: Saturation::Given(vec![15.0, 8.0]),
            ..RealLoop::default()
        };
        let a = simulate_real(&plant, &model, &reg, &q0, &v0, 3.0, &real(options(0.05))).unwrap();
        let b = simulate_real(&plant, &model, &reg, &q0, &v0, 3.0, &real(tool_only)).unwrap();
        assert!(a.saturated_fraction > 0.0);
        assert_eq!(a.saturated_fraction, b.saturated_fraction);
        assert_eq!(a.energy, b.energy);
        runs.push((a.simulation, b.simulation));
    }
    // continuous control without limits: a tool-only run skips the actuator work's quadrature
    // (three torque evaluations per step), and nothing else changes
    let real = |options| RealLoop {
        options,
        ..RealLoop::default()
    };
    let a = simulate_real(&plant, &model, &reg, &q0, &v0, 3.0, &real(options(0.05))).unwrap();
    let b = simulate_real(&plant, &model, &reg, &q0, &v0, 3.0, &real(tool_only)).unwrap();
    assert!(a.energy.actuator_work.is_finite() && a.energy.residual().abs() < 1e-7);
    assert!(b.energy.actuator_work.is_nan() && b.energy.residual().is_nan());
    assert_eq!(
        (a.energy.initial, a.energy.last, a.energy.dissipated),
        (b.energy.initial, b.energy.last, b.energy.dissipated)
    );
    assert_eq!(
        (a.saturated_fraction, b.saturated_fraction, b.limited),
        (0.0, 0.0, false)
    );
    runs.push((a.simulation, b.simulation));
    for (a, b) in runs {
        assert!(a.energy_recorded() && !b.energy_recorded());
        assert_eq!(a.samples.len(), b.samples.len());
        for (x, y) in a.samples.iter().zip(&b.samples) {
            assert_eq!(
                (x.t, x.q, x.v, x.tool, x.psi),
                (y.t, y.q, y.v, y.tool, y.psi)
            );
            assert!(x.energy.is_finite() && x.control.is_finite());
            assert!(y.energy.is_nan() && y.control.is_nan() && y.potential.is_nan());
        }
        assert_eq!(a.final_error(), b.final_error());
        assert_eq!(a.settling(), b.settling());
    }
}

#[test]
fn position_limit_crossings_are_reported_with_time_and_joint() {
    // the cart of the hold test, free (no control): q(t) = v₀ t from 0, limit at 0.25
    let (mut sys, tool) = cart(1.0, 0.0);
    let mut chain = sys.chain().clone();
    chain
        .set_limits(
            0,
            JointLimits::new("slide", Some((-1.0, 0.25)), None, None).unwrap(),
        )
        .unwrap();
    sys = Lagrangian::<1>::new(chain, Vector3::zeros()).unwrap();
    let reg = ToolRegulator::new(tool, Vector2::new(0.0, 0.0), 1.0, 1.0).unwrap();
    let real = RealLoop {
        options: options(0.01),
        saturation: Saturation::Given(vec![0.0]),
        ..RealLoop::default()
    };
    let plant = RealPlant { system: &sys, tool };
    let run = simulate_real(
        &plant,
        &sys,
        &reg,
        &Vector1::zeros(),
        &Vector1::new(0.5),
        1.0,
        &real,
    )
    .unwrap();
    assert_eq!(run.crossings.len(), 1);
    let c = &run.crossings[0];
    assert_eq!(
        (c.joint, c.name.as_str(), c.bound),
        (0, "slide", Bound::Upper)
    );
    assert_abs_diff_eq!(c.t, 0.5, epsilon = 1e-9);
}

#[test]
fn bad_real_loops_are_typed_errors() {
    let (sys, tool) = cart(1.0, 0.0);
    let reg = ToolRegulator::new(tool, Vector2::new(1.0, 0.0), 1.0, 1.0).unwrap();
    let plant = RealPlant { system: &sys, tool };
    let run = |real: RealLoop| {
        simulate_real(
            &plant,
            &sys,
            &reg,
            &Vector1::zeros(),
            &Vector1::zeros(),
            1.0,
            &real,
        )
    };
    let name = |r: Result<_, ControlError>| match r {
        Err(ControlError::InvalidParameter { name, .. }) => name,
        other => panic!("expected an invalid parameter, got {other:?}"),
    };
    for f in [0.0, -10.0, f64::NAN, f64::INFINITY] {
        assert_eq!(
            name(run(RealLoop {
                rate: Some(f),
                ..RealLoop::default()
            })),
            "rate"
        );
    }
    let noisy = |q: f64, v: f64| RealLoop {
        rate: Some(100.0),
        noise: SensorNoise { q, v, seed: 1 },
        ..RealLoop::default()
    };
    assert_eq!(name(run(noisy(-0.1, 0.0))), "noise q");
    assert_eq!(name(run(noisy(0.0, f64::NAN))), "noise v");
    assert_eq!(
        name(run(RealLoop {
            noise: SensorNoise {
                q: 0.1,
                v: 0.0,
                seed: 1
            },
            ..RealLoop::default()
        })),
        "noise"
    );
    assert_eq!(
        name(run(RealLoop {
            delay: 2,
            ..RealLoop::default()
        })),
        "delay"
    );
    assert_eq!(
        name(run(RealLoop {
            saturation: Saturation::Given(vec![1.0, 2.0]),
            ..RealLoop::default()
        })),
        "saturation"
    );
    assert_eq!(
        name(run(RealLoop {
            saturation: Saturation::Given(vec![-1.0]),
            ..RealLoop::default()
        })),
        "saturation"
    );
    for speed in [0.0, -1.0, f64::NAN] {
        assert_eq!(
            name(run(RealLoop {
                bounds: Bounds {
                    speed,
                    ..Bounds::DEFAULT
                },
                ..RealLoop::default()
            })),
            "bounds speed"
        );
    }
    assert_eq!(
        name(run(RealLoop {
            bounds: Bounds {
                steps: 0,
                ..Bounds::DEFAULT
            },
            ..RealLoop::default()
        })),
        "bounds steps"
    );
    // a start already at the speed bound
    let fast = simulate_real(
        &plant,
        &sys,
        &reg,
        &Vector1::zeros(),
        &Vector1::new(2e3),
        1.0,
        &RealLoop::default(),
    );
    assert_eq!(name(fast), "v0");
    assert_eq!(
        name(run(RealLoop {
            options: SimOptions {
                project: true,
                ..SimOptions::default()
            },
            ..RealLoop::default()
        })),
        "project"
    );
    assert!(
        ModelError {
            chain: ChainScale {
                length: -1.0,
                ..ChainScale::EXACT
            },
            tool: 1.0
        }
        .model(&sys)
        .is_err()
    );
    assert!(
        ModelError {
            tool: 0.0,
            ..ModelError::EXACT
        }
        .tool(&tool)
        .is_err()
    );
}

#[test]
fn splitmix64_reproduces_the_reference_streams() {
    // Vigna's splitmix64.c: rand_xoshiro's `reference` test (seed 1477776061723855037) and
    // Rosetta Code's (seed 1234567)
    let mut g = SplitMix64::new(1477776061723855037);
    let want = [
        1985237415132408290u64,
        2979275885539914483,
        13511426838097143398,
        8488337342461049707,
        15141737807933549159,
    ];
    for w in want {
        assert_eq!(g.next_u64(), w);
    }
    let mut g = SplitMix64::new(1234567);
    for w in [
        6457827717110365317u64,
        3203168211198807973,
        9817491932198370423,
        4593380528125082431,
        16408922859458223821,
    ] {
        assert_eq!(g.next_u64(), w);
    }
}

#[test]
fn portable_logarithm_agrees_with_the_platforms() {
    let mut g = SplitMix64::new(3);
    for _ in 0..10_000 {
        // log-uniform over 600 decades, and the polar method's range (0, 1)
        let x = 10f64.powf(600.0 * g.uniform() - 300.0);
        assert_relative_eq!(
            portable_ln(x),
            x.ln(),
            max_relative = 1e-15,
            epsilon = 1e-300
        );
        let s = g.uniform();
        if s > 0.0 {
            assert_relative_eq!(
                portable_ln(s),
                s.ln(),
                max_relative = 1e-15,
                epsilon = 1e-300
            );
        }
    }
    assert_relative_eq!(portable_ln(5e-324), (5e-324f64).ln(), max_relative = 1e-15);
    assert!(portable_ln(0.0).is_nan() && portable_ln(-1.0).is_nan());
}

#[test]
fn gaussian_stream_has_unit_moments() {
    let n = 200_000;
    let mut g = Gaussian::new(42);
    let (mut s1, mut s2, mut s4) = (0.0, 0.0, 0.0);
    for _ in 0..n {
        let x = g.sample();
        s1 += x;
        s2 += x * x;
        s4 += x * x * x * x;
    }
    let nf = n as f64;
    // standard errors: mean 1/√n, variance √(2/n), fourth moment √(96/n)
    assert!((s1 / nf).abs() < 5.0 / nf.sqrt());
    assert!((s2 / nf - 1.0).abs() < 5.0 * (2.0 / nf).sqrt());
    assert!((s4 / nf - 3.0).abs() < 5.0 * (96.0 / nf).sqrt());
}

/// The same seed gives the same run, sample for sample; another seed another run.
#[test]
fn sensor_noise_is_reproducible_with_the_seed() {
    let arm = Lagrangian::<2>::new(paper_arm(), GRAVITY).unwrap();
    let tool = Tool::<2, 2>::end_of_planar_arm(arm.chain()).unwrap();
    let reg = ToolRegulator::new(tool, Vector2::new(0.0, 0.6), 200.0, 30.0).unwrap();
    let plant = RealPlant { system: &arm, tool };
    let real = |seed: u64| RealLoop {
        options: options(0.05),
        rate: Some(200.0),
        delay: 1,
        noise: SensorNoise {
            q: 1e-3,
            v: 1e-2,
            seed,
        },
        ..RealLoop::default()
    };
    let go = |seed| {
        simulate_real(
            &plant,
            &arm,
            &reg,
            &Vector2::zeros(),
            &Vector2::zeros(),
            2.0,
            &real(seed),
        )
        .unwrap()
    };
    let (a, b, c) = (go(9), go(9), go(10));
    assert_eq!(a, b);
    let differs = |x: &SVector<f64, 2>, y: &SVector<f64, 2>| (x - y).norm() > 1e-9;
    assert!(differs(&a.simulation.last().q, &c.simulation.last().q));
    // small noise: still near the target
    assert!(a.simulation.final_error() < 5e-3);
}

/// A cart of mass `m` pushed towards a target 10⁶ m away through an actuator of effort `e`:
/// saturated all the way, `v(t) = e t / m`, so it reaches the speed bound `S` at exactly
/// `t = m S / e`, where the loop stops as diverged; the energy balance closes on the way
/// (`½ m v² = e q`). A step budget stops it too, after that many steps.
#[test]
fn a_loop_past_its_speed_bound_stops_as_diverged_at_the_closed_form_time() {
    let (m, e, bound) = (2.0, 2.0, 5.0);
    let (sys, tool) = cart(m, 0.0);
    let reg = ToolRegulator::new(tool, Vector2::new(1e6, 0.0), 10.0, 1.0).unwrap();
    let plant = RealPlant { system: &sys, tool };
    let t_cross = m * bound / e;
    for rate in [None, Some(100.0)] {
        let real = RealLoop {
            options: options(0.01),
            rate,
            saturation: Saturation::Given(vec![e]),
            bounds: Bounds {
                speed: bound,
                ..Bounds::DEFAULT
            },
            ..RealLoop::default()
        };
        let run = simulate_real(
            &plant,
            &sys,
            &reg,
            &Vector1::zeros(),
            &Vector1::zeros(),
            100.0,
            &real,
        )
        .unwrap();
        let d = run
            .diverged
            .clone()
            .expect("the cart passes the speed bound");
        assert_eq!(d.reason, DivergenceReason::Speed { joint: 0, bound });
        assert_abs_diff_eq!(d.t, t_cross, epsilon = 1e-9);
        assert!(d.to_string().contains("speed of joint 0"), "{d}");
        // stopped with the step that crossed (a long one for this polynomial motion, exact
        // for the integrator): the trajectory ends there, not at the horizon
        let last = run.simulation.last();
        assert!(last.t < 20.0 && last.t > t_cross - 0.02, "{}", last.t);
        let steps = run.simulation.stats.accepted + run.simulation.stats.rejected;
        assert!(steps < 2_000, "{steps} steps");
        if rate.is_some() {
            assert_eq!(run.control_samples, (t_cross * 100.0).ceil() as usize);
        }
        assert_abs_diff_eq!(run.energy.residual(), 0.0, epsilon = 1e-8);
        // saturated the whole time run
        assert_relative_eq!(run.saturated_fraction, 1.0, max_relative = 1e-12);
    }
    // the step budget: at 100 Hz every period takes at least one step
    let real = RealLoop {
        options: options(0.01),
        rate: Some(100.0),
        saturation: Saturation::Given(vec![e]),
        bounds: Bounds {
            steps: 50,
            ..Bounds::DEFAULT
        },
        ..RealLoop::default()
    };
    let run = simulate_real(
        &plant,
        &sys,
        &reg,
        &Vector1::zeros(),
        &Vector1::zeros(),
        100.0,
        &real,
    )
    .unwrap();
    let d = run.diverged.expect("the budget runs out");
    assert_eq!(d.reason, DivergenceReason::Steps { bound: 50 });
    assert!(d.t > 0.0 && d.t <= 0.5, "{}", d.t);
    assert!(run.control_samples <= 50);
    assert!(d.to_string().contains("budget of 50 steps"), "{d}");
}
