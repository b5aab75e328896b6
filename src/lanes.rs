//! Several states at once, one per SIMD lane: [`Lanes`] holds one f64 per
//! state, and generated `*_lanes` functions evaluate the same straight-line
//! code on every lane, so N parameter sets, initial conditions or
//! controllers cost about one evaluation's instructions, N times wider.
//!
//! Each lane is bit-identical to the scalar function of that lane's inputs
//! (the same operations in the same order, the same [`math::sin_cos`]);
//! only throughput changes. A NaN result is NaN in both, but its sign and
//! payload are not specified (IEEE 754 leaves them open).
//!
//! The lane operations are inlined always in optimised builds (the FMA and
//! AVX-512 variants compile them with their CPU features) and only hinted
//! in debug builds, where inlining every operation of a large model would
//! give the lane functions stack frames of megabytes.
//!
//! [`math::sin_cos`]: crate::math::sin_cos

use crate::math::{self, MulAdd};
use core::ops::{Add, Div, Mul, Neg, Sub};

/// N values, one per lane (`N` = 4 fills an AVX2 register, 8 an AVX-512
/// one). Arithmetic is lane by lane.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(transparent)]
pub struct Lanes<const N: usize>(pub [f64; N]);

impl<const N: usize> Lanes<N> {
    /// Every lane `x`.
    #[cfg_attr(not(debug_assertions), inline(always))]
    pub const fn splat(x: f64) -> Self {
        Lanes([x; N])
    }

    /// The lanes from a function of the lane index.
    #[cfg_attr(not(debug_assertions), inline(always))]
    pub fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
        Lanes(core::array::from_fn(f))
    }

    /// Lane `i` of every element of `x`: the scalar arguments of lane `i`.
    #[cfg_attr(not(debug_assertions), inline(always))]
    pub fn lane<const K: usize>(x: &[Self; K], i: usize) -> [f64; K] {
        let mut out = [0.0; K];
        for k in 0..K {
            out[k] = x[k].0[i];
        }
        out
    }

    /// `f` of each lane's three arguments, lane by lane: what a function of
    /// one state gives for every lane.
    pub fn per_lane<const K: usize>(
        a: &[Self; K],
        b: &[Self; K],
        c: &[Self; K],
        mut f: impl FnMut(&[f64; K], &[f64; K], &[f64; K]) -> [f64; K],
    ) -> [Self; K] {
        let mut out = [Self::splat(0.0); K];
        for i in 0..N {
            let r = f(&Self::lane(a, i), &Self::lane(b, i), &Self::lane(c, i));
            Self::set_lane(&mut out, i, &r);
        }
        out
    }

    /// Sets lane `i` of every element of `x` from `v`.
    #[cfg_attr(not(debug_assertions), inline(always))]
    pub fn set_lane<const K: usize>(x: &mut [Self; K], i: usize, v: &[f64; K]) {
        for k in 0..K {
            x[k].0[i] = v[k];
        }
    }
}

/// [`Lanes`] whose fused products are rounded once (one FMA instruction):
/// what the variant of a generated function compiled for FMA CPUs runs.
#[doc(hidden)]
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct FusedLanes<const N: usize>(pub Lanes<N>);

/// The number type generated `*_lanes_with` bodies are written over: f64
/// arithmetic, a fused product and the elementary functions, lane by lane.
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// Every lane `x`.
    fn splat(x: f64) -> Self;
    /// a·b + c.
    fn mul_add(a: Self, b: Self, c: Self) -> Self;
    /// (sin x, cos x).
    fn sin_cos(x: Self) -> (Self, Self);
    /// (sin, cos) of several angles.
    #[cfg_attr(not(debug_assertions), inline(always))]
    fn sin_cos_n<const K: usize>(x: [Self; K]) -> ([Self; K], [Self; K]) {
        let mut s = [Self::splat(0.0); K];
        let mut c = [Self::splat(0.0); K];
        for k in 0..K {
            (s[k], c[k]) = Self::sin_cos(x[k]);
        }
        (s, c)
    }
    /// sin x.
    #[cfg_attr(not(debug_assertions), inline(always))]
    fn sin(x: Self) -> Self {
        Self::sin_cos(x).0
    }
    /// cos x.
    #[cfg_attr(not(debug_assertions), inline(always))]
    fn cos(x: Self) -> Self {
        Self::sin_cos(x).1
    }
    /// eˣ.
    fn exp(x: Self) -> Self;
    /// tanh x.
    fn tanh(x: Self) -> Self;
    /// |x|.
    fn abs(x: Self) -> Self;
    /// The sign of x (1, −1, 0 at 0).
    fn sign(x: Self) -> Self;
}

macro_rules! lanewise {
    ($t:ident, $get:expr, $make:expr) => {
        impl<const N: usize> Add for $t<N> {
            type Output = Self;
            #[cfg_attr(not(debug_assertions), inline(always))]
            fn add(self, o: Self) -> Self {
                let (mut a, b) = ($get(self), $get(o));
                for i in 0..N {
                    a[i] += b[i];
                }
                $make(a)
            }
        }
        impl<const N: usize> Sub for $t<N> {
            type Output = Self;
            #[cfg_attr(not(debug_assertions), inline(always))]
            fn sub(self, o: Self) -> Self {
                let (mut a, b) = ($get(self), $get(o));
                for i in 0..N {
                    a[i] -= b[i];
                }
                $make(a)
            }
        }
        impl<const N: usize> Mul for $t<N> {
            type Output = Self;
            #[cfg_attr(not(debug_assertions), inline(always))]
            fn mul(self, o: Self) -> Self {
                let (mut a, b) = ($get(self), $get(o));
                for i in 0..N {
                    a[i] *= b[i];
                }
                $make(a)
            }
        }
        impl<const N: usize> Div for $t<N> {
            type Output = Self;
            #[cfg_attr(not(debug_assertions), inline(always))]
            fn div(self, o: Self) -> Self {
                let (mut a, b) = ($get(self), $get(o));
                for i in 0..N {
                    a[i] /= b[i];
                }
                $make(a)
            }
        }
        impl<const N: usize> Neg for $t<N> {
            type Output = Self;
            #[cfg_attr(not(debug_assertions), inline(always))]
            fn neg(self) -> Self {
                let mut a = $get(self);
                for x in &mut a {
                    *x = -*x;
                }
                $make(a)
            }
        }
    };
}

lanewise!(Lanes, |x: Lanes<N>| x.0, Lanes);
lanewise!(FusedLanes, |x: FusedLanes<N>| x.0.0, |a| FusedLanes(Lanes(
    a
)));

macro_rules! real {
    ($t:ident, $get:expr, $make:expr, $fma:ty) => {
        impl<const N: usize> Real for $t<N> {
            #[cfg_attr(not(debug_assertions), inline(always))]
            fn splat(x: f64) -> Self {
                $make([x; N])
            }
            #[cfg_attr(not(debug_assertions), inline(always))]
            fn mul_add(a: Self, b: Self, c: Self) -> Self {
                let (a, b, mut c) = ($get(a), $get(b), $get(c));
                for i in 0..N {
                    c[i] = <$fma>::mul_add(a[i], b[i], c[i]);
                }
                $make(c)
            }
            #[cfg_attr(not(debug_assertions), inline(always))]
            fn sin_cos(x: Self) -> (Self, Self) {
                let (s, c) = math::sin_cos_each($get(x));
                ($make(s), $make(c))
            }
            #[cfg_attr(not(debug_assertions), inline(always))]
            fn exp(x: Self) -> Self {
                let mut a = $get(x);
                for x in &mut a {
                    *x = math::exp(*x);
                }
                $make(a)
            }
            #[cfg_attr(not(debug_assertions), inline(always))]
            fn tanh(x: Self) -> Self {
                let mut a = $get(x);
                for x in &mut a {
                    *x = math::tanh(*x);
                }
                $make(a)
            }
            #[cfg_attr(not(debug_assertions), inline(always))]
            fn abs(x: Self) -> Self {
                let mut a = $get(x);
                for x in &mut a {
                    *x = math::abs(*x);
                }
                $make(a)
            }
            #[cfg_attr(not(debug_assertions), inline(always))]
            fn sign(x: Self) -> Self {
                let mut a = $get(x);
                for x in &mut a {
                    *x = math::sign(*x);
                }
                $make(a)
            }
        }
    };
}

real!(Lanes, |x: Lanes<N>| x.0, Lanes, math::Unfused);
real!(
    FusedLanes,
    |x: FusedLanes<N>| x.0.0,
    |a| FusedLanes(Lanes(a)),
    math::Fused
);

/// Plain f64 as one lane (the scalar functions' arithmetic, unfused).
impl Real for f64 {
    #[cfg_attr(not(debug_assertions), inline(always))]
    fn splat(x: f64) -> Self {
        x
    }
    #[cfg_attr(not(debug_assertions), inline(always))]
    fn mul_add(a: Self, b: Self, c: Self) -> Self {
        math::Unfused::mul_add(a, b, c)
    }
    #[cfg_attr(not(debug_assertions), inline(always))]
    fn sin_cos(x: Self) -> (Self, Self) {
        math::sin_cos(x)
    }
    #[cfg_attr(not(debug_assertions), inline(always))]
    fn exp(x: Self) -> Self {
        math::exp(x)
    }
    #[cfg_attr(not(debug_assertions), inline(always))]
    fn tanh(x: Self) -> Self {
        math::tanh(x)
    }
    #[cfg_attr(not(debug_assertions), inline(always))]
    fn abs(x: Self) -> Self {
        math::abs(x)
    }
    #[cfg_attr(not(debug_assertions), inline(always))]
    fn sign(x: Self) -> Self {
        math::sign(x)
    }
}
