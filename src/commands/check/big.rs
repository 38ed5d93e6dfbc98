//! `check --big`: a sweep's batch, big enough to split into binding chunks, one short block
//! on the backend under test, and the worlds on each side of every chunk boundary against CPU
//! runs of those worlds alone.

use super::checks::varied_worlds;
use super::results::{CheckResult, Comparison, Replay, Scale};
use super::tolerance::compare_world;
use crate::backend::cpu::CpuBackend;
use crate::backend::gpu::{self, GpuBackend, GpuDevice, GpuKernel, GpuOptions};
use crate::backend::Backend;
use crate::experiment::batch::Batch;
use crate::records::BlockSpec;
use crate::Result;

/// Worlds of `check --big`: a sweep's batch, large enough to split into binding chunks.
pub const BIG_WORLDS: usize = 65_536;

/// The backend under test of the big check: most of its worlds' weights are never read back.
pub trait Partial: Backend {
    /// One world's weights.
    fn weights_of(&mut self, world: usize) -> Result<Vec<f32>>;
}

impl Partial for GpuBackend {
    fn weights_of(&mut self, world: usize) -> Result<Vec<f32>> {
        self.world_weights(world)
    }
}

impl Partial for CpuBackend {
    fn weights_of(&mut self, world: usize) -> Result<Vec<f32>> {
        let w = self.weights()?;
        let n = w.len() / self.states()?.len();
        Ok(w[world * n..][..n].to_vec())
    }
}

/// The worlds on each side of every chunk boundary, and the first and last.
pub fn boundary_worlds(n: usize, per_chunk: usize) -> Vec<usize> {
    let mut w = vec![0, n - 1];
    for c in (per_chunk..n).step_by(per_chunk) {
        w.extend([c - 1, c]);
    }
    w.sort_unstable();
    w.dedup();
    w
}

/// The big check's comparison: `other` runs one short block of the whole `batch`; the CPU
/// reference runs just the worlds `compared` (each world's run depends on its own parameters
/// alone), and those are compared as every check compares (events exactly, weights and state
/// within tolerance). `what` describes the batch's split.
pub fn big_compare(batch: &Batch, compared: &[usize], other: &mut dyn Partial, what: String) -> Result<CheckResult> {
    let spec = BlockSpec { train_target: 1, test_trials: 1 };
    let mb = other.run_block(spec)?;
    let sb = other.states()?;
    let mut sub = batch.clone();
    sub.worlds = compared.iter().map(|&i| batch.worlds[i].clone()).collect();
    let mut reference = CpuBackend::new(sub.grids, sub.params());
    let start = (reference.states()?, reference.weights()?);
    let ma = reference.run_block(spec)?;
    let (sa, wa) = (reference.states()?, reference.weights()?);
    let per = batch.grids.weights_per_world();
    let mut c = Comparison::default();
    for (k, &i) in compared.iter().enumerate() {
        let wb = other.weights_of(i)?;
        let steps = batch.worlds[i].params.world.max_steps;
        compare_world(
            &mut c,
            i,
            &batch.grids,
            steps,
            (&[ma[k]], &[mb[i]]),
            (&sa[k], &sb[i]),
            (&wa[k * per..][..per], &wb),
        );
    }
    c.replay = Replay::of(&sub, &c, compared, &start, &[spec]);
    Ok(CheckResult {
        name: "big",
        what: format!("{what}, 2 trials; {} worlds at the chunk boundaries against the CPU", compared.len()),
        comparison: c,
        allowed_diverged: 0,
        worst_curve_vs_bound: None,
        failure: None,
    }
    .judge())
}

/// `check --big` of one kernel: `BIG_WORLDS` worlds (`Scale::Quick`: 1,024), split as the
/// adapter's binding limits split them; into at least 4 chunks (`GpuOptions::max_binding_bytes`)
/// where they would fit fewer than 2, and into chunks of 256 worlds at the quick scale.
pub fn big(device: &GpuDevice, kernel: GpuKernel, scale: Scale) -> Result<CheckResult> {
    let n = match scale {
        Scale::Full => BIG_WORLDS,
        Scale::Quick => 1024,
    };
    // Judged before the batch is built: the CPU's copy of every world's weights and the GPU's
    // read-backs (about 111,000 bytes a world resident at 65,536 worlds; counted as twice the
    // weights and the records, to leave room).
    let grids = crate::experiment::config::Config::paper().grids;
    let host = 2 * (grids.weights_per_world() as u64 * 4) + crate::experiment::memory::records_per_world();
    crate::experiment::memory::refuse_over("check --big", n as u64, host)?;
    let batch = varied_worlds(n)?;
    let per_world = batch.grids.weights_per_world() as u64 * 4;
    let natural = gpu::split(&batch.grids, n, &device.limits, None)?;
    let cap = match scale {
        Scale::Quick => Some(256 * per_world),
        Scale::Full if natural.chunks < 2 => Some(n.div_ceil(4) as u64 * per_world),
        Scale::Full => None,
    };
    big_on(device, kernel, &batch, cap)
}

/// `big` of `batch` with the bindings capped at `max_binding_bytes`.
pub fn big_on(
    device: &GpuDevice,
    kernel: GpuKernel,
    batch: &Batch,
    max_binding_bytes: Option<u64>,
) -> Result<CheckResult> {
    let n = batch.worlds.len();
    let split = gpu::split(&batch.grids, n, &device.limits, max_binding_bytes)?;
    let options = GpuOptions { kernel, max_binding_bytes, ..GpuOptions::for_adapter(&device.info) };
    let mut other = GpuBackend::on(device.clone(), batch.grids, batch.params(), options)?;
    let compared = boundary_worlds(n, split.worlds_per_chunk);
    let what = format!("{n} worlds in {} chunks of {} worlds", split.chunks, split.worlds_per_chunk);
    big_compare(batch, &compared, &mut other, what)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::commands::check::replay::{explain, locate, CpuStepper, GpuStepper, Stepper};
    use crate::records::{Grids, Params, WorldState};

    #[test]
    fn boundary_worlds_are_both_sides_of_every_chunk_boundary() {
        assert_eq!(boundary_worlds(10, 4), vec![0, 3, 4, 7, 8, 9]);
        assert_eq!(boundary_worlds(8, 4), vec![0, 3, 4, 7]);
        assert_eq!(boundary_worlds(3, 8), vec![0, 2]);
    }

    fn plain(b: &Batch) -> Result<Box<dyn Backend>> {
        Ok(Box::new(CpuBackend::new(b.grids, b.params())))
    }

    /// The big comparison against a backend whose world at a chunk boundary runs with other
    /// parameters (a boundary off by one would give it its neighbour's): it fails naming that
    /// world, and the replay names the trial, step and field where it first differs and writes
    /// both backends' state and weights to the file it names.
    #[test]
    fn a_world_that_differs_at_a_chunk_boundary_is_named_with_its_first_difference() {
        let batch = varied_worlds(12).unwrap();
        let compared = boundary_worlds(12, 4);
        // Another seed: other action noise from the first step.
        let mut wrong = batch.params();
        wrong[4].seed += 1000;
        let mut other = CpuBackend::new(batch.grids, wrong.clone());
        let r = big_compare(&batch, &compared, &mut other, "12 worlds in 3 chunks of 4".into()).unwrap();
        assert!(!r.passed(), "{}", r.line());
        let bad: Vec<usize> =
            r.comparison.diverged.iter().chain(r.comparison.out_of_tolerance.iter().map(|o| &o.0)).copied().collect();
        assert_eq!(bad, vec![4], "{}", r.line());

        let dir = tempfile::tempdir().unwrap();
        let faulty = |g: &Grids, p: Params, s: &WorldState, w: &[f32]| -> Result<Box<dyn Stepper>> {
            let p = if p.seed == batch.worlds[4].seed { wrong[4] } else { p };
            CpuStepper::make(g, p, s, w)
        };
        let why = explain(&r, "cpu-big", dir.path(), ["cpu", "cpu with a wrong world"], &CpuStepper::make, &faulty)
            .unwrap()
            .expect("a failed check is explained");
        eprintln!("{why}");
        assert!(why.contains("world 4 first differed in trial 0 (training), at its step 0: `"), "{why}");
        assert!(
            why.contains('`') && why.contains(&dir.path().join("check-failure-cpu-big.json").display().to_string()),
            "{why}"
        );
        let doc: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.path().join("check-failure-cpu-big.json")).unwrap()).unwrap();
        let w = &doc["worlds"][0];
        assert_eq!(w["world"], 4);
        assert_eq!(w["first_difference"]["trial"], 0);
        assert_eq!(w["reference"]["weights"].as_array().unwrap().len(), batch.grids.weights_per_world());
        assert!(w["other"]["state"]["arm_on[2]"].is_number() && w["reference"]["state"]["held"].is_u64(), "{w}");
        assert!(w["reference"]["state"] != w["other"]["state"], "the two states written differ");
    }

    /// The GPU big check at a reduced size (300 worlds in chunks of 64): every boundary world
    /// matches its CPU run alone; and the GPU stepper follows the CPU's step for step (a
    /// stepper a step off, or a block begun wrong, would differ at once).
    #[test]
    fn gpu_big_check_at_a_reduced_size_and_the_gpu_steps_with_the_cpu() {
        if !crate::testing::adapter_or_skip("gpu_big_check_at_a_reduced_size_and_the_gpu_steps_with_the_cpu") {
            return;
        }
        let device = GpuDevice::new().unwrap();
        let kernel = gpu::kernel_for_adapter(&device.info);
        let batch = varied_worlds(300).unwrap();
        let per_world = batch.grids.weights_per_world() as u64 * 4;
        let r = big_on(&device, kernel, &batch, Some(64 * per_world)).unwrap();
        eprintln!("{}", r.line());
        assert!(r.passed() && r.what.contains("300 worlds in 5 chunks of 64"), "{}", r.line());
        assert_eq!(r.comparison.replay.as_ref().map(|p| p.worlds.len()), None);

        let small = varied_worlds(4).unwrap();
        let start = (plain(&small).unwrap().states().unwrap(), plain(&small).unwrap().weights().unwrap());
        let blocks = [BlockSpec { train_target: 2, test_trials: 1 }];
        let replay = Replay::all(&small, &start, &blocks);
        let on_gpu = |g: &Grids, p: Params, s: &WorldState, w: &[f32]| -> Result<Box<dyn Stepper>> {
            Ok(Box::new(GpuStepper::new(&device, kernel, g, p, s, w)?))
        };
        for k in [1, 3] {
            let l = locate(&replay, k, &CpuStepper::make, &on_gpu).unwrap();
            assert!(l.first.is_none(), "{}", l.line());
            assert_eq!(l.states[0].trial, 3, "the replay ran the whole block");
        }
    }
}
