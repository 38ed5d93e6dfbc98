//! A run's `snapshots.bin`: chosen worlds' states and weights at earlier test blocks (`train
//! --snapshot-every`), so `render --from-block` can replay a world as it was then. The
//! checkpoint keeps only the latest block.
//!
//! Format (little-endian; native `WorldState` layout): the magic `CUMULSN1`; a header of six
//! u32 — snapshot interval and last snapshot (trials; u32::MAX: none), worlds, weights per
//! world, blocks, bytes per state —; the
//! worlds' batch indices (u32 each); then per block its training trials (u32), the worlds'
//! states, and each world's weights as runs — zeros (u32 count), then values (u32 count and
//! the f32s) — until the world's weights are full (most units of a grid are never visited, so
//! their weights stay exactly zero); then an FNV-1a 64 checksum of all that precedes it.
//! Rewritten whole (a temporary file, then a rename) at each snapshot: a crash keeps the last.

use super::checkpoint::{fnv1a, SavedWorld};
use super::names::SNAPSHOTS as FILE;
use crate::error::{Error, Result, RunDirError};
use crate::records::WorldState;
use std::path::Path;

const MAGIC: &[u8; 8] = b"CUMULSN1";

/// One snapshot: the chosen worlds after one test block.
#[derive(Clone, Debug, PartialEq)]
pub struct Block {
    /// Training trials before the block.
    pub trials: u32,
    /// One per chosen world, in the order of `Snapshots::worlds`.
    pub states: Vec<WorldState>,
    /// The chosen worlds' weights, concatenated in that order.
    pub weights: Vec<f32>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Snapshots {
    /// A snapshot at the first test block at or past every multiple of this many trials...
    pub every: u32,
    /// ...up to this many (`u32::MAX`: to the end).
    pub until: u32,
    /// Batch indices of the chosen worlds.
    pub worlds: Vec<u32>,
    pub weights_per_world: u32,
    pub blocks: Vec<Block>,
}

impl Snapshots {
    /// Snapshots of the worlds `worlds` (batch indices), none taken yet.
    pub fn new(worlds: Vec<u32>, weights_per_world: u32, every: u32, until: u32) -> Snapshots {
        Snapshots { every, until, worlds, weights_per_world, blocks: Vec::new() }
    }

    /// Whether the block that took the run from `before` to `after` trials is snapshotted.
    pub fn due(&self, before: u32, after: u32) -> bool {
        after <= self.until && after / self.every > before / self.every
    }

    /// Adds the chosen worlds of a whole batch's `states` and `weights` after `trials`.
    pub fn push(&mut self, trials: u32, states: &[WorldState], weights: &[f32]) {
        let n = self.weights_per_world as usize;
        let states = self.worlds.iter().map(|&i| states[i as usize]).collect();
        let weights =
            self.worlds.iter().flat_map(|&i| &weights[i as usize * n..(i as usize + 1) * n]).copied().collect();
        self.blocks.push(Block { trials, states, weights });
    }

    /// Drops the snapshots taken after `trials` (a resume goes back to its checkpoint).
    pub fn truncate(&mut self, trials: u32) {
        self.blocks.retain(|b| b.trials <= trials);
    }

    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = MAGIC.to_vec();
        let word = |out: &mut Vec<u8>, v: u32| out.extend_from_slice(&v.to_le_bytes());
        for v in [
            self.every,
            self.until,
            self.worlds.len() as u32,
            self.weights_per_world,
            self.blocks.len() as u32,
            std::mem::size_of::<WorldState>() as u32,
        ] {
            word(&mut out, v);
        }
        for &w in &self.worlds {
            word(&mut out, w);
        }
        for b in &self.blocks {
            word(&mut out, b.trials);
            out.extend_from_slice(bytemuck::cast_slice(&b.states));
            for w in b.weights.chunks(self.weights_per_world as usize) {
                write_runs(&mut out, w);
            }
        }
        let sum = fnv1a(&out);
        out.extend_from_slice(&sum.to_le_bytes());
        out
    }

    /// Parses a snapshots file; `Err(message)` says what is wrong with the bytes.
    pub fn from_bytes(bytes: &[u8]) -> std::result::Result<Snapshots, String> {
        if bytes.len() < 16 || &bytes[..8] != MAGIC {
            return Err("not a cumulearn snapshots file (bad magic)".into());
        }
        let (body, sum) = bytes.split_at(bytes.len() - 8);
        if fnv1a(body) != u64::from_le_bytes(sum.try_into().unwrap()) {
            return Err("checksum mismatch: the file is truncated or corrupt".into());
        }
        let mut r = Reader { rest: &body[8..] };
        let [every, until, worlds, n, blocks, state_size] = [(); 6].map(|()| r.word("header"));
        let (every, until, n, state_size) = (every?, until?, n? as usize, state_size? as usize);
        if state_size != std::mem::size_of::<WorldState>() {
            return Err(format!(
                "world states of {state_size} bytes, this cumulearn's are {}: written by another version",
                std::mem::size_of::<WorldState>()
            ));
        }
        let worlds: Vec<u32> = (0..worlds?).map(|_| r.word("world indices")).collect::<std::result::Result<_, _>>()?;
        let mut out = Snapshots { every, until, worlds, weights_per_world: n as u32, blocks: Vec::new() };
        for _ in 0..blocks? {
            let trials = r.word("block trials")?;
            let states = bytemuck::pod_collect_to_vec(r.take(out.worlds.len() * state_size, "states")?);
            let mut weights = Vec::with_capacity(out.worlds.len() * n);
            for _ in 0..out.worlds.len() {
                read_runs(&mut r, n, &mut weights)?;
            }
            out.blocks.push(Block { trials, states, weights });
        }
        if !r.rest.is_empty() {
            return Err(format!("{} bytes after the last block", r.rest.len()));
        }
        Ok(out)
    }

    /// Writes the snapshots at `path` atomically.
    pub(super) fn write(&self, path: &Path) -> Result<()> {
        super::atomic::write(path, &self.to_bytes())
    }

    /// Reads and checks the snapshots at `path`.
    pub(super) fn read(path: &Path) -> Result<Snapshots> {
        let bytes = std::fs::read(path).map_err(|source| Error::Read { path: path.to_path_buf(), source })?;
        Snapshots::from_bytes(&bytes).map_err(|message| {
            RunDirError::Parse { path: path.to_path_buf(), format: "snapshots file", message }.into()
        })
    }

    /// A request for what this file does not keep.
    fn refuse(&self, message: String) -> Error {
        RunDirError::Snapshots { path: FILE.into(), message }.into()
    }

    /// World `world` at the snapshot of `from` trials and every later one before `latest`.
    pub fn stages_from(&self, world: usize, from: u32, latest: u32) -> Result<Vec<SavedWorld>> {
        let Some(k) = self.worlds.iter().position(|&w| w as usize == world) else {
            return Err(self.refuse(format!(
                "world {world} has no snapshots; the run keeps those of worlds {:?} (train --snapshot-seeds)",
                self.worlds
            )));
        };
        if !self.blocks.iter().any(|b| b.trials == from) {
            let have: Vec<String> = self.blocks.iter().map(|b| b.trials.to_string()).collect();
            return Err(self.refuse(format!(
                "--from-block {from}: no snapshot after {from} training trials; the run has snapshots after {} trials (and the checkpoint after {latest})",
                if have.is_empty() { "no".to_string() } else { have.join(", ") }
            )));
        }
        let n = self.weights_per_world as usize;
        Ok(self
            .blocks
            .iter()
            .filter(|b| b.trials >= from && b.trials < latest)
            .map(|b| SavedWorld {
                trials: b.trials,
                state: b.states[k],
                weights: b.weights[k * n..(k + 1) * n].to_vec(),
            })
            .collect())
    }
}

/// Weights as alternating runs of zeros (by bits: -0.0 is kept as a value) and of values.
fn write_runs(out: &mut Vec<u8>, w: &[f32]) {
    let mut i = 0;
    while i < w.len() {
        let zeros = w[i..].iter().take_while(|x| x.to_bits() == 0).count();
        i += zeros;
        let values = w[i..].iter().take_while(|x| x.to_bits() != 0).count();
        out.extend_from_slice(&(zeros as u32).to_le_bytes());
        out.extend_from_slice(&(values as u32).to_le_bytes());
        for x in &w[i..i + values] {
            out.extend_from_slice(&x.to_le_bytes());
        }
        i += values;
    }
}

fn read_runs(r: &mut Reader, n: usize, into: &mut Vec<f32>) -> std::result::Result<(), String> {
    let end = into.len() + n;
    while into.len() < end {
        let zeros = r.word("weights")? as usize;
        let values = r.word("weights")? as usize;
        if into.len() + zeros + values > end {
            return Err("a world's weights run past its weights per world".into());
        }
        into.resize(into.len() + zeros, 0.0);
        into.extend(r.take(4 * values, "weights")?.chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().unwrap())));
    }
    Ok(())
}

struct Reader<'a> {
    rest: &'a [u8],
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, what: &str) -> std::result::Result<&'a [u8], String> {
        if self.rest.len() < n {
            return Err(format!("ends inside the {what}"));
        }
        let (a, b) = self.rest.split_at(n);
        self.rest = b;
        Ok(a)
    }

    fn word(&mut self, what: &str) -> std::result::Result<u32, String> {
        self.take(4, what).map(|b| u32::from_le_bytes(b.try_into().unwrap()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Snapshots {
        let mut s: WorldState = bytemuck::Zeroable::zeroed();
        s.trial = 550;
        let mut snaps =
            Snapshots { every: 500, until: u32::MAX, worlds: vec![0, 2], weights_per_world: 5, blocks: Vec::new() };
        let weights = [0.0, 1.5, 0.0, 0.0, -0.0, 9.0, 9.0, 9.0, 9.0, 9.0, 0.0, 0.0, 0.0, 0.0, 2.5];
        snaps.push(500, &[s, s, s], &weights);
        s.trial = 1100;
        snaps.push(1000, &[s, s, s], &[0.0; 15]);
        snaps
    }

    #[test]
    fn round_trips_sparse_weights_and_rejects_damage() {
        let snaps = sample();
        assert_eq!(snaps.blocks[0].weights, vec![0.0, 1.5, 0.0, 0.0, -0.0, 0.0, 0.0, 0.0, 0.0, 2.5]);
        let bytes = snaps.to_bytes();
        let back = Snapshots::from_bytes(&bytes).unwrap();
        assert_eq!(back, snaps);
        assert_eq!(back.blocks[0].weights[4].to_bits(), (-0.0f32).to_bits(), "-0.0 is kept bit for bit");
        let mut flipped = bytes.clone();
        flipped[30] ^= 1;
        assert!(Snapshots::from_bytes(&flipped).unwrap_err().contains("checksum"));
        assert!(Snapshots::from_bytes(b"CUMULCK2 a checkpoint, not snapshots").unwrap_err().contains("magic"));
    }

    #[test]
    fn due_at_each_multiple_and_truncated_on_resume() {
        let mut snaps = sample();
        snaps.every = 1000;
        assert!(!snaps.due(0, 500) && snaps.due(500, 1000) && !snaps.due(1000, 1500) && snaps.due(1800, 2300));
        snaps.until = 2000;
        assert!(snaps.due(1500, 2000) && !snaps.due(2800, 3300), "none past `until`");
        snaps.truncate(700);
        assert_eq!(snaps.blocks.len(), 1);
        let e = snaps.stages_from(1, 500, 2000).unwrap_err().to_string();
        assert!(e.contains("world 1 has no snapshots"), "{e}");
        let e = snaps.stages_from(2, 1000, 2000).unwrap_err().to_string();
        assert!(e.contains("--from-block 1000") && e.contains("after 500 trials"), "{e}");
        let stages = snaps.stages_from(2, 500, 2000).unwrap();
        assert_eq!(
            (stages.len(), stages[0].trials, stages[0].weights.clone()),
            (1, 500, vec![0.0, 0.0, 0.0, 0.0, 2.5])
        );
    }
}
