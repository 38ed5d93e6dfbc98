//! The tolerances of `cumulearn check` against deliberately perturbed arithmetic, not only
//! against one device: every check between the plain CPU reference and the CPU reference with
//! GPU-like arithmetic (`backend::gpu_like`: fused multiply-adds, divisions within Vulkan's
//! 2.5 ulp, sine, cosine and exp within the bounds of the shaders' own, and the carried state
//! moved by a couple of ulp after every step). No GPU needed.

use cumulearn::backend::cpu::CpuBackend;
use cumulearn::backend::gpu_like::GpuLikeCpuBackend;
use cumulearn::backend::Backend;
use cumulearn::commands::check::{self, Scale};
use cumulearn::experiment::batch::Batch;

fn plain(b: &Batch) -> cumulearn::Result<Box<dyn Backend>> {
    Ok(Box::new(CpuBackend::new(b.grids, b.params())))
}

fn gpu_like(b: &Batch) -> cumulearn::Result<Box<dyn Backend>> {
    Ok(Box::new(GpuLikeCpuBackend::new(b.grids, b.params())))
}

#[test]
fn every_check_passes_between_gpu_like_and_plain_arithmetic() {
    let results = check::all(&plain, &gpu_like, Scale::Full, false, |r| eprintln!("{}", r.line())).unwrap();
    let failed: Vec<String> = results.iter().filter_map(|r| r.failure.clone()).collect();
    assert!(failed.is_empty(), "{failed:#?}");
}

/// The perturbation is real: the two runs differ (else the test above proves nothing).
#[test]
fn gpu_like_arithmetic_changes_the_weights() {
    let batch = check::varied_worlds(8).unwrap();
    let spec = cumulearn::records::BlockSpec { train_target: 3, test_trials: 1 };
    let (mut a, mut b) = (plain(&batch).unwrap(), gpu_like(&batch).unwrap());
    a.run_block(spec).unwrap();
    b.run_block(spec).unwrap();
    let (wa, wb) = (a.weights().unwrap(), b.weights().unwrap());
    let differ = wa.iter().zip(&wb).filter(|(x, y)| x != y).count();
    eprintln!("{differ} of {} weights differ after 4 trials", wa.len());
    assert!(differ > 0);
}

/// `dim`'s divisions are GPU-like too: within 2 ulp of the quotient, they move the codes'
/// factors (the check above holds with them), not the window's place but near a boundary.
#[test]
fn gpu_like_division_moves_the_codes_within_their_bounds() {
    use cumulearn::backend::gpu_like::Fused;
    use cumulearn::model::rbf::{dims, dims_with};
    let (mut factors, mut moved, mut starts) = (0, 0, 0);
    for k in 0..2000 {
        let x = -7.0 + 14.0 * k as f32 / 1999.0;
        let [a] = dims([x], [-7.0], [7.0], [21]);
        let [b] = dims_with(Fused, [x], [-7.0], [7.0], [21]);
        starts += (a.start != b.start) as u32;
        if a.start == b.start {
            for (fa, fb) in a.f.iter().zip(&b.f) {
                factors += 1;
                moved += (fa != fb) as u32;
                assert!((fa - fb).abs() <= 1e-4 * fa.abs().max(1e-30) + 1e-6, "x {x}: {fa} vs {fb}");
            }
        }
    }
    eprintln!("{moved} of {factors} factors moved; {starts} of 2000 windows start elsewhere");
    assert!(moved > 0, "the division is perturbed");
    assert!(starts < 20, "a window moves only where u rounds across a boundary: {starts}");
}
