//! Integrators: fixed-step RK4, adaptive Dormand–Prince 5(4) with dense
//! output, and a linearly-implicit (Rosenbrock W-) method of order 2 for stiff
//! springs. All work buffers are allocated when an integrator is made; a step
//! allocates nothing.

use super::SimError;
use super::system::OdeSystem;
use crate::Lanes;
use crate::lanes::Real;
use serde::Serialize;

/// Integration method and its parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Method {
    /// Classical 4th-order Runge–Kutta with a fixed step (s).
    Rk4 {
        /// Step, s.
        step: f64,
    },
    /// Dormand–Prince 5(4) with error control (Hairer's DOPRI5 scheme).
    Dopri5 {
        /// Relative tolerance.
        rtol: f64,
        /// Absolute tolerance (in the units of each state entry).
        atol: f64,
        /// First step tried, s.
        initial_step: f64,
        /// Largest step allowed, s.
        max_step: f64,
    },
    /// Linearly-implicit Rosenbrock W-method ROS2 (Verwer et al. 1999), order
    /// 2 and L-stable, with a finite-difference Jacobian of ẋ = f(t, x).
    SemiImplicit {
        /// Step, s.
        step: f64,
        /// Recompute the Jacobian every this many steps (1 = every step).
        jacobian_every: u32,
    },
}

impl Method {
    /// Name as used in scenario files.
    pub fn name(&self) -> &'static str {
        match self {
            Method::Rk4 { .. } => "rk4",
            Method::Dopri5 { .. } => "dopri5",
            Method::SemiImplicit { .. } => "semi-implicit",
        }
    }
}

/// What an integration run did.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Stats {
    /// Method name.
    pub method: &'static str,
    /// Steps taken (accepted).
    pub accepted_steps: u64,
    /// Steps rejected by the error control (dopri5 only).
    pub rejected_steps: u64,
    /// Evaluations of ẋ = f(t, x) (forward dynamics), Jacobians included.
    pub derivative_evaluations: u64,
    /// Finite-difference Jacobians (semi-implicit only).
    pub jacobian_evaluations: u64,
    /// Smallest accepted step, s.
    pub min_step: f64,
    /// Largest accepted step, s.
    pub max_step: f64,
}

impl Stats {
    fn new(method: &'static str) -> Self {
        Stats {
            method,
            accepted_steps: 0,
            rejected_steps: 0,
            derivative_evaluations: 0,
            jacobian_evaluations: 0,
            min_step: f64::INFINITY,
            max_step: 0.0,
        }
    }

    fn accept(&mut self, h: f64) {
        self.accepted_steps += 1;
        self.min_step = self.min_step.min(h);
        self.max_step = self.max_step.max(h);
    }
}

/// out = x + h Σ c_j k_j (`terms` not empty).
fn axpy(out: &mut [f64], x: &[f64], h: f64, terms: &[(f64, &[f64])]) {
    let Some(((c0, k0), rest)) = terms.split_first() else {
        out.copy_from_slice(x);
        return;
    };
    for i in 0..out.len() {
        let mut s = c0 * k0[i];
        for (c, k) in rest {
            s += c * k[i];
        }
        out[i] = x[i] + h * s;
    }
}

/// out = x + h k: an RK4 stage (the arithmetic of [`rk4_step_fixed`]).
fn stage(out: &mut [f64], x: &[f64], h: f64, k: &[f64]) {
    for ((o, x), k) in out.iter_mut().zip(x).zip(k) {
        *o = x + h * k;
    }
}

fn all_finite(x: &[f64]) -> bool {
    x.iter().all(|v| v.is_finite())
}

/// Classical Runge–Kutta of order 4.
pub struct Rk4 {
    k1: Vec<f64>,
    k2: Vec<f64>,
    k3: Vec<f64>,
    k4: Vec<f64>,
    tmp: Vec<f64>,
}

impl Rk4 {
    /// Buffers for a state of length `dim`.
    pub fn new(dim: usize) -> Self {
        let v = || vec![0.0; dim];
        Rk4 {
            k1: v(),
            k2: v(),
            k3: v(),
            k4: v(),
            tmp: v(),
        }
    }

    /// Advances `x` from `t` to `t + h` (4 evaluations of f).
    pub fn step<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t: f64,
        x: &mut [f64],
        h: f64,
    ) -> Result<(), SimError> {
        let half = 0.5 * h;
        sys.derivative(t, x, &mut self.k1)?;
        stage(&mut self.tmp, x, half, &self.k1);
        sys.derivative(t + half, &self.tmp, &mut self.k2)?;
        stage(&mut self.tmp, x, half, &self.k2);
        sys.derivative(t + half, &self.tmp, &mut self.k3)?;
        stage(&mut self.tmp, x, h, &self.k3);
        sys.derivative(t + h, &self.tmp, &mut self.k4)?;
        let sixth = h / 6.0;
        for (i, xi) in x.iter_mut().enumerate() {
            *xi += sixth * (self.k1[i] + 2.0 * (self.k2[i] + self.k3[i]) + self.k4[i]);
        }
        Ok(())
    }
}

/// A second-order system q̈ = a(t, q, q̇) on stack arrays: the state is
/// x = [q; q̇] as two arrays, so no length is checked in the loop.
pub trait FixedOde<const N: usize> {
    /// q̈ at (t, q, q̇).
    fn acceleration(&mut self, t: f64, q: &[f64; N], qd: &[f64; N]) -> Result<[f64; N], SimError>;
}

/// [`Rk4::step`] on stack arrays: the same stages and the same arithmetic
/// (bit for bit) for x = [q; q̇], whose first half of ẋ is q̇ itself.
#[inline]
pub fn rk4_step_fixed<S: FixedOde<N> + ?Sized, const N: usize>(
    sys: &mut S,
    t: f64,
    q: &mut [f64; N],
    qd: &mut [f64; N],
    h: f64,
) -> Result<(), SimError> {
    rk4_stages(|t, q, qd| sys.acceleration(t, q, qd), t, q, qd, h)
}

/// The RK4 step of [`rk4_step_fixed`] over any [`Real`] (f64, or
/// [`Lanes`](crate::Lanes) for several states at once, each lane with the
/// arithmetic of f64): `acc(t, q, q̇)` gives q̈.
#[inline(always)]
pub(crate) fn rk4_stages<T: Real, const N: usize>(
    mut acc: impl FnMut(f64, &[T; N], &[T; N]) -> Result<[T; N], SimError>,
    t: f64,
    q: &mut [T; N],
    qd: &mut [T; N],
    h: f64,
) -> Result<(), SimError> {
    let at = |x: &[T; N], h: f64, k: &[T; N]| -> [T; N] {
        let h = T::splat(h);
        let mut out = *x;
        for i in 0..N {
            out[i] = x[i] + h * k[i];
        }
        out
    };
    let half = 0.5 * h;
    // k1 = (q̇, a1)
    let a1 = acc(t, q, qd)?;
    let (q2, v2) = (at(q, half, qd), at(qd, half, &a1));
    let a2 = acc(t + half, &q2, &v2)?;
    let (q3, v3) = (at(q, half, &v2), at(qd, half, &a2));
    let a3 = acc(t + half, &q3, &v3)?;
    let (q4, v4) = (at(q, h, &v3), at(qd, h, &a3));
    let a4 = acc(t + h, &q4, &v4)?;
    let sixth = T::splat(h / 6.0);
    let two = T::splat(2.0);
    for i in 0..N {
        q[i] = q[i] + sixth * (qd[i] + two * (v2[i] + v3[i]) + v4[i]);
    }
    for i in 0..N {
        qd[i] = qd[i] + sixth * (a1[i] + two * (a2[i] + a3[i]) + a4[i]);
    }
    Ok(())
}

// Dormand–Prince 5(4) tableau.
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
// 5th-order minus embedded 4th-order weights.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
// Dense output (Hairer, Nørsett & Wanner, DOPRI5 `contd5`).
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// Dormand–Prince 5(4): adaptive step with local extrapolation, FSAL and a
/// 4th-order continuous extension for output between steps.
pub struct Dopri5 {
    k: [Vec<f64>; 7],
    y1: Vec<f64>,
    tmp: Vec<f64>,
    dense: [Vec<f64>; 5],
    /// Relative tolerance.
    pub rtol: f64,
    /// Absolute tolerance.
    pub atol: f64,
}

impl Dopri5 {
    /// Buffers for a state of length `dim`.
    pub fn new(dim: usize, rtol: f64, atol: f64) -> Self {
        let v = || vec![0.0; dim];
        Dopri5 {
            k: [v(), v(), v(), v(), v(), v(), v()],
            y1: v(),
            tmp: v(),
            dense: [v(), v(), v(), v(), v()],
            rtol,
            atol,
        }
    }

    /// Sets the first stage k₁ = f(t, x); call once before the first step.
    pub fn start<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t: f64,
        x: &[f64],
    ) -> Result<(), SimError> {
        sys.derivative(t, x, &mut self.k[0])
    }

    /// Tries a step of `h` from (t, x) (6 evaluations) and returns the scaled
    /// error norm (≤ 1: acceptable). The proposed state stays internal until
    /// [`accept`](Self::accept).
    pub fn try_step<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t: f64,
        x: &[f64],
        h: f64,
    ) -> Result<f64, SimError> {
        let [k1, k2, k3, k4, k5, k6, k7] = &mut self.k;
        let tmp = &mut self.tmp;
        axpy(tmp, x, h, &[(A21, &k1[..])]);
        sys.derivative(t + C2 * h, tmp, k2)?;
        axpy(tmp, x, h, &[(A31, &k1[..]), (A32, &k2[..])]);
        sys.derivative(t + C3 * h, tmp, k3)?;
        axpy(tmp, x, h, &[(A41, &k1[..]), (A42, &k2[..]), (A43, &k3[..])]);
        sys.derivative(t + C4 * h, tmp, k4)?;
        axpy(
            tmp,
            x,
            h,
            &[
                (A51, &k1[..]),
                (A52, &k2[..]),
                (A53, &k3[..]),
                (A54, &k4[..]),
            ],
        );
        sys.derivative(t + C5 * h, tmp, k5)?;
        axpy(
            tmp,
            x,
            h,
            &[
                (A61, &k1[..]),
                (A62, &k2[..]),
                (A63, &k3[..]),
                (A64, &k4[..]),
                (A65, &k5[..]),
            ],
        );
        sys.derivative(t + h, tmp, k6)?;
        axpy(
            &mut self.y1,
            x,
            h,
            &[
                (A71, &k1[..]),
                (A73, &k3[..]),
                (A74, &k4[..]),
                (A75, &k5[..]),
                (A76, &k6[..]),
            ],
        );
        sys.derivative(t + h, &self.y1, k7)?;
        let mut sum = 0.0;
        for i in 0..x.len() {
            let e =
                h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
            let sc = self.atol + self.rtol * x[i].abs().max(self.y1[i].abs());
            sum += (e / sc) * (e / sc);
        }
        let err = (sum / x.len().max(1) as f64).sqrt();
        Ok(if err.is_finite() && all_finite(&self.y1) {
            err
        } else {
            f64::INFINITY
        })
    }

    /// Accepts the last tried step of `h` from `x`: prepares the dense output
    /// over it, writes the new state into `x` and reuses k₇ as the next k₁.
    pub fn accept(&mut self, x: &mut [f64], h: f64) {
        let [k1, _, k3, k4, k5, k6, k7] = &self.k;
        let [r1, r2, r3, r4, r5] = &mut self.dense;
        for i in 0..x.len() {
            let ydiff = self.y1[i] - x[i];
            let bspl = h * k1[i] - ydiff;
            r1[i] = x[i];
            r2[i] = ydiff;
            r3[i] = bspl;
            r4[i] = ydiff - h * k7[i] - bspl;
            r5[i] =
                h * (D1 * k1[i] + D3 * k3[i] + D4 * k4[i] + D5 * k5[i] + D6 * k6[i] + D7 * k7[i]);
        }
        x.copy_from_slice(&self.y1);
        self.k.swap(0, 6);
    }

    /// State at fraction `theta` ∈ [0, 1] of the last accepted step.
    pub fn dense_output(&self, theta: f64, out: &mut [f64]) {
        let [r1, r2, r3, r4, r5] = &self.dense;
        let t1 = 1.0 - theta;
        for i in 0..out.len() {
            out[i] = r1[i] + theta * (r2[i] + t1 * (r3[i] + theta * (r4[i] + t1 * r5[i])));
        }
    }
}

/// γ of ROS2: 1 + 1/√2 (L-stable).
const ROS2_GAMMA: f64 = 1.0 + std::f64::consts::FRAC_1_SQRT_2;

/// ROS2 Rosenbrock W-method: with W = I − γ h J,
/// W k₁ = f(tₙ, xₙ), W k₂ = f(tₙ + h, xₙ + h k₁) − 2 k₁,
/// xₙ₊₁ = xₙ + h (3/2 k₁ + 1/2 k₂). Order 2 for any J (a W-method), so the
/// Jacobian may be reused over several steps.
pub struct SemiImplicit {
    f0: Vec<f64>,
    f1: Vec<f64>,
    k1: Vec<f64>,
    k2: Vec<f64>,
    xt: Vec<f64>,
    jac: Vec<f64>,
    lu: Vec<f64>,
    perm: Vec<usize>,
    lu_h: f64,
    since_jacobian: u32,
    /// Recompute the Jacobian every this many steps.
    pub jacobian_every: u32,
    /// Jacobians computed so far.
    pub jacobians: u64,
}

impl SemiImplicit {
    /// Buffers for a state of length `dim`.
    pub fn new(dim: usize, jacobian_every: u32) -> Self {
        let v = || vec![0.0; dim];
        let every = jacobian_every.max(1);
        SemiImplicit {
            f0: v(),
            f1: v(),
            k1: v(),
            k2: v(),
            xt: v(),
            jac: vec![0.0; dim * dim],
            lu: vec![0.0; dim * dim],
            perm: vec![0; dim],
            lu_h: f64::NAN,
            since_jacobian: every,
            jacobian_every: every,
            jacobians: 0,
        }
    }

    /// Advances `x` from `t` to `t + h`; returns the number of evaluations of f.
    pub fn step<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t: f64,
        x: &mut [f64],
        h: f64,
    ) -> Result<u64, SimError> {
        let n = x.len();
        let mut evals = 2;
        sys.derivative(t, x, &mut self.f0)?;
        if self.since_jacobian >= self.jacobian_every {
            jacobian_fd(
                sys,
                t,
                x,
                &self.f0,
                &mut self.xt,
                &mut self.f1,
                &mut self.jac,
            )?;
            evals += n as u64;
            self.jacobians += 1;
            self.since_jacobian = 0;
            self.lu_h = f64::NAN;
        }
        self.since_jacobian += 1;
        if self.lu_h != h {
            for i in 0..n {
                for j in 0..n {
                    let id = if i == j { 1.0 } else { 0.0 };
                    self.lu[i * n + j] = id - ROS2_GAMMA * h * self.jac[i * n + j];
                }
            }
            if !lu_factor(&mut self.lu, &mut self.perm, n) {
                return Err(SimError::Singular { t });
            }
            self.lu_h = h;
        }
        self.k1.copy_from_slice(&self.f0);
        lu_solve(&self.lu, &self.perm, n, &mut self.k1);
        for ((xt, xi), k1) in self.xt.iter_mut().zip(x.iter()).zip(&self.k1) {
            *xt = xi + h * k1;
        }
        sys.derivative(t + h, &self.xt, &mut self.f1)?;
        for ((k2, f1), k1) in self.k2.iter_mut().zip(&self.f1).zip(&self.k1) {
            *k2 = f1 - 2.0 * k1;
        }
        lu_solve(&self.lu, &self.perm, n, &mut self.k2);
        for ((xi, k1), k2) in x.iter_mut().zip(&self.k1).zip(&self.k2) {
            *xi += h * (1.5 * k1 + 0.5 * k2);
        }
        Ok(evals)
    }
}

/// Forward-difference Jacobian ∂f/∂x at (t, x), row-major, given f0 = f(t, x).
pub fn jacobian_fd<S: OdeSystem + ?Sized>(
    sys: &mut S,
    t: f64,
    x: &[f64],
    f0: &[f64],
    xt: &mut [f64],
    ft: &mut [f64],
    jac: &mut [f64],
) -> Result<(), SimError> {
    let n = x.len();
    xt.copy_from_slice(x);
    for j in 0..n {
        let eps = f64::EPSILON.sqrt() * x[j].abs().max(1.0);
        xt[j] = x[j] + eps;
        sys.derivative(t, xt, ft)?;
        xt[j] = x[j];
        for i in 0..n {
            jac[i * n + j] = (ft[i] - f0[i]) / eps;
        }
    }
    Ok(())
}

/// In-place LU factorization with partial pivoting of a row-major n×n
/// matrix; false if singular.
fn lu_factor(a: &mut [f64], perm: &mut [usize], n: usize) -> bool {
    for (i, p) in perm.iter_mut().enumerate() {
        *p = i;
    }
    for k in 0..n {
        let mut p = k;
        for i in k + 1..n {
            if a[i * n + k].abs() > a[p * n + k].abs() {
                p = i;
            }
        }
        let pivot = a[p * n + k];
        if pivot == 0.0 || !pivot.is_finite() {
            return false;
        }
        if p != k {
            for j in 0..n {
                a.swap(k * n + j, p * n + j);
            }
            perm.swap(k, p);
        }
        for i in k + 1..n {
            let l = a[i * n + k] / pivot;
            a[i * n + k] = l;
            for j in k + 1..n {
                a[i * n + j] -= l * a[k * n + j];
            }
        }
    }
    true
}

/// Solves LU x = P b in place (b becomes x).
fn lu_solve(lu: &[f64], perm: &[usize], n: usize, b: &mut [f64]) {
    // apply the permutation: row i of PA is row perm[i] of A
    // (done with a small cycle walk to stay allocation-free)
    permute(perm, b);
    for i in 0..n {
        let mut s = b[i];
        for j in 0..i {
            s -= lu[i * n + j] * b[j];
        }
        b[i] = s;
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for j in i + 1..n {
            s -= lu[i * n + j] * b[j];
        }
        b[i] = s / lu[i * n + i];
    }
}

/// b ← (b[perm[0]], b[perm[1]], …) without allocating.
fn permute(perm: &[usize], b: &mut [f64]) {
    let n = b.len();
    // mark visited by walking cycles; perm is a permutation of 0..n
    for start in 0..n {
        // process each cycle once, from its smallest index
        let mut j = perm[start];
        while j > start {
            j = perm[j];
        }
        if j < start {
            continue;
        }
        let first = b[start];
        let mut i = start;
        loop {
            let next = perm[i];
            if next == start {
                b[i] = first;
                break;
            }
            b[i] = b[next];
            i = next;
        }
    }
}

/// Output times t₀, t₀ + T, t₀ + 2T, …, and t_end itself.
struct SampleClock {
    t0: f64,
    period: f64,
    t_end: f64,
    k: u64,
    done: bool,
}

impl SampleClock {
    fn new(t0: f64, t_end: f64, period: f64) -> Self {
        SampleClock {
            t0,
            period,
            t_end,
            k: 0,
            done: false,
        }
    }

    fn peek(&self) -> Option<f64> {
        if self.done {
            return None;
        }
        let t = self.t0 + self.k as f64 * self.period;
        if t >= self.t_end - 1e-9 * self.period {
            Some(self.t_end)
        } else {
            Some(t)
        }
    }

    fn advance(&mut self) {
        let t = self.t0 + self.k as f64 * self.period;
        if t >= self.t_end - 1e-9 * self.period {
            self.done = true;
        }
        self.k += 1;
    }
}

/// At least the number of samples [`integrate`] reports for these times
/// (for preallocation; 0 for arguments it rejects).
pub fn sample_count(t0: f64, t_end: f64, period: f64) -> usize {
    if !(period > 0.0 && period.is_finite() && t_end.is_finite() && t0.is_finite() && t_end > t0) {
        return 0; // integrate rejects these arguments
    }
    let n = ((t_end - t0) / period).ceil() + 2.0;
    if n < usize::MAX as f64 {
        n as usize
    } else {
        usize::MAX
    }
}

fn check_arguments(
    method: &Method,
    t0: f64,
    t_end: f64,
    x: &[f64],
    sample_period: f64,
) -> Result<(), SimError> {
    let bad = |message: String| Err(SimError::InvalidArgument { message });
    let pos = |v: f64| v.is_finite() && v > 0.0;
    if !(t0.is_finite() && t_end.is_finite() && t_end > t0) {
        return bad(format!(
            "the end time {t_end} must be finite and after the start {t0}"
        ));
    }
    if !pos(sample_period) {
        return bad(format!(
            "the sample period must be positive, got {sample_period}"
        ));
    }
    let steps_ok = match *method {
        Method::Rk4 { step } | Method::SemiImplicit { step, .. } => pos(step),
        Method::Dopri5 {
            rtol,
            atol,
            initial_step,
            max_step,
        } => pos(rtol) && pos(atol) && pos(initial_step) && pos(max_step),
    };
    if !steps_ok {
        return bad(format!("the parameters of {method:?} must be positive"));
    }
    if !all_finite(x) {
        return bad("the initial state is not finite".into());
    }
    Ok(())
}

/// The sample loop of the fixed-step methods. Between consecutive sample
/// times it takes equal sub-steps of at most `step`: `advance(ctx, t, h)`
/// takes one and returns its derivative evaluations, `finite(ctx)` checks
/// the new state, `observe(ctx, t)` records a sample.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn fixed_step_loop<C>(
    ctx: &mut C,
    clock: &mut SampleClock,
    mut t: f64,
    step: f64,
    stats: &mut Stats,
    mut advance: impl FnMut(&mut C, f64, f64) -> Result<u64, SimError>,
    mut finite: impl FnMut(&mut C) -> bool,
    mut observe: impl FnMut(&mut C, f64) -> Result<(), SimError>,
) -> Result<(), SimError> {
    while let Some(ts) = clock.peek() {
        let span = ts - t;
        let k = ((span / step) - 1e-9).ceil().max(1.0) as u64;
        let h = span / k as f64;
        for i in 0..k {
            let ti = t + i as f64 * h;
            stats.derivative_evaluations += advance(ctx, ti, h)?;
            if !finite(ctx) {
                return Err(SimError::Diverged { t: ti, step: h });
            }
            stats.accept(h);
        }
        t = ts;
        observe(ctx, ts)?;
        clock.advance();
    }
    Ok(())
}

/// An output callback of [`integrate_rk4_fixed`]: `(system, t, q, q̇)`.
pub type FixedObserver<'o, S, const N: usize> =
    dyn FnMut(&mut S, f64, &[f64; N], &[f64; N]) -> Result<(), SimError> + 'o;

/// [`integrate`] with [`Method::Rk4`] for a [`FixedOde`]: stack arrays and
/// static dispatch, the same sample times, sub-steps, checks and statistics,
/// and the same results bit for bit as `integrate` on the equivalent
/// [`OdeSystem`] with state x = [q; q̇]. `q` and `qd` hold the initial state
/// and end with the final one.
#[allow(clippy::too_many_arguments)]
pub fn integrate_rk4_fixed<S: FixedOde<N> + ?Sized, const N: usize>(
    sys: &mut S,
    step: f64,
    t0: f64,
    t_end: f64,
    q: &mut [f64; N],
    qd: &mut [f64; N],
    sample_period: f64,
    observer: &mut FixedObserver<'_, S, N>,
) -> Result<Stats, SimError> {
    let method = Method::Rk4 { step };
    check_arguments(&method, t0, t_end, q, sample_period)?;
    check_arguments(&method, t0, t_end, qd, sample_period)?;
    let mut stats = Stats::new(method.name());
    let mut clock = SampleClock::new(t0, t_end, sample_period);
    if let Some(ts) = clock.peek() {
        observer(sys, ts, q, qd)?;
        clock.advance();
    }
    let mut ctx = (sys, q, qd);
    fixed_step_loop(
        &mut ctx,
        &mut clock,
        t0,
        step,
        &mut stats,
        |(sys, q, qd), ti, h| rk4_step_fixed(*sys, ti, q, qd, h).map(|()| 4),
        |(_, q, qd)| all_finite(&q[..]) && all_finite(&qd[..]),
        |(sys, q, qd), ts| observer(sys, ts, q, qd),
    )?;
    Ok(stats)
}

/// A second-order system evaluated for `L` states at once, one per lane
/// (see [`Lanes`]).
pub trait FixedOdeLanes<const N: usize, const L: usize> {
    /// q̈ at (t, q, q̇), lane by lane.
    fn acceleration(&mut self, t: f64, q: &[Lanes<L>; N], qd: &[Lanes<L>; N]) -> [Lanes<L>; N];
}

/// An output callback of [`integrate_rk4_lanes`]: `(system, t, q, q̇,
/// live)`, where `live[l]` is false for lanes that have diverged.
pub type LanesObserver<'o, S, const N: usize, const L: usize> =
    dyn FnMut(&mut S, f64, &[Lanes<L>; N], &[Lanes<L>; N], &[bool; L]) -> Result<(), SimError> + 'o;

/// [`integrate_rk4_fixed`] for `L` systems at once, one per lane: the same
/// sample times, sub-steps and arithmetic, so every lane's samples are bit
/// for bit those of `integrate_rk4_fixed` from that lane's initial state.
/// Returns the statistics (the same for every lane) and, per lane, where
/// it diverged: `Some(SimError::Diverged)` as the scalar run would have
/// returned. A diverged lane is reset to its initial state (so that its
/// NaN costs the others nothing) and no longer observed.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn integrate_rk4_lanes<S: FixedOdeLanes<N, L> + ?Sized, const N: usize, const L: usize>(
    sys: &mut S,
    step: f64,
    t0: f64,
    t_end: f64,
    q: &mut [Lanes<L>; N],
    qd: &mut [Lanes<L>; N],
    sample_period: f64,
    observer: &mut LanesObserver<'_, S, N, L>,
) -> Result<(Stats, [Option<SimError>; L]), SimError> {
    let method = Method::Rk4 { step };
    for l in 0..L {
        check_arguments(&method, t0, t_end, &Lanes::lane(q, l), sample_period)?;
        check_arguments(&method, t0, t_end, &Lanes::lane(qd, l), sample_period)?;
    }
    let mut stats = Stats::new(method.name());
    let mut clock = SampleClock::new(t0, t_end, sample_period);
    let mut lanes = LaneHealth {
        live: [true; L],
        diverged: core::array::from_fn(|_| None),
        last: (t0, step),
        q0: *q,
        qd0: *qd,
    };
    if let Some(ts) = clock.peek() {
        observer(sys, ts, q, qd, &lanes.live)?;
        clock.advance();
    }
    let mut ctx = (sys, q, qd, &mut lanes);
    let run = fixed_step_loop(
        &mut ctx,
        &mut clock,
        t0,
        step,
        &mut stats,
        // inlined all the way down to the forward dynamics call, so that a
        // caller compiled for AVX2 keeps the lanes in vector registers
        #[inline(always)]
        |(sys, q, qd, lanes), ti, h| {
            lanes.last = (ti, h);
            rk4_stages(
                #[inline(always)]
                |t, q, qd| Ok(sys.acceleration(t, q, qd)),
                ti,
                q,
                qd,
                h,
            )
            .map(|()| 4)
        },
        #[inline(always)]
        |(_, q, qd, lanes)| lanes.check(q, qd),
        |(sys, q, qd, lanes), ts| observer(sys, ts, q, qd, &lanes.live),
    );
    match run {
        // every lane diverged: each has its own error
        Err(SimError::Diverged { .. }) if lanes.live.iter().all(|&x| !x) => {}
        other => other?,
    }
    let diverged = lanes.diverged;
    Ok((stats, diverged))
}

/// Which lanes of [`integrate_rk4_lanes`] are still finite.
struct LaneHealth<const N: usize, const L: usize> {
    live: [bool; L],
    diverged: [Option<SimError>; L],
    /// (t, h) of the step being checked.
    last: (f64, f64),
    q0: [Lanes<L>; N],
    qd0: [Lanes<L>; N],
}

impl<const N: usize, const L: usize> LaneHealth<N, L> {
    /// Marks the lanes that are no longer finite and resets them to their
    /// initial state; false when no lane is left.
    #[inline(always)]
    #[allow(clippy::eq_op)] // x − x on purpose: NaN exactly for non-finite x
    fn check(&mut self, q: &mut [Lanes<L>; N], qd: &mut [Lanes<L>; N]) -> bool {
        // x − x is 0 for finite x and NaN for ±∞ and NaN: one vector sum
        let mut nonfinite = Lanes::<L>::splat(0.0);
        for i in 0..N {
            nonfinite = nonfinite + (q[i] - q[i]) + (qd[i] - qd[i]);
        }
        for l in 0..L {
            let finite = nonfinite.0[l] == 0.0;
            if self.live[l] && !finite {
                self.live[l] = false;
                let (t, step) = self.last;
                self.diverged[l] = Some(SimError::Diverged { t, step });
            }
            if !self.live[l] {
                Lanes::set_lane(q, l, &Lanes::lane(&self.q0, l));
                Lanes::set_lane(qd, l, &Lanes::lane(&self.qd0, l));
            }
        }
        self.live.iter().any(|&x| x)
    }
}

/// An output callback: `(system, t, x)`; returning an error stops the run.
pub type Observer<'o, S> = dyn FnMut(&mut S, f64, &[f64]) -> Result<(), SimError> + 'o;

/// Integrates from `t0` to `t_end`, calling `observer` at t₀, every
/// `sample_period` and at `t_end`. Fixed-step methods take equal sub-steps of
/// at most their step between samples; dopri5 reports samples from its dense
/// output. `x` holds the initial state and ends with the final one.
pub fn integrate<S: OdeSystem + ?Sized>(
    sys: &mut S,
    method: &Method,
    t0: f64,
    t_end: f64,
    x: &mut [f64],
    sample_period: f64,
    observer: &mut Observer<'_, S>,
) -> Result<Stats, SimError> {
    let n = sys.dim();
    crate::check_len("x", x.len(), n)?;
    check_arguments(method, t0, t_end, x, sample_period)?;
    let mut stats = Stats::new(method.name());
    let mut clock = SampleClock::new(t0, t_end, sample_period);
    let mut t = t0;
    if let Some(ts) = clock.peek() {
        observer(sys, ts, x)?;
        clock.advance();
    }
    match *method {
        Method::Rk4 { step } | Method::SemiImplicit { step, .. } => {
            let mut rk4 = Rk4::new(n);
            let mut semi = match *method {
                Method::SemiImplicit { jacobian_every, .. } => {
                    Some(SemiImplicit::new(n, jacobian_every))
                }
                _ => None,
            };
            let mut ctx = (sys, x);
            fixed_step_loop(
                &mut ctx,
                &mut clock,
                t,
                step,
                &mut stats,
                |(sys, x), ti, h| match &mut semi {
                    Some(s) => s.step(*sys, ti, x, h),
                    None => rk4.step(*sys, ti, x, h).map(|()| 4),
                },
                |(_, x)| all_finite(x),
                |(sys, x), ts| observer(sys, ts, x),
            )?;
            if let Some(s) = &semi {
                stats.jacobian_evaluations = s.jacobians;
            }
        }
        Method::Dopri5 {
            rtol,
            atol,
            initial_step,
            max_step,
        } => {
            let mut dp = Dopri5::new(n, rtol, atol);
            let mut xs = vec![0.0; n];
            dp.start(sys, t, x)?;
            stats.derivative_evaluations += 1;
            let mut h = initial_step.min(max_step);
            let mut last_rejected = false;
            while t < t_end {
                h = h.min(max_step);
                let remaining = t_end - t;
                // do not leave a sliver at the end
                if h >= remaining * (1.0 - 1e-12) {
                    h = remaining;
                }
                let err = dp.try_step(sys, t, x, h)?;
                stats.derivative_evaluations += 6;
                if err <= 1.0 {
                    let x_old_t = t;
                    dp.accept(x, h);
                    stats.accept(h);
                    let t_new = if h == remaining { t_end } else { t + h };
                    while let Some(ts) = clock.peek() {
                        if ts > t_new {
                            break;
                        }
                        let theta = ((ts - x_old_t) / h).clamp(0.0, 1.0);
                        dp.dense_output(theta, &mut xs);
                        observer(sys, ts, &xs)?;
                        clock.advance();
                    }
                    t = t_new;
                    let mut factor = if err == 0.0 {
                        5.0
                    } else {
                        (0.9 * err.powf(-0.2)).clamp(0.2, 5.0)
                    };
                    if last_rejected {
                        factor = factor.min(1.0);
                    }
                    last_rejected = false;
                    h *= factor;
                } else {
                    stats.rejected_steps += 1;
                    last_rejected = true;
                    let factor = if err.is_finite() {
                        (0.9 * err.powf(-0.2)).clamp(0.2, 1.0)
                    } else {
                        0.2
                    };
                    h *= factor;
                    if h < 16.0 * f64::EPSILON * t.abs().max(1.0) {
                        return Err(SimError::StepUnderflow { t, step: h });
                    }
                }
            }
        }
    }
    Ok(stats)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ẏ = 4 t³: dopri5 and its dense output are exact for quartic solutions.
    struct Quartic;
    impl OdeSystem for Quartic {
        fn dim(&self) -> usize {
            1
        }
        fn derivative(&mut self, t: f64, _x: &[f64], dx: &mut [f64]) -> Result<(), SimError> {
            dx[0] = 4.0 * t * t * t;
            Ok(())
        }
    }

    #[test]
    fn dopri5_dense_output_is_exact_for_quartics() {
        let mut dp = Dopri5::new(1, 1.0, 1.0);
        let mut x = [0.0];
        dp.start(&mut Quartic, 0.0, &x).unwrap();
        let err = dp.try_step(&mut Quartic, 0.0, &x, 1.0).unwrap();
        assert!(err.is_finite());
        dp.accept(&mut x, 1.0);
        assert!((x[0] - 1.0).abs() < 1e-14, "{}", x[0]);
        for theta in [0.1, 0.25, 0.5, 0.8] {
            let mut y = [0.0];
            dp.dense_output(theta, &mut y);
            let exact = theta.powi(4);
            assert!(
                (y[0] - exact).abs() < 1e-14,
                "theta {theta}: {} vs {exact}",
                y[0]
            );
        }
    }

    #[test]
    fn lu_solves_a_permuted_system() {
        // A = [[0, 2, 1], [1, 1, 0], [3, 0, 1]], x = [1, -2, 3]
        let a0 = [0.0, 2.0, 1.0, 1.0, 1.0, 0.0, 3.0, 0.0, 1.0];
        let x = [1.0, -2.0, 3.0];
        let mut b = [0.0; 3];
        for i in 0..3 {
            b[i] = (0..3).map(|j| a0[i * 3 + j] * x[j]).sum();
        }
        let mut a = a0;
        let mut p = [0; 3];
        assert!(lu_factor(&mut a, &mut p, 3));
        lu_solve(&a, &p, 3, &mut b);
        for i in 0..3 {
            assert!((b[i] - x[i]).abs() < 1e-12, "{b:?}");
        }
    }

    #[test]
    fn permute_matches_gather() {
        let perm = [3, 0, 4, 1, 2];
        let src = [10.0, 11.0, 12.0, 13.0, 14.0];
        let mut b = src;
        permute(&perm, &mut b);
        let want: Vec<f64> = perm.iter().map(|&i| src[i]).collect();
        assert_eq!(b.to_vec(), want);
    }
}
