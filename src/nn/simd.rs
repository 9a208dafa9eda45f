//! One build of a hot loop for processors with AVX2 and one for the rest, chosen at run time,
//! so that a portable binary still runs its element-wise passes eight lanes wide.

/// Runs `$imp` compiled for AVX2 where the processor has it, and as it is otherwise. The two
/// give the same numbers: the loops neither fuse nor reorder operations.
macro_rules! with_avx2 {
    ($(#[$doc:meta])* $vis:vis fn $name:ident => $avx:ident, $imp:ident ($($arg:ident : $ty:ty),* $(,)?)) => {
        $(#[$doc])*
        $vis fn $name($($arg: $ty),*) {
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the processor supports AVX2, checked just above.
                return unsafe { $avx($($arg),*) };
            }
            $imp($($arg),*)
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        unsafe fn $avx($($arg: $ty),*) {
            $imp($($arg),*)
        }
    };
}
pub(crate) use with_avx2;
