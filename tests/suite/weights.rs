//! A condition's weights as sweep axes end to end: `configs/mix-simplex.toml`'s list sweep
//! over one condition's weights makes the worlds of `configs/mix-sweep.toml`'s five
//! conditions, named by the swept condition, with the point's weights as columns.

use std::path::Path;
use std::process::Command;

/// `cumulearn COMMAND --backend cpu --config CONFIG` for 2 blocks of 500 trials on 2 seeds.
fn short(command: &str, config: &str, out: &Path) -> std::process::Output {
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join(config);
    let args = [command, "--backend", "cpu", "--config", config.to_str().unwrap(), "--trials", "1000", "--seeds", "2"];
    let protocol = ["--set", "run.test_every=500", "--set", "run.test_trials=5", "-q", "--out", out.to_str().unwrap()];
    Command::new(env!("CARGO_BIN_EXE_cumulearn")).args(args).args(protocol).output().expect("runs")
}

#[test]
fn a_list_sweep_over_a_conditions_weights_runs_the_worlds_of_those_conditions() {
    let dir = tempfile::tempdir().unwrap();
    let (sweep, conditions) = (dir.path().join("simplex"), dir.path().join("conditions"));
    let o = short("sweep", "configs/mix-simplex.toml", &sweep);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = short("train", "configs/mix-sweep.toml", &conditions);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let a = std::fs::read_to_string(sweep.join("curves.csv")).unwrap();
    let b = std::fs::read_to_string(conditions.join("curves.csv")).unwrap();
    let (a, b): (Vec<&str>, Vec<&str>) = (a.lines().collect(), b.lines().collect());
    assert_eq!(a[0], format!("{},conditions.mix.progress,conditions.mix.unpredicted", b[0]));
    assert_eq!((a.len(), b.len()), (1 + 5 * 2 * 2, 1 + 5 * 2 * 2), "5 points (conditions) x 2 seeds x 2 blocks");
    // Point i is condition i of mix-sweep, whose seeds it shares: the same world, bit for bit
    // in every measure, named `mix` and with its weights appended.
    let name = |w: &str| match w {
        "1" => "intrinsic",
        "0.75" => "mix-75",
        "0.5" => "mix-50",
        "0.25" => "mix-25",
        "0" => "progress",
        w => panic!("no condition of mix-sweep has unpredicted = {w}"),
    };
    for (ra, rb) in a[1..].iter().zip(&b[1..]) {
        let f: Vec<&str> = ra.split(',').collect();
        let (progress, unpredicted) = (f[f.len() - 2], f[f.len() - 1]);
        assert_eq!(progress.parse::<f64>().unwrap() + unpredicted.parse::<f64>().unwrap(), 1.0, "{ra}");
        assert_eq!(f[1], "mix");
        let mut named = f[..f.len() - 2].to_vec();
        named[1] = name(unpredicted);
        assert_eq!(named.join(","), *rb);
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(sweep.join("summary.json")).unwrap()).unwrap();
    let axes: Vec<(f64, f64)> = summary["conditions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|g| {
            assert_eq!(g["condition"], "mix");
            (
                g["axes"]["conditions.mix.unpredicted"].as_f64().unwrap(),
                g["axes"]["conditions.mix.progress"].as_f64().unwrap(),
            )
        })
        .collect();
    assert_eq!(axes, [(1.0, 0.0), (0.75, 0.25), (0.5, 0.5), (0.25, 0.75), (0.0, 1.0)]);
}

#[test]
fn a_bad_weight_axis_is_refused_before_work_starts_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    for (axes, want) in [
        (
            "\"conditions.intrinsic.progress\" = [0.5, 1.0]",
            "axis `conditions.intrinsic.progress`: `intrinsic` is a preset",
        ),
        ("\"conditions.mix.progres\" = [0.5, 1.0]", "axis `conditions.mix.progres`: unknown term `progres`"),
        (
            "\"conditions.mix.gain.touch\" = [0.5, -1.0]",
            "`conditions.mix.gain.touch` = -1 is out of range: must not be negative",
        ),
        ("\"conditions.mix.on.eye\" = [0.5, 1.0]", "unknown sensor `eye`"),
    ] {
        let config = dir.path().join("bad.toml");
        std::fs::write(
            &config,
            format!("[run]\nconditions = [\"mix\"]\n[conditions.mix]\non = 1\n[sweep.axes]\n{axes}\n"),
        )
        .unwrap();
        let out = dir.path().join("run");
        let o = Command::new(env!("CARGO_BIN_EXE_cumulearn"))
            .args(["sweep", "--backend", "cpu", "--config", config.to_str().unwrap(), "--out", out.to_str().unwrap()])
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && e.contains(want), "{axes}: {e}");
        assert!(!out.join("curves.csv").exists(), "{axes}: nothing ran");
    }
}
