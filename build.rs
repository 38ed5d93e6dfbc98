//! The build's provenance for `run_dir::provenance`: the commit the code was built from and
//! whether the tree differed from it, from `git` where the source is a git checkout ("unknown"
//! otherwise, e.g. a source tarball), and the build profile. Cargo reruns this only when HEAD,
//! the branch it names or the index changes, so a tree edited after the last of those without
//! touching the index still reads as it was then (`git add` or a commit updates it).

use std::path::{Path, PathBuf};
use std::process::Command;

/// `git ARGS` in the manifest's directory, its stdout trimmed; `None` where git is missing or
/// fails (not a checkout).
fn git(dir: &Path, args: &[&str]) -> Option<String> {
    let out = Command::new("git").arg("-C").arg(dir).args(args).output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    let dir = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"));
    let commit = git(&dir, &["rev-parse", "HEAD"]);
    // Tracked files that differ from HEAD, staged or not; untracked files do not count (a run
    // directory or a build folder in the tree is not the code).
    let dirty = commit.as_ref().and_then(|_| git(&dir, &["status", "--porcelain", "--untracked-files=no"]));
    println!("cargo:rustc-env=CUMULEARN_COMMIT={}", commit.as_deref().unwrap_or("unknown"));
    let dirty = match dirty {
        Some(s) if s.is_empty() => "false",
        Some(_) => "true",
        None => "unknown",
    };
    println!("cargo:rustc-env=CUMULEARN_DIRTY={dirty}");
    // "release" for the release and dist profiles, "debug" for dev and test.
    println!("cargo:rustc-env=CUMULEARN_PROFILE={}", std::env::var("PROFILE").unwrap_or_else(|_| "unknown".into()));
    println!("cargo:rustc-env=CUMULEARN_OPT_LEVEL={}", std::env::var("OPT_LEVEL").unwrap_or_else(|_| "unknown".into()));
    println!("cargo:rerun-if-changed=build.rs");
    // A worktree keeps HEAD and its index in its own git directory, the branches in the
    // common one; a commit moves the branch HEAD names, a checkout moves HEAD itself.
    if let (Some(git_dir), Some(common)) =
        (git(&dir, &["rev-parse", "--absolute-git-dir"]), git(&dir, &["rev-parse", "--git-common-dir"]))
    {
        let git_dir = PathBuf::from(git_dir);
        let common = if Path::new(&common).is_absolute() { PathBuf::from(common) } else { dir.join(common) };
        let mut watch = vec![git_dir.join("HEAD"), git_dir.join("index"), common.join("packed-refs")];
        watch.extend(git(&dir, &["symbolic-ref", "-q", "HEAD"]).map(|branch| common.join(branch)));
        // A path that does not exist would make cargo rerun this at every build.
        for path in watch.iter().filter(|p| p.exists()) {
            println!("cargo:rerun-if-changed={}", path.display());
        }
    }
}
