//! The CPU features this build was compiled for, checked at start-up.
//!
//! `.cargo/config.toml` builds for x86-64-v3 (AVX2, FMA, BMI2). On an older
//! CPU such a binary would stop with "illegal instruction" somewhere inside
//! a time step; [`check`] turns that into a clear message before any work.

/// `Err(message)` when the binary uses instructions this CPU lacks.
pub fn check() -> Result<(), String> {
    #[cfg(target_arch = "x86_64")]
    {
        let used = [
            ("avx", cfg!(target_feature = "avx"), std::arch::is_x86_feature_detected!("avx")),
            ("avx2", cfg!(target_feature = "avx2"), std::arch::is_x86_feature_detected!("avx2")),
            ("fma", cfg!(target_feature = "fma"), std::arch::is_x86_feature_detected!("fma")),
            ("bmi2", cfg!(target_feature = "bmi2"), std::arch::is_x86_feature_detected!("bmi2")),
        ];
        let missing: Vec<&str> = used.iter().filter(|(_, built, here)| *built && !*here).map(|(n, _, _)| *n).collect();
        if !missing.is_empty() {
            return Err(format!(
                "this build uses CPU instructions this machine lacks ({}); it was compiled for x86-64-v3 (.cargo/config.toml). \
                 Rebuild for a baseline x86-64 CPU with RUSTFLAGS=\"-C target-cpu=x86-64\" (e.g. RUSTFLAGS=\"-C target-cpu=x86-64\" make demo)",
                missing.join(", ")
            ));
        }
    }
    Ok(())
}

/// [`check`], printing the message and exiting with status 1 on failure;
/// the first call of every binary's `main`.
pub fn require(tool: &str) {
    if let Err(e) = check() {
        eprintln!("{tool}: {e}");
        std::process::exit(1);
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_machine_that_runs_the_tests_has_what_the_build_uses() {
        // The tests run on the build machine, so the check must pass here;
        // and it names the rebuild command when it fails.
        assert_eq!(super::check(), Ok(()));
    }
}
