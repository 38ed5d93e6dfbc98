//! `check --compiler` on RADV's null device (scripts/radv-null.sh): every default kernel
//! compiled by ACO for RDNA2 (navi21) and RDNA3 (navi31), against the ceilings of
//! tests/data/compiler-ceilings.csv: the most VGPRs, spills, scratch and instructions each
//! kernel's entry point may have, the fewest waves per SIMD. Skips, saying why, where the null
//! device is not set up; fails then when CUMULEARN_REQUIRE_RADV=1 (CI).

use std::collections::HashMap;
use std::path::PathBuf;
use std::process::Command;

/// The statistics bounded from above, as RADV names them; "Subgroups per SIMD" from below.
const AT_MOST: [&str; 5] = ["VGPRs", "Spilled VGPRs", "Spilled SGPRs", "Scratch size", "Instructions"];
const AT_LEAST: &str = "Subgroups per SIMD";

/// The directory scripts/radv-null.sh set up: CUMULEARN_RADV_DIR, else its default.
fn radv_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("CUMULEARN_RADV_DIR").map(PathBuf::from).or_else(|| {
        let cache = std::env::var_os("XDG_CACHE_HOME")
            .map(PathBuf::from)
            .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))?;
        Some(cache.join("radv-null"))
    })?;
    dir.join("radv.json").is_file().then_some(dir)
}

fn rows(path: &std::path::Path) -> Vec<HashMap<String, String>> {
    let mut r = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let header: Vec<String> = r.headers().expect("a header").iter().map(String::from).collect();
    r.records().map(|rec| header.iter().cloned().zip(rec.expect("a row").iter().map(String::from)).collect()).collect()
}

#[test]
fn every_default_kernel_stays_within_its_ceilings_on_rdna2_and_rdna3() {
    let Some(dir) = radv_dir() else {
        let why = "RADV's null device is not set up (scripts/radv-null.sh; CUMULEARN_RADV_DIR names its directory)";
        assert!(std::env::var("CUMULEARN_REQUIRE_RADV").as_deref() != Ok("1"), "CUMULEARN_REQUIRE_RADV=1: {why}");
        eprintln!("skipped: {why}");
        return;
    };
    let ceilings = rows(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/compiler-ceilings.csv"));
    let tmp = tempfile::tempdir().unwrap();
    let mut failures = Vec::new();
    for family in ["navi21", "navi31"] {
        let csv = tmp.path().join(format!("{family}.csv"));
        let runtime = tmp.path().join("runtime");
        std::fs::create_dir_all(&runtime).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_cumulearn"))
            .args(["check", &format!("--compiler={}", csv.display())])
            .env("XDG_RUNTIME_DIR", &runtime)
            .env("LD_LIBRARY_PATH", dir.join("root/usr/lib/x86_64-linux-gnu"))
            .env("VK_ICD_FILENAMES", dir.join("radv.json"))
            .env("RADV_FORCE_FAMILY", family)
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{family}: {}{stdout}", String::from_utf8_lossy(&out.stderr));
        assert!(stdout.contains(&format!("RADV {}", family.to_uppercase())), "{family}: not the null device: {stdout}");
        let got = rows(&csv);
        let wanted: Vec<_> = ceilings.iter().filter(|c| c["family"] == family).collect();
        assert_eq!(got.len(), wanted.len(), "{family}: one row per kernel and entry point: {stdout}");
        for c in wanted {
            let key = (&c["kernel"], &c["entry_point"]);
            let r = got
                .iter()
                .find(|r| (&r["kernel"], &r["entry_point"]) == key)
                .unwrap_or_else(|| panic!("{family}: no {key:?}"));
            let num = |m: &HashMap<String, String>, s: &str| -> u64 {
                m[s].parse().unwrap_or_else(|e| panic!("{family} {key:?} {s} = {:?}: {e}", m[s]))
            };
            for s in AT_MOST {
                if num(r, s) > num(c, s) {
                    failures.push(format!(
                        "{family} {} {}: {s} {} over its ceiling {}",
                        key.0,
                        key.1,
                        num(r, s),
                        num(c, s)
                    ));
                }
            }
            if num(r, AT_LEAST) < num(c, AT_LEAST) {
                failures.push(format!(
                    "{family} {} {}: {AT_LEAST} {} under its floor {}",
                    key.0,
                    key.1,
                    num(r, AT_LEAST),
                    num(c, AT_LEAST)
                ));
            }
        }
    }
    assert!(failures.is_empty(), "past tests/data/compiler-ceilings.csv (docs/gpu.md):\n{}", failures.join("\n"));
}
