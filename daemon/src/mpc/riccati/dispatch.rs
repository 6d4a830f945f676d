//! Which build of the interior-point iteration runs.

/// Which build of the solver's iteration runs. The builds compile the same code, and
/// Rust never contracts a·b + c into an FMA nor reorders sums, so they give the same
/// bits (a test checks it); the wider one is faster.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// Portable (SSE2 on x86-64).
    Baseline,
    /// Compiled for AVX2.
    Avx2,
}

impl Kernel {
    /// The widest build this CPU runs.
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                return Self::Avx2;
            }
        }
        Self::Baseline
    }

    /// Every build this CPU runs.
    pub fn available() -> Vec<Self> {
        let mut all = vec![Self::Baseline];
        if Self::detect() == Self::Avx2 {
            all.push(Self::Avx2);
        }
        all
    }
}
