//! The bundle for a bare GPU machine (scripts/gpu-bundle.sh), tested as it will run there:
//! built from the tests' binary, copied into an empty directory and run with `env -i` and a
//! PATH without cargo, on whatever adapter is here (llvmpipe in CI), at the quick scale and
//! with one kernel to keep CI short. A second run hides the system's Vulkan loader in a
//! mount namespace, so that run.sh must unpack the loader it carries; others put a fake
//! `nvidia-smi` that lists a GPU on PATH (run.sh must refuse the software adapter), and give
//! run.sh a driver folder with a library and no ICD json (it must write one and find the
//! adapter through it).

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
    let rows: Vec<Vec<&str>> = csv.lines().skip(1).map(|l| l.rsplitn(15, ',').collect()).collect();
    // Columns from the end (the backend's name may hold commas): n_worlds is the 13th.
    let has = |backend: &str, n: &str| rows.iter().any(|r| r[12] == n && r[14].contains(backend));
    assert!(has("cpu", "64") && has("gpu", "64"), "phase 4 (CPU beside the kernel at 64 worlds):\n{csv}");
    assert!(has("gpu", "30"), "phase 7 (latency at 30 worlds):\n{csv}");
    assert!(has("gpu", "96") && has("gpu", "256"), "phases 4 and 7 (throughput):\n{csv}");
    // The headline rows on stdout: each as its benchmark ends, then all again at the end.
    let headline = "headline: ";
    let cpu = stdout.lines().filter(|l| l.starts_with(headline) && l.contains(", - kernel (-), 64 worlds: ")).count();
    assert_eq!(cpu, 2, "the CPU's headline as its phase ended and again at the end:\n{stdout}");
    assert!(stdout.contains("headline: the GPU at 64 worlds over the CPU: "), "{stdout}");
    let manifest = std::fs::read_to_string(copy.join("MANIFEST")).unwrap();
    assert!(manifest.contains("limits (s): DEADLINE=") && manifest.contains("worst case "), "{manifest}");
    // The phases in the order that matters; a skipped one says why.
    let order = [
        "== environment",
        "== adapter",
        "== 3. ",
        "== 4. ",
        "== 5. cumulearn check",
        "== 6. ",
        "== 7. ",
        "== 8. ",
        "== 9. ",
        "== headlines",
    ];
    let at: Vec<usize> =
        order.iter().map(|p| log.find(p).unwrap_or_else(|| panic!("no phase {p:?} in\n{log}"))).collect();
    assert!(at.windows(2).all(|w| w[0] < w[1]), "phases out of order {at:?}:\n{log}");
    assert!(log.contains("limits: max_storage_buffer_binding_size") && log.contains("subgroup size: "), "{log}");
    assert!(log.contains("big: 1024 worlds in 4 chunks of 256 worlds"), "check --big --quick:\n{log}");
    assert!(log.contains("a * b + c: fused in ") && log.contains("a / b: the correctly rounded quotient in "), "{log}");
}

/// A directory holding `nvidia-smi`, a shell script that lists one GPU for `-L`.
fn fake_nvidia_smi(dir: &Path) -> PathBuf {
    let bin = dir.join("fake-bin");
    std::fs::create_dir_all(&bin).unwrap();
    let smi = bin.join("nvidia-smi");
    std::fs::write(
        &smi,
        "#!/bin/sh\nif [ \"$1\" = -L ]; then echo 'GPU 0: NVIDIA H100 80GB HBM3 (UUID: GPU-00000000-0000-0000-0000-000000000000)'; else echo 'fake nvidia-smi'; fi\n",
    )
    .unwrap();
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&smi, std::fs::Permissions::from_mode(0o755)).unwrap();
    bin
}

/// Whether the adapter here is a software one (llvmpipe); says why a test skips otherwise.
fn software_adapter_or_skip(test: &str) -> bool {
    if !cumulearn::testing::adapter_or_skip(test) {
        return false;
    }
    let info = cumulearn::backend::gpu::adapter().unwrap().get_info();
    let software = info.device_type == wgpu::DeviceType::Cpu;
    if !software {
        eprintln!(
            "skipping {test}: the adapter {} is a hardware one, so there is no software adapter to refuse",
            info.name
        );
    }
    software
}

/// run.sh under `env -i` with `PATH`, the given variables and `CUMULEARN_STOP_AFTER=adapter`:
/// its status, stdout, and OUTDIR's files.
fn run_to_the_adapter(
    path: &str,
    vars: &[(&str, String)],
) -> (std::process::ExitStatus, String, PathBuf, Vec<String>, tempfile::TempDir) {
    let (tmp, copy, out) = fresh_copy();
    let run = Command::new("env")
        .args(["-i", &format!("PATH={path}"), "CUMULEARN_STOP_AFTER=adapter"])
        .args(vars.iter().map(|(k, v)| format!("{k}={v}")))
        .arg(copy.join("run.sh"))
        .arg(&out)
        .output()
        .unwrap();
    let stdout = format!("{}{}", String::from_utf8_lossy(&run.stdout), String::from_utf8_lossy(&run.stderr));
    let names = files(&out);
    (run.status, stdout, out, names, tmp)
}

/// With only a software adapter while `nvidia-smi -L` lists a GPU, run.sh stops with status 3
/// and a log that says so, unless `CUMULEARN_ALLOW_SOFTWARE=1`, with which it goes on.
#[test]
fn the_bundle_refuses_a_software_adapter_where_nvidia_smi_lists_a_gpu() {
    if !software_adapter_or_skip("the_bundle_refuses_a_software_adapter_where_nvidia_smi_lists_a_gpu") {
        return;
    }
    let fake = tempfile::tempdir().unwrap();
    let path = format!("{}:{PATH}", fake_nvidia_smi(fake.path()).display());
    let (status, stdout, out, names, _tmp) = run_to_the_adapter(&path, &[]);
    assert_eq!(status.code(), Some(3), "{stdout}");
    assert!(
        stdout.contains("refusing the software adapter llvmpipe") && stdout.contains("nvidia-smi -L lists a GPU"),
        "{stdout}"
    );
    assert_eq!(names, ["software-adapter.log"], "{stdout}");
    let log = std::fs::read_to_string(out.join("software-adapter.log")).unwrap();
    assert!(log.contains("nvidia-smi -L: GPU 0: NVIDIA H100") && log.contains("adapter: llvmpipe"), "{log}");

    let (status, stdout, _out, names, _tmp) = run_to_the_adapter(&path, &[("CUMULEARN_ALLOW_SOFTWARE", "1".into())]);
    assert!(status.success(), "{status:?}\n{stdout}");
    assert!(stdout.contains("going on (CUMULEARN_ALLOW_SOFTWARE=1)"), "{stdout}");
    assert_eq!(names, ["llvmpipe.log"], "{stdout}");
    // Without the fake, the same adapter is taken without a word.
    let (status, stdout, _out, _names, _tmp) = run_to_the_adapter(PATH, &[]);
    assert!(status.success() && !stdout.contains("refusing"), "{status:?}\n{stdout}");
}

/// A driver folder with the driver's library (here llvmpipe's ICD library, under NVIDIA's name)
/// and no ICD json, and the system's drivers out of sight (`VK_DRIVER_FILES` at a file that does
/// not exist): run.sh writes a json for the library, puts the folder on LD_LIBRARY_PATH, and
/// finds the adapter through the json with `VK_DRIVER_FILES` and `VK_ICD_FILENAMES` set to it.
#[test]
fn the_bundle_writes_an_icd_json_for_a_driver_without_one() {
    if !software_adapter_or_skip("the_bundle_writes_an_icd_json_for_a_driver_without_one") {
        return;
    }
    let lvp = std::fs::read_dir("/usr/share/vulkan/icd.d")
        .into_iter()
        .flatten()
        .filter_map(|e| std::fs::read_to_string(e.ok()?.path()).ok())
        .filter(|j| j.contains("libvulkan_lvp"))
        .find_map(|j| Some(j.split("\"library_path\"").nth(1)?.split('"').nth(1)?.to_string()))
        .expect("llvmpipe is the adapter, so its ICD json is installed");
    let driver = tempfile::tempdir().unwrap();
    let glx = driver.path().join("libGLX_nvidia.so.0");
    std::os::unix::fs::symlink(&lvp, &glx).unwrap();
    std::fs::write(driver.path().join("libnvidia-glvkspirv.so.550.54.15"), b"").unwrap();
    let vars = [
        ("CUMULEARN_DRIVER_DIRS", driver.path().display().to_string()),
        ("VK_DRIVER_FILES", "/nonexistent/icd.json".to_string()),
    ];
    let (status, stdout, out, names, _tmp) = run_to_the_adapter(PATH, &vars);
    assert!(status.success(), "{status:?}\n{stdout}");
    let written = stdout
        .lines()
        .find_map(|l| l.split("wrote ").nth(1))
        .and_then(|l| l.split(' ').next())
        .unwrap_or_else(|| panic!("no json written:\n{stdout}"))
        .to_string();
    assert!(written.ends_with("/icd.d/nvidia_icd.json"), "{written}");
    assert!(
        stdout.contains(&format!("adapter llvmpipe (VK_DRIVER_FILES={written} VK_ICD_FILENAMES={written})")),
        "the adapter was found through the written json:\n{stdout}"
    );
    assert_eq!(names, ["llvmpipe.log"], "{stdout}");
    let log = std::fs::read_to_string(out.join("llvmpipe.log")).unwrap();
    let dir = driver.path().display();
    assert!(log.contains(&format!("\"library_path\": \"{}\"", glx.display())), "{log}");
    assert!(log.contains(&format!("LD_LIBRARY_PATH={dir}")), "{log}");
    assert!(
        log.contains(&format!("{dir}/libnvidia-glvkspirv.so.550.54.15")),
        "the driver's libraries are listed:\n{log}"
    );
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
    // Why the system's loader did not load, in the dynamic linker's words, and that the
    // carried one does.
    assert!(log.contains("the system's loader: libvulkan.so.1 does not load: "), "{log}");
    assert!(log.contains("the carried loader: libvulkan.so.1 loads"), "{log}");
}
