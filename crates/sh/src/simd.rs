//! Helpers of the runtime-dispatched SIMD kernels (`pulp::Arch::dispatch`) that evaluate
//! spherical-harmonic polynomials across the workspace: the estimation's normal equations
//! (eq. 16) and the ratio image (eq. 8, 13). No equation of the paper of their own.

/// `a · b + c`, fused when `FMA` (one instruction where the CPU has FMA; kernels are instantiated
/// with `FMA = true` only inside a runtime-dispatched SIMD context that has it, see
/// [`use_fma`]), else a separate multiply and add (`f32::mul_add` without hardware FMA is a slow
/// library call). The two round differently in the last bit.
#[inline(always)]
pub fn madd<const FMA: bool>(a: f32, b: f32, c: f32) -> f32 {
    if FMA {
        a.mul_add(b, c)
    } else {
        a * b + c
    }
}

/// The smooth step from 0 at `e0` to 1 at `e1` (`3t² − 2t³` of the clamped `t`), without a
/// branch: the ratio kernel's lanes vectorize through it; the head's geometry uses it per pixel.
#[inline(always)]
pub fn smoothstep(e0: f32, e1: f32, x: f32) -> f32 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Whether kernels running under the SIMD level `S` of `pulp::Arch::dispatch` use fused
/// multiply-adds: every non-scalar level pulp dispatches to on x86-64 (AVX2+FMA, AVX-512) and
/// aarch64 (NEON) has them.
#[inline(always)]
pub fn use_fma<S: pulp::Simd>() -> bool {
    !S::IS_SCALAR && cfg!(any(target_arch = "x86_64", target_arch = "aarch64"))
}

/// `pulp`, for [`crate::fma_kernel!`]'s expansion in the crates that use it.
pub use pulp;

/// Implements [`pulp::WithSimd`] for a kernel type that has
/// `fn run<const FMA: bool>(self) -> Output`: under a SIMD level with fused multiply-adds
/// ([`use_fma`]) it runs `run::<true>`, else `run::<false>`, compiled inside pulp's
/// `#[target_feature]` function (so `run` and what it calls must be `#[inline(always)]`).
///
/// ```ignore
/// relight_sh::fma_kernel!(RatioKernel<'_> => ());
/// ```
#[macro_export]
macro_rules! fma_kernel {
    ($kernel:ty => $out:ty) => {
        impl $crate::simd::pulp::WithSimd for $kernel {
            type Output = $out;
            #[inline(always)]
            fn with_simd<S: $crate::simd::pulp::Simd>(self, _simd: S) -> $out {
                if $crate::simd::use_fma::<S>() {
                    self.run::<true>()
                } else {
                    self.run::<false>()
                }
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fused_and_separate_agree_up_to_rounding() {
        let (a, b, c) = (1.0f32 + f32::EPSILON, 1.0f32 - f32::EPSILON, -1.0f32);
        // The exact product is 1 − ε²: the fused form keeps the −ε², the separate one rounds
        // the product to 1 first.
        assert_eq!(madd::<true>(a, b, c), -f32::EPSILON * f32::EPSILON);
        assert_eq!(madd::<false>(a, b, c), 0.0);
        assert!(!use_fma::<pulp::Scalar>());
    }
}
