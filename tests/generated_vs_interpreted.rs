//! The generated code of every model equals the interpreted model built at
//! run time from the same TOML (+ variant): M, V, G, F, bias, τ and forward
//! dynamics at 1000 seeded random states each, to 1e-9 of the norm.

#[macro_use]
mod common;
#[allow(dead_code)]
mod test_models {
    include!(concat!(env!("OUT_DIR"), "/sylva_test_models.rs"));
}

use common::*;
use sylva::Model;

const STATES: usize = 1000;
const REL: f64 = 1e-9;
const ABS: f64 = 1e-12;

fn check(case: &Case, states: usize, seed: u64) {
    let im = case.interpreted();
    let d = im.dynamics();
    let f = case.fixed;
    assert_eq!(d.dof(), f.dof, "{}: DOF", case.name());
    for (k, c) in f.coordinates.iter().enumerate() {
        assert_eq!(
            Some(*c),
            im.coordinate(k),
            "{}: coordinate {k}",
            case.name()
        );
    }
    assert_close("preload", f.preload, d.preload(), REL, ABS);
    let mut rng = Rng::new(seed);
    for s in 0..states {
        let st = case.random_state(&mut rng);
        let (q, qd, qdd, tau) = (&st.q, &st.qd, &st.qdd, &st.tau);
        let at = |what: &str| format!("{} {what} at state {s} {st:?}", case.name());
        assert_close_m(&at("M"), &(f.mass_matrix)(q), &d.mass_matrix(q), REL, ABS);
        assert_close(&at("V"), &(f.coriolis)(q, qd), &d.coriolis(q, qd), REL, ABS);
        assert_close(&at("G"), &(f.gravity)(q), &d.gravity(q), REL, ABS);
        assert_close(
            &at("F"),
            &(f.joint_forces)(q, qd),
            &d.joint_forces(q, qd),
            REL,
            ABS,
        );
        assert_close(&at("bias"), &(f.bias)(q, qd), &d.bias(q, qd), REL, ABS);
        let t_gen = (f.inverse_dynamics)(q, qd, qdd);
        assert_close(
            &at("tau"),
            &t_gen,
            &d.inverse_dynamics(q, qd, qdd),
            REL,
            ABS,
        );
        let a_gen = (f.forward_dynamics)(q, qd, tau);
        assert_close(
            &at("qdd"),
            &a_gen,
            &d.forward_dynamics(q, qd, tau),
            REL,
            ABS,
        );
    }
}

/// The `Model` trait objects of the generated models forward to the free
/// functions, and the interpreted model's trait methods agree with its `Dynamics`.
#[test]
fn trait_objects_agree_with_free_functions() {
    let cases = all_cases!();
    let mut rng = Rng::new(99);
    for case in &cases {
        let model = sylva::builtin(case.name())
            .or_else(|| {
                test_models::ALL
                    .iter()
                    .copied()
                    .find(|m| m.name() == case.name())
            })
            .expect("generated model by name");
        let im = case.interpreted();
        let n = case.dof();
        assert_eq!(model.dof(), n);
        for _ in 0..5 {
            let st = case.random_state(&mut rng);
            let (q, qd, qdd, tau) = (&st.q, &st.qd, &st.qdd, &st.tau);
            let f = case.fixed;
            let mut m = vec![0.0; n * n];
            let mut v = vec![0.0; n];
            for which in [model as &dyn Model, &im as &dyn Model] {
                which.mass_matrix(q, &mut m).unwrap();
                let flat: Vec<f64> = (f.mass_matrix)(q).concat();
                assert_close("M", &m, &flat, REL, ABS);
                which.coriolis(q, qd, &mut v).unwrap();
                assert_close("V", &v, &(f.coriolis)(q, qd), REL, ABS);
                which.gravity(q, &mut v).unwrap();
                assert_close("G", &v, &(f.gravity)(q), REL, ABS);
                which.joint_forces(q, qd, &mut v).unwrap();
                assert_close("F", &v, &(f.joint_forces)(q, qd), REL, ABS);
                which.inverse_dynamics(q, qd, qdd, &mut v).unwrap();
                assert_close("tau", &v, &(f.inverse_dynamics)(q, qd, qdd), REL, ABS);
                which.forward_dynamics(q, qd, tau, &mut v).unwrap();
                assert_close("qdd", &v, &(f.forward_dynamics)(q, qd, tau), REL, ABS);
            }
            // a wrong length is an error, not a panic
            let short = vec![0.0; n + 1];
            assert!(model.gravity(&short, &mut v).is_err());
            assert!(im.gravity(&short, &mut v).is_err());
        }
    }
}

macro_rules! model_tests {
    ($($name:ident: $seed:expr),* $(,)?) => {$(
        #[test]
        fn $name() {
            let cases = all_cases!();
            let case = cases.iter().find(|c| c.name() == stringify!($name)).expect("case");
            check(case, STATES, $seed);
        }
    )*};
}

model_tests! {
    feric8: 1,
    feric5: 2,
    feric3: 3,
    bouncer: 4,
    feric_undamped: 5,
    hooke: 6,
    pendulum: 7,
    planar2: 8,
    spinner: 9,
    slider: 10,
    spring_arm: 11,
    tree: 12,
}

/// Many more states (run with `cargo test -- --ignored`).
#[test]
#[ignore]
fn sweep_all_models() {
    for (k, case) in all_cases!().iter().enumerate() {
        check(case, 20_000, 1000 + k as u64);
    }
}

/// Every generated function has a plain and an FMA variant (chosen at run
/// time): both equal the interpreted model, and the public function runs
/// the FMA one exactly when the CPU has FMA and AVX2. A fused product is
/// rounded once, in hardware or in the library alike, so the dispatched
/// result must equal the FMA variant bit for bit.
#[test]
fn fma_dispatch_picks_the_variant_the_cpu_can_run_and_both_match_the_reference() {
    use sylva::math::{Fused, Unfused, fma_detected};
    use sylva::models::feric8 as g;
    #[cfg(all(target_arch = "x86_64", not(target_feature = "fma")))]
    if std::env::var_os("SYLVA_FMA").is_none() {
        let cpu = is_x86_feature_detected!("fma") && is_x86_feature_detected!("avx2");
        assert_eq!(fma_detected(), cpu, "detection disagrees with the CPU");
    }
    let cases = all_cases!();
    let case = cases.iter().find(|c| c.name() == "feric8").expect("feric8");
    let d = case.interpreted();
    let d = d.dynamics();
    let mut rng = Rng::new(7);
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let mut differ = 0;
    for _ in 0..200 {
        let st = case.random_state(&mut rng);
        let q: &[f64; 8] = st.q.as_slice().try_into().unwrap();
        let qd: &[f64; 8] = st.qd.as_slice().try_into().unwrap();
        let qdd: &[f64; 8] = st.qdd.as_slice().try_into().unwrap();
        let tau: &[f64; 8] = st.tau.as_slice().try_into().unwrap();
        let want = d.forward_dynamics(q, qd, tau);
        let plain = g::forward_dynamics_with::<Unfused>(q, qd, tau);
        let fused = g::forward_dynamics_with::<Fused>(q, qd, tau);
        assert_close("qdd plain", &plain, &want, REL, ABS);
        assert_close("qdd fused", &fused, &want, REL, ABS);
        let chosen = if fma_detected() { &fused } else { &plain };
        assert_eq!(bits(&g::forward_dynamics(q, qd, tau)), bits(chosen));
        differ += usize::from(bits(&plain) != bits(&fused));
        let want = d.inverse_dynamics(q, qd, qdd);
        let plain = g::inverse_dynamics_with::<Unfused>(q, qd, qdd);
        let fused = g::inverse_dynamics_with::<Fused>(q, qd, qdd);
        assert_close("tau plain", &plain, &want, REL, ABS);
        assert_close("tau fused", &fused, &want, REL, ABS);
        let chosen = if fma_detected() { &fused } else { &plain };
        assert_eq!(bits(&g::inverse_dynamics(q, qd, qdd)), bits(chosen));
    }
    // the two variants are really different code (unless the build's
    // target already fuses, when both round once)
    if !cfg!(target_feature = "fma") {
        assert!(
            differ > 100,
            "plain and fused agree bit for bit: {differ} of 200 differ"
        );
    }
}
