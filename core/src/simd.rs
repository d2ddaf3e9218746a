//! The instruction set the pair kernel runs on, chosen at run time.
//!
//! The pair kernel (`contact::pairs`) evaluates contacts eight at a time in stage loops that
//! the compiler turns into SIMD instructions. It is compiled three times — for the x86-64
//! baseline (SSE2), for AVX2 and for AVX-512 (`simd::dispatch`) — and each particle block runs
//! the best copy the processor supports ([`Isa::detected`]), capped by
//! [`World::set_isa_limit`](crate::World::set_isa_limit). Every copy performs the same IEEE
//! operations on every lane (no fused multiply-add: Rust never contracts `a * b + c`; `sqrt`
//! and `/` are correctly rounded in every width), so the bits do not depend on the copy
//! (`tests/pair_pass.rs` `every_contact_model_keeps_its_golden` runs every copy the processor
//! has).
//!
//! The copies for AVX2 and AVX-512 exist with `std` on x86-64 (the processor is asked with
//! `is_x86_feature_detected!`); elsewhere the kernel is the one the build targets.

/// An instruction-set level of the pair kernel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Isa {
    /// The target's baseline (SSE2 on x86-64).
    Baseline,
    /// AVX2 and POPCNT (256-bit lanes).
    Avx2,
    /// AVX-512 F, DQ, VL and BW, and POPCNT (512-bit lanes).
    Avx512,
}

impl Isa {
    /// Every level, lowest first.
    pub const ALL: [Isa; 3] = [Isa::Baseline, Isa::Avx2, Isa::Avx512];

    /// The best level this processor supports.
    pub fn detected() -> Isa {
        #[cfg(all(feature = "std", target_arch = "x86_64"))]
        {
            let popcnt = std::is_x86_feature_detected!("popcnt");
            if std::is_x86_feature_detected!("avx512f")
                && std::is_x86_feature_detected!("avx512dq")
                && std::is_x86_feature_detected!("avx512vl")
                && std::is_x86_feature_detected!("avx512bw")
                && popcnt
            {
                return Isa::Avx512;
            }
            if std::is_x86_feature_detected!("avx2") && popcnt {
                return Isa::Avx2;
            }
        }
        Isa::Baseline
    }

    /// `self`, lowered to what the processor supports.
    pub fn supported(self) -> Isa {
        self.min(Isa::detected())
    }

    /// Name, as the bench prints it.
    pub fn name(self) -> &'static str {
        match self {
            Isa::Baseline => "baseline",
            Isa::Avx2 => "avx2",
            Isa::Avx512 => "avx512",
        }
    }

    /// The level of a [`Isa::name`].
    pub fn from_name(name: &str) -> Option<Isa> {
        Isa::ALL.into_iter().find(|i| i.name() == name)
    }
}

/// Run `f` compiled for the best instruction set up to `isa` that the processor supports. `f`
/// (called once) is inlined into a copy of this function compiled for that set, and with it
/// everything `f` inlines; so `f` should be a closure around `#[inline(always)]` code.
#[inline(always)]
pub(crate) fn dispatch<R>(isa: Isa, f: impl FnOnce() -> R) -> R {
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    match isa.supported() {
        #[allow(unsafe_code)]
        // SAFETY: `Isa::supported` asked the processor: it has AVX-512 F, DQ, VL and BW and
        // POPCNT, the features `x86::avx512` is compiled for.
        Isa::Avx512 => return unsafe { x86::avx512(f) },
        #[allow(unsafe_code)]
        // SAFETY: as above: the processor has AVX2 and POPCNT.
        Isa::Avx2 => return unsafe { x86::avx2(f) },
        Isa::Baseline => {}
    }
    let _ = isa;
    f()
}

#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[allow(unsafe_code)]
mod x86 {
    // `unsafe fn` (a safe `#[target_feature]` fn needs Rust 1.86; the workspace builds with
    // 1.85). Safety: the caller makes sure the processor has the features.
    #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx512bw,popcnt")]
    pub(super) unsafe fn avx512<R>(f: impl FnOnce() -> R) -> R {
        f()
    }

    #[target_feature(enable = "avx2,popcnt")]
    pub(super) unsafe fn avx2<R>(f: impl FnOnce() -> R) -> R {
        f()
    }
}
