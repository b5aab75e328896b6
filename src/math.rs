//! The elementary functions generated code calls, with or without `std`.
//!
//! [`sin_cos`] is implemented here, the same bits with `std` and `libm`:
//! x = kπ/64 + r, a 128-entry table of sin(kπ/64) in double-double, and
//! short Taylor polynomials of r (|r| ≤ π/128), about 25 floating-point
//! operations and 13 deep for both results. Results are within 2 ulp of
//! glibc's (98 % identical, 2 % one ulp apart, a few in 10⁵ two; near the
//! zeros of large arguments within 10⁻²² |x| absolute). The
//! platform `sin`/`cos` are used only for |x| ≥ 10⁵ and non-finite x.
//! `std`'s `f64::sin_cos` calls `sin` and `cos` separately, and trigonometry
//! is a large part of every generated function; [`sin_cos_n`] evaluates all
//! joint angles of a model in one vectorisable block.
//!
//! [`exp`], [`tanh`] and [`sqrt`] forward to `std` (feature `std`) or to the
//! `libm` crate (feature `libm`, for `no_std` targets); [`mul_add`] is one
//! FMA instruction on targets that have it, and [`MulAdd`] lets generated
//! code compile one body for the target and once more for FMA CPUs.

#[cfg(not(any(feature = "std", feature = "libm")))]
compile_error!("sylva needs feature `std` or feature `libm` (elementary functions for no_std)");

/// 64/π.
const INV_PIO64: f64 = f64::from_bits(0x4034_5f30_6dc9_c883);
/// π/64 to 32 significant bits (k·PIO64_1 is exact for |k| < 2²¹).
const PIO64_1: f64 = f64::from_bits(0x3fa9_21fb_5440_0000);
/// π/64 − PIO64_1 (to 1e-28).
const PIO64_2: f64 = f64::from_bits(0x3d80_b461_1a62_6331);
/// 1.5·2⁵²: adding and subtracting it rounds to the nearest integer.
const TO_INT: f64 = 6_755_399_441_055_744.0;
/// Below this |x| (< 2²¹·π/64) the fast reduction is exact enough.
const FAST_LIMIT: f64 = 1.0e5;

/// sin(kπ/64) for k = 0..128 as the nearest double and the rest (hi, lo),
/// computed with 300-bit arithmetic (mpmath).
#[rustfmt::skip]
static SIN_TABLE: [[u64; 2]; 128] = [
    [0x0000000000000000, 0x0000000000000000],
    [0x3fa91f65f10dd814, 0xbc2912bd0d569a90],
    [0x3fb917a6bc29b42c, 0xbc3e2718d26ed688],
    [0x3fc2c8106e8e613a, 0x3c513000a89a11e0],
    [0x3fc8f8b83c69a60b, 0xbc626d19b9ff8d82],
    [0x3fcf19f97b215f1b, 0xbc642deef11da2c4],
    [0x3fd294062ed59f06, 0xbc75d28da2c4612d],
    [0x3fd58f9a75ab1fdd, 0xbc1efdc0d58cf620],
    [0x3fd87de2a6aea963, 0xbc672cedd3d5a610],
    [0x3fdb5d1009e15cc0, 0x3c65b362cb974183],
    [0x3fde2b5d3806f63b, 0x3c5e0d891d3c6841],
    [0x3fe073879922ffee, 0xbc8a5a014347406c],
    [0x3fe1c73b39ae68c8, 0x3c8b25dd267f6600],
    [0x3fe30ff7fce17035, 0xbc6efcc626f74a6f],
    [0x3fe44cf325091dd6, 0x3c68076a2cfdc6b3],
    [0x3fe57d69348ceca0, 0xbc875720992bfbb2],
    [0x3fe6a09e667f3bcd, 0xbc8bdd3413b26456],
    [0x3fe7b5df226aafaf, 0xbc70f537acdf0ad7],
    [0x3fe8bc806b151741, 0xbc82c5e12ed1336d],
    [0x3fe9b3e047f38741, 0xbc830ee286712474],
    [0x3fea9b66290ea1a3, 0x3c39f630e8b6dac8],
    [0x3feb728345196e3e, 0xbc8bc69f324e6d61],
    [0x3fec38b2f180bdb1, 0xbc76e0b1757c8d07],
    [0x3feced7af43cc773, 0xbc5e7b6bb5ab58ae],
    [0x3fed906bcf328d46, 0x3c7457e610231ac2],
    [0x3fee212104f686e5, 0xbc8014c76c126527],
    [0x3fee9f4156c62dda, 0x3c8760b1e2e3f81e],
    [0x3fef0a7efb9230d7, 0x3c752c7adc6b4989],
    [0x3fef6297cff75cb0, 0x3c7562172a361fd3],
    [0x3fefa7557f08a517, 0xbc87a0a8ca13571f],
    [0x3fefd88da3d12526, 0xbc887df6378811c7],
    [0x3feff621e3796d7e, 0xbc6c57bc2e24aa15],
    [0x3ff0000000000000, 0x0000000000000000],
    [0x3feff621e3796d7e, 0xbc6c57bc2e24aa15],
    [0x3fefd88da3d12526, 0xbc887df6378811c7],
    [0x3fefa7557f08a517, 0xbc87a0a8ca13571f],
    [0x3fef6297cff75cb0, 0x3c7562172a361fd3],
    [0x3fef0a7efb9230d7, 0x3c752c7adc6b4989],
    [0x3fee9f4156c62dda, 0x3c8760b1e2e3f81e],
    [0x3fee212104f686e5, 0xbc8014c76c126527],
    [0x3fed906bcf328d46, 0x3c7457e610231ac2],
    [0x3feced7af43cc773, 0xbc5e7b6bb5ab58ae],
    [0x3fec38b2f180bdb1, 0xbc76e0b1757c8d07],
    [0x3feb728345196e3e, 0xbc8bc69f324e6d61],
    [0x3fea9b66290ea1a3, 0x3c39f630e8b6dac8],
    [0x3fe9b3e047f38741, 0xbc830ee286712474],
    [0x3fe8bc806b151741, 0xbc82c5e12ed1336d],
    [0x3fe7b5df226aafaf, 0xbc70f537acdf0ad7],
    [0x3fe6a09e667f3bcd, 0xbc8bdd3413b26456],
    [0x3fe57d69348ceca0, 0xbc875720992bfbb2],
    [0x3fe44cf325091dd6, 0x3c68076a2cfdc6b3],
    [0x3fe30ff7fce17035, 0xbc6efcc626f74a6f],
    [0x3fe1c73b39ae68c8, 0x3c8b25dd267f6600],
    [0x3fe073879922ffee, 0xbc8a5a014347406c],
    [0x3fde2b5d3806f63b, 0x3c5e0d891d3c6841],
    [0x3fdb5d1009e15cc0, 0x3c65b362cb974183],
    [0x3fd87de2a6aea963, 0xbc672cedd3d5a610],
    [0x3fd58f9a75ab1fdd, 0xbc1efdc0d58cf620],
    [0x3fd294062ed59f06, 0xbc75d28da2c4612d],
    [0x3fcf19f97b215f1b, 0xbc642deef11da2c4],
    [0x3fc8f8b83c69a60b, 0xbc626d19b9ff8d82],
    [0x3fc2c8106e8e613a, 0x3c513000a89a11e0],
    [0x3fb917a6bc29b42c, 0xbc3e2718d26ed688],
    [0x3fa91f65f10dd814, 0xbc2912bd0d569a90],
    [0x2d301377be5466cf, 0x29ca748636605615],
    [0xbfa91f65f10dd814, 0x3c2912bd0d569a90],
    [0xbfb917a6bc29b42c, 0x3c3e2718d26ed688],
    [0xbfc2c8106e8e613a, 0xbc513000a89a11e0],
    [0xbfc8f8b83c69a60b, 0x3c626d19b9ff8d82],
    [0xbfcf19f97b215f1b, 0x3c642deef11da2c4],
    [0xbfd294062ed59f06, 0x3c75d28da2c4612d],
    [0xbfd58f9a75ab1fdd, 0x3c1efdc0d58cf620],
    [0xbfd87de2a6aea963, 0x3c672cedd3d5a610],
    [0xbfdb5d1009e15cc0, 0xbc65b362cb974183],
    [0xbfde2b5d3806f63b, 0xbc5e0d891d3c6841],
    [0xbfe073879922ffee, 0x3c8a5a014347406c],
    [0xbfe1c73b39ae68c8, 0xbc8b25dd267f6600],
    [0xbfe30ff7fce17035, 0x3c6efcc626f74a6f],
    [0xbfe44cf325091dd6, 0xbc68076a2cfdc6b3],
    [0xbfe57d69348ceca0, 0x3c875720992bfbb2],
    [0xbfe6a09e667f3bcd, 0x3c8bdd3413b26456],
    [0xbfe7b5df226aafaf, 0x3c70f537acdf0ad7],
    [0xbfe8bc806b151741, 0x3c82c5e12ed1336d],
    [0xbfe9b3e047f38741, 0x3c830ee286712474],
    [0xbfea9b66290ea1a3, 0xbc39f630e8b6dac8],
    [0xbfeb728345196e3e, 0x3c8bc69f324e6d61],
    [0xbfec38b2f180bdb1, 0x3c76e0b1757c8d07],
    [0xbfeced7af43cc773, 0x3c5e7b6bb5ab58ae],
    [0xbfed906bcf328d46, 0xbc7457e610231ac2],
    [0xbfee212104f686e5, 0x3c8014c76c126527],
    [0xbfee9f4156c62dda, 0xbc8760b1e2e3f81e],
    [0xbfef0a7efb9230d7, 0xbc752c7adc6b4989],
    [0xbfef6297cff75cb0, 0xbc7562172a361fd3],
    [0xbfefa7557f08a517, 0x3c87a0a8ca13571f],
    [0xbfefd88da3d12526, 0x3c887df6378811c7],
    [0xbfeff621e3796d7e, 0x3c6c57bc2e24aa15],
    [0xbff0000000000000, 0x0000000000000000],
    [0xbfeff621e3796d7e, 0x3c6c57bc2e24aa15],
    [0xbfefd88da3d12526, 0x3c887df6378811c7],
    [0xbfefa7557f08a517, 0x3c87a0a8ca13571f],
    [0xbfef6297cff75cb0, 0xbc7562172a361fd3],
    [0xbfef0a7efb9230d7, 0xbc752c7adc6b4989],
    [0xbfee9f4156c62dda, 0xbc8760b1e2e3f81e],
    [0xbfee212104f686e5, 0x3c8014c76c126527],
    [0xbfed906bcf328d46, 0xbc7457e610231ac2],
    [0xbfeced7af43cc773, 0x3c5e7b6bb5ab58ae],
    [0xbfec38b2f180bdb1, 0x3c76e0b1757c8d07],
    [0xbfeb728345196e3e, 0x3c8bc69f324e6d61],
    [0xbfea9b66290ea1a3, 0xbc39f630e8b6dac8],
    [0xbfe9b3e047f38741, 0x3c830ee286712474],
    [0xbfe8bc806b151741, 0x3c82c5e12ed1336d],
    [0xbfe7b5df226aafaf, 0x3c70f537acdf0ad7],
    [0xbfe6a09e667f3bcd, 0x3c8bdd3413b26456],
    [0xbfe57d69348ceca0, 0x3c875720992bfbb2],
    [0xbfe44cf325091dd6, 0xbc68076a2cfdc6b3],
    [0xbfe30ff7fce17035, 0x3c6efcc626f74a6f],
    [0xbfe1c73b39ae68c8, 0xbc8b25dd267f6600],
    [0xbfe073879922ffee, 0x3c8a5a014347406c],
    [0xbfde2b5d3806f63b, 0xbc5e0d891d3c6841],
    [0xbfdb5d1009e15cc0, 0xbc65b362cb974183],
    [0xbfd87de2a6aea963, 0x3c672cedd3d5a610],
    [0xbfd58f9a75ab1fdd, 0x3c1efdc0d58cf620],
    [0xbfd294062ed59f06, 0x3c75d28da2c4612d],
    [0xbfcf19f97b215f1b, 0x3c642deef11da2c4],
    [0xbfc8f8b83c69a60b, 0x3c626d19b9ff8d82],
    [0xbfc2c8106e8e613a, 0xbc513000a89a11e0],
    [0xbfb917a6bc29b42c, 0x3c3e2718d26ed688],
    [0xbfa91f65f10dd814, 0x3c2912bd0d569a90],
];

/// (sin x, cos x) for |x| < FAST_LIMIT: x = kπ/64 + r with |r| ≤ π/128, a
/// table for kπ/64 and short Taylor polynomials for r (exact to 1e-20):
/// sin x = S + (S_lo + S (cos r − 1) + C sin r), and likewise cos x.
#[inline(always)]
fn fast_sin_cos(x: f64) -> (f64, f64) {
    const S3: f64 = -1.0 / 6.0;
    const S5: f64 = 1.0 / 120.0;
    const S7: f64 = -1.0 / 5040.0;
    const C2: f64 = -0.5;
    const C4: f64 = 1.0 / 24.0;
    const C6: f64 = -1.0 / 720.0;
    let t = mul_add(x, INV_PIO64, TO_INT);
    let k = t - TO_INT;
    // t = 1.5·2⁵² + k exactly, so its low mantissa bits are k mod 128
    let i = (t.to_bits() & 127) as usize;
    let r = mul_add(-k, PIO64_2, mul_add(-k, PIO64_1, x));
    let z = r * r;
    let sin_r = mul_add(r * z, mul_add(z, mul_add(z, S7, S5), S3), r);
    let cos_r_m1 = z * mul_add(z, mul_add(z, C6, C4), C2);
    let [s_hi, s_lo] = SIN_TABLE[i].map(f64::from_bits);
    let [c_hi, c_lo] = SIN_TABLE[(i + 32) & 127].map(f64::from_bits);
    let sin = s_hi + (s_lo + mul_add(s_hi, cos_r_m1, c_hi * sin_r));
    let cos = c_hi + (c_lo + mul_add(c_hi, cos_r_m1, -(s_hi * sin_r)));
    (sin, cos)
}

/// Whether the fast reduction applies (false for NaN and ±∞).
#[inline(always)]
fn is_small(x: f64) -> bool {
    f64::from_bits(x.to_bits() & !(1 << 63)) < FAST_LIMIT
}

/// (sin x, cos x), sharing one range reduction (accuracy: see the module).
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if is_small(x) {
        fast_sin_cos(x)
    } else {
        slow_sin_cos(x)
    }
}

/// [`sin_cos`] of several angles at once, bit-identical to [`sin_cos`] of
/// each. Without AVX2 the lane loop is vectorised with scalar table loads
/// (two angles per instruction with SSE2). With AVX2 the lanes run one by
/// one in a function of their own (overlapped by the out-of-order core):
/// vectorised, or inlined and merged with other code, the table loads
/// would become gather instructions, which are microcoded and slow on
/// current x86 cores.
#[inline]
pub fn sin_cos_n<const K: usize>(x: [f64; K]) -> ([f64; K], [f64; K]) {
    #[cfg(target_feature = "avx2")]
    {
        sin_cos_lanes(x)
    }
    #[cfg(not(target_feature = "avx2"))]
    {
        sin_cos_each(x)
    }
}

/// [`sin_cos`] of every element: one range check for all, then the fast
/// kernel on each in one loop (vectorisable), or the exact path for all.
/// Also the trigonometry of [`Lanes`](crate::Lanes).
#[cfg_attr(not(debug_assertions), inline(always))]
pub(crate) fn sin_cos_each<const K: usize>(x: [f64; K]) -> ([f64; K], [f64; K]) {
    let mut small = true;
    for v in x {
        small &= is_small(v);
    }
    if !small {
        return slow_sin_cos_n(x);
    }
    let mut sin = [0.0; K];
    let mut cos = [0.0; K];
    for i in 0..K {
        (sin[i], cos[i]) = fast_sin_cos(x[i]);
    }
    (sin, cos)
}

/// The lanes of [`sin_cos_n`] one by one; the range check inside the loop
/// keeps the loop vectoriser out.
#[cfg(target_feature = "avx2")]
#[inline(never)]
fn sin_cos_lanes<const K: usize>(x: [f64; K]) -> ([f64; K], [f64; K]) {
    let mut sin = [0.0; K];
    let mut cos = [0.0; K];
    for i in 0..K {
        if !is_small(x[i]) {
            return slow_sin_cos_n(x);
        }
        (sin[i], cos[i]) = fast_sin_cos(x[i]);
    }
    (sin, cos)
}

#[cold]
#[inline(never)]
fn slow_sin_cos_n<const K: usize>(x: [f64; K]) -> ([f64; K], [f64; K]) {
    let mut sin = [0.0; K];
    let mut cos = [0.0; K];
    for i in 0..K {
        (sin[i], cos[i]) = sin_cos(x[i]);
    }
    (sin, cos)
}

#[cold]
#[inline(never)]
fn slow_sin_cos(x: f64) -> (f64, f64) {
    #[cfg(feature = "std")]
    {
        (x.sin(), x.cos())
    }
    #[cfg(all(not(feature = "std"), feature = "libm"))]
    {
        libm::sincos(x)
    }
    #[cfg(not(any(feature = "std", feature = "libm")))]
    {
        (x - x, x - x)
    }
}

/// eˣ.
#[inline]
pub fn exp(x: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        x.exp()
    }
    #[cfg(all(not(feature = "std"), feature = "libm"))]
    {
        libm::exp(x)
    }
    #[cfg(not(any(feature = "std", feature = "libm")))]
    {
        x
    }
}

/// |x| (core only: clears the sign bit).
#[inline(always)]
pub fn abs(x: f64) -> f64 {
    f64::from_bits(x.to_bits() & !(1u64 << 63))
}

/// The sign of x: 1, −1, or 0 at 0 (NaN for NaN).
#[inline(always)]
pub fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else if x.is_nan() {
        x
    } else {
        0.0
    }
}

/// tanh x.
#[inline]
pub fn tanh(x: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        x.tanh()
    }
    #[cfg(all(not(feature = "std"), feature = "libm"))]
    {
        libm::tanh(x)
    }
    #[cfg(not(any(feature = "std", feature = "libm")))]
    {
        x
    }
}

/// a·b + c: one fused multiply–add on targets with FMA (e.g. `-C
/// target-cpu=native` on x86-64), otherwise the plain expression. Generated
/// code fuses every product used by a single sum through this function.
#[inline(always)]
pub fn mul_add(a: f64, b: f64, c: f64) -> f64 {
    #[cfg(all(target_feature = "fma", feature = "std"))]
    {
        a.mul_add(b, c)
    }
    #[cfg(all(target_feature = "fma", not(feature = "std"), feature = "libm"))]
    {
        libm::fma(a, b, c)
    }
    #[cfg(not(all(target_feature = "fma", any(feature = "std", feature = "libm"))))]
    {
        a * b + c
    }
}

/// How generated code evaluates a fused product a·b + c. Every generated
/// function has one body over this trait, compiled with [`Unfused`] for the
/// build's target and, on x86-64, also with [`Fused`] inside a function
/// compiled for CPUs with FMA and AVX2, which [`fma_detected`] selects at
/// run time.
pub trait MulAdd {
    /// a·b + c.
    fn mul_add(a: f64, b: f64, c: f64) -> f64;
}

/// [`mul_add`]: one FMA where the build's target has it, `a * b + c`
/// otherwise.
#[derive(Clone, Copy, Debug)]
pub enum Unfused {}

impl MulAdd for Unfused {
    #[inline(always)]
    fn mul_add(a: f64, b: f64, c: f64) -> f64 {
        mul_add(a, b, c)
    }
}

/// The fused multiply–add, rounded once: one instruction in code compiled
/// with FMA enabled (a slow library call elsewhere, so generated code uses
/// it only there).
#[derive(Clone, Copy, Debug)]
pub enum Fused {}

impl MulAdd for Fused {
    #[inline(always)]
    fn mul_add(a: f64, b: f64, c: f64) -> f64 {
        #[cfg(feature = "std")]
        {
            a.mul_add(b, c)
        }
        #[cfg(all(not(feature = "std"), feature = "libm"))]
        {
            libm::fma(a, b, c)
        }
        #[cfg(not(any(feature = "std", feature = "libm")))]
        {
            a * b + c
        }
    }
}

/// Whether generated functions run their variant compiled for FMA and AVX2:
/// true on x86-64 CPUs that have both, when the build's target does not
/// already include FMA (then the plain variant has it) and the environment
/// variable `SYLVA_FMA` is not `0` (results then match a build for
/// baseline x86-64 bit for bit). Needs `std` (CPU detection); false
/// without it. The answer is detected once and cached.
#[inline]
pub fn fma_detected() -> bool {
    #[cfg(all(feature = "std", target_arch = "x86_64", not(target_feature = "fma")))]
    {
        use std::sync::atomic::{AtomicU8, Ordering};
        // 0: not yet detected, 1: no, 2: yes
        static STATE: AtomicU8 = AtomicU8::new(0);
        match STATE.load(Ordering::Relaxed) {
            0 => {
                let yes = std::is_x86_feature_detected!("fma")
                    && std::is_x86_feature_detected!("avx2")
                    && std::env::var_os("SYLVA_FMA").is_none_or(|v| v != "0");
                STATE.store(if yes { 2 } else { 1 }, Ordering::Relaxed);
                yes
            }
            s => s == 2,
        }
    }
    #[cfg(not(all(feature = "std", target_arch = "x86_64", not(target_feature = "fma"))))]
    {
        false
    }
}

/// Whether generated `*_lanes` functions of a multiple of 8 lanes run
/// their variant compiled for AVX-512 (F and VL): [`fma_detected`] and the
/// CPU has both, and the environment variable `SYLVA_AVX512` is not `0`.
/// The results are those of the FMA variant bit for bit (the same
/// operations, one 512-bit register per value). Detected once and cached.
#[inline]
pub fn avx512_detected() -> bool {
    #[cfg(all(feature = "std", target_arch = "x86_64", not(target_feature = "fma")))]
    {
        use std::sync::atomic::{AtomicU8, Ordering};
        // 0: not yet detected, 1: no, 2: yes
        static STATE: AtomicU8 = AtomicU8::new(0);
        match STATE.load(Ordering::Relaxed) {
            0 => {
                let yes = fma_detected()
                    && std::is_x86_feature_detected!("avx512f")
                    && std::is_x86_feature_detected!("avx512vl")
                    && std::env::var_os("SYLVA_AVX512").is_none_or(|v| v != "0");
                STATE.store(if yes { 2 } else { 1 }, Ordering::Relaxed);
                yes
            }
            s => s == 2,
        }
    }
    #[cfg(not(all(feature = "std", target_arch = "x86_64", not(target_feature = "fma"))))]
    {
        false
    }
}

/// sin x alone (generated code pairs sin with cos whenever both are used).
#[inline]
pub fn sin(x: f64) -> f64 {
    sin_cos(x).0
}

/// cos x alone.
#[inline]
pub fn cos(x: f64) -> f64 {
    sin_cos(x).1
}

/// √x.
#[inline]
pub fn sqrt(x: f64) -> f64 {
    #[cfg(feature = "std")]
    {
        x.sqrt()
    }
    #[cfg(all(not(feature = "std"), feature = "libm"))]
    {
        libm::sqrt(x)
    }
    #[cfg(not(any(feature = "std", feature = "libm")))]
    {
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Distance in units in the last place.
    fn ulps(a: f64, b: f64) -> u64 {
        if a == b {
            return 0;
        }
        let key = |x: f64| {
            let b = x.to_bits() as i64;
            if b < 0 { i64::MIN - b } else { b }
        };
        key(a).abs_diff(key(b))
    }

    #[test]
    fn sin_cos_matches_the_platform_within_two_ulp_plus_tiny_absolute() {
        let mut x = 0x1234_5678_9abc_def0u64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let mut worst = 0u64;
        for i in 0..400_000 {
            let u = (next() >> 11) as f64 / (1u64 << 53) as f64;
            let scale = [1.0, 4.0, 40.0, 1e3, 1e4, 9.9e4][i % 6];
            let a = (2.0 * u - 1.0) * scale;
            let (s, c) = sin_cos(a);
            let (s0, c0) = (a.sin(), a.cos());
            for (got, want) in [(s, s0), (c, c0)] {
                // 1.5 ulp here and 0.5 in the platform, or the rounding of
                // the reduced argument near a zero of the function
                let u = ulps(got, want);
                assert!(
                    u <= 2 || (got - want).abs() < 1e-22 * a.abs().max(1.0),
                    "x = {a:e}: {got:e} vs {want:e} ({u} ulp)"
                );
                if want.abs() > 1e-3 {
                    worst = worst.max(u);
                }
            }
        }
        assert!(worst <= 2, "worst {worst} ulp");
    }

    #[test]
    fn sin_cos_n_is_sin_cos_of_each_angle() {
        let x = [0.3, -2.0, 7.5, -0.0, 1e-300, 123.456, -3.9];
        let (s, c) = sin_cos_n(x);
        for i in 0..x.len() {
            assert_eq!((s[i].to_bits(), c[i].to_bits()), {
                let (a, b) = sin_cos(x[i]);
                (a.to_bits(), b.to_bits())
            });
        }
        // one huge angle sends all of them through the exact path
        let (s, c) = sin_cos_n([0.5, 1e9]);
        assert_eq!(
            (s, c),
            ([0.5f64.sin(), 1e9f64.sin()], [0.5f64.cos(), 1e9f64.cos()])
        );
    }

    #[test]
    fn sin_cos_edge_cases() {
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        let (s, c) = sin_cos(-0.0);
        assert!(s == 0.0 && c == 1.0);
        for x in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let (s, c) = sin_cos(x);
            assert!(s.is_nan() && c.is_nan(), "{x}");
        }
        for x in [1e6, -3e7, 1e300, core::f64::consts::FRAC_PI_2 * 1e6] {
            assert_eq!(sin_cos(x), (x.sin(), x.cos()), "{x}");
        }
        // quadrant boundaries
        for k in -8..=8 {
            let x = k as f64 * core::f64::consts::FRAC_PI_4;
            let (s, c) = sin_cos(x);
            assert!(
                (s - x.sin()).abs() < 1e-16 && (c - x.cos()).abs() < 1e-16,
                "{x}"
            );
        }
    }
}
