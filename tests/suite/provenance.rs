//! The committed runs' provenance.json against git: a run names the commit its binary was
//! built from and the hash of the config it was given, so a pre-registered config is
//! checkable. For every run in results/ that has the file (the runs made before it existed
//! have none), each training session's config as given must hash to the recorded value at
//! the recorded commit (`git show COMMIT:PATH`), that commit must come before the commit
//! that added the run's provenance.json, and the run's config.toml must be the resolved
//! config its last session recorded. The check itself is tested on a temporary repository,
//! where doctored records must fail it.

use cumulearn::run_dir::provenance::{session, sha256_hex, Given, Provenance, PROVENANCE};
use std::path::Path;
use std::process::Command;

fn git(repo: &Path, args: &[&str]) -> Result<String, String> {
    let out = Command::new("git").arg("-C").arg(repo).args(args).output().map_err(|e| format!("git: {e}"))?;
    if out.status.success() {
        Ok(String::from_utf8_lossy(&out.stdout).trim().to_string())
    } else {
        Err(format!("git {}: {}", args.join(" "), String::from_utf8_lossy(&out.stderr).trim()))
    }
}

/// The bytes of `path` at `commit`.
fn show(repo: &Path, commit: &str, path: &str) -> Result<Vec<u8>, String> {
    let out = Command::new("git")
        .arg("-C")
        .arg(repo)
        .args(["show", &format!("{commit}:{path}")])
        .output()
        .map_err(|e| format!("git: {e}"))?;
    if out.status.success() {
        Ok(out.stdout)
    } else {
        Err(format!("{path} is not in commit {commit}: {}", String::from_utf8_lossy(&out.stderr).trim()))
    }
}

/// Checks every run under `repo/results` that has a provenance.json; returns how many it
/// checked, or what is wrong with each that fails.
fn check_results(repo: &Path) -> Result<usize, Vec<String>> {
    let mut problems = Vec::new();
    let mut checked = 0;
    let mut dirs: Vec<_> = std::fs::read_dir(repo.join("results")).unwrap().flatten().map(|e| e.path()).collect();
    dirs.sort();
    for dir in dirs.iter().filter(|d| d.join(PROVENANCE).exists()) {
        checked += 1;
        let name = dir.file_name().unwrap().to_string_lossy().into_owned();
        let mut fail = |why: String| problems.push(format!("results/{name}: {why}"));
        let p = match Provenance::load(dir) {
            Ok(Some(p)) => p,
            other => {
                fail(format!("{PROVENANCE} does not load: {other:?}"));
                continue;
            }
        };
        let added =
            git(repo, &["log", "--diff-filter=A", "--format=%H", "--", &format!("results/{name}/{PROVENANCE}")]);
        let added = match added.as_deref().map(|l| l.lines().last().unwrap_or("")) {
            Ok(c) if !c.is_empty() => c.to_string(),
            _ => {
                fail(format!("{PROVENANCE} is not committed ({added:?})"));
                continue;
            }
        };
        for s in p.all_sessions() {
            let commit = &s.build.commit;
            if commit == "unknown" {
                fail(format!("a {} session's binary was built outside a git checkout: its code is unknown", s.role));
                continue;
            }
            if s.build.dirty != Some(false) {
                fail(format!("a {} session's binary was built from a tree that differed from {commit}", s.role));
            }
            if commit == &added || git(repo, &["merge-base", "--is-ancestor", commit, &added]).is_err() {
                fail(format!("{commit} does not precede {added}, the commit that added the run"));
            }
            if let Some(g) = &s.given {
                match show(repo, commit, &g.path) {
                    Ok(bytes) if sha256_hex(&bytes) == g.sha256 => {}
                    Ok(bytes) => fail(format!(
                        "{} at {commit} hashes to {}, the run was given one hashing to {}",
                        g.path,
                        sha256_hex(&bytes),
                        g.sha256
                    )),
                    Err(e) => fail(e),
                }
            }
        }
        let resolved = p.sessions.last().and_then(|s| s.resolved_sha256.clone());
        if let (Ok(text), Some(want)) = (std::fs::read(dir.join("config.toml")), resolved) {
            if sha256_hex(&text) != want {
                fail(format!(
                    "config.toml hashes to {}, its last session wrote one hashing to {want}",
                    sha256_hex(&text)
                ));
            }
        }
    }
    if problems.is_empty() {
        Ok(checked)
    } else {
        Err(problems)
    }
}

#[test]
fn committed_runs_name_a_config_committed_before_them() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let with =
        std::fs::read_dir(root.join("results")).unwrap().flatten().filter(|e| e.path().join(PROVENANCE).exists());
    if with.count() > 0 {
        assert!(
            git(root, &["rev-parse", "HEAD"]).is_ok(),
            "results/ holds provenance records: checking them needs git and the repository's history"
        );
    }
    match check_results(root) {
        Ok(n) => eprintln!("{n} runs in results/ carry {PROVENANCE}; each checked against git"),
        Err(problems) => panic!("{}", problems.join("\n")),
    }
}

#[test]
fn the_check_fails_a_doctored_record() {
    let repo = tempfile::tempdir().unwrap();
    let r = repo.path();
    let run = |args: &[&str]| git(r, args).unwrap();
    run(&["init", "-q", "-b", "main"]);
    run(&["config", "user.email", "test@example.org"]);
    run(&["config", "user.name", "test"]);
    std::fs::create_dir_all(r.join("configs")).unwrap();
    let config = "# Predicted: at most 6 of 20 learn.\n[run]\nseeds = 2\n";
    std::fs::write(r.join("configs/x.toml"), config).unwrap();
    run(&["add", "."]);
    run(&["commit", "-q", "-m", "pre-register x"]);
    let registered = run(&["rev-parse", "HEAD"]);
    // The run: its resolved config and the record its session wrote.
    let out = r.join("results/x");
    std::fs::create_dir_all(&out).unwrap();
    let resolved = "[run]\nseeds = 2\ntrials = 1000\n";
    std::fs::write(out.join("config.toml"), resolved).unwrap();
    let write = |commit: &str, given: &str| {
        let mut s = session("train", 0, Some(Given::new("configs/x.toml", given, &[])), Some(resolved), "cpu".into());
        s.build.commit = commit.to_string();
        s.build.dirty = Some(false);
        let text = serde_json::to_string_pretty(&Provenance { sessions: vec![s], inputs: vec![] }).unwrap();
        std::fs::write(out.join(PROVENANCE), text).unwrap();
    };
    write(&registered, config);
    run(&["add", "."]);
    run(&["commit", "-q", "-m", "results of x"]);
    assert_eq!(check_results(r), Ok(1));

    // The prediction edited after the run, and the record made to match the edited file.
    let edited = config.replace("at most 6", "at least 15");
    write(&registered, &edited);
    let e = check_results(r).unwrap_err().join("\n");
    assert!(e.contains("configs/x.toml at") && e.contains(&sha256_hex(edited.as_bytes())), "{e}");

    // A record naming a commit made after the results were added.
    std::fs::write(r.join("configs/x.toml"), &edited).unwrap();
    run(&["commit", "-q", "-am", "edit x"]);
    let later = run(&["rev-parse", "HEAD"]);
    write(&later, &edited);
    let e = check_results(r).unwrap_err().join("\n");
    assert!(e.contains(&format!("{later} does not precede")), "{e}");

    // The run's config.toml changed after its session wrote it.
    write(&registered, config);
    assert_eq!(check_results(r), Ok(1));
    std::fs::write(out.join("config.toml"), "[run]\nseeds = 3\n").unwrap();
    let e = check_results(r).unwrap_err().join("\n");
    assert!(e.contains("config.toml hashes to"), "{e}");
}
