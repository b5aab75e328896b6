//! The reduced models are the full model with coordinates held: feric5 and
//! feric3 equal feric8 restricted to their free coordinates, at states with
//! the locked coordinates at their lock values and at rest (and feric3 equals
//! feric5 restricted the same way).

#[macro_use]
mod common;

use common::*;
use sylva_codegen::load_machine;

/// For each coordinate of `small`: its index in `big`. For each coordinate
/// of `big` not in `small`: its lock value in the variant `small`.
fn embedding(big: &Fixed, small: &Fixed) -> (Vec<usize>, Vec<(usize, f64)>) {
    let feric = load_machine(&repo("model/feric.toml")).expect("feric.toml parses");
    let variant = feric.variant(small.name).expect("variant exists");
    let index = |name: &str| big.coordinates.iter().position(|c| c.name == name);
    let free: Vec<usize> = small
        .coordinates
        .iter()
        .map(|c| index(c.name).unwrap_or_else(|| panic!("{} not in {}", c.name, big.name)))
        .collect();
    let mut locked = Vec::new();
    for (i, c) in big.coordinates.iter().enumerate() {
        if !free.contains(&i) {
            let j = variant
                .joints
                .iter()
                .find(|j| j.name == c.name)
                .expect("joint");
            let v = j
                .locked
                .unwrap_or_else(|| panic!("{} is neither free nor locked", c.name));
            locked.push((i, v));
        }
    }
    assert_eq!(free.len() + locked.len(), big.dof);
    (free, locked)
}

fn check(big: Fixed, small: Fixed, seed: u64) {
    let (free, locked) = embedding(&big, &small);
    let case = Case::feric(small);
    let embed = |x: &[f64], positions: bool| {
        let mut y = vec![0.0; big.dof];
        for (k, &i) in free.iter().enumerate() {
            y[i] = x[k];
        }
        if positions {
            for &(i, v) in &locked {
                y[i] = v;
            }
        }
        y
    };
    let restrict = |y: &[f64]| free.iter().map(|&i| y[i]).collect::<Vec<f64>>();
    let mut rng = Rng::new(seed);
    for s in 0..300 {
        let st = case.random_state(&mut rng);
        let (q, qd, qdd) = (
            embed(&st.q, true),
            embed(&st.qd, false),
            embed(&st.qdd, false),
        );
        let what = |f: &str| format!("{} vs {} {f} at state {s}", small.name, big.name);
        let mb = (big.mass_matrix)(&q);
        let sub: Vec<Vec<f64>> = free
            .iter()
            .map(|&i| free.iter().map(|&j| mb[i][j]).collect())
            .collect();
        assert_close_m(&what("M"), &(small.mass_matrix)(&st.q), &sub, 1e-12, 1e-12);
        let pairs: [(&str, Vec<f64>, Vec<f64>); 5] = [
            (
                "V",
                (small.coriolis)(&st.q, &st.qd),
                restrict(&(big.coriolis)(&q, &qd)),
            ),
            ("G", (small.gravity)(&st.q), restrict(&(big.gravity)(&q))),
            (
                "F",
                (small.joint_forces)(&st.q, &st.qd),
                restrict(&(big.joint_forces)(&q, &qd)),
            ),
            (
                "bias",
                (small.bias)(&st.q, &st.qd),
                restrict(&(big.bias)(&q, &qd)),
            ),
            (
                "tau",
                (small.inverse_dynamics)(&st.q, &st.qd, &st.qdd),
                restrict(&(big.inverse_dynamics)(&q, &qd, &qdd)),
            ),
        ];
        for (f, a, b) in &pairs {
            assert_close(&what(f), a, b, 1e-12, 1e-9);
        }
    }
}

#[test]
fn feric5_is_feric8_with_rigid_base() {
    check(
        fixed!(sylva::models::feric8),
        fixed!(sylva::models::feric5),
        1,
    );
}

#[test]
fn feric3_is_feric8_with_rigid_base_and_hooke_joint() {
    check(
        fixed!(sylva::models::feric8),
        fixed!(sylva::models::feric3),
        2,
    );
}

#[test]
fn feric3_is_feric5_with_rigid_hooke_joint() {
    check(
        fixed!(sylva::models::feric5),
        fixed!(sylva::models::feric3),
        3,
    );
}

/// The restriction is not trivially true: with the base moving, the arm rows
/// of feric8 do differ from feric5.
#[test]
fn moving_base_changes_the_arm_equations() {
    use sylva::models::{feric5, feric8};
    let q8 = [0.0, 0.03, 0.0, 0.2, 0.1, -0.1, 0.0, 0.0];
    let qd8 = [0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
    let q5 = [0.2, 0.1, -0.1, 0.0, 0.0];
    let g8 = feric8::gravity(&q8);
    let g5 = feric5::gravity(&q5);
    assert!(
        (g8[4] - g5[1]).abs() > 1.0,
        "a pitched base changes the boom gravity torque"
    );
    let v8 = feric8::coriolis(&q8, &qd8);
    assert!(v8[4].abs() > 1.0, "a pitching base loads the boom");
}
