//! Several states at once: the generated `forward_dynamics_lanes` and
//! `inverse_dynamics_lanes` against the scalar functions they must
//! reproduce bit for bit (every lane,
//! fast and slow trigonometry, a NaN lane beside finite ones), and
//! `sim::run_batch` against each scenario run on its own.

use sylva::sim::{Method, Scenario, Setup, SimError, run_batch};
use sylva::{FixedModel, Lanes, Model};

mod common;

#[allow(dead_code)]
mod test_models {
    include!(concat!(env!("OUT_DIR"), "/sylva_test_models.rs"));
}

/// xorshift64 in [-1, 1).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// Equal bits, or both NaN (a NaN's sign and payload are not specified by
/// IEEE 754 arithmetic, and differ between scalar and vector code).
fn same(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

type Scalar<const D: usize> = fn(&[f64; D], &[f64; D], &[f64; D]) -> [f64; D];
type Wide<const D: usize, const L: usize> =
    fn(&[Lanes<L>; D], &[Lanes<L>; D], &[Lanes<L>; D]) -> [Lanes<L>; D];

/// `wide` on random lanes (one lane past the fast trigonometry's range when
/// `odd`, one with a NaN force) equals `scalar` lane by lane.
fn lanes_match<const D: usize, const L: usize>(
    name: &str,
    scalar: Scalar<D>,
    wide: Wide<D, L>,
    rng: &mut Rng,
    odd: bool,
) {
    let mut q = [Lanes::<L>::splat(0.0); D];
    let (mut qd, mut tau) = (q, q);
    for l in 0..L {
        let mut s: [[f64; D]; 3] = [[0.0; D]; 3];
        for (k, scale) in [4.0, 3.0, 2e3].into_iter().enumerate() {
            for v in &mut s[k] {
                *v = scale * rng.next();
            }
        }
        if odd && l == 1 {
            s[0][D - 1] = 2.5e5;
        }
        if odd && l == L - 1 {
            s[2][0] = f64::NAN;
        }
        Lanes::set_lane(&mut q, l, &s[0]);
        Lanes::set_lane(&mut qd, l, &s[1]);
        Lanes::set_lane(&mut tau, l, &s[2]);
    }
    let out = wide(&q, &qd, &tau);
    for l in 0..L {
        let want = scalar(
            &Lanes::lane(&q, l),
            &Lanes::lane(&qd, l),
            &Lanes::lane(&tau, l),
        );
        let got = Lanes::lane(&out, l);
        for i in 0..D {
            assert!(
                same(got[i], want[i]),
                "{name}, {L} lanes, lane {l}, q̈[{i}]: {:e} vs scalar {:e}",
                got[i],
                want[i]
            );
        }
        let nan_lane = odd && l == L - 1;
        assert_eq!(
            got.iter().any(|v| v.is_nan()),
            nan_lane,
            "{name}: lane {l} (NaN only in the lane that has one)"
        );
    }
}

macro_rules! check_models {
    ($rng:expr, $scalar:ident, $with:ident, $lanes:ident, $lanes_with:ident; $($m:path),*) => {$({
        use $m as m;
        for odd in [false, true] {
            lanes_match::<{ m::DOF }, 4>(m::NAME, m::$scalar, m::$lanes::<4>, $rng, odd);
            lanes_match::<{ m::DOF }, 8>(m::NAME, m::$scalar, m::$lanes::<8>, $rng, odd);
            lanes_match::<{ m::DOF }, 2>(m::NAME, m::$scalar, m::$lanes::<2>, $rng, odd);
            // both variants, whatever this CPU dispatches to: unfused lanes
            // are the unfused scalar body
            lanes_match::<{ m::DOF }, 4>(
                m::NAME,
                m::$with::<sylva::math::Unfused>,
                m::$lanes_with::<Lanes<4>>,
                $rng,
                odd,
            );
            // fused lanes are the fused scalar body on every CPU (a library
            // FMA where the CPU has none)
            lanes_match::<{ m::DOF }, 4>(
                m::NAME,
                m::$with::<sylva::math::Fused>,
                |q, qd, tau| {
                    let f = |x: &[Lanes<4>; { m::DOF }]| x.map(sylva::lanes::FusedLanes);
                    m::$lanes_with::<sylva::lanes::FusedLanes<4>>(&f(q), &f(qd), &f(tau))
                        .map(|x| x.0)
                },
                $rng,
                odd,
            );
            // the lane body over plain f64 is the portable scalar body
            lanes_match::<{ m::DOF }, 1>(
                m::NAME,
                m::$with::<sylva::math::Unfused>,
                |q, qd, tau| {
                    let one = |x: &[Lanes<1>; { m::DOF }]| x.map(|v| v.0[0]);
                    m::$lanes_with::<f64>(&one(q), &one(qd), &one(tau))
                        .map(|v| Lanes([v]))
                },
                $rng,
                odd,
            );
        }
    })*};
}

/// [`check_models!`] of one function on the three FERIC models and every
/// test model.
macro_rules! on_every_model {
    ($rng:expr, $($f:ident),*) => {
        check_models!(
            $rng, $($f),*;
            sylva::models::feric8,
            sylva::models::feric5,
            sylva::models::feric3,
            test_models::pendulum,
            test_models::planar2,
            test_models::slider,
            test_models::hooke,
            test_models::tree,
            test_models::spring_arm,
            test_models::spinner,
            test_models::bouncer
        )
    };
}

#[test]
fn lanes_forward_dynamics_is_the_scalar_one_bit_for_bit_on_every_model() {
    let mut rng = Rng(0x5eed_1a9e_5000_0001);
    on_every_model!(
        &mut rng,
        forward_dynamics,
        forward_dynamics_with,
        forward_dynamics_lanes,
        forward_dynamics_lanes_with
    );
}

#[test]
fn lanes_inverse_dynamics_is_the_scalar_one_bit_for_bit_on_every_model() {
    let mut rng = Rng(0x5eed_1a9e_5000_0002);
    on_every_model!(
        &mut rng,
        inverse_dynamics,
        inverse_dynamics_with,
        inverse_dynamics_lanes,
        inverse_dynamics_lanes_with
    );
}

#[test]
fn the_generated_lanes_overrides_equal_the_traits_lane_by_lane_defaults() {
    use sylva::models::feric8::Feric8;
    let mut rng = Rng(77);
    let mut q = [Lanes::<4>::splat(0.0); 8];
    let (mut qd, mut tau) = (q, q);
    for i in 0..8 {
        q[i] = Lanes::from_fn(|_| 2.0 * rng.next());
        qd[i] = Lanes::from_fn(|_| rng.next());
        tau[i] = Lanes::from_fn(|_| 1e4 * rng.next());
    }
    let generated = Feric8.forward_dynamics_lanes(&q, &qd, &tau);
    let generated_id = Feric8.inverse_dynamics_lanes(&q, &qd, &tau);
    let default_id = common::Defaults.inverse_dynamics_lanes(&q, &qd, &tau);
    // feric8 through the trait's default (lane by lane), not the generated one
    let default = common::Defaults.forward_dynamics_lanes(&q, &qd, &tau);
    for i in 0..8 {
        for l in 0..4 {
            assert!(same(generated[i].0[l], default[i].0[l]), "q̈[{i}] lane {l}");
            assert!(
                same(generated_id[i].0[l], default_id[i].0[l]),
                "τ[{i}] lane {l}"
            );
        }
    }
}

// ---------------------------------------------------------------------------
// run_batch

const TABLE2: &str = include_str!("../scenarios/paper-table2.toml");

fn setup(model: &dyn Model, toml: &str, duration: f64) -> Setup {
    let mut s = Scenario::parse(toml, "t.toml")
        .and_then(|s| s.resolve(model))
        .unwrap_or_else(|e| panic!("{e}"));
    s.duration = duration;
    s
}

/// Table II with the actuated set-points shifted by `k`-dependent amounts.
fn shifted(base: &Setup, k: usize) -> Setup {
    let mut s = base.clone();
    let pd = s
        .controller
        .pd
        .as_mut()
        .expect("Table II has a PD controller");
    for (i, sp) in pd.setpoint.iter_mut().enumerate() {
        if pd.kp[i] != 0.0 {
            *sp += 0.04 * ((3 * k + i) as f64).sin();
        }
    }
    s
}

/// `batch` is `setup.run(model)` bit for bit, wall time aside, and setup
/// k ran in a group of `lanes[k]` lanes (1: alone).
fn assert_same_run(
    model: &dyn Model,
    setups: &[Setup],
    batch: &[Result<sylva::sim::Outcome, SimError>],
    lanes: &[usize],
) {
    assert_eq!(batch.len(), setups.len());
    for (k, (s, b)) in setups.iter().zip(batch).enumerate() {
        let alone = s.run(model, &mut |_| {});
        match (alone, b) {
            (Ok(a), Ok(b)) => {
                assert_eq!(b.lanes, lanes[k], "setup {k}: lanes of its group");
                assert_eq!(a.lanes, 1);
                assert_eq!(a.stats, b.stats, "setup {k}");
                assert_eq!(a.fixed_size, b.fixed_size, "setup {k}");
                assert_eq!(a.duration, b.duration, "setup {k}");
                let (a, b) = (&a.trajectory, &b.trajectory);
                assert_eq!(a.t, b.t, "setup {k}");
                assert!(!a.t.is_empty());
                for (x, y, what) in [
                    (&a.q, &b.q, "q"),
                    (&a.qd, &b.qd, "qd"),
                    (&a.tau, &b.tau, "tau"),
                ] {
                    for i in 0..x.len() {
                        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                        assert_eq!(bits(&x[i]), bits(&y[i]), "setup {k}: {what} {}", a.names[i]);
                    }
                }
            }
            (Err(a), Err(b)) => assert_eq!(&a, b, "setup {k}"),
            (a, b) => panic!(
                "setup {k}: alone {:?}, in the batch {:?}",
                a.err(),
                b.as_ref().err()
            ),
        }
    }
}

#[test]
fn run_batch_gives_every_scenario_its_own_run_bit_for_bit() {
    let model = sylva::builtin("feric8").unwrap();
    let base = setup(model, TABLE2, 0.4);
    // eight set-point PD runs: one group, the PD vectorised
    let mut setups: Vec<Setup> = (0..8).map(|k| shifted(&base, k)).collect();
    // a reference trajectory and a moving start: a second group, padded,
    // running each lane's own controller
    let fourier = TABLE2.replacen(
        "[controller.joints.boom]\nsetpoint_deg = -10.0",
        "[controller.joints.boom]\nfourier = { base_hz = 0.5, offset_deg = -10.0, a = [0.02, -0.02], b = [0.01, -0.005] }",
        1,
    );
    assert_ne!(fourier, TABLE2, "the boom's set-point line moved");
    setups.push(setup(model, &fourier, 0.4));
    let mut moving = shifted(&base, 8);
    moving.qd0[3] = 0.2;
    setups.push(moving);
    // another duration and another integrator: each alone
    setups.push(shifted(&setup(model, TABLE2, 0.25), 9));
    let mut dopri = shifted(&base, 7);
    dopri.method = Method::Dopri5 {
        rtol: 1e-6,
        atol: 1e-9,
        initial_step: 1e-3,
        max_step: 0.01,
    };
    setups.push(dopri);
    let finished = std::sync::Mutex::new(Vec::new());
    let batch = run_batch(model, &setups, &|n| finished.lock().unwrap().push(n));
    let finished = finished.into_inner().unwrap();
    assert!(finished.windows(2).all(|w| w[0] < w[1]), "{finished:?}");
    assert_eq!(finished.last(), Some(&setups.len()));
    let lanes = [8, 8, 8, 8, 8, 8, 8, 8, 8, 8, 1, 1];
    assert_same_run(model, &setups, &batch, &lanes);
    // the lanes really differ from each other
    let swing = |r: &Result<sylva::sim::Outcome, SimError>| {
        let t = &r.as_ref().unwrap().trajectory;
        *t.q[t.index("swing").unwrap()].last().unwrap()
    };
    assert_ne!(swing(&batch[0]).to_bits(), swing(&batch[1]).to_bits());
}

#[test]
fn a_diverging_scenario_fails_alone_and_leaves_its_lane_mates_intact() {
    let model = sylva::builtin("feric8").unwrap();
    let base = setup(model, TABLE2, 0.3);
    let mut setups: Vec<Setup> = (0..3).map(|k| shifted(&base, k)).collect();
    // gains far beyond RK4's stability limit at h = 1 ms
    let pd = setups[1].controller.pd.as_mut().unwrap();
    for k in pd.kp.iter_mut().chain(pd.kv.iter_mut()) {
        *k *= 1e6;
    }
    let batch = run_batch(model, &setups, &|_| {});
    assert!(
        matches!(batch[1], Err(SimError::Diverged { .. })),
        "{:?}",
        batch[1].as_ref().err()
    );
    assert_same_run(model, &setups, &batch, &[8; 3]);
    // all lanes diverging is a result too, not a failure of the batch
    let all: Vec<Setup> = (0..2).map(|_| setups[1].clone()).collect();
    let batch = run_batch(model, &all, &|_| {});
    assert_same_run(model, &all, &batch, &[8; 2]);
}

#[test]
fn run_batch_on_an_interpreted_model_runs_each_scenario_alone() {
    let toml = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("model/feric.toml");
    let model = sylva::InterpretedModel::from_file(&toml, None).unwrap();
    let base = setup(&model, TABLE2, 0.02);
    let setups: Vec<Setup> = (0..3).map(|k| shifted(&base, k)).collect();
    let batch = run_batch(&model, &setups, &|_| {});
    assert!(batch.iter().all(|r| !r.as_ref().unwrap().fixed_size));
    assert_same_run(&model, &setups, &batch, &[1; 3]);
}

/// In debug builds, inlining every lane operation gave the lanes forward
/// dynamics frames of over a megabyte, and `run_batch` overflowed the 2 MB
/// stack of a test thread.
#[test]
fn run_batch_fits_a_one_megabyte_thread_stack_in_every_build() {
    let model = sylva::builtin("feric8").unwrap();
    let base = setup(model, TABLE2, 0.01);
    let setups: Vec<Setup> = (0..8).map(|k| shifted(&base, k)).collect();
    // the group runs on the pool's one thread
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .stack_size(1 << 20)
        .build()
        .unwrap();
    let batch = pool.install(|| run_batch(model, &setups, &|_| {}));
    assert!(batch.iter().all(Result::is_ok));
}
