//! The generated functions allocate nothing: a counting global allocator sees
//! no allocation during many calls of every function of every built-in model
//! (free functions, `FixedModel` and the slice-based `Model` trait).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::hint::black_box;
use sylva::{FixedModel, Model};

struct Counting;

thread_local! {
    // Per thread, so the test harness's own threads do not count.
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn bump() {
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: forwards every call to the system allocator unchanged.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        bump();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(|c| c.get())
}

/// Calls every function `CALLS` times with varying inputs; returns a checksum.
fn exercise<const N: usize, M: FixedModel<N> + Model>(model: &M) -> f64 {
    const CALLS: usize = 300;
    let mut sum = 0.0;
    let mut q = [0.0; N];
    let mut qd = [0.0; N];
    let mut flat = [0.0; 64];
    let mut out = [0.0; 8];
    for k in 0..CALLS {
        for i in 0..N {
            let x = (k * N + i) as f64;
            q[i] = 0.01 * (0.37 * x).sin();
            qd[i] = 0.5 * (0.11 * x).cos();
        }
        let (q, qd) = (black_box(q), black_box(qd));
        let m = FixedModel::mass_matrix(model, &q);
        let v = FixedModel::coriolis(model, &q, &qd);
        let g = FixedModel::gravity(model, &q);
        let f = FixedModel::joint_forces(model, &q, &qd);
        let b = FixedModel::bias(model, &q, &qd);
        let t = FixedModel::inverse_dynamics(model, &q, &qd, &v);
        let a = FixedModel::forward_dynamics(model, &q, &qd, &t);
        sum += m[0][0] + v[0] + g[0] + f[0] + b[0] + t[0] + a[0];
        // four states at once
        let wide = |x: &[f64; N]| x.map(|v| sylva::Lanes::<4>([v, -v, 0.5 * v, 2.0 * v]));
        let a4 = FixedModel::forward_dynamics_lanes(model, &wide(&q), &wide(&qd), &wide(&t));
        sum += a4[0].0[3];
        // the slice API writes into caller buffers
        let mm = &mut flat[..N * N];
        Model::mass_matrix(model, &q, mm).unwrap();
        let o = &mut out[..N];
        Model::coriolis(model, &q, &qd, o).unwrap();
        Model::gravity(model, &q, o).unwrap();
        Model::joint_forces(model, &q, &qd, o).unwrap();
        Model::inverse_dynamics(model, &q, &qd, &v, o).unwrap();
        Model::forward_dynamics(model, &q, &qd, &t, o).unwrap();
        sum += mm[0] + o[0];
        // a dimension error is reported without allocating
        assert!(Model::gravity(model, &q[..N - 1], o).is_err());
    }
    sum
}

#[test]
fn generated_functions_do_not_allocate() {
    use sylva::models::{feric3, feric5, feric8};
    // the counter works
    let before = allocations();
    black_box(vec![1u8; 10]);
    assert_eq!(allocations(), before + 1, "the counting allocator counts");

    let before = allocations();
    let mut sum = exercise(&feric8::Feric8);
    sum += exercise(&feric5::Feric5);
    sum += exercise(&feric3::Feric3);
    // free functions directly, too
    for k in 0..300 {
        let q = black_box([0.001 * k as f64; 8]);
        let qd = black_box([0.1; 8]);
        let qdd = feric8::forward_dynamics(&q, &qd, &feric8::bias(&q, &qd));
        sum += feric8::mass_matrix(&q)[7][7]
            + feric8::coriolis(&q, &qd)[3]
            + feric8::gravity(&q)[4]
            + feric8::joint_forces(&q, &qd)[0]
            + feric8::inverse_dynamics(&q, &qd, &qdd)[5];
    }
    let count = allocations() - before;
    assert!(sum.is_finite());
    assert_eq!(count, 0, "generated code allocated {count} times");
}
