//! Run-time dispatch of the hot loops: each is compiled twice, for the x86-64 baseline (SSE2: 8 lanes of 16
//! bits) and with AVX2 (16 lanes), and the wide copy runs where the CPU has it. Both copies compute the same
//! integers, so the output does not depend on the CPU.

/// Whether the running CPU has AVX2, detected once.
#[cfg(target_arch = "x86_64")]
pub(super) fn has_avx2() -> bool {
    static AVX2: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *AVX2.get_or_init(|| std::is_x86_feature_detected!("avx2"))
}

/// Defines `$name` as a dispatcher to `$imp` (an `#[inline(always)]` function, so that all it inlines is
/// compiled for the caller's target features): on x86-64 CPUs with AVX2 it calls `$avx2`, a copy of `$imp`
/// compiled with AVX2 enabled, elsewhere `$imp` itself. Dispatch happens once per row, band or sweep.
macro_rules! dispatch_avx2 {
    ($(#[$meta:meta])* fn $name:ident => $avx2:ident => $imp:ident ($($arg:ident : $ty:ty),* $(,)?) $(-> $ret:ty)?) => {
        $(#[$meta])*
        pub(super) fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            if $crate::sgm::simd::has_avx2() {
                // SAFETY: `$avx2` only needs AVX2, which this CPU was detected to have.
                #[allow(unsafe_code)]
                return unsafe { $avx2($($arg),*) };
            }
            $imp($($arg),*)
        }

        /// The AVX2 copy of the dispatched function.
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        fn $avx2($($arg: $ty),*) $(-> $ret)? {
            $imp($($arg),*)
        }
    };
}

pub(super) use dispatch_avx2;
