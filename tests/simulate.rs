//! Simulation: integrators against analytic solutions and stability theory,
//! the paper's qualitative results on the FERIC models, scenario errors,
//! the `simulate`/`demo` commands.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::{Path, PathBuf};
use sylva::sim::analysis::{decay_fit, final_mean, second_difference};
use sylva::sim::integrate::{Dopri5, Rk4, SemiImplicit};
use sylva::sim::modal;
use sylva::sim::{MechanicalSystem, Method, OdeSystem, Scenario, SimError, controller};
use sylva::{InterpretedModel, Model, Role};

// ---------------------------------------------------------------------------
// Allocation counting (per thread, so parallel tests do not interfere).

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(|c| c.get())
}

// ---------------------------------------------------------------------------
// Helpers.

const TABLE2: &str = include_str!("../scenarios/paper-table2.toml");

fn model_file(dir: &Path, name: &str, toml: &str) -> InterpretedModel {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, toml).unwrap();
    InterpretedModel::from_file(&path, None).unwrap_or_else(|e| panic!("{e}"))
}

/// m ẍ + k x = 0 (no gravity): ω = √(k/m).
fn spring(dir: &Path, mass: f64, stiffness: f64) -> InterpretedModel {
    model_file(
        dir,
        "spring",
        &format!(
            "[machine]\nname = \"spring\"\n[gravity]\ng = 0.0\n\
             [[link]]\nname = \"x\"\njoint = \"prismatic\"\nrole = \"spring-damper\"\n\
             mass = {mass}\nstiffness = {stiffness}\ndamping = 0.0\n"
        ),
    )
}

/// A 1-dof actuated slider of mass `mass`, no gravity, no friction.
fn slider(dir: &Path, mass: f64) -> InterpretedModel {
    model_file(
        dir,
        "slider",
        &format!(
            "[machine]\nname = \"slider\"\n[gravity]\ng = 0.0\n\
             [[link]]\nname = \"x\"\njoint = \"prismatic\"\nrole = \"actuated\"\nmass = {mass}\n"
        ),
    )
}

/// The planar double pendulum of tests/models/planar2.toml without friction,
/// both joints passive: a conservative system.
fn pendulum2(dir: &Path) -> InterpretedModel {
    model_file(
        dir,
        "pendulum2",
        r#"
[machine]
name = "pendulum2"
[[link]]
name = "shoulder"
joint = "revolute"
role = "passive"
alpha_deg = 90.0
mass = 2.0
com = [0.5, 0.0, 0.0]
inertia = { ixx = 0.01, iyy = 0.2, izz = 0.2 }
[[link]]
name = "elbow"
joint = "revolute"
role = "passive"
a = 1.0
mass = 1.0
com = [0.4, 0.0, 0.0]
inertia = { ixx = 0.01, iyy = 0.1, izz = 0.1 }
"#,
    )
}

fn run(
    model: &dyn Model,
    method: Method,
    duration: f64,
    period: f64,
    q0: &[f64],
    ctl: &mut dyn controller::Controller,
) -> Result<sylva::sim::Outcome, SimError> {
    let qd0 = vec![0.0; q0.len()];
    sylva::sim::simulate(model, ctl, &method, duration, period, q0, &qd0, &mut |_| {})
}

fn table2(step: &str, duration: &str) -> String {
    TABLE2
        .replace("step = 0.001 ", &format!("step = {step} "))
        .replace("duration = 20.0 ", &format!("duration = {duration} "))
}

fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

// ---------------------------------------------------------------------------
// Integrators against analytic truths.

#[test]
fn rk4_is_fourth_order_and_the_semi_implicit_method_second_order() {
    let dir = tempfile::tempdir().unwrap();
    let m = spring(dir.path(), 2.0, 800.0); // ω = 20 rad/s
    let w: f64 = 20.0;
    let exact = 0.1 * (w * 1.0).cos();
    let err = |method: Method| {
        let out = run(&m, method, 1.0, 1.0, &[0.1], &mut controller::Free).unwrap();
        (out.trajectory.q[0].last().unwrap() - exact).abs()
    };
    let (e1, e2) = (
        err(Method::Rk4 { step: 0.01 }),
        err(Method::Rk4 { step: 0.005 }),
    );
    let p = (e1 / e2).log2();
    assert!(
        (3.7..4.3).contains(&p),
        "RK4 observed order {p} ({e1:e}, {e2:e})"
    );
    let si = |h| {
        err(Method::SemiImplicit {
            step: h,
            jacobian_every: 1,
        })
    };
    let (s1, s2) = (si(0.002), si(0.001));
    let p = (s1 / s2).log2();
    assert!(
        (1.8..2.3).contains(&p),
        "ROS2 observed order {p} ({s1:e}, {s2:e})"
    );
    // a reused Jacobian keeps order 2 (W-method)
    let w1 = err(Method::SemiImplicit {
        step: 0.002,
        jacobian_every: 50,
    });
    assert!(w1 < 2.0 * s1, "{w1:e} vs {s1:e}");
}

#[test]
fn dopri5_meets_its_tolerance_and_reports_rejections() {
    let dir = tempfile::tempdir().unwrap();
    let m = spring(dir.path(), 2.0, 800.0);
    let method = Method::Dopri5 {
        rtol: 1e-9,
        atol: 1e-12,
        initial_step: 0.5,
        max_step: 1.0,
    };
    let out = run(&m, method, 2.0, 0.01, &[0.1], &mut controller::Free).unwrap();
    let tr = &out.trajectory;
    assert_eq!(tr.len(), 201);
    // dense output at every sample against x(t) = 0.1 cos 20 t
    let worst =
        tr.t.iter()
            .zip(&tr.q[0])
            .map(|(t, x)| (x - 0.1 * (20.0 * t).cos()).abs())
            .fold(0.0, f64::max);
    assert!(worst < 5e-9, "max error {worst:e}");
    // the error follows the tolerance (error control is active)
    let loose = run(
        &m,
        Method::Dopri5 {
            rtol: 1e-5,
            atol: 1e-8,
            initial_step: 0.5,
            max_step: 1.0,
        },
        2.0,
        0.01,
        &[0.1],
        &mut controller::Free,
    )
    .unwrap();
    let worst_loose = loose
        .trajectory
        .t
        .iter()
        .zip(&loose.trajectory.q[0])
        .map(|(t, x)| (x - 0.1 * (20.0 * t).cos()).abs())
        .fold(0.0, f64::max);
    assert!(
        worst_loose > 100.0 * worst && worst_loose < 1e-3,
        "{worst_loose:e} vs {worst:e}"
    );
    assert!(loose.stats.accepted_steps < out.stats.accepted_steps / 4);
    // a first step of 0.5 s on a 20 rad/s oscillator must be rejected
    assert!(out.stats.rejected_steps > 0, "{:?}", out.stats);
    assert!(out.stats.accepted_steps > 20);
    assert!(out.stats.min_step < out.stats.max_step);
}

#[test]
fn open_loop_inputs_move_a_slider_as_newton_says() {
    let dir = tempfile::tempdir().unwrap();
    let m = slider(dir.path(), 4.0);
    let src = "[simulation]\nduration = 2.0\nstep = 0.01\nintegrator = \"rk4\"\n\
               [controller]\nkind = \"none\"\n\
               [inputs]\nx = { points = [[0.0, 0.0], [2.0, 24.0]] }\n";
    let setup = Scenario::parse(src, "ramp.toml")
        .unwrap()
        .resolve(&m)
        .unwrap();
    let out = setup.run(&m, &mut |_| {}).unwrap();
    let tr = &out.trajectory;
    // F = 12 t  ⇒  x = 12 t³ / (6 m) = t³ / 2 (RK4 is exact for cubics)
    for (t, x) in tr.t.iter().zip(&tr.q[0]) {
        assert!((x - t * t * t / 2.0).abs() < 1e-9, "t {t}: {x}");
    }
    assert!((tr.tau[0].last().unwrap() - 24.0).abs() < 1e-12);
    // a constant force: x = F t² / (2 m)
    let src = src.replace("points = [[0.0, 0.0], [2.0, 24.0]]", "constant = 8.0");
    let setup = Scenario::parse(&src, "const.toml")
        .unwrap()
        .resolve(&m)
        .unwrap();
    let out = setup.run(&m, &mut |_| {}).unwrap();
    assert!((out.trajectory.q[0].last().unwrap() - 8.0 * 4.0 / 8.0).abs() < 1e-9);
}

#[test]
fn rk4_stability_limit_is_where_theory_puts_it() {
    let dir = tempfile::tempdir().unwrap();
    let m = spring(dir.path(), 2.0, 2.0e6); // ω = 1000 rad/s, eigenvalues ±1000 i
    let s = modal::stability(&m, &mut controller::Free, 0.0, &[0.0], &[0.0]).unwrap();
    assert!((s.omega_max - 1000.0).abs() < 0.1, "{}", s.omega_max);
    assert!((s.rk4_bound - 2.785e-3).abs() < 1e-5);
    // undamped: the exact limit is on the imaginary axis, 2√2/ω
    assert!(
        (s.rk4_limit - 2.0 * 2f64.sqrt() / 1000.0).abs() < 1e-5,
        "{}",
        s.rk4_limit
    );
    let peak = |method| match run(&m, method, 0.5, 0.5, &[0.01], &mut controller::Free) {
        Ok(out) => out.trajectory.q[0]
            .iter()
            .map(|x| x.abs())
            .fold(0.0, f64::max),
        Err(SimError::Diverged { .. }) => f64::INFINITY,
        Err(e) => panic!("{e}"),
    };
    let h = s.rk4_limit;
    assert!(peak(Method::Rk4 { step: 0.95 * h }) <= 0.01 * (1.0 + 1e-9));
    assert!(
        peak(Method::Rk4 { step: 1.05 * h }) > 1.0,
        "RK4 beyond its limit must blow up"
    );
    // the L-stable semi-implicit method is bounded far beyond it
    assert!(
        peak(Method::SemiImplicit {
            step: 10.0 * h,
            jacobian_every: 1
        }) <= 0.01 * (1.0 + 1e-9)
    );
}

#[test]
fn energy_is_conserved_on_an_undamped_free_run() {
    let dir = tempfile::tempdir().unwrap();
    let m = pendulum2(dir.path());
    let d = m.dynamics();
    let energy = |q: &[f64], qd: &[f64]| d.kinetic_energy(q, qd) + d.potential_energy(q);
    let out = run(
        &m,
        Method::Rk4 { step: 1e-3 },
        5.0,
        0.01,
        &[0.8, -0.5],
        &mut controller::Free,
    )
    .unwrap();
    let tr = &out.trajectory;
    let e: Vec<f64> = (0..tr.len())
        .map(|k| energy(&[tr.q[0][k], tr.q[1][k]], &[tr.qd[0][k], tr.qd[1][k]]))
        .collect();
    // the motion is large (energy exchanges between T and U) ...
    let t_max = (0..tr.len())
        .map(|k| d.kinetic_energy(&[tr.q[0][k], tr.q[1][k]], &[tr.qd[0][k], tr.qd[1][k]]))
        .fold(0.0, f64::max);
    assert!(t_max > 1.0, "kinetic energy {t_max}");
    // ... while the total stays constant
    let drift = e.iter().map(|v| (v - e[0]).abs()).fold(0.0, f64::max);
    assert!(drift < 1e-7 * t_max, "energy drift {drift:e} of {t_max}");
    // and dopri5 at a loose tolerance drifts more, but stays within it
    let out = run(
        &m,
        Method::Dopri5 {
            rtol: 1e-6,
            atol: 1e-9,
            initial_step: 0.01,
            max_step: 0.1,
        },
        5.0,
        0.01,
        &[0.8, -0.5],
        &mut controller::Free,
    )
    .unwrap();
    let tr = &out.trajectory;
    let last = tr.len() - 1;
    let e_end = energy(
        &[tr.q[0][last], tr.q[1][last]],
        &[tr.qd[0][last], tr.qd[1][last]],
    );
    assert!((e_end - e[0]).abs() < 1e-3 * t_max, "{e_end} vs {}", e[0]);
}

#[test]
fn bad_integration_arguments_are_errors_not_hangs() {
    let model = sylva::builtin("feric3").unwrap();
    let q = [0.0; 3];
    let cases = [
        (Method::Rk4 { step: 0.01 }, 1.0, 0.0),
        (Method::Rk4 { step: 0.0 }, 1.0, 0.1),
        (
            Method::SemiImplicit {
                step: f64::NAN,
                jacobian_every: 1,
            },
            1.0,
            0.1,
        ),
        (
            Method::Dopri5 {
                rtol: 0.0,
                atol: 1e-9,
                initial_step: 0.01,
                max_step: 0.1,
            },
            1.0,
            0.1,
        ),
        (Method::Rk4 { step: 0.01 }, -1.0, 0.1),
    ];
    for (method, duration, period) in cases {
        match run(model, method, duration, period, &q, &mut controller::Free) {
            Err(SimError::InvalidArgument { .. }) => {}
            other => panic!(
                "{method:?}, {duration}, {period}: {:?}",
                other.map(|o| o.stats)
            ),
        }
    }
    let nan = run(
        model,
        Method::Rk4 { step: 0.01 },
        1.0,
        0.1,
        &[f64::NAN, 0.0, 0.0],
        &mut controller::Free,
    );
    assert!(matches!(nan, Err(SimError::InvalidArgument { .. })));
}

#[test]
fn stepping_allocates_nothing_on_a_generated_model() {
    let model = sylva::builtin("feric8").unwrap();
    let setup = Scenario::parse(TABLE2, "t.toml")
        .unwrap()
        .resolve(model)
        .unwrap();
    let mut ctl = setup.controller.clone();
    let mut sys = MechanicalSystem::new(model, &mut ctl);
    let mut x: Vec<f64> = setup.q0.iter().chain(&setup.qd0).copied().collect();
    let (mut rk4, mut semi, mut dp) = (
        Rk4::new(16),
        SemiImplicit::new(16, 1),
        Dopri5::new(16, 1e-6, 1e-9),
    );
    dp.start(&mut sys, 0.0, &x).unwrap();
    let before = allocations();
    for k in 0..50 {
        let t = k as f64 * 1e-3;
        rk4.step(&mut sys, t, &mut x, 1e-3).unwrap();
        semi.step(&mut sys, t, &mut x, 1e-3).unwrap();
        let err = dp.try_step(&mut sys, t, &x, 1e-3).unwrap();
        assert!(err.is_finite());
        dp.accept(&mut x, 1e-3);
    }
    assert_eq!(allocations() - before, 0, "the per-step path allocated");
    assert!(x.iter().all(|v| v.is_finite()));
    assert_eq!(sys.dim(), 16);
    // four scenarios in SIMD lanes, under per-lane and vectorised PD
    use sylva::sim::{FixedOdeLanes, LanePd, LaneSystem};
    let feric8 = sylva::models::feric8::Feric8;
    let mut each: [_; 4] = std::array::from_fn(|_| setup.controller.clone());
    let mut pd = LanePd::<8, 4>::from_scenarios(&each).expect("Table II is set-point PD");
    let q: [f64; 8] = setup.q0.clone().try_into().unwrap();
    let q = q.map(sylva::Lanes::<4>::splat);
    let qd = [sylva::Lanes::<4>::splat(0.01); 8];
    let before = allocations();
    let mut sum = 0.0;
    for k in 0..50 {
        let t = k as f64 * 1e-3;
        sum += LaneSystem::new(&feric8, &mut each).acceleration(t, &q, &qd)[3].0[1];
        sum += LaneSystem::new(&feric8, &mut pd).acceleration(t, &q, &qd)[3].0[2];
    }
    assert_eq!(
        allocations() - before,
        0,
        "the lanes' per-step path allocated"
    );
    assert!(sum.is_finite());
}

// ---------------------------------------------------------------------------
// The paper's section 6 on the FERIC models.

#[test]
fn table2_gains_come_from_eq37_and_match_the_paper() {
    let model = sylva::builtin("feric8").unwrap();
    let setup = Scenario::parse(TABLE2, "t.toml")
        .unwrap()
        .resolve(model)
        .unwrap();
    let mut m = vec![0.0; 64];
    model.mass_matrix(&[0.0; 8], &mut m).unwrap();
    // Table II (published): kp, kv; ν = 0.15, 0.34, 0.34 Hz, ζ = 1
    let paper = [
        ("swing", 3, 93_997.0, 199_469.0),
        ("boom", 4, 564_595.0, 528_577.0),
        ("stick", 5, 173_207.0, 162_158.0),
    ];
    assert_eq!(setup.gains.len(), 3);
    for (g, (name, i, kp, kv)) in setup.gains.iter().zip(paper) {
        assert_eq!(g.name, name);
        assert_eq!(g.index, i);
        assert_eq!(g.m_ii, m[i * 8 + i]);
        // model masses were calibrated to Table II: agreement to 0.1 %
        assert!((g.kp / kp - 1.0).abs() < 1e-3, "{name} kp {} vs {kp}", g.kp);
        assert!((g.kv / kv - 1.0).abs() < 1e-3, "{name} kv {} vs {kv}", g.kv);
    }
}

#[test]
fn feedforward_is_gravity_at_the_setpoint_with_the_head_hanging() {
    let model = sylva::builtin("feric8").unwrap();
    let setup = Scenario::parse(TABLE2, "t.toml")
        .unwrap()
        .resolve(model)
        .unwrap();
    let qn = &setup.q_nominal;
    // base at home, arm at q_d
    assert_eq!(&qn[..3], &[0.0, 0.0, 0.0]);
    let deg = |v: f64| v.to_radians();
    assert!(
        (qn[3] - deg(10.0)).abs() < 1e-12
            && (qn[4] - deg(-10.0)).abs() < 1e-12
            && (qn[5] - deg(-10.0)).abs() < 1e-12
    );
    // the pin axis is parallel to boom and stick: hanging straight down needs
    // pin = −(Δboom + Δstick) = +20°, head 0
    assert!(
        (qn[6] - deg(20.0)).abs() < 1e-6,
        "pin {}",
        qn[6].to_degrees()
    );
    assert!(qn[7].abs() < 1e-6, "head {}", qn[7].to_degrees());
    let mut g = [0.0; 8];
    model.gravity(qn, &mut g).unwrap();
    // balanced to 1e-8 of the head's weight torque (1165 kg · g · 1.2 m)
    assert!(g[6].abs() < 1e-4 && g[7].abs() < 1e-4, "{g:?}");
    let pd = setup.controller.pd.as_ref().unwrap();
    for (i, gi) in g.iter().enumerate() {
        let want = if (3..6).contains(&i) { *gi } else { 0.0 };
        assert_eq!(pd.feedforward[i], want, "coordinate {i}");
    }
    // gains only on actuated coordinates
    for i in [0, 1, 2, 6, 7] {
        assert_eq!((pd.kp[i], pd.kv[i]), (0.0, 0.0));
    }
}

#[test]
fn table2_reproduces_the_papers_qualitative_results() {
    let f8 = sylva::builtin("feric8").unwrap();
    let f5 = sylva::builtin("feric5").unwrap();
    // 5 ms is 10x inside the closed-loop RK4 limit (see docs/simulation.md)
    let sc = Scenario::parse(&table2("0.005", "20.0"), "t.toml").unwrap();
    let s8 = sc.resolve(f8).unwrap();
    let stab = modal::stability(f8, &mut s8.controller.clone(), 0.0, &s8.q0, &s8.qd0).unwrap();
    assert!(0.005 < 0.2 * stab.rk4_limit, "{stab:?}");
    let out8 = s8.run(f8, &mut |_| {}).unwrap();
    let sum8 = sylva::sim::summarize(f8, &s8, &out8, None);
    let s5 = sc.resolve(f5).unwrap();
    let out5 = s5.run(f5, &mut |_| {}).unwrap();
    let sum5 = sylva::sim::summarize(f5, &s5, &out5, None);
    let tr = &out8.trajectory;

    // Fig. 9: smooth torques. A jump would give a second difference of the
    // order of the jump at any sampling; a smooth torque's shrinks as h².
    let fine = Scenario::parse(
        &table2("0.005", "20.0").replace("sample_rate = 100.0", "sample_rate = 200.0"),
        "t.toml",
    )
    .unwrap()
    .resolve(f8)
    .unwrap()
    .run(f8, &mut |_| {})
    .unwrap();
    for i in 3..6 {
        let peak = tr.tau[i].iter().map(|v| v.abs()).fold(0.0, f64::max);
        let coarse = second_difference(&tr.tau[i]);
        let finer = second_difference(&fine.trajectory.tau[i]);
        assert!(coarse < 0.1 * peak, "{}: {coarse} of {peak}", tr.names[i]);
        assert!(
            coarse / finer > 2.5,
            "{}: second difference does not shrink with h ({coarse} vs {finer})",
            tr.names[i]
        );
    }

    // Fig. 10 a-c: overshoot through coupling although each loop is critically damped
    let os: Vec<f64> = sum8
        .actuated
        .iter()
        .map(|a| a.step_response.as_ref().unwrap().overshoot_percent.unwrap())
        .collect();
    assert!(os.iter().any(|&o| o > 0.5), "overshoot {os:?}");

    // Eq. 36: non-zero E_ss on the compliant base, vanishing on the rigid one
    let ess = |s: &sylva::sim::Summary| -> Vec<f64> {
        s.actuated
            .iter()
            .map(|a| a.step_response.as_ref().unwrap().steady_state_error.abs())
            .collect()
    };
    let (e8, e5) = (ess(&sum8), ess(&sum5));
    assert!(e8.iter().all(|&e| e > 1e-5), "feric8 E_ss {e8:?}");
    assert!(e8.iter().all(|&e| e < 0.05), "feric8 E_ss {e8:?} rad");
    let (max8, max5) = (
        e8.iter().copied().fold(0.0, f64::max),
        e5.iter().copied().fold(0.0, f64::max),
    );
    assert!(max5 < 0.05 * max8, "feric5 {e5:?} vs feric8 {e8:?}");

    // Fig. 10 d-f: base motion on feric8; feric5 has no base coordinates
    assert_eq!(sum8.spring_damper.len(), 3);
    for m in &sum8.spring_damper {
        assert!(m.peak_deviation > 1e-4, "{} {}", m.name, m.peak_deviation);
    }
    assert!((0..f5.dof()).all(|i| f5.coordinate(i).unwrap().role != Role::SpringDamper));
    assert!(sum5.spring_damper.is_empty());

    // Fig. 10 g-h: the Hooke oscillation dies out
    for name in ["pin", "head"] {
        let i = tr.index(name).unwrap();
        let center = final_mean(&tr.t, &tr.q[i], 0.1);
        let amp = |from: f64, to: f64| {
            tr.t.iter()
                .zip(&tr.q[i])
                .filter(|(t, _)| **t >= from && **t < to)
                .map(|(_, q)| (q - center).abs())
                .fold(0.0, f64::max)
        };
        assert!(
            amp(15.0, 20.0) < 0.7 * amp(5.0, 10.0),
            "{name}: {} vs {}",
            amp(15.0, 20.0),
            amp(5.0, 10.0)
        );
        let d = decay_fit(&tr.t, &tr.q[i], center).unwrap();
        assert!(
            d.sigma_per_s > 0.0 && d.last_peak < d.first_peak,
            "{name} {d:?}"
        );
    }
}

#[test]
fn rk4_and_dopri5_agree_on_feric8() {
    let model = sylva::builtin("feric8").unwrap();
    let base = table2("0.002", "3.0");
    let rk4 = Scenario::parse(&base, "t.toml")
        .unwrap()
        .resolve(model)
        .unwrap()
        .run(model, &mut |_| {})
        .unwrap();
    let dp_src = base.replace(
        "integrator = \"rk4\"",
        "integrator = \"dopri5\"\nrtol = 1e-10\natol = 1e-12",
    );
    let dp = Scenario::parse(&dp_src, "t.toml")
        .unwrap()
        .resolve(model)
        .unwrap()
        .run(model, &mut |_| {})
        .unwrap();
    assert_eq!(rk4.trajectory.t, dp.trajectory.t);
    for i in 0..8 {
        let d = max_abs_diff(&rk4.trajectory.q[i], &dp.trajectory.q[i]);
        assert!(d < 5e-9, "{}: {d:e}", rk4.trajectory.names[i]);
    }
    assert!(dp.stats.accepted_steps < rk4.stats.accepted_steps);
}

#[test]
fn fixed_size_path_gives_the_generic_trajectory_on_table2() {
    let model = sylva::builtin("feric8").unwrap();
    let setup = Scenario::parse(&table2("0.001", "3.0"), "t.toml")
        .unwrap()
        .resolve(model)
        .unwrap();
    let fixed = setup.run(model, &mut |_| {}).unwrap();
    let generic = setup.run_generic(model, &mut |_| {}).unwrap();
    assert!(fixed.fixed_size && !generic.fixed_size);
    // the public entry point with a `dyn Controller` takes the fixed path too
    let mut ctl = setup.controller.clone();
    let (method, q0, qd0) = (setup.method, &setup.q0, &setup.qd0);
    let via_dyn = sylva::sim::simulate(
        model,
        &mut ctl,
        &method,
        3.0,
        setup.sample_period,
        q0,
        qd0,
        &mut |_| {},
    )
    .unwrap();
    assert!(via_dyn.fixed_size);
    assert_eq!(fixed.stats, generic.stats);
    let (a, b, c) = (&fixed.trajectory, &generic.trajectory, &via_dyn.trajectory);
    assert_eq!(a.t, b.t);
    assert_eq!(a.t.len(), 301);
    for i in 0..8 {
        for (x, y, z, what) in [
            (&a.q, &b.q, &c.q, "q"),
            (&a.qd, &b.qd, &c.qd, "qd"),
            (&a.tau, &b.tau, &c.tau, "tau"),
        ] {
            let scale = y[i].iter().fold(1.0f64, |m, v| m.max(v.abs()));
            let d = max_abs_diff(&x[i], &y[i]).max(max_abs_diff(&z[i], &y[i]));
            assert!(d <= 1e-12 * scale, "{what} {}: {d:e}", a.names[i]);
        }
    }
    // a real run: the swing is on its way to the 10 degree set-point
    let swing = a.index("swing").unwrap();
    let last = a.q[swing].last().unwrap().to_degrees();
    assert!(last > 3.0 && last < 15.0, "swing at {last} deg");
    // an interpreted model never takes the fixed path, RK4 or not
    let toml = Path::new(env!("CARGO_MANIFEST_DIR")).join("model/feric.toml");
    let interpreted = InterpretedModel::from_file(&toml, None).unwrap();
    let mut ctl = setup.controller.clone();
    let short = sylva::sim::simulate(
        &interpreted,
        &mut ctl,
        &method,
        0.01,
        0.01,
        q0,
        qd0,
        &mut |_| {},
    )
    .unwrap();
    assert!(!short.fixed_size);
    let d = max_abs_diff(&short.trajectory.q[swing], &a.q[swing][..2]);
    assert!(d < 1e-9, "interpreted vs generated swing: {d:e}");
}

#[test]
fn a_very_stiff_base_turns_feric8_into_feric5() {
    let src =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/model/feric.toml")).unwrap();
    // tyres 1000x stiffer (ω_bounce ≈ 370 rad/s)
    let stiff = src.replace(
        "stiffness_kg_per_mm = 49.23",
        "stiffness_kg_per_mm = 49230.0",
    );
    assert_ne!(stiff, src);
    let dir = tempfile::tempdir().unwrap();
    let m8 = model_file(dir.path(), "stiff", &stiff);
    let f5 = sylva::builtin("feric5").unwrap();
    let sc = Scenario::parse(&table2("0.001", "2.0"), "t.toml").unwrap();
    let o8 = sc.resolve(&m8).unwrap().run(&m8, &mut |_| {}).unwrap();
    let o5 = sc.resolve(f5).unwrap().run(f5, &mut |_| {}).unwrap();
    let soft = sc
        .resolve(sylva::builtin("feric8").unwrap())
        .unwrap()
        .run(sylva::builtin("feric8").unwrap(), &mut |_| {})
        .unwrap();
    for name in ["swing", "boom", "stick", "pin", "head"] {
        let (a, b) = (
            o8.trajectory.index(name).unwrap(),
            o5.trajectory.index(name).unwrap(),
        );
        let d_stiff = max_abs_diff(&o8.trajectory.q[a], &o5.trajectory.q[b]);
        let d_soft = max_abs_diff(&soft.trajectory.q[a], &o5.trajectory.q[b]);
        assert!(
            d_stiff < 0.02 * d_soft,
            "{name}: stiff {d_stiff:e}, soft {d_soft:e}"
        );
    }
}

// ---------------------------------------------------------------------------
// Scenario errors.

fn resolve_err(src: &str) -> String {
    let model = sylva::builtin("feric8").unwrap();
    match Scenario::parse(src, "bad.toml").and_then(|s| s.resolve(model)) {
        Ok(_) => panic!("accepted:\n{src}"),
        Err(e) => e.to_string(),
    }
}

/// `bad.toml:LINE:` where LINE is the first line of `src` containing `needle`.
fn at_line(src: &str, needle: &str) -> String {
    let line = src
        .lines()
        .position(|l| l.contains(needle))
        .unwrap_or_else(|| panic!("{needle}"))
        + 1;
    format!("bad.toml:{line}:")
}

#[test]
fn scenario_errors_name_the_key_and_the_fix() {
    // (text replaced, replacement, words the message must contain, line it must point at)
    let cases: [(&str, &str, &[&str], Option<&str>); 10] = [
        (
            "q_deg = { swing = 0.0, boom = 0.0, stick = 0.0 }",
            "q_deg = { swing = 0.0, bom = 0.0, stick = 0.0 }",
            &["`bom`", "swing", "stick", "valid names"],
            Some("bom = 0.0"),
        ),
        (
            "step = 0.001 ",
            "step = -0.001 ",
            &["`step`", "positive"],
            Some("step = -0.001"),
        ),
        (
            "duration = 20.0 ",
            "durration = 20.0 ",
            &["durration", "unknown field"],
            Some("durration"),
        ),
        (
            "integrator = \"rk4\"",
            "integrator = \"euler\"",
            &["euler", "\"dopri5\"", "\"semi-implicit\""],
            Some("\"euler\""),
        ),
        (
            "integrator = \"rk4\"",
            "integrator = \"rk4\"\nrtol = 1e-6",
            &["`rtol`", "dopri5"],
            Some("rtol = 1e-6"),
        ),
        (
            "[controller.joints.stick]\nsetpoint_deg = -10.0\nzeta = 1.0\nfrequency_hz = 0.34\n",
            "",
            &["stick", "no entry"],
            None,
        ),
        (
            "[controller.joints.swing]",
            "[controller.joints.pin]\nsetpoint_deg = 1.0\nzeta = 1.0\nfrequency_hz = 1.0\n[controller.joints.swing]",
            &["`pin`", "passive", "swing (revolute, actuated)"],
            Some("[controller.joints.pin]"),
        ),
        (
            "q_deg = { swing = 0.0, boom = 0.0, stick = 0.0 }",
            "q_deg = { bounce = 1.0 }",
            &["`bounce`", "prismatic"],
            Some("q_deg = { bounce"),
        ),
        (
            "kind = \"pd-gravity\"",
            "kind = \"pid\"",
            &["pid", "pd-gravity"],
            Some("kind = \"pid\""),
        ),
        (
            "frequency_hz = 0.15",
            "frequency_hz = 0.15\nkp = 5.0",
            &["swing", "either"],
            None,
        ),
    ];
    for (from, to, needles, line) in cases {
        assert!(TABLE2.contains(from), "{from}");
        let src = TABLE2.replacen(from, to, 1);
        let e = resolve_err(&src);
        for n in needles {
            assert!(e.contains(n), "error for `{to}` lacks `{n}`:\n{e}");
        }
        assert!(e.contains("help:"), "{e}");
        if let Some(line) = line {
            assert!(
                e.starts_with(&at_line(&src, line)),
                "wrong position for `{to}`: {e}"
            );
        }
    }
    // missing required key
    let src = TABLE2.replace("duration = 20.0 ", "");
    let e = resolve_err(&src);
    assert!(e.contains("missing field") && e.contains("duration"), "{e}");
    // input time series out of order, on an existing coordinate
    let src =
        format!("{TABLE2}\n[inputs]\npin = {{ points = [[0.0, 1.0], [2.0, 0.0], [1.0, 3.0]] }}\n");
    let e = resolve_err(&src);
    assert!(
        e.contains("increase") && e.starts_with(&at_line(&src, "pin = {")),
        "{e}"
    );
    // a model without the scenario's joints lists its own
    let dir = tempfile::tempdir().unwrap();
    let m = slider(dir.path(), 1.0);
    let e = Scenario::parse(TABLE2, "bad.toml")
        .unwrap()
        .resolve(&m)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("no coordinate `boom`") && e.contains("x (prismatic, actuated)"),
        "{e}"
    );
}

// ---------------------------------------------------------------------------
// Commands.

fn sylva() -> std::process::Command {
    std::process::Command::new(env!("CARGO_BIN_EXE_sylva"))
}

fn short_scenario(dir: &Path) -> PathBuf {
    let p = dir.join("short.toml");
    std::fs::write(&p, table2("0.005", "2.0")).unwrap();
    p
}

#[test]
fn simulate_writes_csv_figures_and_summary() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let scenario = short_scenario(dir.path());
    let r = sylva()
        .args(["simulate", "feric8"])
        .arg(&scenario)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert!(
        r.status.success(),
        "{}\n{}",
        stdout,
        String::from_utf8_lossy(&r.stderr)
    );
    for needle in [
        "93997",
        "564595",
        "173207",
        "199469",
        "528577",
        "162158",
        "real-time factor",
        "ns per step (fixed-size path",
    ] {
        assert!(stdout.contains(needle), "stdout lacks {needle}:\n{stdout}");
    }
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    let names = [
        "bounce", "pitch", "roll", "swing", "boom", "stick", "pin", "head",
    ];
    let mut want = vec!["t".to_string()];
    for p in ["q", "qd", "tau"] {
        want.extend(names.iter().map(|n| format!("{p}.{n}")));
    }
    assert_eq!(header, want.join(","));
    assert_eq!(csv.lines().count(), 1 + 201);
    for (file, titles) in [
        (
            "fig9_torques.svg",
            &["Fig. 9", "swing actuator", "torque (kN m)", "time (s)"][..],
        ),
        (
            "fig10_response.svg",
            &[
                "Fig. 10",
                "swing error",
                "base pitch",
                "base roll",
                "base bounce",
                "passive pin",
                "passive head",
                "bounce (mm)",
            ][..],
        ),
    ] {
        let svg = std::fs::read_to_string(out.join(file)).unwrap();
        assert!(svg.contains("<text"), "{file} has no text");
        for t in titles {
            assert!(svg.contains(t), "{file} lacks `{t}`");
        }
    }
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["model"], "feric8");
    assert_eq!(json["integrator"]["method"], "rk4");
    assert_eq!(json["actuated"].as_array().unwrap().len(), 3);
    assert_eq!(json["gains"][1]["table_ii_kp"], 564595.0);
    assert!(json["real_time_factor"].as_f64().unwrap() > 0.0);
    assert!(json["stability"]["rk4_limit"].as_f64().unwrap() > 0.005);
    // no temporary files left behind
    let leftovers: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains("tmp"))
        .collect();
    assert!(leftovers.is_empty());
}

#[test]
fn simulate_rejects_a_bad_scenario_without_writing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        TABLE2.replace("setpoint_deg = 10.0", "setpoint_deg = \"ten\""),
    )
    .unwrap();
    let r = sylva()
        .args(["simulate", "feric8"])
        .arg(&bad)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(!r.status.success());
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(err.contains("bad.toml:") && err.contains("help:"), "{err}");
    assert!(!out.exists(), "output written for a bad scenario");
}

/// Column `name` of a CSV text, as numbers (NaN for empty cells).
fn csv_column(text: &str, name: &str) -> Vec<f64> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let i = header
        .iter()
        .position(|h| *h == name)
        .unwrap_or_else(|| panic!("no {name}: {header:?}"));
    lines
        .map(|l| l.split(',').nth(i).unwrap().parse().unwrap_or(f64::NAN))
        .collect()
}

#[test]
fn sweep_of_the_boom_damping_ratio_follows_second_order_overshoot() {
    // feric3 (rigid base), boom PD at nu = 0.34 Hz with gravity feed-forward:
    // nearly m q'' + kv q' + kp q = kp q_d, whose overshoot is
    // exp(-pi zeta / sqrt(1 - zeta^2)): 16.3 % at 0.5, 4.6 % at 0.7, 0 at 1
    // (the stick's coupling adds some)
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("sw");
    let r = sylva()
        .args(["sweep", "feric3", "scenarios/paper-table2.toml"])
        .args(["--set", "controller.joints.boom.zeta=0.5,0.7,1.0"])
        .args(["--set", "simulation.duration=7:8:2"])
        .arg("--out")
        .arg(&out)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&r.stdout);
    assert!(
        r.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&r.stderr)
    );
    // two durations: two groups of three
    assert!(
        text.contains("6 runs (0 failed), 45.0 s simulated")
            && text.contains("6 of them in SIMD groups of 8"),
        "{text}"
    );
    let csv = std::fs::read_to_string(out.join("sweep.csv")).unwrap();
    assert_eq!(csv.lines().count(), 7, "{csv}");
    assert_eq!(
        csv_column(&csv, "controller.joints.boom.zeta"),
        [0.5, 0.5, 0.7, 0.7, 1.0, 1.0]
    );
    assert_eq!(
        csv_column(&csv, "simulation.duration"),
        [7.0, 8.0, 7.0, 8.0, 7.0, 8.0]
    );
    let os = csv_column(&csv, "boom.overshoot_pct");
    let analytic = |z: f64| 100.0 * (-std::f64::consts::PI * z / (1.0 - z * z).sqrt()).exp();
    assert!(
        os[0] > analytic(0.5) * 0.8 && os[0] < analytic(0.5) * 1.6,
        "{os:?}"
    );
    assert!(
        os[2] > analytic(0.7) * 0.8 && os[2] < analytic(0.7) * 2.5,
        "{os:?}"
    );
    assert!(os[4] < 1.0, "{os:?}");
    // the overshoot happens within 7 s: both durations agree
    assert!(
        (os[0] - os[1]).abs() < 1e-9 && (os[2] - os[3]).abs() < 1e-9,
        "{os:?}"
    );
    for f in ["sweep_overshoot.svg", "sweep_ess.svg"] {
        let svg = std::fs::read_to_string(out.join(f)).unwrap();
        assert!(svg.contains("<svg") && svg.contains("boom"), "{f}");
    }
    // one row is the run `Setup::run` gives for the edited scenario
    let model = sylva::builtin("feric3").unwrap();
    let src = TABLE2
        .replace("duration = 20.0 ", "duration = 8.0 ")
        .replacen(
            "zeta = 1.0\nfrequency_hz = 0.34",
            "zeta = 0.7\nfrequency_hz = 0.34",
            1,
        );
    let setup = Scenario::parse(&src, "t.toml")
        .unwrap()
        .resolve(model)
        .unwrap();
    let alone = setup.run(model, &mut |_| {}).unwrap();
    let s = sylva::sim::summarize(model, &setup, &alone, None);
    let boom = s.actuated.iter().find(|a| a.motion.name == "boom").unwrap();
    let want = boom
        .step_response
        .as_ref()
        .unwrap()
        .overshoot_percent
        .unwrap();
    assert_eq!(
        os[3], want,
        "the sweep's row against the scenario run alone"
    );
}

#[test]
fn sweep_rejects_bad_keys_and_values_naming_them() {
    for (set, needle) in [
        (
            "controller.joints.nosuch.zeta=1",
            "controller.joints.nosuch",
        ),
        ("controller.joints.boom.zeta", "no `=`"),
        ("controller.joints.boom.zeta=1:2", "three"),
        ("controller.joints.boom.zeta=abc", "`abc`"),
        ("controller.joints.boom.zeta=-1", "zeta"),
        ("controller.joints.boom=1", "is a table"),
        ("controller.joints.boom.zeta=0:1:100000000000", "from 1 to"),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("sw");
        let r = sylva()
            .args([
                "sweep",
                "feric3",
                "scenarios/paper-table2.toml",
                "--set",
                set,
            ])
            .arg("--out")
            .arg(&out)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success(), "{set}");
        assert!(
            err.contains(needle) && err.contains("help:"),
            "{set}: {err}"
        );
        assert!(!out.exists(), "{set}: output written");
    }
}

#[test]
fn demo_runs_from_any_folder() {
    let dir = tempfile::tempdir().unwrap();
    let r = sylva()
        .arg("demo")
        .current_dir(dir.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert!(
        r.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&r.stderr)
    );
    assert!(stdout.contains("comparison with the paper"), "{stdout}");
    for f in [
        "trajectory.csv",
        "fig9_torques.svg",
        "fig10_response.svg",
        "summary.json",
    ] {
        assert!(dir.path().join("out/demo").join(f).is_file(), "{f}");
    }
}
