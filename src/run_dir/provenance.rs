//! provenance.json: what made a run, so that a committed run names the code and the config it
//! came from. Each session that wrote the run (`train`, then every `resume`) adds an entry:
//! the build (commit, whether the tree differed from it, version, profile; from `build.rs`),
//! the config as given (its path, the SHA-256 of its bytes, header included, and the `--set`
//! overrides) and as resolved (the SHA-256 of the config.toml the session wrote), and the
//! machine (CPU model, instruction sets, threads, the backend with its adapter). `merge` keeps
//! every input's provenance beside its own entry.
//!
//! A pre-registration is then checkable: the config hash given equals the hash of the config
//! file at the recorded commit (`git show COMMIT:PATH | sha256sum`), and that commit precedes
//! the one that adds the results (tests/suite/provenance.rs does both for results/).

use super::atomic;
use super::dir::RunDir;
use crate::error::{Error, Result, RunDirError};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The file's name in a run directory.
pub const PROVENANCE: &str = "provenance.json";

/// What the binary was built from (`build.rs`).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Build {
    /// The commit HEAD named at build time, or "unknown" (no git, not a checkout).
    pub commit: String,
    /// Whether tracked files differed from that commit at build time; `None`: unknown.
    pub dirty: Option<bool>,
    /// The package's version (Cargo.toml).
    pub version: String,
    /// Cargo's profile kind ("release" or "debug") and its optimisation level.
    pub profile: String,
    pub opt_level: String,
}

impl Build {
    /// This binary's.
    pub fn this() -> Build {
        Build {
            commit: env!("CUMULEARN_COMMIT").to_string(),
            dirty: match env!("CUMULEARN_DIRTY") {
                "true" => Some(true),
                "false" => Some(false),
                _ => None,
            },
            version: env!("CARGO_PKG_VERSION").to_string(),
            profile: env!("CUMULEARN_PROFILE").to_string(),
            opt_level: env!("CUMULEARN_OPT_LEVEL").to_string(),
        }
    }
}

/// The config file as given on the command line (`--config`, or `reproduce`'s embedded one).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Given {
    /// Its path as given (`reproduce NAME`: `configs/NAME.toml`, relative to the repository).
    pub path: String,
    /// SHA-256 of its bytes, comments and all, in hex.
    pub sha256: String,
    /// The `--set KEY=VALUE` (and `--trials`, `--seeds`, `--condition`) overrides over it.
    pub overrides: Vec<String>,
}

impl Given {
    pub fn new(path: &str, text: &str, overrides: &[String]) -> Given {
        Given { path: path.to_string(), sha256: sha256_hex(text.as_bytes()), overrides: overrides.to_vec() }
    }

    /// The file at `path`, read (a config that cannot be read has already failed to load).
    pub fn of_file(path: &Path, overrides: &[String]) -> Result<Given> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Read { path: path.to_path_buf(), source })?;
        Ok(Given::new(&path.display().to_string(), &text, overrides))
    }
}

/// Where a session ran.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Machine {
    /// /proc/cpuinfo's model name, or "unknown".
    pub cpu: String,
    /// The target architecture and the step's instruction sets the CPU has (`model::simd`).
    pub arch: String,
    pub isa: Vec<String>,
    /// The worker threads of the CPU backend (`--threads`).
    pub threads: usize,
    /// The backend as it names itself: its instruction set, or its adapter, API and kernel.
    pub backend: String,
}

impl Machine {
    pub fn this(backend: String) -> Machine {
        let cpu = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|t| {
                t.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split_once(':'))
                    .map(|(_, v)| v.trim().to_string())
            })
            .unwrap_or_else(|| "unknown".to_string());
        let isa =
            crate::model::simd::Isa::ALL.into_iter().filter(|i| i.available()).map(|i| i.name().to_string()).collect();
        Machine { cpu, arch: std::env::consts::ARCH.to_string(), isa, threads: rayon::current_num_threads(), backend }
    }
}

/// One session that wrote the run.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Session {
    /// "train" (train, sweep, reproduce), "resume" or "merge".
    pub role: String,
    /// The training trials the run had when the session started.
    pub from_trials: u32,
    pub build: Build,
    /// The config as given; `None` for a resume (its config is the checkpoint's), a merge,
    /// or a run of the paper's defaults with no file.
    pub given: Option<Given>,
    /// SHA-256 of the config.toml the session wrote (the resolved config), in hex.
    pub resolved_sha256: Option<String>,
    pub machine: Machine,
}

/// A merged run's input and what its provenance said (`None`: it had none).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Input {
    pub dir: String,
    pub provenance: Option<Provenance>,
}

/// The whole file.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Provenance {
    pub sessions: Vec<Session>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub inputs: Vec<Input>,
}

impl Provenance {
    /// The run's provenance.json; `None` where it has none (every run made before it existed).
    pub fn load(dir: &Path) -> Result<Option<Provenance>> {
        let path = dir.join(PROVENANCE);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(source) => return Err(Error::Read { path, source }),
        };
        serde_json::from_str(&text)
            .map(Some)
            .map_err(|e| RunDirError::Parse { path, format: "provenance record", message: e.to_string() }.into())
    }

    pub fn save(&self, run: &RunDir) -> Result<()> {
        let text = serde_json::to_string_pretty(self).expect("provenance serializes");
        atomic::write(&run.file(PROVENANCE), format!("{text}\n").as_bytes())
    }

    /// Every session of this run and, recursively, of the runs merged into it.
    pub fn all_sessions(&self) -> Vec<&Session> {
        let mut v: Vec<&Session> = self.sessions.iter().collect();
        for i in &self.inputs {
            if let Some(p) = &i.provenance {
                v.extend(p.all_sessions());
            }
        }
        v
    }
}

/// Records this session in `run`'s provenance.json: a new file for a `train` (whatever an
/// earlier run under `--force` left), one entry more for a `resume` or a merge.
pub fn record(run: &RunDir, session: Session, inputs: Vec<Input>) -> Result<()> {
    let mut p = if session.role == "resume" {
        Provenance::load(run.path())?.unwrap_or_default()
    } else {
        Provenance::default()
    };
    p.sessions.push(session);
    p.inputs = if inputs.is_empty() { p.inputs } else { inputs };
    p.save(run)
}

/// A session of this binary on this machine.
pub fn session(role: &str, from_trials: u32, given: Option<Given>, resolved: Option<&str>, backend: String) -> Session {
    Session {
        role: role.to_string(),
        from_trials,
        build: Build::this(),
        given,
        resolved_sha256: resolved.map(|t| sha256_hex(t.as_bytes())),
        machine: Machine::this(backend),
    }
}

/// A merge's record: its own session and each input's provenance.
pub fn record_merge(run: &RunDir, inputs: &[&Path], resolved: Option<&str>, backend: String) -> Result<()> {
    let inputs = inputs
        .iter()
        .map(|d| Ok(Input { dir: d.display().to_string(), provenance: Provenance::load(d)? }))
        .collect::<Result<Vec<_>>>()?;
    record(run, session("merge", 0, None, resolved, backend), inputs)
}

impl std::fmt::Display for Provenance {
    /// One line per session (and per merged input's session, indented).
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        fn sessions(f: &mut std::fmt::Formatter<'_>, p: &Provenance, indent: &str) -> std::fmt::Result {
            for s in &p.sessions {
                let b = &s.build;
                let dirty = match b.dirty {
                    Some(true) => ", tree dirty",
                    Some(false) => "",
                    None => ", tree state unknown",
                };
                let given = match &s.given {
                    Some(g) if g.overrides.is_empty() => format!("; config {} sha256 {}", g.path, &g.sha256),
                    Some(g) => format!("; config {} sha256 {} with {}", g.path, &g.sha256, g.overrides.join(" ")),
                    None => String::new(),
                };
                let resolved = s.resolved_sha256.as_ref().map(|h| format!("; resolved sha256 {h}")).unwrap_or_default();
                let m = &s.machine;
                writeln!(
                    f,
                    "{indent}{} from {} trials: cumulearn {} ({} opt {}) at {}{dirty}{given}{resolved}; {} ({}: {}), {} threads, {}",
                    s.role,
                    s.from_trials,
                    b.version,
                    b.profile,
                    b.opt_level,
                    b.commit,
                    m.cpu,
                    m.arch,
                    m.isa.join(" "),
                    m.threads,
                    m.backend
                )?;
            }
            for i in &p.inputs {
                match &i.provenance {
                    Some(q) => {
                        writeln!(f, "{indent}input {}:", i.dir)?;
                        sessions(f, q, &format!("{indent}  "))?;
                    }
                    None => writeln!(f, "{indent}input {}: no provenance.json", i.dir)?,
                }
            }
            Ok(())
        }
        sessions(f, self, "")
    }
}

/// SHA-256 (FIPS 180-4) of `data`, in lower-case hex: the hash `sha256sum` prints, so a
/// recorded config hash can be checked with the shell alone.
pub fn sha256_hex(data: &[u8]) -> String {
    const K: [u32; 64] = [
        0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4, 0xab1c5ed5, 0xd807aa98,
        0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe, 0x9bdc06a7, 0xc19bf174, 0xe49b69c1, 0xefbe4786,
        0x0fc19dc6, 0x240ca1cc, 0x2de92c6f, 0x4a7484aa, 0x5cb0a9dc, 0x76f988da, 0x983e5152, 0xa831c66d, 0xb00327c8,
        0xbf597fc7, 0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967, 0x27b70a85, 0x2e1b2138, 0x4d2c6dfc, 0x53380d13,
        0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85, 0xa2bfe8a1, 0xa81a664b, 0xc24b8b70, 0xc76c51a3, 0xd192e819,
        0xd6990624, 0xf40e3585, 0x106aa070, 0x19a4c116, 0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a,
        0x5b9cca4f, 0x682e6ff3, 0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7,
        0xc67178f2,
    ];
    let mut h: [u32; 8] =
        [0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a, 0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19];
    // The message, a 1 bit, zeros to 56 mod 64 bytes, and its length in bits (big-endian).
    let mut msg = data.to_vec();
    msg.push(0x80);
    while msg.len() % 64 != 56 {
        msg.push(0);
    }
    msg.extend_from_slice(&((data.len() as u64).wrapping_mul(8)).to_be_bytes());
    for block in msg.chunks_exact(64) {
        let mut w = [0u32; 64];
        for (i, c) in block.chunks_exact(4).enumerate() {
            w[i] = u32::from_be_bytes([c[0], c[1], c[2], c[3]]);
        }
        for i in 16..64 {
            let s0 = w[i - 15].rotate_right(7) ^ w[i - 15].rotate_right(18) ^ (w[i - 15] >> 3);
            let s1 = w[i - 2].rotate_right(17) ^ w[i - 2].rotate_right(19) ^ (w[i - 2] >> 10);
            w[i] = w[i - 16].wrapping_add(s0).wrapping_add(w[i - 7]).wrapping_add(s1);
        }
        let mut v = h;
        for i in 0..64 {
            let [a, b, c, d, e, f, g, hh] = v;
            let s1 = e.rotate_right(6) ^ e.rotate_right(11) ^ e.rotate_right(25);
            let ch = (e & f) ^ (!e & g);
            let t1 = hh.wrapping_add(s1).wrapping_add(ch).wrapping_add(K[i]).wrapping_add(w[i]);
            let s0 = a.rotate_right(2) ^ a.rotate_right(13) ^ a.rotate_right(22);
            let maj = (a & b) ^ (a & c) ^ (b & c);
            let t2 = s0.wrapping_add(maj);
            v = [t1.wrapping_add(t2), a, b, c, d.wrapping_add(t1), e, f, g];
        }
        for (x, y) in h.iter_mut().zip(v) {
            *x = x.wrapping_add(y);
        }
    }
    h.iter().map(|x| format!("{x:08x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sha256_known_answers() {
        // FIPS 180-4's examples (NIST's "SHA256.pdf"): "", "abc", and the two-block message.
        assert_eq!(sha256_hex(b""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
        assert_eq!(sha256_hex(b"abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
        assert_eq!(
            sha256_hex(b"abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1"
        );
        // A million 'a's (FIPS 180-2, appendix B.3): many blocks.
        assert_eq!(
            sha256_hex(&vec![b'a'; 1_000_000]),
            "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0"
        );
    }

    #[test]
    fn a_train_writes_one_session_and_a_resume_appends_one() {
        let dir = tempfile::tempdir().unwrap();
        let run = RunDir::create(dir.path(), false).unwrap();
        assert_eq!(Provenance::load(dir.path()).unwrap(), None);
        let given = Given::new("configs/x.toml", "# header\n[run]\nseeds = 2\n", &["--set learning.Re=5".into()]);
        record(&run, session("train", 0, Some(given.clone()), Some("resolved"), "cpu portable".into()), vec![])
            .unwrap();
        record(&run, session("resume", 1000, None, Some("resolved2"), "cpu avx2".into()), vec![]).unwrap();
        let p = Provenance::load(dir.path()).unwrap().unwrap();
        assert_eq!(p.sessions.len(), 2);
        assert_eq!(p.sessions[0].given, Some(given));
        assert_eq!(p.sessions[0].resolved_sha256.as_deref(), Some(sha256_hex(b"resolved").as_str()));
        assert_eq!((p.sessions[1].role.as_str(), p.sessions[1].from_trials), ("resume", 1000));
        assert_eq!(p.sessions[0].build, Build::this());
        assert!(p.sessions[0].machine.threads >= 1 && p.sessions[0].machine.isa.contains(&"portable".to_string()));
        // A new train replaces the file.
        record(&run, session("train", 0, None, None, "cpu".into()), vec![]).unwrap();
        assert_eq!(Provenance::load(dir.path()).unwrap().unwrap().sessions.len(), 1);
        let text = p.to_string();
        assert!(
            text.contains("train from 0 trials")
                && text.contains("configs/x.toml")
                && text.contains("--set learning.Re=5"),
            "{text}"
        );
        std::fs::write(dir.path().join(PROVENANCE), "{").unwrap();
        let e = Provenance::load(dir.path()).unwrap_err().to_string();
        assert!(e.contains(PROVENANCE) && e.contains("provenance record"), "{e}");
    }

    #[test]
    fn a_merge_keeps_each_inputs_record() {
        let root = tempfile::tempdir().unwrap();
        let (a, b, out) = (root.path().join("a"), root.path().join("b"), root.path().join("m"));
        let run_a = RunDir::create(&a, false).unwrap();
        std::fs::create_dir(&b).unwrap();
        record(&run_a, session("train", 0, None, Some("x"), "cpu".into()), vec![]).unwrap();
        let merged = RunDir::create(&out, false).unwrap();
        record_merge(&merged, &[&a, &b], None, "cpu".into()).unwrap();
        let p = Provenance::load(&out).unwrap().unwrap();
        assert_eq!(p.sessions[0].role, "merge");
        assert_eq!(p.inputs.len(), 2);
        assert_eq!(p.inputs[0].provenance, Provenance::load(&a).unwrap());
        assert_eq!(p.inputs[1].provenance, None);
        assert_eq!(p.all_sessions().len(), 2, "the merge's and a's train");
        assert!(p.to_string().contains("no provenance.json"), "{p}");
    }
}
