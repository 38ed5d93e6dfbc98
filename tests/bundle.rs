//! The bundle for a bare GPU machine (scripts/gpu-bundle.sh), tested as it will run there:
//! built from the tests' binary, copied into an empty directory and run with `env -i` and a
//! PATH without cargo, on whatever adapter is here (llvmpipe in CI), at the quick scale and
//! with one kernel to keep CI short. A second run hides the system's Vulkan loader in a
//! mount namespace, so that run.sh must unpack the loader it carries.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

const PATH: &str = "/usr/bin:/bin:/usr/sbin:/sbin";

/// The bundle, built once for both tests.
fn bundle() -> &'static Path {
    static DIR: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    &DIR.get_or_init(|| {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("bundle");
        let out = Command::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/gpu-bundle.sh"))
            .arg(&dir)
            .env("CUMULEARN_BIN", env!("CARGO_BIN_EXE_cumulearn"))
            .output()
            .unwrap();
        assert!(out.status.success(), "gpu-bundle.sh: {}", String::from_utf8_lossy(&out.stderr));
        let size: u64 = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().metadata().unwrap().len()).sum();
        eprintln!("bundle: {size} bytes");
        assert!(size <= 8_000_000, "the bundle is {size} bytes, over 8 MB");
        (tmp, dir)
    })
    .1
}

/// A copy of the bundle in an empty directory, and an empty output directory beside it.
fn fresh_copy() -> (tempfile::TempDir, PathBuf, PathBuf) {
    let tmp = tempfile::tempdir().unwrap();
    let (copy, out) = (tmp.path().join("b"), tmp.path().join("out"));
    std::fs::create_dir(&copy).unwrap();
    for e in std::fs::read_dir(bundle()).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), copy.join(e.file_name())).unwrap();
    }
    (tmp, copy, out)
}

fn files(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

#[test]
fn the_bundle_runs_without_cargo_and_writes_a_row_per_phase() {
    if !cumulearn::testing::adapter_or_skip("the_bundle_runs_without_cargo_and_writes_a_row_per_phase") {
        return;
    }
    let (_tmp, copy, out) = fresh_copy();
    let started = std::time::Instant::now();
    let run = Command::new("env")
        .args(["-i", &format!("PATH={PATH}"), "CUMULEARN_GPU_KERNELS=invocation"])
        .arg(copy.join("run.sh"))
        .arg(&out)
        .arg("--quick")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    eprintln!("run.sh --quick: {:.0} s\n{stdout}", started.elapsed().as_secs_f64());
    assert!(run.status.success(), "run.sh: {:?}\n{stdout}\n{}", run.status, String::from_utf8_lossy(&run.stderr));
    let names = files(&out);
    let csv = names.iter().find(|n| n.ends_with(".csv")).expect("a CSV");
    let gpu = csv.trim_end_matches(".csv");
    assert_eq!(names, [format!("{gpu}.csv"), format!("{gpu}.log")], "two files in OUTDIR");
    let log = std::fs::read_to_string(out.join(format!("{gpu}.log"))).unwrap();
    assert!(log.contains("check passed") && log.contains("short_block") && log.contains("curves"), "{log}");
    let csv = std::fs::read_to_string(out.join(csv)).unwrap();
    let rows: Vec<Vec<&str>> = csv.lines().skip(1).map(|l| l.rsplitn(14, ',').collect()).collect();
    // Columns from the end (the backend's name may hold commas): n_worlds is the 12th.
    let has = |backend: &str, n: &str| rows.iter().any(|r| r[11] == n && r[13].contains(backend));
    assert!(has("cpu", "64") && has("gpu", "64"), "phase 1 (CPU beside the kernel at 64 worlds):\n{csv}");
    assert!(has("gpu", "30"), "phase 2 (latency at 30 worlds):\n{csv}");
    assert!(has("gpu", "96"), "phase 3 (throughput):\n{csv}");
}

/// The system's loader hidden (`/dev/null` mounted over it in a private mount namespace):
/// run.sh unpacks the carried packages with dpkg -x and finds the adapter through them. Needs
/// `unshare` and the right to mount (root); skips, saying why, without them.
#[test]
fn the_bundle_unpacks_its_loader_where_there_is_none() {
    if !cumulearn::testing::adapter_or_skip("the_bundle_unpacks_its_loader_where_there_is_none") {
        return;
    }
    let probe = Command::new("unshare").args(["--mount", "true"]).output();
    if !probe.is_ok_and(|o| o.status.success()) {
        eprintln!("skipping the_bundle_unpacks_its_loader_where_there_is_none: cannot make a mount namespace here");
        return;
    }
    let loaders: Vec<PathBuf> = ["/usr/lib/x86_64-linux-gnu", "/usr/lib64", "/usr/lib"]
        .iter()
        .map(|d| Path::new(d).join("libvulkan.so.1"))
        .filter_map(|p| p.canonicalize().ok())
        .collect();
    assert!(!loaders.is_empty(), "an adapter was found, so a loader is installed");
    let hide: String = loaders.iter().map(|p| format!("mount --bind /dev/null {} && ", p.display())).collect();
    let (_tmp, copy, out) = fresh_copy();
    let script = format!(
        "{hide}exec env -i PATH={PATH} CUMULEARN_STOP_AFTER=adapter {} {}",
        copy.join("run.sh").display(),
        out.display()
    );
    let run =
        Command::new("unshare").args(["--mount", "--propagation", "private", "sh", "-c", &script]).output().unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(run.status.success(), "run.sh: {:?}\n{stdout}\n{}", run.status, String::from_utf8_lossy(&run.stderr));
    assert!(stdout.contains("no libvulkan.so.1: unpacking the carried loader"), "{stdout}");
    let log = files(&out).into_iter().find(|n| n.ends_with(".log")).expect("a log");
    let log = std::fs::read_to_string(out.join(log)).unwrap();
    assert!(log.contains("LD_LIBRARY_PATH=/tmp/") && log.contains("adapter: "), "{log}");
}
