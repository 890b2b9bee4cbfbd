//! Runtime instruction-set dispatch for the hot loops.

/// Runs `f` compiled for the best instruction set the CPU offers (AVX2 where present, found
/// at run time by `pulp`; the code inlined into `f` is vectorised for it). Sums keep their
/// order, and Rust never contracts `a * b + c` into a fused multiply-add, so the results are
/// bit for bit those of the baseline x86-64 build; loops that want fused multiply-adds ask
/// for them explicitly where [`fused`] says the CPU has them.
#[inline(always)]
pub(crate) fn simd<R>(f: impl FnOnce() -> R) -> R {
    pulp::Arch::new().dispatch(f)
}

/// Whether the hot loops accumulate with fused multiply-adds (`f64::mul_add`, one rounding):
/// where the CPU has them (the FIR stage of [`crate::decimate::decimate_fir`] and the
/// resonance scan's per-bin sums). Both ways give the same numbers on every run of a machine; a
/// machine without them gives results that differ in the last bits.
pub(crate) fn fused() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        cfg!(target_arch = "aarch64")
    }
}
