//! Instructions per world-step of each stage of the CPU step (`model::profile`, docs/cpu.md),
//! counted by callgrind on a short fixed run, held under the ceilings of
//! `tests/data/stage_counts.txt`: a change that makes a stage cost more instructions fails
//! here, as the GPU kernels' compiler statistics do in tests/kernels.rs.
//!
//! Built only with the `profile` feature, which gives each stage a function callgrind can
//! name: `cargo test --release --features profile --test stage_counts` (.ci/run runs it).
//! Instruction counts repeat exactly from run to run, on a loaded machine as on an idle one;
//! the fixed run takes about two seconds under callgrind.
//!
//! Without its harness: `main` is either the check, or, with `CUMULEARN_STAGE_RUN` set, the
//! fixed run that the check starts under callgrind.

use cumulearn::backend::cpu::CpuBackend;
use cumulearn::backend::Backend;
use cumulearn::commands::bench::bench_batch;
use cumulearn::model::profile::STAGES;
use cumulearn::model::simd::Isa;
use cumulearn::records::BlockSpec;
use std::path::Path;
use std::process::Command;

/// Set to a file for the fixed run's world-steps; its value names the instruction set.
const RUN: &str = "CUMULEARN_STAGE_RUN";
const CEILINGS: &str = "tests/data/stage_counts.txt";
/// Counted instruction sets: the portable build's (in a profiling build the AVX copies call
/// their intrinsics out of line, `model::profile`).
const COUNTED: [Isa; 1] = [Isa::Portable];

fn main() {
    if let Ok(out) = std::env::var(RUN) {
        let isa = std::env::var("CUMULEARN_STAGE_ISA").expect("the check names the instruction set");
        let steps = fixed_run(Isa::named(&isa).expect("an instruction set the machine has"));
        std::fs::write(out, steps.to_string()).expect("the world-steps file");
        return;
    }
    check();
}

/// Three worlds (the paper's three conditions), 60 training trials and 10 test trials each,
/// on one thread: about 9,000 world-steps. Returns how many.
fn fixed_run(isa: Isa) -> u64 {
    let batch = bench_batch(3).expect("paper config");
    let mut b = CpuBackend::with_isa(batch.grids, batch.params(), isa);
    let m = b.run_block(BlockSpec { train_target: 60, test_trials: 10 }).expect("block");
    m.iter().map(|m| m.train_steps as u64 + m.test_steps as u64).sum()
}

/// Instructions per world-step of each stage (`STAGES`) under callgrind.
fn count(isa: Isa) -> [f64; STAGES.len()] {
    let dir = tempfile::tempdir().expect("temp dir");
    let (out, steps_file) = (dir.path().join("callgrind.out"), dir.path().join("steps"));
    let exe = std::env::current_exe().expect("this test's path");
    let status = Command::new("valgrind")
        .args(["--tool=callgrind", "--quiet"])
        .arg(format!("--callgrind-out-file={}", out.display()))
        .arg(&exe)
        .env(RUN, &steps_file)
        .env("CUMULEARN_STAGE_ISA", isa.name())
        .env("RAYON_NUM_THREADS", "1")
        .status()
        .unwrap_or_else(|e| panic!("valgrind did not start ({e}): install it (`apt-get install valgrind`, .ci/run)"));
    assert!(status.success(), "{}: the fixed run under callgrind failed ({status})", isa.name());
    let steps: f64 = std::fs::read_to_string(&steps_file).expect("world-steps").trim().parse().expect("a count");
    let text = std::fs::read_to_string(&out).expect("callgrind's output");
    inclusive(&text).map(|x| x as f64 / steps)
}

/// Each stage function's inclusive instructions (every instantiation of it) in callgrind's
/// output: the cost lines of its blocks, its own and its calls' (`act`'s include the `draws`
/// marked inside it; no stage calls itself).
/// Format: `fn=(id) name` opens a function's block (`fn=(id)` again later, names compressed);
/// a cost line is a position and the count, a `calls=` line's next one the call's inclusive cost.
fn inclusive(text: &str) -> [u64; STAGES.len()] {
    let mut names = std::collections::HashMap::new();
    let mut name = |spec: &str| -> String {
        let spec = spec.trim();
        match spec.strip_prefix('(').and_then(|r| r.split_once(')')) {
            Some((id, rest)) if !rest.trim().is_empty() => {
                names.insert(id.to_string(), rest.trim().to_string());
                rest.trim().to_string()
            }
            Some((id, _)) => names.get(id).cloned().unwrap_or_default(),
            None => spec.to_string(),
        }
    };
    let mut ir = [0; STAGES.len()];
    let mut stage = None;
    for line in text.lines() {
        if let Some(spec) = line.strip_prefix("fn=") {
            let f = name(spec);
            stage = f.rsplit_once("model::profile::").and_then(|(_, s)| {
                let s: String = s.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
                STAGES.iter().position(|x| *x == s)
            });
        } else if let Some(spec) = line.strip_prefix("cfn=") {
            name(spec);
        } else if line.starts_with(|c: char| c.is_ascii_digit() || "+-*".contains(c)) {
            if let (Some(i), Some(cost)) = (stage, line.split_whitespace().last().and_then(|c| c.parse::<u64>().ok())) {
                ir[i] += cost;
            }
        }
    }
    ir
}

/// `isa stage ceiling` lines, `#` comments.
fn ceilings(text: &str) -> Vec<(String, String, f64)> {
    text.lines()
        .map(|l| l.split('#').next().unwrap_or("").trim())
        .filter(|l| !l.is_empty())
        .map(|l| {
            let w: Vec<&str> = l.split_whitespace().collect();
            assert_eq!(w.len(), 3, "{CEILINGS}: `{l}` is not `isa stage ceiling`");
            (w[0].to_string(), w[1].to_string(), w[2].parse().unwrap_or_else(|e| panic!("{CEILINGS}: `{l}`: {e}")))
        })
        .collect()
}

fn check() {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(CEILINGS)).expect(CEILINGS);
    let limits = ceilings(&text);
    let mut failures = Vec::new();
    for isa in COUNTED.into_iter().filter(|i| i.available()) {
        let ir = count(isa);
        println!("{}: instructions per world-step", isa.name());
        for (i, stage) in STAGES.iter().enumerate() {
            let ceiling = limits.iter().find(|(a, s, _)| a == isa.name() && s == stage).map(|l| l.2);
            println!("  {stage:<10} {:>9.1}   ceiling {}", ir[i], ceiling.map_or("none".into(), |c| format!("{c:.0}")));
            match ceiling {
                None => failures.push(format!("{}/{stage}: no ceiling in {CEILINGS}", isa.name())),
                Some(_) if ir[i] <= 0.0 => {
                    failures.push(format!("{}/{stage}: callgrind counted nothing (inlined away?)", isa.name()))
                }
                Some(c) if ir[i] > c => failures.push(format!(
                    "{}/{stage}: {:.1} instructions per world-step, over its ceiling {c:.0} in {CEILINGS}; \
                     make it cheaper, or raise the ceiling in the same commit and say why",
                    isa.name(),
                    ir[i]
                )),
                Some(_) => {}
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    println!("stage counts: under their ceilings");
}
