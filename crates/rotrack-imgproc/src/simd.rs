//! Which instruction-set path the image kernels take.
//!
//! Several kernels (grey conversion and downscale, Gaussian pyramid, gradients, minimum
//! eigenvalues, Lucas-Kanade, and the `orb` plugin's FAST pre-test and matching) are compiled twice:
//! a portable version and one for AVX2 (or POPCNT) chosen at run time when the CPU has it. Both run
//! the same operations in the same order, so they give the same values. So that both paths are
//! tested on every machine, whatever its CPU, the wide paths can be switched off: set
//! `ROTRACK_IMGPROC_PORTABLE=1` in the environment, or call [`force_portable`] (tests compare the
//! two paths bit for bit in one process).

use std::sync::atomic::{AtomicU8, Ordering};

/// 0: not decided yet (read the environment), 1: wide paths allowed, 2: portable only.
static MODE: AtomicU8 = AtomicU8::new(0);

/// The environment variable that forces the portable kernels.
pub const PORTABLE_ENV: &str = "ROTRACK_IMGPROC_PORTABLE";

/// Forces the portable kernels (`true`) or allows the wide ones again (`false`), process-wide.
pub fn force_portable(on: bool) {
    MODE.store(if on { 2 } else { 1 }, Ordering::SeqCst);
}

/// Whether only the portable kernels run.
pub fn portable() -> bool {
    match MODE.load(Ordering::Relaxed) {
        0 => {
            let on = std::env::var(PORTABLE_ENV).is_ok_and(|v| v == "1");
            MODE.store(if on { 2 } else { 1 }, Ordering::Relaxed);
            on
        }
        m => m == 2,
    }
}

/// Whether the AVX2 kernels run (the CPU has AVX2 and the portable ones are not forced).
pub fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        !portable() && std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Whether the POPCNT kernels run (the CPU has POPCNT and the portable ones are not forced).
pub fn popcnt() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        !portable() && std::is_x86_feature_detected!("popcnt")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The body of a kernel compiled twice: `avx2_or_portable!(body(a: &A, b: B) -> R)` calls the
/// `#[inline(always)]` function `body` through a copy compiled for AVX2 when [`avx2`] allows it,
/// else through the portable build, and returns its result. It must be the tail of the calling
/// function (it returns from it on the AVX2 path); the arguments are the caller's, named with
/// their types.
#[macro_export]
macro_rules! avx2_or_portable {
    ($body:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)?) => {{
        #[cfg(target_arch = "x86_64")]
        {
            #[target_feature(enable = "avx2")]
            fn wide($($arg: $ty),*) $(-> $ret)? {
                $body($($arg),*)
            }
            if $crate::simd::avx2() {
                // SAFETY: the running CPU has the feature `wide` is compiled for.
                return unsafe { wide($($arg),*) };
            }
        }
        $body($($arg),*)
    }};
}
