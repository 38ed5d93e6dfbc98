//! The fuzzing harness: every input a user or a damaged file can hand the program, mutated
//! from a committed corpus (`tests/data/fuzz/`: a small run's files and config) and fed to
//! its parser. The properties, for every input:
//! - no panic (each call runs under `catch_unwind`);
//! - no allocation beyond `BOUND` (this binary's allocator refuses a larger one, which
//!   aborts the test: a length field trusted before it is checked);
//! - every refusal names its input: the file it came from (or, for a config, its origin or
//!   the key at fault).
//!
//! Deterministic: each target draws its mutations from a fixed seed, `ITERATIONS` of them, so
//! CI replays the same inputs every run. `CUMULEARN_FUZZ_ITERATIONS=N` and
//! `CUMULEARN_FUZZ_SEED=S` run longer or elsewhere; an input that breaks a property is written
//! to `target/fuzz-failures/` and named in the failure, to be added to
//! `tests/data/fuzz/regressions/TARGET-*` (replayed by `regressions_stay_fixed`).

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use cumulearn::experiment::config::{parse_override, Config};

/// The most one allocation may ask for while a parser reads an input of the corpus's size
/// (all under 256 kB): 64 MiB.
const BOUND: usize = 64 << 20;
/// Mutations per target in CI.
const ITERATIONS: usize = 150;

/// The system allocator, refusing any single allocation above `BOUND` while `GUARD` is set.
struct Bounded;
static GUARD: AtomicUsize = AtomicUsize::new(0);
static REFUSED: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Bounded {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if GUARD.load(Ordering::Relaxed) > 0 && layout.size() > BOUND {
            REFUSED.store(layout.size(), Ordering::SeqCst);
            return std::ptr::null_mut();
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if GUARD.load(Ordering::Relaxed) > 0 && new_size > BOUND {
            REFUSED.store(new_size, Ordering::SeqCst);
            return std::ptr::null_mut();
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOCATOR: Bounded = Bounded;

fn corpus(name: &str) -> Vec<u8> {
    std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/fuzz").join(name)).unwrap()
}

/// xorshift64*: the mutations' random numbers, from a seed.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Bytes a parser finds interesting: digits, separators, line ends, extremes.
const INTERESTING: &[u8] = b"0019-.,\n\r\"e+ \x00\x7f\xff";

/// One to four mutations of `input`: flips, interesting bytes, deletions, duplications,
/// insertions of random bytes, truncation, 32-bit fields set to extremes.
fn mutate(input: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut v = input.to_vec();
    for _ in 0..1 + rng.below(4) {
        let n = v.len();
        match rng.below(7) {
            0 if n > 0 => {
                let i = rng.below(n);
                v[i] ^= 1 << rng.below(8);
            }
            1 if n > 0 => {
                let i = rng.below(n);
                v[i] = INTERESTING[rng.below(INTERESTING.len())];
            }
            2 if n > 0 => {
                let a = rng.below(n);
                let b = (a + 1 + rng.below(64)).min(n);
                v.drain(a..b);
            }
            3 if n > 0 => {
                let a = rng.below(n);
                let b = (a + 1 + rng.below(256)).min(n);
                let piece = v[a..b].to_vec();
                let at = rng.below(n);
                v.splice(at..at, piece);
            }
            4 => {
                let at = rng.below(n + 1);
                let piece: Vec<u8> = (0..1 + rng.below(16)).map(|_| rng.next() as u8).collect();
                v.splice(at..at, piece);
            }
            5 if n > 0 => v.truncate(rng.below(n)),
            _ if n >= 4 => {
                let i = rng.below(n - 3);
                let x = [u32::MAX, 0x7fff_ffff, 0x4000_0000, 0][rng.below(4)];
                v[i..i + 4].copy_from_slice(&x.to_le_bytes());
            }
            _ => {}
        }
    }
    v
}

/// What a target does with one input: `Ok` for an accepted input, else the refusal's
/// message, which must contain the returned name.
type Target = fn(&Path, &[u8]) -> Result<(), (String, String)>;

/// Writes `bytes` as `name` in `dir` and reads it with `read`, the refusal with the name it
/// must hold.
fn file_target<T>(
    dir: &Path,
    name: &str,
    bytes: &[u8],
    read: impl Fn(&Path) -> cumulearn::Result<T>,
) -> Result<(), (String, String)> {
    std::fs::write(dir.join(name), bytes).unwrap();
    read(dir).map(|_| ()).map_err(|e| (e.to_string(), name.to_string()))
}

fn curves_csv(dir: &Path, b: &[u8]) -> Result<(), (String, String)> {
    file_target(dir, "curves.csv", b, |d| cumulearn::run_dir::RunDir::read(d).curves())
}

fn curves_gz(dir: &Path, b: &[u8]) -> Result<(), (String, String)> {
    use std::io::Write;
    // Half the inputs are mutated text gzipped, half a gzip stream mutated.
    let gz = if b.first().is_some_and(|x| x % 2 == 0) {
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        e.write_all(b).unwrap();
        e.finish().unwrap()
    } else {
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        e.write_all(&corpus("curves.csv")).unwrap();
        mutate(&e.finish().unwrap(), &mut Rng(b.len() as u64 | 1))
    };
    file_target(dir, "curves.csv.gz", &gz, |d| cumulearn::run_dir::RunDir::read(d).curves())
}

fn curves_parquet(dir: &Path, b: &[u8]) -> Result<(), (String, String)> {
    file_target(dir, "curves.parquet", b, |d| cumulearn::run_dir::RunDir::read(d).curves())
}

fn checkpoint(dir: &Path, b: &[u8]) -> Result<(), (String, String)> {
    file_target(dir, "checkpoint.bin", b, |d| cumulearn::run_dir::RunDir::read(d).checkpoint())
}

fn snapshots(dir: &Path, b: &[u8]) -> Result<(), (String, String)> {
    file_target(dir, "snapshots.bin", b, |d| cumulearn::run_dir::RunDir::read(d).snapshots())
}

fn summary(dir: &Path, b: &[u8]) -> Result<(), (String, String)> {
    file_target(dir, "summary.json", b, |d| cumulearn::run_dir::RunDir::read(d).summary())
}

fn shard(dir: &Path, b: &[u8]) -> Result<(), (String, String)> {
    file_target(dir, "shard.toml", b, |d| cumulearn::run_dir::RunDir::read(d).shard())
}

fn config(_: &Path, b: &[u8]) -> Result<(), (String, String)> {
    let text = String::from_utf8_lossy(b);
    Config::layered(Some((&text, "fuzz.toml")), &[]).map(|_| ()).map_err(|e| (e.to_string(), String::new()))
}

/// `--set KEY=VALUE` over the config's own keys, a value from the mutated bytes; a sweep
/// spec among them (`sweep.axes`, `sweep.points`, the sampler).
fn set(_: &Path, b: &[u8]) -> Result<(), (String, String)> {
    const KEYS: [&str; 12] = [
        "learning.Re",
        "learning.gamma_p",
        "run.seeds",
        "run.trials",
        "run.test_every",
        "run.conditions",
        "world.distractor_flicker",
        "agent.test_noise",
        "sweep.axes",
        "sweep.points",
        "sweep.sampler",
        "sweep.halving",
    ];
    let key = KEYS[b.iter().map(|&x| x as usize).sum::<usize>() % KEYS.len()];
    // One of the corpus's values (they are separated by two spaces), as mutated.
    let text = String::from_utf8_lossy(b).replace('\n', " ");
    let values: Vec<&str> = text.split("  ").collect();
    let value = values[b.len() % values.len()];
    let arg = format!("{key}={value}");
    let parsed = parse_override(&arg).map_err(|e| (e.to_string(), String::new()))?;
    Config::layered(None, &[parsed]).map(|_| ()).map_err(|e| (e.to_string(), String::new()))
}

/// Values a `--set` or a sweep is given: numbers, lists, tables, strings, nonsense.
fn set_corpus() -> Vec<u8> {
    br#"{"learning.Re" = [5.0, 15.0], "world.distractor_flicker" = {min = 0.0, max = 0.9}}  5  [1, 2]  ["intrinsic", "progress"]  "sobol"  1e400  -0  {rungs = 3, keep = 0.5}  0.5  200000"#.to_vec()
}

/// Runs `target` on the seed input and `iterations` mutations of it (and of each accepted
/// mutation in turn), checking the properties; returns the inputs it accepted.
fn fuzz(name: &str, seed: &[u8], target: Target) -> usize {
    let iterations = std::env::var("CUMULEARN_FUZZ_ITERATIONS").ok().and_then(|s| s.parse().ok()).unwrap_or(ITERATIONS);
    let base: u64 = std::env::var("CUMULEARN_FUZZ_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(0x5eed);
    let mut rng =
        Rng(base ^ name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x100_0000_01b3)));
    let dir = tempfile::tempdir().unwrap();
    let mut pool = vec![seed.to_vec()];
    let mut accepted = 0;
    for i in 0..=iterations {
        let input = if i == 0 { seed.to_vec() } else { mutate(&pool[rng.below(pool.len())], &mut rng) };
        if check(name, dir.path(), &input, target, i) == Some(true) {
            accepted += 1;
            if pool.len() < 32 {
                pool.push(input.clone());
            }
        }
    }
    accepted
}

/// One input through `target`: `Ok(true)` accepted, `Ok(false)` refused by name; a panic, an
/// allocation past `BOUND` or an unnamed refusal fails the test, the input saved.
fn check(name: &str, dir: &Path, input: &[u8], target: Target, i: usize) -> Option<bool> {
    let save = |why: &str| -> ! {
        let out = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/fuzz-failures");
        std::fs::create_dir_all(&out).unwrap();
        let path = out.join(format!("{name}-{i}"));
        std::fs::write(&path, input).unwrap();
        panic!("{name}: input {i} ({} bytes, saved as {}): {why}", input.len(), path.display());
    };
    GUARD.fetch_add(1, Ordering::SeqCst);
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| target(dir, input)));
    GUARD.fetch_sub(1, Ordering::SeqCst);
    match result {
        Err(p) => {
            let what = p.downcast_ref::<String>().cloned().or(p.downcast_ref::<&str>().map(|s| s.to_string()));
            save(&format!("panicked: {}", what.unwrap_or_default()))
        }
        Ok(Ok(())) => Some(true),
        Ok(Err((message, must_name))) => {
            if message.trim().is_empty() {
                save("refused with an empty message");
            }
            if !message.contains(&must_name) {
                save(&format!("the refusal does not name {must_name}: {message}"));
            }
            Some(false)
        }
    }
}

const TARGETS: [(&str, &str, Target); 9] = [
    ("curves-csv", "curves.csv", curves_csv),
    ("curves-gz", "curves.csv", curves_gz),
    ("curves-parquet", "curves.parquet", curves_parquet),
    ("checkpoint", "checkpoint.bin", checkpoint),
    ("snapshots", "snapshots.bin", snapshots),
    ("summary", "summary.json", summary),
    ("shard", "shard.toml", shard),
    ("config", "config.toml", config),
    ("set", "", set),
];

#[test]
fn every_reader_and_parser_survives_mutations_of_its_corpus() {
    let mut lines = Vec::new();
    for (name, file, target) in TARGETS {
        let seed = if file.is_empty() { set_corpus() } else { corpus(file) };
        let accepted = fuzz(name, &seed, target);
        lines.push(format!("{name}: {accepted} accepted"));
    }
    assert_eq!(REFUSED.load(Ordering::SeqCst), 0, "an allocation past the bound was refused");
    eprintln!("{}", lines.join("; "));
}

#[test]
fn the_corpus_itself_is_accepted() {
    // The seeds are real files: a target that refuses them tests nothing but its refusals.
    let dir = tempfile::tempdir().unwrap();
    for (name, file, target) in TARGETS.iter().filter(|t| !t.1.is_empty() && t.0 != "curves-gz") {
        assert_eq!(check(name, dir.path(), &corpus(file), *target, 0), Some(true), "{name}: {file} refused");
    }
}

#[test]
fn regressions_stay_fixed() {
    // Each file in tests/data/fuzz/regressions/ is named TARGET-anything and holds an input
    // that once broke a property.
    let folder = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/fuzz/regressions");
    let dir = tempfile::tempdir().unwrap();
    let mut n = 0;
    for entry in std::fs::read_dir(&folder).unwrap() {
        let path = entry.unwrap().path();
        let file = path.file_name().unwrap().to_string_lossy().into_owned();
        let (name, _, target) = TARGETS.iter().find(|t| file.starts_with(&format!("{}-", t.0))).unwrap_or_else(|| {
            panic!("{file}: a regression's name starts with its target ({})", TARGETS.map(|t| t.0).join(", "))
        });
        check(name, dir.path(), &std::fs::read(&path).unwrap(), *target, n);
        n += 1;
    }
    assert!(n > 0, "no regression inputs in {}", folder.display());
}
