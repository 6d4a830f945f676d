//! The line every benchmark prints before its figures: the CPU's SIMD level (what the
//! CPU offers at run time and what the binary was compiled to use) and the load
//! average, because wall-clock figures on a shared machine mean little without them.

/// The widest x86 SIMD extension the CPU reports at run time (other architectures:
/// the architecture's name).
pub fn simd_runtime() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx512f") {
            "AVX-512F"
        } else if std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma")
        {
            "AVX2+FMA"
        } else if std::arch::is_x86_feature_detected!("avx2") {
            "AVX2"
        } else if std::arch::is_x86_feature_detected!("avx") {
            "AVX"
        } else if std::arch::is_x86_feature_detected!("sse4.2") {
            "SSE4.2"
        } else {
            "SSE2"
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        std::env::consts::ARCH
    }
}

/// The widest SIMD extension the binary was compiled for (`target-cpu` / features).
pub fn simd_compiled() -> &'static str {
    if cfg!(target_feature = "avx512f") {
        "AVX-512F"
    } else if cfg!(target_feature = "avx2") && cfg!(target_feature = "fma") {
        "AVX2+FMA"
    } else if cfg!(target_feature = "avx2") {
        "AVX2"
    } else if cfg!(target_feature = "avx") {
        "AVX"
    } else if cfg!(target_feature = "sse4.2") {
        "SSE4.2"
    } else if cfg!(target_feature = "sse2") {
        "SSE2"
    } else {
        "none"
    }
}

/// The 1, 5 and 15 min load averages of `/proc/loadavg` ("unknown" elsewhere).
pub fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".to_string())
}

/// "machine: N cores, SIMD … (binary compiled for …), load average (1, 5, 15 min): …".
pub fn banner() -> String {
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!(
        "machine: {cores} cores, SIMD {} (binary compiled for {}), load average (1, 5, 15 min): {}",
        simd_runtime(),
        simd_compiled(),
        load_average()
    )
}

#[cfg(test)]
mod tests {
    #[test]
    fn banner_names_simd_and_load() {
        let b = super::banner();
        assert!(b.contains("SIMD ") && b.contains("load average"), "{b}");
        assert_ne!(super::simd_compiled(), "");
    }
}
