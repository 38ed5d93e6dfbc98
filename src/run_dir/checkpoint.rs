//! A run's `checkpoint.bin`: everything needed to continue it bit for bit after a crash, a
//! kill or a `--until` stop — the resolved config, every world's state and weights at the end
//! of a block, the performance series so far (the summary needs them unrounded), and how much
//! of curves.csv they account for.
//!
//! Format (little-endian; native `WorldState` layout, shared by both backends): the magic
//! `CUMULCK5`, then sections, each a u64 byte length and its bytes — config (UTF-8), the
//! backends that ran it (UTF-8, for people), the same as data (a JSON list of `BackendId`,
//! the last the one `resume` continues on), header
//! (curves bytes u64, wall seconds f64, worlds u64, blocks u64), block trials (u32 each),
//! performance (f64, world-major; NaN after a world stopped), divergence (u32 per world,
//! u32::MAX for none), the rung a world stopped at under successive halving (likewise), states,
//! weights (f32) — then an FNV-1a 64 checksum of all
//! that precedes it. A `CUMULCK4` file (before halving) is read too, no world stopped, and a
//! `CUMULCK3` file (before the backend identity), its identity taken from the name that
//! version wrote. Written to a temporary file and renamed, so a crash while writing leaves
//! the previous checkpoint whole.

use super::backend_id::{BackendId, GpuKernel};
use crate::error::{Error, Result, RunDirError};
use crate::model::simd::Isa;
use crate::records::WorldState;
use std::fs;
use std::io::Write;
use std::path::Path;

const MAGIC: &[u8; 8] = b"CUMULCK5";
/// The format before the halving section, still read.
const MAGIC_UNHALVED: &[u8; 8] = b"CUMULCK4";
/// The format before the backend identity section, still read.
const MAGIC_NAMED: &[u8; 8] = b"CUMULCK3";
/// Older formats: before the backend and divergence sections (1), and before `WorldState`
/// held the learning-progress averages (2).
const OLD_MAGICS: [&[u8; 8]; 2] = [b"CUMULCK1", b"CUMULCK2"];

#[derive(Clone, Debug, PartialEq)]
pub struct Checkpoint {
    /// The resolved config of the run (as in its config.toml).
    pub config: String,
    /// The backends that ran it (`Backend::name`), joined by ", then " when a resume changed it.
    pub backend: String,
    /// The same as data (`Backend::id`), in order: the last ran the last block, and `resume`
    /// continues on its kind.
    pub backend_ids: Vec<BackendId>,
    /// Bytes of curves.csv written when the checkpoint was taken.
    pub curves_bytes: u64,
    /// Wall seconds of training so far.
    pub wall_seconds: f64,
    /// Training trials at the end of each test block so far.
    pub block_trials: Vec<u32>,
    /// Per world, performance (%) in each of those blocks.
    pub perf: Vec<Vec<f64>>,
    /// Per world, the training trials at the first test block that found it non-finite
    /// (`train`; `None`: all finite so far).
    pub diverged: Vec<Option<u32>>,
    /// Per world, the rung of successive halving at which it stopped training (`None`: it
    /// trains on); its performance series ends there.
    pub stopped: Vec<Option<u32>>,
    pub states: Vec<WorldState>,
    pub weights: Vec<f32>,
}

/// One world as a test block left it: the last block's, from a checkpoint, or an earlier
/// one's, from snapshots.bin.
#[derive(Clone, Debug)]
pub struct SavedWorld {
    /// Training trials before the block.
    pub trials: u32,
    pub state: WorldState,
    pub weights: Vec<f32>,
}

const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

fn fnv1a_from(hash: u64, bytes: &[u8]) -> u64 {
    bytes.iter().fold(hash, |h, &b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
}

pub(crate) fn fnv1a(bytes: &[u8]) -> u64 {
    fnv1a_from(FNV_OFFSET, bytes)
}

/// A writer that keeps the FNV-1a hash of everything written through it.
struct Hashing<'a, W: Write> {
    inner: &'a mut W,
    hash: u64,
}

impl<W: Write> Write for Hashing<'_, W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.hash = fnv1a_from(self.hash, &buf[..n]);
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

impl Checkpoint {
    /// Training trials done.
    pub fn trials(&self) -> u32 {
        self.block_trials.last().copied().unwrap_or(0)
    }

    /// World `world` as the last block left it (a world stopped by halving: its rung's), of
    /// `n` weights per world.
    pub fn world(&self, world: usize, n: usize) -> SavedWorld {
        SavedWorld {
            trials: self.stopped.get(world).copied().flatten().unwrap_or(self.trials()),
            state: self.states[world],
            weights: self.weights[world * n..(world + 1) * n].to_vec(),
        }
    }

    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::new();
        self.write_to(&mut out).expect("writing to memory");
        out
    }

    /// Streams the checkpoint into `w`, hashing as it goes: no copy of the weights is made
    /// (at 65,536 worlds they are 7 GB).
    pub fn write_to(&self, w: &mut impl Write) -> std::io::Result<()> {
        let mut h = Hashing { inner: w, hash: FNV_OFFSET };
        h.write_all(MAGIC)?;
        // A section: its byte length, then its items' little-endian bytes.
        fn section<W: Write, const K: usize>(
            h: &mut Hashing<W>,
            items: impl ExactSizeIterator<Item = [u8; K]>,
        ) -> std::io::Result<()> {
            h.write_all(&((items.len() * K) as u64).to_le_bytes())?;
            let mut buf = Vec::with_capacity(K * 4096);
            for item in items {
                buf.extend_from_slice(&item);
                if buf.len() >= K * 4096 {
                    h.write_all(&buf)?;
                    buf.clear();
                }
            }
            h.write_all(&buf)
        }
        section(&mut h, self.config.bytes().map(|b| [b]))?;
        section(&mut h, self.backend.bytes().map(|b| [b]))?;
        let id = serde_json::to_string(&self.backend_ids).expect("a backend identity serializes");
        section(&mut h, id.bytes().map(|b| [b]))?;
        let header = [
            self.curves_bytes.to_le_bytes(),
            self.wall_seconds.to_le_bytes(),
            (self.perf.len() as u64).to_le_bytes(),
            (self.block_trials.len() as u64).to_le_bytes(),
        ];
        section(&mut h, header.into_iter())?;
        section(&mut h, self.block_trials.iter().map(|t| t.to_le_bytes()))?;
        // A rectangle: a stopped world's series padded with NaN.
        let blocks = self.block_trials.len();
        let perf: Vec<[u8; 8]> = self
            .perf
            .iter()
            .flat_map(|p| p.iter().copied().chain(std::iter::repeat(f64::NAN)).take(blocks))
            .map(|p| p.to_le_bytes())
            .collect();
        section(&mut h, perf.into_iter())?;
        section(&mut h, self.diverged.iter().map(|d| d.unwrap_or(u32::MAX).to_le_bytes()))?;
        section(&mut h, self.stopped.iter().map(|d| d.unwrap_or(u32::MAX).to_le_bytes()))?;
        section(&mut h, bytemuck::cast_slice::<WorldState, u8>(&self.states).iter().map(|&b| [b]))?;
        section(&mut h, self.weights.iter().map(|w| w.to_le_bytes()))?;
        let sum = h.hash;
        h.inner.write_all(&sum.to_le_bytes())
    }

    /// Parses a checkpoint; `Err(message)` says what is wrong with the bytes.
    pub fn from_bytes(bytes: &[u8]) -> std::result::Result<Checkpoint, String> {
        if bytes.len() >= 8 && OLD_MAGICS.iter().any(|m| &bytes[..8] == *m) {
            return Err(
                "written by an older cumulearn, whose checkpoints this one cannot read; rerun the experiment".into()
            );
        }
        let named = bytes.len() >= 8 && &bytes[..8] == MAGIC_NAMED;
        let unhalved = named || (bytes.len() >= 8 && &bytes[..8] == MAGIC_UNHALVED);
        if bytes.len() < 16 || (&bytes[..8] != MAGIC && !unhalved) {
            return Err("not a cumulearn checkpoint (bad magic)".into());
        }
        let (body, sum) = bytes.split_at(bytes.len() - 8);
        if fnv1a(body) != u64::from_le_bytes(sum.try_into().unwrap()) {
            return Err("checksum mismatch: the file is truncated or corrupt".into());
        }
        let mut rest = &body[8..];
        let mut section = |what: &str| -> std::result::Result<&[u8], String> {
            let len = rest
                .get(..8)
                .map(|b| u64::from_le_bytes(b.try_into().unwrap()))
                .ok_or(format!("ends before the {what}"))?;
            let end = usize::try_from(len)
                .ok()
                .and_then(|l| l.checked_add(8))
                .filter(|&e| e <= rest.len())
                .ok_or(format!("ends inside the {what}"))?;
            let bytes = &rest[8..end];
            rest = &rest[end..];
            Ok(bytes)
        };
        let text = |b: &[u8], what: &str| String::from_utf8(b.to_vec()).map_err(|_| format!("the {what} is not UTF-8"));
        let config = text(section("config")?, "config")?;
        let backend = text(section("backend")?, "backend name")?;
        let backend_ids: Vec<BackendId> = if named {
            backend
                .split(", then ")
                .map(|name| id_of_name(name).ok_or(format!("backend `{name}` is not one this version knows")))
                .collect::<std::result::Result<_, _>>()?
        } else {
            let ids = text(section("backend identity")?, "backend identity")?;
            serde_json::from_str(&ids).map_err(|e| format!("backend identity {ids}: {e}"))?
        };
        if backend_ids.is_empty() {
            return Err("names no backend that ran it".into());
        }
        let header = section("header")?;
        if header.len() != 32 {
            return Err(format!("header of {} bytes, expected 32", header.len()));
        }
        let word = |i: usize| u64::from_le_bytes(header[8 * i..8 * i + 8].try_into().unwrap());
        let (curves_bytes, wall_seconds, worlds, blocks) =
            (word(0), f64::from_bits(word(1)), word(2) as usize, word(3) as usize);
        let block_trials: Vec<u32> =
            section("block trials")?.chunks_exact(4).map(|b| u32::from_le_bytes(b.try_into().unwrap())).collect();
        let flat: Vec<f64> =
            section("performance")?.chunks_exact(8).map(|b| f64::from_le_bytes(b.try_into().unwrap())).collect();
        let trials_or_none = |b: &[u8]| Some(u32::from_le_bytes(b.try_into().unwrap())).filter(|&t| t != u32::MAX);
        let diverged: Vec<Option<u32>> = section("divergence")?.chunks_exact(4).map(trials_or_none).collect();
        let stopped: Vec<Option<u32>> = if unhalved {
            vec![None; worlds]
        } else {
            section("halving")?.chunks_exact(4).map(trials_or_none).collect()
        };
        let state_bytes = section("states")?;
        let weights: Vec<f32> =
            section("weights")?.chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().unwrap())).collect();
        if !rest.is_empty() {
            return Err(format!("{} bytes after the last section", rest.len()));
        }
        let state_size = std::mem::size_of::<WorldState>();
        if block_trials.len() != blocks
            || flat.len() != worlds * blocks
            || diverged.len() != worlds
            || stopped.len() != worlds
            || state_bytes.len() != worlds * state_size
        {
            return Err(format!("sections disagree: {worlds} worlds and {blocks} blocks, but {} block trials, {} performance values, {} state bytes", block_trials.len(), flat.len(), state_bytes.len()));
        }
        let states = bytemuck::pod_collect_to_vec(state_bytes);
        // A stopped world's series ends at its first NaN.
        let series = |c: &[f64]| c.iter().copied().take_while(|p| !p.is_nan()).collect::<Vec<f64>>();
        let perf = if blocks == 0 { vec![Vec::new(); worlds] } else { flat.chunks(blocks).map(series).collect() };
        Ok(Checkpoint {
            config,
            backend,
            backend_ids,
            curves_bytes,
            wall_seconds,
            block_trials,
            perf,
            diverged,
            stopped,
            states,
            weights,
        })
    }

    /// Writes the checkpoint at `path` atomically (`atomic::write_with`: its temporary is
    /// `path` with `.tmp` added).
    pub(super) fn write(&self, path: &Path) -> Result<()> {
        super::atomic::write_with(path, |mut w| self.write_to(&mut w)).map(|_| ())
    }

    /// Reads and checks the checkpoint at `path`.
    pub(super) fn read(path: &Path) -> Result<Checkpoint> {
        let bytes = fs::read(path).map_err(|source| Error::Read { path: path.to_path_buf(), source })?;
        Checkpoint::from_bytes(&bytes)
            .map_err(|message| RunDirError::Checkpoint { path: path.to_path_buf(), message }.into())
    }
}

/// The training trials of the checkpoint in `path` from its first sections alone, without
/// reading (or checking the checksum of) its states and weights, which at 65,536 worlds are
/// 7 GB: where an unfinished run stopped. `None` where there is no checkpoint.
pub fn trials_in(path: &Path) -> Result<Option<u32>> {
    use std::io::{Read, Seek, SeekFrom};
    let mut file = match fs::File::open(path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(source) => return Err(Error::Read { path: path.to_path_buf(), source }),
    };
    let bad = |message: String| Error::from(RunDirError::Checkpoint { path: path.to_path_buf(), message });
    let io = |e: std::io::Error| bad(format!("ends early: {e}"));
    let mut magic = [0u8; 8];
    file.read_exact(&mut magic).map_err(io)?;
    if OLD_MAGICS.contains(&&magic) {
        return Err(bad(
            "written by an older cumulearn, whose checkpoints this one cannot read; rerun the experiment".into()
        ));
    }
    let skipped = match &magic {
        m if m == MAGIC || m == MAGIC_UNHALVED => 4,
        m if m == MAGIC_NAMED => 3,
        _ => return Err(bad("not a cumulearn checkpoint (bad magic)".into())),
    };
    let len = |file: &mut fs::File| -> Result<u64> {
        let mut b = [0u8; 8];
        file.read_exact(&mut b).map_err(io)?;
        Ok(u64::from_le_bytes(b))
    };
    // config, backend names, (backend identity,) header: then the block trials.
    for _ in 0..skipped {
        let n = i64::try_from(len(&mut file)?).map_err(|_| bad("a section's length is past the end".into()))?;
        file.seek(SeekFrom::Current(n)).map_err(io)?;
    }
    let blocks = len(&mut file)?;
    if blocks % 4 != 0 {
        return Err(bad(format!("block trials of {blocks} bytes, not whole u32s")));
    }
    if blocks == 0 {
        return Ok(Some(0));
    }
    file.seek(SeekFrom::Current(blocks as i64 - 4)).map_err(io)?;
    let mut last = [0u8; 4];
    file.read_exact(&mut last).map_err(io)?;
    Ok(Some(u32::from_le_bytes(last)))
}

/// The identity of a backend from the name a `CUMULCK3` checkpoint recorded (`Backend::name`
/// as it was then): `cpu (T threads)`, `cpu ISA (T threads)` or `gpu (ADAPTER, API, K kernel)`.
fn id_of_name(name: &str) -> Option<BackendId> {
    if let Some(rest) = name.strip_prefix("cpu") {
        let isa = rest.trim_start().split(' ').next().and_then(|w| Isa::ALL.into_iter().find(|i| i.name() == w));
        return Some(BackendId::Cpu { isa });
    }
    let inner = name.strip_prefix("gpu (")?.strip_suffix(" kernel)")?;
    // The adapter's name may hold commas (llvmpipe's does): the API and kernel are the last two.
    let mut parts = inner.rsplitn(3, ", ");
    let kernel = parts.next()?;
    let api = parts.next()?.to_string();
    let adapter = parts.next()?.to_string();
    let kernel = [GpuKernel::Invocation, GpuKernel::Workgroup].into_iter().find(|k| k.name() == kernel)?;
    Some(BackendId::Gpu { adapter, api, kernel })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Checkpoint {
        let mut s: WorldState = bytemuck::Zeroable::zeroed();
        s.trial = 7;
        s.food = [0.25, -1.5];
        Checkpoint {
            config: "[run]\ntrials = 1000\n".into(),
            backend: "cpu avx2 (2 threads)".into(),
            backend_ids: vec![BackendId::Cpu { isa: Some(Isa::Avx2) }],
            curves_bytes: 1234,
            wall_seconds: 5.5,
            block_trials: vec![500, 1000],
            perf: vec![vec![0.0, 12.5], vec![50.0, 100.0], vec![1.0, 2.0]],
            diverged: vec![None, Some(1000), None],
            stopped: vec![None; 3],
            states: vec![s, bytemuck::Zeroable::zeroed(), s],
            weights: vec![0.5, -0.25, 3.0e-7],
        }
    }

    /// `c` (no world stopped) in the format before halving: CUMULCK4, without its section.
    fn as_unhalved(c: &Checkpoint) -> Vec<u8> {
        let bytes = c.to_bytes();
        let tail = 8 + std::mem::size_of_val(&c.states[..]) + 8 + 4 * c.weights.len() + 8;
        let halving = 8 + 4 * c.states.len();
        let mut old = MAGIC_UNHALVED.to_vec();
        old.extend_from_slice(&bytes[8..bytes.len() - tail - halving]);
        old.extend_from_slice(&bytes[bytes.len() - tail..bytes.len() - 8]);
        old.extend_from_slice(&fnv1a(&old).to_le_bytes());
        old
    }

    /// `c` in the format before the backend identity: CUMULCK3, without that section either.
    fn as_named(c: &Checkpoint) -> Vec<u8> {
        let bytes = as_unhalved(c);
        let name_end = 8 + 8 + c.config.len() + 8 + c.backend.len();
        let id_len = u64::from_le_bytes(bytes[name_end..name_end + 8].try_into().unwrap()) as usize;
        let mut old = MAGIC_NAMED.to_vec();
        old.extend_from_slice(&bytes[8..name_end]);
        old.extend_from_slice(&bytes[name_end + 8 + id_len..bytes.len() - 8]);
        old.extend_from_slice(&fnv1a(&old).to_le_bytes());
        old
    }

    #[test]
    fn the_format_before_the_backend_identity_is_read_with_its_backends_from_the_names() {
        let c = sample();
        assert_eq!(Checkpoint::from_bytes(&as_named(&c)).unwrap(), c);
        let gpu =
            |adapter: &str, api: &str, kernel| BackendId::Gpu { adapter: adapter.into(), api: api.into(), kernel };
        let llvmpipe = "llvmpipe (LLVM 15.0.7, 256 bits)";
        let resumed = Checkpoint {
            backend: format!("cpu (2 threads), then gpu ({llvmpipe}, Vulkan, invocation kernel)"),
            backend_ids: vec![BackendId::Cpu { isa: None }, gpu(llvmpipe, "Vulkan", GpuKernel::Invocation)],
            ..c.clone()
        };
        assert_eq!(Checkpoint::from_bytes(&as_named(&resumed)).unwrap(), resumed);
        assert_eq!(id_of_name("cpu avx512 (16 threads)"), Some(BackendId::Cpu { isa: Some(Isa::Avx512) }));
        assert_eq!(
            id_of_name("gpu (NVIDIA H100, Vulkan, workgroup kernel)"),
            Some(gpu("NVIDIA H100", "Vulkan", GpuKernel::Workgroup))
        );
        let unknown = Checkpoint { backend: "tpu (one)".into(), ..c };
        assert!(Checkpoint::from_bytes(&as_named(&unknown)).unwrap_err().contains("`tpu (one)`"));
    }

    #[test]
    fn a_stopped_world_keeps_its_shorter_series_and_the_format_before_halving_reads() {
        let c = sample();
        assert_eq!(Checkpoint::from_bytes(&as_unhalved(&c)).unwrap(), c);
        // World 1 stopped at the first rung (500 trials): its series ends there.
        let halved = Checkpoint {
            stopped: vec![None, Some(500), None],
            perf: vec![vec![0.0, 12.5], vec![50.0], vec![1.0, 2.0]],
            ..c
        };
        assert_eq!(Checkpoint::from_bytes(&halved.to_bytes()).unwrap(), halved);
    }

    #[test]
    fn the_committed_fig3_checkpoint_loads() {
        // The committed checkpoint `render results/fig3` replays on a fresh clone.
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("results/fig3");
        let c = crate::run_dir::RunDir::read(&dir).checkpoint().unwrap();
        assert_eq!(c.backend_ids, vec![BackendId::Cpu { isa: Some(Isa::Avx2) }]);
        assert!(c.trials() > 0 && !c.states.is_empty());
    }

    #[test]
    fn round_trips_and_rejects_damage() {
        let c = sample();
        let bytes = c.to_bytes();
        assert_eq!(Checkpoint::from_bytes(&bytes).unwrap(), c);
        assert_eq!(c.trials(), 1000);
        let mut flipped = bytes.clone();
        flipped[40] ^= 1;
        assert!(Checkpoint::from_bytes(&flipped).unwrap_err().contains("checksum"));
        assert!(Checkpoint::from_bytes(&bytes[..bytes.len() - 100]).unwrap_err().contains("checksum"));
        assert!(Checkpoint::from_bytes(b"curves.csv, not a checkpoint").unwrap_err().contains("magic"));
        assert!(Checkpoint::from_bytes(b"CUMULCK1 and the old sections").unwrap_err().contains("older cumulearn"));
        assert!(Checkpoint::from_bytes(b"CUMULCK2 and the old states").unwrap_err().contains("older cumulearn"));
        // Consistent checksums over inconsistent sections: a length past the end, a tail.
        let resum = |mut b: Vec<u8>| {
            let n = b.len();
            let sum = fnv1a(&b[..n - 8]);
            b[n - 8..].copy_from_slice(&sum.to_le_bytes());
            b
        };
        let mut long = bytes.clone();
        long[8..16].copy_from_slice(&u64::MAX.to_le_bytes());
        assert!(Checkpoint::from_bytes(&resum(long)).unwrap_err().contains("ends inside the config"));
        let mut tail = bytes[..bytes.len() - 8].to_vec();
        tail.extend([0u8; 3 + 8]);
        assert!(Checkpoint::from_bytes(&resum(tail)).unwrap_err().contains("3 bytes after the last section"));
    }

    #[test]
    fn the_trials_read_from_the_first_sections_are_the_whole_checkpoints() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("checkpoint.bin");
        assert_eq!(trials_in(&path).unwrap(), None);
        let c = sample();
        for (bytes, trials) in [(c.to_bytes(), 1000), (as_unhalved(&c), 1000), (as_named(&c), 1000)] {
            fs::write(&path, bytes).unwrap();
            assert_eq!(trials_in(&path).unwrap(), Some(trials));
        }
        let none = Checkpoint { block_trials: vec![], perf: vec![vec![]; 3], ..c };
        fs::write(&path, none.to_bytes()).unwrap();
        assert_eq!(trials_in(&path).unwrap(), Some(0));
        fs::write(&path, b"curves.csv, not a checkpoint").unwrap();
        assert!(trials_in(&path).unwrap_err().to_string().contains("bad magic"));
        fs::write(&path, &none.to_bytes()[..20]).unwrap();
        assert!(trials_in(&path).unwrap_err().to_string().contains("ends early"));
    }

    #[test]
    fn save_replaces_atomically() {
        let dir = tempfile::tempdir().unwrap();
        let mut c = sample();
        let run = crate::run_dir::RunDir::open(dir.path()).unwrap();
        run.write_checkpoint(&c).unwrap();
        c.wall_seconds = 9.0;
        run.write_checkpoint(&c).unwrap();
        assert_eq!(run.checkpoint().unwrap(), c);
        assert!(!dir.path().join("checkpoint.bin.tmp").exists());
        let err = crate::run_dir::RunDir::read(&dir.path().join("missing")).checkpoint().unwrap_err().to_string();
        assert!(err.contains("checkpoint.bin"), "{err}");
    }
}
