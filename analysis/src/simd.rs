//! Runtime instruction-set dispatch for the hot loops.

/// Runs `f` compiled for the best instruction set the CPU offers (AVX2 where present, found
/// at run time by `pulp`; the code inlined into `f` is vectorised for it). Sums keep their
/// order, and no multiply-add is fused (Rust never contracts `a * b + c`), so the results are
/// bit for bit those of the baseline x86-64 build.
#[inline(always)]
pub(crate) fn simd<R>(f: impl FnOnce() -> R) -> R {
    pulp::Arch::new().dispatch(f)
}
