//! Support for the project's own tests and benchmarks, kept out of the library's interface:
//! skipping a GPU test where there is no adapter. Nothing shipped calls it.

use crate::backend::gpu::REQUIRE_GPU_ENV;

/// For GPU tests: `true` when an adapter exists. Without one the test should return: this
/// prints why, unless `CUMULEARN_REQUIRE_GPU=1`, which turns the missing adapter into a panic.
pub fn adapter_or_skip(test: &str) -> bool {
    match crate::backend::gpu::adapter() {
        Ok(_) => true,
        Err(e) if std::env::var(REQUIRE_GPU_ENV).as_deref() == Ok("1") => panic!("{test}: {REQUIRE_GPU_ENV}=1 but {e}"),
        Err(e) => {
            eprintln!("skipping {test}: {e} (set {REQUIRE_GPU_ENV}=1 to fail instead)");
            false
        }
    }
}
