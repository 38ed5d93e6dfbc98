//! Shards: the K-th of N parts of a batch's worlds, so that one batch can run as N jobs (a
//! Slurm array, a loop over machines, a Kubernetes Indexed Job) and be merged back into the
//! run it would have been at once.
//!
//! The assignment is fixed and documented (docs/cluster.md): the batch's worlds in their one
//! order (conditions × sweep points × seeds, `Batch::from_config`) are numbered from 0, and
//! world `i` belongs to shard `i mod N`. Neighbouring worlds differ in seed, sweep point or
//! condition, so every shard gets about the same mix, and so about the same work. A world
//! keeps its number in its shard's curves.csv and summary.json; a world's results do not
//! depend on the batch it runs in, so the merged shards equal the one batch byte for byte.
//!
//! A shard's run directory records which part it is in `shard.toml` (`run_dir::shard`, where
//! the type is declared, below the batch that assigns it).

pub use crate::run_dir::shard::Shard;

/// The environment variable that names a Slurm array task (`--shard slurm/N`).
pub const SLURM_TASK: &str = "SLURM_ARRAY_TASK_ID";

impl Shard {
    /// The whole batch as one shard.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Parses `K/N`, or `slurm/N` with K from `$SLURM_ARRAY_TASK_ID` (`--shard`'s value, which
    /// clap parses with this); `Err` says what is wrong with it.
    pub fn parse(text: &str) -> std::result::Result<Shard, String> {
        Shard::parse_with(text, |name| std::env::var(name).ok())
    }

    /// As `parse`, reading the environment through `env` (for tests).
    pub fn parse_with(text: &str, env: impl Fn(&str) -> Option<String>) -> std::result::Result<Shard, String> {
        let bad = |why: String| why;
        let (k, n) = text.split_once('/').ok_or_else(|| bad("expected K/N (e.g. 0/4) or slurm/N".into()))?;
        let count: u32 = n
            .trim()
            .parse()
            .ok()
            .filter(|&n| n >= 1)
            .ok_or_else(|| bad(format!("N = `{n}` is not a whole number of at least 1")))?;
        let index: u32 = if k.trim() == "slurm" {
            let v = env(SLURM_TASK).ok_or_else(|| {
                bad(format!("${SLURM_TASK} is not set (slurm/N is for a Slurm array job; elsewhere give K/N)"))
            })?;
            v.trim().parse().map_err(|_| bad(format!("${SLURM_TASK} = `{v}` is not a whole number")))?
        } else {
            k.trim().parse().map_err(|_| bad(format!("K = `{k}` is not a whole number")))?
        };
        if index >= count {
            return Err(bad(format!("K = {index} is not below N = {count} (shards are numbered 0 to N-1)")));
        }
        Ok(Shard { index, count })
    }

    /// Whether world `i` of the whole batch (in its fixed order) belongs to this shard.
    pub fn holds(&self, world: usize) -> bool {
        world % self.count as usize == self.index as usize
    }

    /// How many of a batch of `worlds` this shard holds.
    pub fn len(&self, worlds: u64) -> u64 {
        let (n, k) = (self.count as u64, self.index as u64);
        worlds / n + u64::from(worlds % n > k)
    }

    pub fn is_whole(&self) -> bool {
        self.count == 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_k_of_n_and_slurm() {
        let none = |_: &str| None;
        assert_eq!(Shard::parse_with("2/5", none).unwrap(), Shard { index: 2, count: 5 });
        let task = |name: &str| (name == SLURM_TASK).then(|| "3".to_string());
        assert_eq!(Shard::parse_with("slurm/4", task).unwrap(), Shard { index: 3, count: 4 });
        for (bad, says) in [
            ("5/5", "not below N = 5"),
            ("1/0", "at least 1"),
            ("x/2", "K = `x`"),
            ("3", "expected K/N"),
            ("slurm/2", "SLURM_ARRAY_TASK_ID is not set"),
        ] {
            let e = Shard::parse_with(bad, none).unwrap_err().to_string();
            assert!(e.contains(says), "{bad}: {e}");
        }
        assert!(Shard::parse_with("slurm/3", task).unwrap_err().to_string().contains("K = 3 is not below N = 3"));
    }

    #[test]
    fn shards_partition_the_batch_evenly() {
        for worlds in [1usize, 7, 12, 30] {
            for n in 1..=8u32 {
                let shards: Vec<Shard> = (0..n).map(|index| Shard { index, count: n }).collect();
                for i in 0..worlds {
                    assert_eq!(shards.iter().filter(|s| s.holds(i)).count(), 1);
                }
                let lens: Vec<u64> = shards.iter().map(|s| s.len(worlds as u64)).collect();
                assert_eq!(lens.iter().sum::<u64>(), worlds as u64);
                assert!(lens.iter().max().unwrap() - lens.iter().min().unwrap() <= 1, "{lens:?}");
                for s in &shards {
                    assert_eq!(s.len(worlds as u64), (0..worlds).filter(|&i| s.holds(i)).count() as u64);
                }
            }
        }
    }
}
