//! `cumulearn plot` on synthetic run directories: the figures a run calls for are written as
//! SVG and PNG of the documented sizes, with the legend labels and condition colours, and bad
//! input is refused with the file named.

use cumulearn::commands::plot::{plot, SIZE, STACKED_SIZE};
use std::fmt::Write;
use std::path::{Path, PathBuf};

const HEADER: &str = "world,condition,seed,trial,perf,l_food,l_distr,touch,r_food,r_distr,r_touch";

/// The colours the figures give the conditions (a line's pixels have exactly this colour).
const EXTRINSIC: [u8; 3] = [204, 121, 167];
const SUB_TASKS: [u8; 3] = [230, 159, 0];
const INTRINSIC: [u8; 3] = [0, 114, 178];

/// A run directory whose curves.csv has `blocks` blocks of every (condition, seed, axis
/// value) world; perf rises by `gain` % a block, plus 2 % per seed.
fn run_dir(conditions: &[(&str, f64)], seeds: u32, blocks: u32, axis: Option<(&str, &[f64])>) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let (axis_name, values): (Option<&str>, &[f64]) = match axis {
        Some((name, values)) => (Some(name), values),
        None => (None, &[f64::NAN]),
    };
    let mut text = HEADER.to_string() + &axis_name.map(|a| format!(",{a}")).unwrap_or_default() + "\n";
    for block in 1..=blocks {
        let mut world = 0;
        for &v in values {
            for &(condition, gain) in conditions {
                for seed in 1..=seeds {
                    let perf = (gain * block as f64 + 2.0 * seed as f64).min(100.0);
                    write!(
                        text,
                        "{world},{condition},{seed},{},{perf:.2},{:.2},50.00,{:.2},0.010000,0.020000,0.030000",
                        500 * block,
                        perf / 2.0,
                        perf / 3.0
                    )
                    .unwrap();
                    text += &axis_name.map(|_| format!(",{v}")).unwrap_or_default();
                    text += "\n";
                    world += 1;
                }
            }
        }
    }
    std::fs::write(dir.path().join("curves.csv"), text).unwrap();
    dir
}

fn names(paths: &[PathBuf]) -> Vec<String> {
    paths.iter().map(|p| p.file_name().unwrap().to_string_lossy().into_owned()).collect()
}

/// Decodes a PNG: its size and whether any pixel has exactly `colour`.
fn png_size_and_has(path: &Path, colours: &[[u8; 3]]) -> ((u32, u32), Vec<bool>) {
    let mut reader = png::Decoder::new(std::fs::File::open(path).unwrap()).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb, "{}", path.display());
    let pixels: Vec<&[u8]> = buf[..info.buffer_size()].chunks(3).collect();
    ((info.width, info.height), colours.iter().map(|c| pixels.contains(&c.as_slice())).collect())
}

/// The texts of an SVG's `<text>` elements, trimmed.
fn svg_texts(path: &Path) -> Vec<String> {
    let svg = std::fs::read_to_string(path).unwrap();
    svg.split("<text")
        .skip(1)
        .map(|t| t[t.find('>').unwrap() + 1..t.find("</text>").unwrap()].trim().to_string())
        .collect()
}

fn assert_texts(path: &Path, labels: &[&str]) {
    let texts = svg_texts(path);
    for label in labels {
        assert!(texts.iter().any(|t| t == label), "{} has no text {label:?} among {texts:?}", path.display());
    }
}

#[test]
fn figures_of_a_run_without_sweep() {
    let run = run_dir(&[("extrinsic", 0.0), ("intrinsic", 5.0)], 2, 20, None);
    let written = plot(run.path(), run.path(), 1).unwrap();
    // No sub-tasks worlds, so no Fig. 4; no sweep, so no final_vs_* figure.
    assert_eq!(
        names(&written),
        [
            "fig3_performance.svg",
            "fig3_performance.png",
            "time_to_learn.svg",
            "time_to_learn.png",
            "fig5_intrinsic.svg",
            "fig5_intrinsic.png"
        ]
    );
    assert!(written.iter().all(|p| p.starts_with(run.path()) && std::fs::metadata(p).unwrap().len() > 1000));

    let (size, has) = png_size_and_has(&run.path().join("fig3_performance.png"), &[EXTRINSIC, SUB_TASKS, INTRINSIC]);
    assert_eq!(size, SIZE);
    assert_eq!(has, [true, false, true], "the two conditions' colours, not the absent one's");
    assert_texts(
        &run.path().join("fig3_performance.svg"),
        &[
            "extrinsic (2 seeds)",
            "intrinsic (2 seeds)",
            "Trials",
            "Performance (%)",
            "0",
            "100",
            "Performance: mean over seeds, band ±1 SD clipped to 0–100",
        ],
    );

    // Time to learn: intrinsic's seeds rise 5% a block from 2% and 4%, so their 10-block
    // means reach 50% at blocks 15 and 14; extrinsic's never.
    let (size, has) = png_size_and_has(&run.path().join("time_to_learn.png"), &[EXTRINSIC, INTRINSIC]);
    assert_eq!((size, has), (SIZE, vec![true, true]));
    assert_texts(
        &run.path().join("time_to_learn.svg"),
        &["extrinsic (0/2)", "intrinsic (2/2)", "Trials", "Seeds that reached 50% (%)"],
    );

    let (size, _) = png_size_and_has(&run.path().join("fig5_intrinsic.png"), &[]);
    assert_eq!(size, STACKED_SIZE);
    assert_texts(
        &run.path().join("fig5_intrinsic.svg"),
        &[
            "L-Food",
            "L-Distr",
            "Touch",
            "R-Food",
            "R-Distr",
            "R-Touch",
            "Test trials (%)",
            "Reinforcement per step",
            "Behaviour in the intrinsic condition: mean over 2 seeds",
        ],
    );
}

#[test]
fn sweep_axis_gives_figures_per_point_and_final_performance_against_the_axis() {
    let run = run_dir(&[("sub-tasks", 1.0), ("intrinsic", 5.0)], 2, 20, Some(("learning.Re", &[5.0, 15.0])));
    let out = run.path().join("figures");
    let written = plot(run.path(), &out, 3).unwrap();
    let mut expected = Vec::new();
    for re in ["5", "15"] {
        for fig in ["fig3_performance", "time_to_learn", "fig4_sub-tasks", "fig5_intrinsic"] {
            expected.extend([format!("{fig}_learning_Re_{re}.svg"), format!("{fig}_learning_Re_{re}.png")]);
        }
    }
    expected.extend(["final_vs_learning_Re.svg".to_string(), "final_vs_learning_Re.png".to_string()]);
    assert_eq!(names(&written), expected);
    assert!(written.iter().all(|p| p.starts_with(&out) && p.exists()), "all into --out");
    assert!(!run.path().join("fig3_performance_learning_Re_5.png").exists());

    let (size, has) = png_size_and_has(&out.join("final_vs_learning_Re.png"), &[EXTRINSIC, SUB_TASKS, INTRINSIC]);
    assert_eq!((size, has), (SIZE, vec![false, true, true]));
    // Ticks at the swept values of Re.
    assert_texts(
        &out.join("final_vs_learning_Re.svg"),
        &["sub-tasks", "intrinsic", "Re", "5", "15", "Final performance (%)"],
    );
    let texts = svg_texts(&out.join("fig3_performance_learning_Re_15.svg"));
    assert!(
        texts[0].contains("running mean over 3 blocks") && texts[0].ends_with("(learning.Re = 15)"),
        "{}",
        texts[0]
    );
}

#[test]
fn a_partly_written_file_is_plotted() {
    let run = run_dir(&[("intrinsic", 5.0)], 2, 4, None);
    let path = run.path().join("curves.csv");
    let mut text = std::fs::read_to_string(&path).unwrap();
    // Block 5 written for seed 1 only, and seed 2's row cut off mid-line.
    text += "0,intrinsic,1,2500,30.00,1.00,2.00,3.00,0.1,0.2,0.3\n1,intrinsic,2,25";
    std::fs::write(&path, text).unwrap();
    assert_eq!(plot(run.path(), run.path(), 1).unwrap().len(), 6);
}

#[test]
fn missing_or_garbled_curves_are_refused_with_the_file_named() {
    let dir = tempfile::tempdir().unwrap();
    let e = plot(dir.path(), dir.path(), 1).unwrap_err().to_string();
    assert!(e.contains("cannot read") && e.contains(&dir.path().join("curves.csv").display().to_string()), "{e}");

    std::fs::write(
        dir.path().join("curves.csv"),
        format!("{HEADER}\n0,intrinsic,1,500,12.00,1,2,3,0.1,0.2,0.3\n1,intrinsic,2,500,1x,1,2,3,0.1,0.2,0.3\n"),
    )
    .unwrap();
    let e = plot(dir.path(), dir.path(), 1).unwrap_err().to_string();
    assert!(e.contains("curves.csv, line 3: column `perf`: `1x` is not a number"), "{e}");
    assert!(std::fs::read_dir(dir.path()).unwrap().count() == 1, "nothing drawn");
}

#[test]
fn the_binary_prints_the_paths_it_writes() {
    let run = run_dir(&[("sub-tasks", 1.0)], 1, 3, None);
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_cumulearn"))
        .args(["plot", run.path().to_str().unwrap(), "--smooth", "2"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let printed: Vec<PathBuf> = String::from_utf8(o.stdout).unwrap().lines().map(PathBuf::from).collect();
    assert_eq!(
        names(&printed),
        [
            "fig3_performance.svg",
            "fig3_performance.png",
            "time_to_learn.svg",
            "time_to_learn.png",
            "fig4_sub-tasks.svg",
            "fig4_sub-tasks.png"
        ]
    );
    assert!(printed.iter().all(|p| p.exists()));
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_cumulearn"))
        .args(["plot", run.path().to_str().unwrap(), "--smooth", "0"])
        .output()
        .unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stderr).contains("--smooth"));
}

#[test]
fn every_file_plot_writes_is_a_figure_the_cleaner_removes() {
    // Every condition at two sweep points: each kind of figure but the rendered trials (which
    // need a checkpoint: tests/suite/cli.rs) is written, and `train --force` would remove each.
    use cumulearn::run_dir::dir::Figure;
    use cumulearn::run_dir::RunDir;
    let conditions = [("extrinsic", 0.0), ("sub-tasks", 1.0), ("intrinsic", 5.0), ("progress", 4.0)];
    let run = run_dir(&conditions, 2, 20, Some(("learning.Re", &[5.0, 15.0])));
    let written = plot(run.path(), run.path(), 1).unwrap();
    let mut on_disk: Vec<String> = std::fs::read_dir(run.path())
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n != "curves.csv")
        .collect();
    on_disk.sort();
    let mut reported = names(&written);
    reported.sort();
    assert_eq!(on_disk, reported, "plot reports the files it writes");
    // Two axes add the axis ranking and the heatmaps.
    let two = two_axis_sweep(&[5.0, 15.0], &[0.1, 0.2]);
    let mut two_written = names(&plot(two.path(), two.path(), 1).unwrap());
    on_disk.append(&mut two_written);
    let kinds: Vec<Option<Figure>> = on_disk.iter().map(|n| Figure::of(n)).collect();
    assert!(kinds.iter().all(Option::is_some), "{on_disk:?}");
    for kind in Figure::ALL.into_iter().filter(|&f| f != Figure::Trial) {
        assert!(kinds.contains(&Some(kind)), "no {kind:?} among {on_disk:?}");
    }
    for dir in [run.path(), two.path()] {
        RunDir::open(dir).unwrap().clear().unwrap();
        let left: Vec<_> =
            std::fs::read_dir(dir).unwrap().flatten().filter(|e| e.file_name() != ".cumulearn.lock").collect();
        assert!(left.is_empty(), "{left:?}");
    }
}

/// Curves of a 2-axis sweep, 2 intrinsic seeds per point, flat at perf = 2 Re + eta + seed.
fn two_axis_sweep(re: &[f64], eta: &[f64]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let mut text = format!("{HEADER},fixations,p_distr,learning.Re,learning.eta_a_arm\n");
    for block in 1..=12 {
        let mut world = 0;
        for &r in re {
            for &e in eta {
                for seed in 1..=2 {
                    let perf = (2.0 * r + e + seed as f64).min(100.0);
                    writeln!(
                        text,
                        "{world},intrinsic,{seed},{},{perf:.2},1.00,2.00,3.00,0.1,0.2,0.3,1.5,0.25,{r},{e}",
                        500 * block
                    )
                    .unwrap();
                    world += 1;
                }
            }
        }
    }
    std::fs::write(dir.path().join("curves.csv"), text).unwrap();
    dir
}

#[test]
fn a_large_sweep_gets_figures_for_its_best_points_and_a_mark_per_world_per_axis() {
    use cumulearn::commands::plot::{plot_with, PlotOptions};
    let re = [1.0, 2.0, 4.0, 8.0, 16.0, 32.0];
    let eta: Vec<f64> = (0..9).map(|i| 0.01 * (i + 1) as f64).collect();
    let run = two_axis_sweep(&re, &eta);
    let out = run.path().join("figures");
    let opts = PlotOptions { top: 2, ..PlotOptions::new(1) };
    let written = names(&plot_with(run.path(), &out, &opts).unwrap());
    // 54 points: Figs. 3 and 5 only for the best two (Re 32 with the two largest eta), and
    // one figure per axis.
    let per_point: Vec<&String> = written.iter().filter(|n| n.starts_with("fig")).collect();
    assert_eq!(per_point.len(), 2 * 2 * 2, "{written:?}");
    assert!(
        per_point
            .iter()
            .all(|n| n.contains("Re_32_learning_eta_a_arm_0_08") || n.contains("Re_32_learning_eta_a_arm_0_09")),
        "{per_point:?}"
    );
    assert_eq!(written.iter().filter(|n| n.starts_with("final_vs_")).count(), 4);
    // The axes ranked: Re first (perf rises with it, rho near 1), eta second; the heatmap of
    // the two, one cell per (Re, eta bin), its mean and its worlds written in it: Re 32 and
    // 16 at about 65.5 and 33.5.
    assert!(
        written.contains(&"axis_importance.svg".to_string()) && written.contains(&"heatmap_intrinsic.png".to_string())
    );
    let texts = svg_texts(&out.join("axis_importance.svg"));
    let at = |t: &str| texts.iter().position(|x| x == t);
    assert!(at("Re").is_some() && at("Re") < at("eta_a_arm"), "{texts:?}");
    let cells = svg_texts(&out.join("heatmap_intrinsic.svg"));
    assert!(
        cells.iter().any(|t| t == "66") && cells.iter().any(|t| t == "34") && cells.iter().any(|t| t == "n 2"),
        "{cells:?}"
    );
    // 9 lines of Re (one per eta) are too many to tell apart: one mark per world instead.
    let texts = svg_texts(&out.join("final_vs_learning_Re.svg"));
    assert!(texts[0].contains("log scale; circles: worlds"), "{}", texts[0]);
    // Points named on the command line instead of the best.
    let named = PlotOptions {
        points: vec![vec![("learning.Re".into(), 4.0), ("learning.eta_a_arm".into(), 0.03)]],
        ..opts.clone()
    };
    let written = names(&plot_with(run.path(), &run.path().join("named"), &named).unwrap());
    let per_point: Vec<&String> = written.iter().filter(|n| n.starts_with("fig")).collect();
    assert_eq!(per_point.len(), 4, "{written:?}");
    assert!(per_point.iter().all(|n| n.contains("Re_4_learning_eta_a_arm_0_03")), "{per_point:?}");
    let bad = PlotOptions { points: vec![vec![("learning.Re".into(), 5.0)]], ..opts.clone() };
    let e = plot_with(run.path(), &run.path().join("bad"), &bad).unwrap_err().to_string();
    assert!(e.contains("--point learning.Re=5: no such point"), "{e}");
    let bad = PlotOptions { points: vec![vec![("learning.eta_p".into(), 5.0)]], ..opts };
    let e = plot_with(run.path(), &run.path().join("bad"), &bad).unwrap_err().to_string();
    assert!(e.contains("`learning.eta_p` is not a sweep axis"), "{e}");
}

#[test]
fn the_outputs_docs_figures_table_is_every_figure_plot_names() {
    use cumulearn::run_dir::dir::Figure;
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/outputs.md")).unwrap();
    let table = doc.split("| prefix | what it shows |").nth(1).expect("the figures table in docs/outputs.md");
    let rows: Vec<&str> = table
        .lines()
        .skip(2)
        .take_while(|l| l.trim_start().starts_with('|'))
        .map(|l| l.trim().trim_start_matches("| `").split('`').next().unwrap())
        .collect();
    let want: Vec<&str> = Figure::ALL.iter().map(|f| f.prefix()).collect();
    assert_eq!(rows, want, "docs/outputs.md's figures table against run_dir::dir::Figure");
}
