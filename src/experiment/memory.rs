//! The memory a batch needs against what the machine has, checked before any work starts (and
//! before the run directory is touched), so that a batch too large for the machine is refused
//! with the largest one that fits rather than aborting in an allocation hours in.

use crate::error::{Error, Result};
use crate::experiment::batch::{Batch, World};
use crate::experiment::config::Config;
use crate::experiment::shard::Shard;
use crate::records::{BlockMetrics, Params, WorldState};
use crate::run_dir::metrics::BlockRow;

/// Host bytes one world of `config`'s batch takes while it trains: its world record and
/// parameters, its state and weights in the backend, in the checkpoint kept between saves and
/// in the copy read back for the next one (three of each), its block metrics and its
/// performance series; a resume also holds the checkpoint file it read.
pub fn per_world(config: &Config, resume: bool) -> u64 {
    per_world_of(&config.grids, &config.run, resume)
}

/// `per_world` from a batch's grids and protocol.
pub fn per_world_of(grids: &crate::records::Grids, run: &crate::experiment::config::RunConfig, resume: bool) -> u64 {
    let weights = grids.weights_per_world() as u64 * 4;
    let state = std::mem::size_of::<WorldState>() as u64;
    let copies = if resume { 4 } else { 3 };
    let blocks = run.trials.div_ceil(run.test_every) as u64;
    (std::mem::size_of::<World>() + std::mem::size_of::<Params>()) as u64
        + copies * (weights + state)
        + (std::mem::size_of::<BlockMetrics>() + std::mem::size_of::<BlockRow>()) as u64
        + blocks * 8
}

/// Memory this process may still take: the kernel's MemAvailable, less where a cgroup limit
/// (v2 `memory.max`, v1 `memory.limit_in_bytes`) leaves less; `None` where neither is known.
pub fn available() -> Option<(u64, &'static str)> {
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok();
    let mem = meminfo.as_deref().and_then(|m| {
        let line = m.lines().find(|l| l.starts_with("MemAvailable:"))?;
        line.split_whitespace().nth(1)?.parse::<u64>().ok().map(|kb| (kb * 1024, "MemAvailable"))
    });
    let cgroup = cgroup_room().map(|b| (b, "the cgroup's memory limit"));
    match (mem, cgroup) {
        (Some(m), Some(c)) => Some(if c.0 < m.0 { c } else { m }),
        (m, c) => m.or(c),
    }
}

/// The room left under this process's cgroup memory limit, if one is set.
fn cgroup_room() -> Option<u64> {
    let own = std::fs::read_to_string("/proc/self/cgroup").ok()?;
    let read = |path: String| std::fs::read_to_string(path).ok().and_then(|s| s.trim().parse::<u64>().ok());
    for line in own.lines() {
        let mut parts = line.splitn(3, ':');
        let (_, controllers, path) = (parts.next()?, parts.next()?, parts.next()?);
        let room = if controllers.is_empty() {
            let dir = format!("/sys/fs/cgroup{path}");
            // "max" (no limit) does not parse.
            read(format!("{dir}/memory.max"))
                .map(|max| max.saturating_sub(read(format!("{dir}/memory.current")).unwrap_or(0)))
        } else if controllers.split(',').any(|c| c == "memory") {
            let dir = format!("/sys/fs/cgroup/memory{path}");
            // v1 writes "no limit" as a number near 2^63.
            read(format!("{dir}/memory.limit_in_bytes"))
                .filter(|&l| l < 1 << 62)
                .map(|l| l.saturating_sub(read(format!("{dir}/memory.usage_in_bytes")).unwrap_or(0)))
        } else {
            None
        };
        if room.is_some() {
            return room;
        }
    }
    None
}

/// A world's records without its weights: the world and its parameters twice (a batch and a
/// backend's copy), its state and its block metrics.
pub fn records_per_world() -> u64 {
    2 * (std::mem::size_of::<World>() + std::mem::size_of::<Params>()) as u64
        + std::mem::size_of::<WorldState>() as u64
        + std::mem::size_of::<BlockMetrics>() as u64
}

/// Host bytes one world of a benchmark batch takes in one setup: its world record and
/// parameters (twice: the batch and the backend's copy), state and block metrics, and its
/// weights four times (the backend's or the upload's, the read-backs a block may make).
pub fn bench_per_world(grids: &crate::records::Grids) -> u64 {
    records_per_world() + 4 * grids.weights_per_world() as u64 * 4
}

/// The batch sizes of `bench --worlds` that fit the memory `have` when `setups` backends of
/// each size live at once, and a sentence for each that does not (its need, what is
/// available, the largest size that fits). Nothing is allocated here.
pub fn bench_sizes(
    worlds: &[usize],
    setups: usize,
    per_world: u64,
    have: Option<(u64, &str)>,
) -> (Vec<usize>, Vec<String>) {
    let Some((have, source)) = have else { return (worlds.to_vec(), Vec::new()) };
    let setups = setups.max(1);
    // Every setup's backend of a size lives at once: a world costs that many times its bytes.
    let per = per_world.saturating_mul(setups as u64);
    let note = format!(" and setup, {setups} setup{} at once", if setups == 1 { "" } else { "s" });
    let (ok, too_big): (Vec<usize>, Vec<usize>) = worlds.iter().partition(|&&n| (n as u64).saturating_mul(per) <= have);
    let refused = too_big
        .into_iter()
        .map(|n| {
            let need = (n as u64).saturating_mul(per);
            format!("--worlds {}: {}", group(n as u64), shortfall(need, per_world, &note, have, source, have / per))
        })
        .collect();
    (ok, refused)
}

/// Refuses `worlds` worlds of `per_world` host bytes each where they need more than the
/// machine has; `what` names the option or check that asked for them.
pub fn refuse_over(what: &str, worlds: u64, per_world: u64) -> Result<()> {
    let Some((have, source)) = available() else { return Ok(()) };
    let need = worlds.saturating_mul(per_world);
    if need <= have {
        return Ok(());
    }
    let message = format!(
        "{what}: {} worlds {}",
        group(worlds),
        shortfall(need, per_world, "", have, source, have / per_world.max(1))
    );
    Err(Error::Memory { need, available: have, message })
}

/// Refuses `need` host bytes where the machine has less; `what` names what asked for them.
pub fn refuse_bytes(what: &str, need: u64) -> Result<()> {
    refuse_bytes_with(what, need, "")
}

/// `refuse_bytes`, the refusal ending with `fit`: what would fit.
pub fn refuse_bytes_with(what: &str, need: u64, fit: &str) -> Result<()> {
    let Some((have, source)) = available() else { return Ok(()) };
    if need <= have {
        return Ok(());
    }
    let message = format!(
        "{what}: needs {} bytes ({}), but {} bytes are available ({}, {source}){}{fit}",
        group(need),
        gigabytes(need),
        group(have),
        gigabytes(have),
        if fit.is_empty() { "" } else { ": " }
    );
    Err(Error::Memory { need, available: have, message })
}

/// Refuses `shard` of `config`'s batch where it needs more than the machine has.
pub fn check(config: &Config, shard: Shard, resume: bool) -> Result<()> {
    let Some((have, source)) = available() else { return Ok(()) };
    verdict(Batch::count(config), shard, per_world(config, resume), have, source)
}

fn verdict(batch: u64, shard: Shard, per_world: u64, have: u64, source: &str) -> Result<()> {
    let worlds = shard.len(batch);
    let need = worlds.saturating_mul(per_world);
    if need <= have {
        return Ok(());
    }
    let fit = have / per_world;
    let what =
        if shard.is_whole() { String::new() } else { format!(" (shard {shard} of a batch of {})", group(batch)) };
    let suggestion = if fit == 0 {
        "not even one world fits: free memory or use a larger machine".to_string()
    } else {
        let n = batch.div_ceil(fit);
        format!("split it into shards that fit, e.g. `--shard K/{n}` for K = 0 to {} (docs/cluster.md; `cumulearn slurm submit --shards {n}` on a Slurm cluster)", n - 1)
    };
    let short = shortfall(need, per_world, ": weights, states, checkpoint copies", have, source, fit);
    Err(Error::Memory {
        need,
        available: have,
        message: format!("the batch of {} worlds{what} {short}: {suggestion}", group(worlds)),
    })
}

/// What a shortfall is, in one sentence's middle: "needs N bytes (G GB; P per world...),
/// but H bytes are available (G GB, SOURCE); at most F worlds fit".
fn shortfall(need: u64, per_world: u64, per: &str, have: u64, source: &str, fit: u64) -> String {
    format!(
        "needs {} bytes ({}; {} per world{per}), but {} bytes are available ({}, {source}); at most {} worlds fit",
        group(need),
        gigabytes(need),
        group(per_world),
        group(have),
        gigabytes(have),
        group(fit)
    )
}

/// Bytes in GB (10^9), for a reader.
fn gigabytes(bytes: u64) -> String {
    format!("{:.1} GB", bytes as f64 / 1e9)
}

fn group(n: u64) -> String {
    crate::text::with_commas(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bench_sizes_keep_what_fits_all_setups_at_once_and_size_the_rest() {
        let (ok, refused) = bench_sizes(&[100, 1000, 250], 2, 1000, Some((500_000, "test")));
        assert_eq!(ok, vec![100, 250], "250 worlds x 2 setups x 1,000 bytes fit 500,000");
        assert_eq!(refused.len(), 1);
        let e = &refused[0];
        assert!(e.starts_with("--worlds 1,000: needs 2,000,000 bytes"), "{e}");
        assert!(e.contains("2 setups at once") && e.contains("500,000 bytes are available"), "{e}");
        assert!(e.ends_with("at most 250 worlds fit"), "{e}");
        // Where the memory is not known, nothing is refused.
        // A request of a million terabytes is refused by name on any machine that says what
        // it has (Linux's MemAvailable).
        assert!(available().is_some(), "/proc/meminfo gives MemAvailable");
        let e = refuse_over("check --big", 1 << 30, 1 << 30).unwrap_err().to_string();
        assert!(e.starts_with("check --big: 1,073,741,824 worlds need") && e.contains("worlds fit"), "{e}");
        assert_eq!(bench_sizes(&[1 << 30], 1, 1000, None), (vec![1 << 30], Vec::new()));
    }

    #[test]
    fn a_batch_that_fits_passes_and_one_that_does_not_is_sized() {
        assert!(verdict(100, Shard::WHOLE, 1000, 100_000, "test").is_ok());
        let e = verdict(1000, Shard::WHOLE, 1000, 250_500, "MemAvailable").unwrap_err().to_string();
        assert!(e.contains("batch of 1,000 worlds needs 1,000,000 bytes"), "{e}");
        assert!(e.contains("250,500 bytes are available (0.0 GB, MemAvailable)"), "{e}");
        assert!(e.contains("at most 250 worlds fit") && e.contains("--shard K/4") && e.contains("K = 0 to 3"), "{e}");
        // A shard is judged by its own worlds.
        assert!(verdict(1000, Shard { index: 0, count: 4 }, 1000, 250_500, "test").is_ok());
        let e = verdict(1000, Shard { index: 0, count: 2 }, 1000, 250_500, "test").unwrap_err().to_string();
        assert!(e.contains("500 worlds (shard 0/2 of a batch of 1,000)"), "{e}");
        let e = verdict(10, Shard::WHOLE, 1000, 10, "test").unwrap_err().to_string();
        assert!(e.contains("not even one world fits"), "{e}");
    }

    #[test]
    fn the_paper_world_is_mostly_weights() {
        let c = Config::paper();
        let w = per_world(&c, false);
        assert!(w > 3 * 4 * c.grids.weights_per_world() as u64 && w < 4 * 4 * c.grids.weights_per_world() as u64);
        assert!(per_world(&c, true) > w);
        assert!(available().is_some(), "Linux reports MemAvailable");
    }
}
