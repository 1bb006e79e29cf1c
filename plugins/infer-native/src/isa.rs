//! Which instruction sets the kernels use. Each plan carries an [`Isa`]: the best level the CPU
//! has ([`Isa::detect`]), or the portable kernels when they are forced, per backend
//! ([`crate::NativeLoader::with_portable`]) or for the whole process (`ROTRACK_NATIVE_PORTABLE=1`,
//! read once). Every kernel that has an AVX-512 or AVX2 version takes the plan's `Isa` and uses
//! the version it names, so the paths can be compared in one process.

use std::sync::OnceLock;

/// The environment variable that forces the portable kernels for every backend of the process.
pub const PORTABLE_ENV: &str = "ROTRACK_NATIVE_PORTABLE";

/// The kernels a plan runs. Only [`Isa::detect`] yields a level above portable, and only one the
/// running CPU has: kernels rely on that for their `target_feature` calls.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Isa(Level);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Level {
    /// The `gemm` crate for matrix products and loops compiled for the baseline target.
    Portable,
    /// As portable, with the element-wise loops compiled for AVX2 and FMA.
    Avx2,
    /// This crate's AVX-512 kernels (1x1 and direct convolutions, depthwise, gathers) and
    /// element-wise loops compiled for AVX-512.
    Avx512,
}

impl Isa {
    /// The portable kernels, on any CPU.
    pub(crate) const PORTABLE: Isa = Isa(Level::Portable);

    /// The best level of the running CPU (detected once).
    pub(crate) fn detect() -> Isa {
        static BEST: OnceLock<Isa> = OnceLock::new();
        *BEST.get_or_init(|| {
            #[cfg(target_arch = "x86_64")]
            {
                use std::arch::is_x86_feature_detected as has;
                let avx2 = has!("avx2") && has!("fma");
                if avx2 && has!("avx512f") && has!("avx512vl") {
                    return Isa(Level::Avx512);
                }
                if avx2 {
                    return Isa(Level::Avx2);
                }
            }
            Isa::PORTABLE
        })
    }

    /// The kernels of a backend: portable when `portable` is set or the process forces it
    /// ([`PORTABLE_ENV`]), the best of the CPU otherwise.
    pub(crate) fn select(portable: bool) -> Isa {
        if portable || forced_by_env() {
            Isa::PORTABLE
        } else {
            Isa::detect()
        }
    }

    /// Whether this crate's AVX-512 kernels run (the CPU has AVX-512F, AVX-512VL, AVX2 and FMA).
    pub(crate) fn avx512(self) -> bool {
        self.0 == Level::Avx512
    }

    /// Whether loops compiled for AVX2 and FMA may run (true on AVX-512 levels too).
    pub(crate) fn avx2(self) -> bool {
        matches!(self.0, Level::Avx2 | Level::Avx512)
    }

    /// `"avx512"`, `"avx2"` or `"portable"`.
    pub(crate) fn name(self) -> &'static str {
        match self.0 {
            Level::Portable => "portable",
            Level::Avx2 => "avx2",
            Level::Avx512 => "avx512",
        }
    }
}

/// Whether [`PORTABLE_ENV`] is set to a true value (`1`, `true`, `yes`, `on`), read once.
fn forced_by_env() -> bool {
    static FORCED: OnceLock<bool> = OnceLock::new();
    *FORCED.get_or_init(|| {
        std::env::var(PORTABLE_ENV).is_ok_and(|v| {
            matches!(
                v.trim().to_ascii_lowercase().as_str(),
                "1" | "true" | "yes" | "on"
            )
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_nest_and_portable_is_always_available() {
        assert!(!Isa::PORTABLE.avx512() && !Isa::PORTABLE.avx2());
        assert_eq!(Isa::PORTABLE.name(), "portable");
        assert_eq!(Isa::select(true), Isa::PORTABLE);
        let best = Isa::detect();
        assert!(!best.avx512() || best.avx2());
        #[cfg(target_arch = "x86_64")]
        assert_eq!(
            best.avx512(),
            std::arch::is_x86_feature_detected!("avx512f")
                && std::arch::is_x86_feature_detected!("avx512vl")
                && std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
        );
    }
}
