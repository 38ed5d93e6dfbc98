//! `render`: a replayed trial is the trial its test block ran (outcome, step count and the
//! block's metrics, exactly, on the CPU reference); the SVG is XML with one frame per step;
//! GIF, PNG, snapshots and the plot hook write what they say; bad input is refused by name.

use cumulearn::backend::cpu::CpuBackend;
use cumulearn::backend::Backend;
use cumulearn::commands::render::{self, block_test_trials, TrialEnd};
use cumulearn::experiment::batch::Batch;
use cumulearn::experiment::config::Config;
use cumulearn::model::step::{self, Nets, PrevWindows};
use cumulearn::records::{BlockMetrics, BlockSpec, EVENT_NONE, PHASE_TEST};
use std::path::{Path, PathBuf};
use std::process::Command;

fn cumulearn(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_cumulearn")).args(args).output().expect("runs")
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The test fields of block metrics (the training ones are not the replay's).
fn test_part(m: &BlockMetrics) -> (u32, u32, u32, u32, u32, u32, [u32; 3]) {
    (
        m.test_steps,
        m.test_trials,
        m.eaten,
        m.l_food,
        m.l_distr,
        m.touch,
        [m.r_food.to_bits(), m.r_distr.to_bits(), m.r_touch.to_bits()],
    )
}

#[test]
fn replayed_trials_are_the_trials_the_test_block_ran() {
    let config = Config::load(
        None,
        &["run.seeds=2", "run.test_trials=8", "run.test_every=300"].iter().map(|s| s.to_string()).collect::<Vec<_>>(),
    )
    .unwrap();
    let batch = Batch::from_config(&config).unwrap();
    let (g, n) = (batch.grids, batch.grids.weights_per_world());
    let mut backend = CpuBackend::new(g, batch.params());
    backend.run_block(BlockSpec { train_target: 300, test_trials: 8 }).unwrap();
    let (before, weights_before) = (backend.states().unwrap(), backend.weights().unwrap());
    let spec = BlockSpec { train_target: 600, test_trials: 8 };
    let metrics = backend.run_block(spec).unwrap();
    let (after, weights) = (backend.states().unwrap(), backend.weights().unwrap());
    let mut outcomes = std::collections::BTreeSet::new();
    for (i, w) in batch.worlds.iter().enumerate() {
        // The block again, step by step: each test trial's outcome and steps as it ends (the
        // call that ends a trial starts with its last action's event in the state).
        let (mut s, mut wts) = (before[i], weights_before[i * n..(i + 1) * n].to_vec());
        let mut nets = Nets::split(&g, &mut wts);
        let mut prev = PrevWindows::of(&w.params, &g, &s);
        let mut m = BlockMetrics::default();
        s.block_done = 0;
        let mut ran = Vec::new();
        while s.block_done == 0 {
            if s.phase == PHASE_TEST && s.has_prev == 1 && s.event != EVENT_NONE {
                ran.push((s.trial, TrialEnd::of(s.event), s.step as usize));
            }
            step::step(step::Block { p: &w.params, g: &g, spec: &spec }, &mut s, &mut nets, &mut prev, &mut m);
        }
        assert_eq!(m, metrics[i], "stepping by hand is the backend's block");
        // The replay from the state and weights the block left.
        let mut replayed = BlockMetrics::default();
        let keys = block_test_trials(&after[i], 8);
        let traces: Vec<render::Trace> = keys
            .map(|t| render::replay(&w.params, &g, &after[i], &weights[i * n..(i + 1) * n], t, &mut replayed))
            .collect();
        let got: Vec<(u32, TrialEnd, usize)> = traces.iter().map(|t| (t.trial, t.outcome, t.steps())).collect();
        assert_eq!(got, ran, "world {i}: trials, outcomes and step counts");
        assert_eq!(test_part(&replayed), test_part(&metrics[i]), "world {i}: the block's test metrics, bit for bit");
        // The frames' reinforcement is what the block summed.
        let r_food: f32 = traces.iter().flat_map(|t| &t.frames).fold(0.0, |a, f| a + f.reinforcement.sensors[0]);
        assert_eq!(r_food.to_bits(), metrics[i].r_food.to_bits());
        outcomes.extend(got.iter().map(|g| format!("{:?}", g.1)));
    }
    assert!(outcomes.len() >= 2, "the worlds ended their trials in more than one way: {outcomes:?}");
}

/// A short CPU run of one world per condition, with snapshots every block, into `dir/name`.
fn short_run(dir: &Path, name: &str, more: &[&str]) -> PathBuf {
    let out = dir.join(name);
    let protocol = ["--trials", "1000", "--seeds", "1", "--set", "run.test_every=500", "--set", "run.test_trials=4"];
    let args = [&["train", "--backend", "cpu", "--snapshot-every", "500", "-q"], &protocol[..], more].concat();
    let o = cumulearn(&[&args[..], &["--out", out.to_str().unwrap()]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    out
}

/// The `data-step`s of the SVG's frames, after checking it is XML.
fn svg_frames(path: &Path) -> Vec<(usize, usize)> {
    let text = std::fs::read_to_string(path).unwrap();
    let doc = roxmltree::Document::parse(&text).expect("the SVG is XML");
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    doc.descendants()
        .filter(|n| n.attribute("class") == Some("frame"))
        .map(|n| {
            (n.attribute("data-trial").unwrap().parse().unwrap(), n.attribute("data-step").unwrap().parse().unwrap())
        })
        .collect()
}

/// Per line of render's report: (outcome, steps).
fn reported(o: &std::process::Output) -> Vec<(String, usize)> {
    stderr(o)
        .lines()
        .filter_map(|l| l.split_once(": "))
        .filter_map(|(_, rest)| {
            rest.rsplit_once(" in ").map(|(a, b)| (a.to_string(), b.trim_end_matches(" steps").parse().unwrap()))
        })
        .collect()
}

#[test]
fn render_writes_svg_gif_png_and_snapshot_stages() {
    let dir = tempfile::tempdir().unwrap();
    let run = short_run(dir.path(), "run", &[]);
    let svg = dir.path().join("a.svg");
    let o = cumulearn(&[
        "render",
        run.to_str().unwrap(),
        "--condition",
        "intrinsic",
        "--seed",
        "1",
        "--trials",
        "4",
        "--out",
        svg.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let trials = reported(&o);
    assert_eq!(trials.len(), 4, "{}", stderr(&o));
    // One frame per step and one for each trial's start, in order.
    let frames = svg_frames(&svg);
    let want: Vec<(usize, usize)> =
        trials.iter().enumerate().flat_map(|(t, (_, steps))| (0..=*steps).map(move |s| (t, s))).collect();
    assert_eq!(frames, want);
    // The trials eaten are the block's performance in curves.csv (world 2, the last block).
    let curves = std::fs::read_to_string(run.join("curves.csv")).unwrap();
    let row = curves.lines().find(|l| l.starts_with("2,intrinsic,1,1000,")).unwrap();
    let perf: f64 = row.split(',').nth(4).unwrap().parse().unwrap();
    let eaten = trials.iter().filter(|(o, _)| o == "eaten").count();
    assert_eq!(perf, 25.0 * eaten as f64, "{row}");

    let gif = dir.path().join("a.gif");
    let o = cumulearn(&["render", run.to_str().unwrap(), "--world", "2", "--out", gif.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    // A GIF frame per step and the start, the last held as long as six.
    let mut frames = 0;
    let mut d = gif::DecodeOptions::new().read_info(std::fs::File::open(&gif).unwrap()).unwrap();
    while d.read_next_frame().unwrap().is_some() {
        frames += 1;
    }
    assert_eq!(frames, reported(&o)[0].1 + 6, "{}", stderr(&o));
    let png = dir.path().join("a.png");
    let o = cumulearn(&["render", run.to_str().unwrap(), "--world", "2", "--out", png.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let info = png::Decoder::new(std::fs::File::open(&png).unwrap()).read_info().unwrap().info().clone();
    assert!(info.width > 1000 && info.height > 200, "a contact sheet: {}x{}", info.width, info.height);
    // An existing file is kept unless --force.
    let o = cumulearn(&["render", run.to_str().unwrap(), "--world", "2", "--out", png.to_str().unwrap()]);
    assert!(!o.status.success() && stderr(&o).contains("--force"), "{}", stderr(&o));

    // The snapshot after 500 trials beside the checkpoint, on block 500's trials: the first
    // stage is exactly what that block ran.
    let opts = render::RenderOptions {
        world: render::WorldChoice::Index(2),
        trials: 4,
        first_trial: 0,
        noise: render::Noise::Test,
        from_block: Some(500),
        step: None,
        out: Some(dir.path().join("stages.svg")),
        force: false,
    };
    let r = render::render(&run, &opts).unwrap();
    assert_eq!(r.stages.iter().map(|s| s.0).collect::<Vec<_>>(), vec![500, 1000]);
    let row = curves.lines().find(|l| l.starts_with("2,intrinsic,1,500,")).unwrap();
    let fields: Vec<f64> = row.split(',').skip(4).take(4).map(|v| v.parse().unwrap()).collect();
    let traces = &r.stages[0].1;
    let pct = |k: usize| 25.0 * k as f64;
    let got = [
        pct(traces.iter().filter(|t| t.outcome == TrialEnd::Eaten).count()),
        pct(traces.iter().filter(|t| t.frames.iter().any(|f| f.fovea_food)).count()),
        pct(traces.iter().filter(|t| t.frames.iter().any(|f| f.fovea_distr)).count()),
        pct(traces.iter().filter(|t| t.frames.iter().any(|f| f.touch)).count()),
    ];
    assert_eq!(got.to_vec(), fields, "perf, l_food, l_distr, touch of block 500: {row}");
    assert!(r.stages[0].1.iter().zip(&r.stages[1].1).all(|(a, b)| a.frames[0] == b.frames[0]), "same starts");
    let frames = svg_frames(&dir.path().join("stages.svg"));
    let longest: usize = (0..4).map(|t| r.stages.iter().map(|s| s.1[t].frames.len()).max().unwrap()).sum();
    assert_eq!(frames.len(), longest, "a frame per step of the longer stage");
    let e = render::render(&run, &render::RenderOptions { from_block: Some(700), force: true, ..opts.clone() })
        .unwrap_err()
        .to_string();
    assert!(e.contains("--from-block 700") && e.contains("after 500"), "{e}");
}

#[test]
fn bad_worlds_and_runs_without_a_checkpoint_are_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let run = short_run(dir.path(), "run", &[]);
    let out = dir.path().join("x.svg");
    let err = |args: &[&str]| {
        let o = cumulearn(&[&["render"], args, &["--out", out.to_str().unwrap()]].concat());
        assert!(!o.status.success());
        assert!(!out.exists(), "nothing written");
        stderr(&o)
    };
    let e = err(&[run.to_str().unwrap(), "--world", "3"]);
    assert!(e.contains("--world 3") && e.contains("3 worlds, numbered 0 to 2"), "{e}");
    let e = err(&[run.to_str().unwrap(), "--condition", "intrinsic", "--seed", "7"]);
    assert!(e.contains("--seed 7") && e.contains("seeds 1 to 1"), "{e}");
    let e = err(&[run.to_str().unwrap(), "--world", "0", "--first-trial", "3", "--trials", "2"]);
    assert!(e.contains("4 test trials"), "{e}");
    let e = err(&[run.to_str().unwrap(), "--world", "0", "--step", "2"]);
    assert!(e.contains("--step") && e.contains(".png"), "{e}");
    let empty = dir.path().join("merged");
    std::fs::create_dir(&empty).unwrap();
    std::fs::copy(run.join("curves.csv"), empty.join("curves.csv")).unwrap();
    let e = err(&[empty.to_str().unwrap(), "--world", "0"]);
    assert!(e.contains(&format!("{} has no checkpoint.bin", empty.display())), "{e}");
    let e = err(&[empty.to_str().unwrap(), "--world", "0", "--from-block", "500"]);
    assert!(e.contains("checkpoint.bin"), "{e}");
    std::fs::copy(run.join("checkpoint.bin"), empty.join("checkpoint.bin")).unwrap();
    let e = err(&[empty.to_str().unwrap(), "--world", "0", "--from-block", "500"]);
    assert!(e.contains("no snapshots.bin") && e.contains("--snapshot-every"), "{e}");
}

#[test]
fn a_resumed_run_keeps_the_same_snapshots_and_plot_adds_a_trial_per_condition() {
    let dir = tempfile::tempdir().unwrap();
    let whole = short_run(dir.path(), "whole", &[]);
    let part = short_run(dir.path(), "part", &["--until", "500"]);
    let o = cumulearn(&["resume", part.to_str().unwrap(), "-q"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(std::fs::read(part.join("snapshots.bin")).unwrap(), std::fs::read(whole.join("snapshots.bin")).unwrap());

    let o = cumulearn(&["plot", whole.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    for c in ["extrinsic", "sub-tasks", "intrinsic"] {
        let frames = svg_frames(&whole.join(format!("trial_{c}.svg")));
        assert!(frames.len() >= 2 && frames.iter().all(|f| f.0 == 0), "{c}: one trial");
        assert!(whole.join(format!("trial_{c}.png")).exists());
    }
}
