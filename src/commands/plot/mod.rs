//! `cumulearn plot`: the paper's Figs. 3–6 (§3) drawn from a run's curves.csv, each figure
//! written as SVG and PNG. A file still being written is fine: an unfinished last row is
//! dropped and each group is cut to the blocks all its seeds have. A finished run with its
//! checkpoint also gets one rendered test trial per condition (replayed by `render`). Every
//! file is named by its `run_dir::dir::Figure`.

use crate::commands::render::{self, Noise, TrialChoice};
use crate::error::{Error, Result};
use crate::experiment::config::Condition;
use crate::run_dir::dir::Figure;
use crate::run_dir::metrics::{mean, BlockRow, FINAL_BLOCKS};
use crate::run_dir::reader::RunSize;
use crate::run_dir::Curves;

mod draw;
mod figures;
mod groups;
mod importance;
mod time_to_learn;

use draw::save;
pub use draw::{SIZE, STACKED_SIZE};
use figures::{Behaviour, FinalVsAxis, Performance, Trap};
use groups::{file_safe, groups, Group, Place};
use std::path::{Path, PathBuf};

/// Which figures `plot` draws.
#[derive(Clone, Debug, PartialEq)]
pub struct PlotOptions {
    /// Running mean over this many test blocks per seed before averaging (1: none).
    pub smooth: usize,
    /// Per-point Figs. 3–5 for the this many best sweep points (by the best mean final
    /// performance of their conditions); every point where the sweep has no more.
    pub top: usize,
    /// Per-point figures for these points instead, each as (axis, value) pairs.
    pub points: Vec<Vec<(String, f64)>>,
}

impl PlotOptions {
    /// Per-point figures for up to `DEFAULT_TOP` points.
    pub fn new(smooth: usize) -> PlotOptions {
        PlotOptions { smooth, top: DEFAULT_TOP, points: Vec::new() }
    }
}

/// How many sweep points get their own Figs. 3–5 by default.
pub const DEFAULT_TOP: usize = 4;

/// Draws every figure the run has data for into `out` and returns the files written.
pub fn plot(run_dir: &Path, out: &Path, smooth: usize) -> Result<Vec<PathBuf>> {
    plot_with(run_dir, out, &PlotOptions::new(smooth))
}

/// `plot` with the per-point figures chosen by `opts`: a sweep of thousands of points gets
/// its per-axis figures and the figures of a few points, not thousands of files.
pub fn plot_with(run_dir: &Path, out: &Path, opts: &PlotOptions) -> Result<Vec<PathBuf>> {
    let smooth = opts.smooth;
    let run = crate::run_dir::RunDir::read(run_dir);
    // Two passes over the curves, neither holding them all: every world's last blocks (its
    // final performance, for the sweep's figures and the choice of points), then the whole
    // curves of the worlds at the points drawn.
    let size = run_size(run_dir)?;
    let (curves, longest) = Curves::tails(run.curves_reader(size)?, FINAL_BLOCKS)?;
    let groups = groups(&curves);
    let points: Vec<Vec<f64>> = chosen_points(&curves.axes, &groups, opts)?.into_iter().map(|p| p.to_vec()).collect();
    let drawn = curves.worlds.iter().filter(|w| points.contains(&w.axes)).count() as u64;
    let per_world = (longest as u64) * (std::mem::size_of::<BlockRow>() + 4) as u64 + 256;
    crate::experiment::memory::refuse_bytes_with(
        &format!(
            "plot's figures of {} sweep point{} ({} worlds of {longest} test blocks each)",
            points.len(),
            if points.len() == 1 { "" } else { "s" },
            crate::text::with_commas(drawn)
        ),
        drawn.saturating_mul(per_world),
        "fewer points (`--top`, `--point`) need less",
    )?;
    let whole = Curves::gather(run.curves_reader(size)?, |row| points.contains(&row.axes))?;
    let whole_groups = self::groups(&whole);
    std::fs::create_dir_all(out).map_err(|source| Error::Write { path: out.to_path_buf(), source })?;
    let mut written = Vec::new();
    for point in &points {
        let at: Vec<&Group> = whole_groups.iter().filter(|g| g.axes == *point).collect();
        let place = Place::new(&curves.axes, point);
        written.extend(save(
            &Performance { groups: &at, place: &place, smooth },
            out,
            &Figure::Performance.name(&place.suffix),
        )?);
        written.extend(save(
            &time_to_learn::TimeToLearn::new(&at, &place),
            out,
            &Figure::TimeToLearn.name(&place.suffix),
        )?);
        // Fig. 5's measures for the progress condition too (beyond the paper).
        let behaviour = [
            (Figure::SubTasks, Condition::SubTasks),
            (Figure::Intrinsic, Condition::Intrinsic),
            (Figure::Progress, Condition::Progress),
        ];
        for (fig, condition) in behaviour {
            if let Some(group) = at.iter().find(|g| g.condition == condition) {
                written.extend(save(&Behaviour { group, place: &place, smooth }, out, &fig.name(&place.suffix))?);
            }
        }
        // How far the distractor holds the eye, where the curves measure it.
        if Trap::has_data(&at) {
            written.extend(save(&Trap { groups: &at, place: &place }, out, &Figure::Trap.name(&place.suffix))?);
        }
    }
    for axis in 0..curves.axes.len() {
        written.extend(save(
            &FinalVsAxis::new(&curves.axes, axis, &groups),
            out,
            &Figure::FinalVs.name(&file_safe(&curves.axes[axis])),
        )?);
    }
    // Many axes and points: which axes matter, and the two that matter most against each other.
    let distinct = |a: usize| {
        let mut v: Vec<u64> = groups.iter().map(|g| g.axes[a].to_bits()).collect();
        v.sort_unstable();
        v.dedup();
        v.len()
    };
    let varied = (0..curves.axes.len()).filter(|&a| distinct(a) >= 2).count();
    if varied >= 2 {
        let ranked = importance::AxisImportance::new(&curves.axes, &groups);
        written.extend(save(&ranked, out, &Figure::Importance.name(""))?);
        let order: Vec<usize> = ranked.order().into_iter().filter(|&a| distinct(a) >= 2).collect();
        let mut conditions: Vec<Condition> = groups.iter().map(|g| g.condition).collect();
        conditions.sort();
        conditions.dedup();
        for c in conditions {
            if let Some(map) = importance::Heatmap::new(&curves.axes, [order[0], order[1]], &groups, c) {
                written.extend(save(&map, out, &Figure::Heatmap.name(c.name()))?);
            }
        }
    }
    // What the curves describe, seen: one test trial per condition (a finished run's).
    if run.has_summary() {
        written.extend(trials(run_dir, out)?);
    }
    Ok(written)
}

/// A run's size by its config.toml, which bounds its curves; `None` where it has none (a
/// merged run).
fn run_size(run_dir: &Path) -> Result<Option<RunSize>> {
    let run = crate::run_dir::RunDir::read(run_dir);
    let Some(config) = crate::experiment::config::Config::of_run(&run)? else {
        return Ok(None);
    };
    let shard = run.shard()?.unwrap_or(crate::experiment::shard::Shard::WHOLE);
    let worlds = shard.len(crate::experiment::batch::Batch::count(&config));
    Ok(Some(RunSize { worlds, trials: config.run.trials, file: "config.toml" }))
}

/// One test trial per condition — its first world's (the first seed), the first test trial
/// of the checkpoint's block — as an animated SVG and a PNG contact sheet, `trial_<condition>`
/// in `out`, from one read of the checkpoint. A run without a checkpoint (merged, or from a
/// clone without its checkpoints) has none to render: nothing is written.
fn trials(run_dir: &Path, out: &Path) -> Result<Vec<PathBuf>> {
    if !crate::run_dir::RunDir::read(run_dir).has_checkpoint() {
        return Ok(Vec::new());
    }
    // The figures do not need the checkpoint: one this version cannot read (an older format)
    // leaves the trials out, saying why, rather than the figures.
    let checkpoint = match render::load_checkpoint(run_dir) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("note: no rendered trials: {e}");
            return Ok(Vec::new());
        }
    };
    let src = render::Source::of(run_dir, checkpoint)?;
    let choice = TrialChoice { trials: 1, first_trial: 0, noise: Noise::Test, from_block: None };
    let mut written = Vec::new();
    for &condition in &src.batch.run.conditions {
        let Some(world) = src.batch.worlds.iter().position(|w| w.condition == condition) else { continue };
        let (p, drawn) = render::replay_stages(&src, world, choice)?;
        let film = render::film(&src, world, &p, choice.noise, &drawn);
        let name = Figure::Trial.name(condition.name());
        let (svg, png) = (out.join(format!("{name}.svg")), out.join(format!("{name}.png")));
        render::svg::write(&film, &svg)?;
        render::bitmap::write_sheet(&film, &png)?;
        written.extend([svg, png]);
    }
    Ok(written)
}

/// The sweep points that get their own figures, in sweep order: those named in `opts`, else
/// the `opts.top` best by the best group mean of final performance (every point if no more).
fn chosen_points<'a>(axes: &[String], groups: &'a [Group], opts: &PlotOptions) -> Result<Vec<&'a [f64]>> {
    let mut points: Vec<&[f64]> = groups.iter().map(|g| g.axes.as_slice()).collect();
    points.dedup();
    if !opts.points.is_empty() {
        let mut chosen = Vec::new();
        for named in &opts.points {
            let describe = || named.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(",");
            if let Some((k, _)) = named.iter().find(|(k, _)| !axes.contains(k)) {
                return Err(Error::PlotPoint {
                    point: describe(),
                    why: format!("`{k}` is not a sweep axis of the run ({})", axes.join(", ")),
                });
            }
            let hit = points
                .iter()
                .position(|p| named.iter().all(|(k, v)| p[axes.iter().position(|a| a == k).expect("checked")] == *v));
            match hit {
                Some(i) => chosen.push(i),
                None => {
                    return Err(Error::PlotPoint {
                        point: describe(),
                        why: "no such point in the run (`report --top` lists the best)".into(),
                    })
                }
            }
        }
        chosen.sort_unstable();
        chosen.dedup();
        return Ok(chosen.into_iter().map(|i| points[i]).collect());
    }
    if points.len() <= opts.top {
        return Ok(points);
    }
    let score = |p: &[f64]| {
        groups
            .iter()
            .filter(|g| g.axes == p)
            .map(|g| {
                mean(
                    &g.worlds
                        .iter()
                        .map(|w| {
                            crate::run_dir::metrics::final_value(&w.rows.iter().map(|r| r.perf).collect::<Vec<_>>())
                        })
                        .collect::<Vec<_>>(),
                )
            })
            .fold(f64::NEG_INFINITY, f64::max)
    };
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by(|&a, &b| score(points[b]).total_cmp(&score(points[a])).then(a.cmp(&b)));
    let mut chosen: Vec<usize> = order.into_iter().take(opts.top).collect();
    chosen.sort_unstable();
    Ok(chosen.into_iter().map(|i| points[i]).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run_dir::curves::testing::{curves_from, row, HEADER};
    use crate::run_dir::metrics::interval;

    #[test]
    fn final_performance_per_condition_along_an_axis() {
        // Two seeds at each Re; perf is constant over 12 blocks so the final value is that constant.
        let mut text = format!("{HEADER},learning.Re\n");
        for block in 1..=12 {
            for (world, (condition, seed, re, perf)) in [
                ("intrinsic", 1, 5, 60.0),
                ("intrinsic", 2, 5, 80.0),
                ("intrinsic", 1, 45, 90.0),
                ("intrinsic", 2, 45, 90.0),
                ("extrinsic", 1, 5, 0.0),
                ("extrinsic", 2, 5, 2.0),
            ]
            .into_iter()
            .enumerate()
            {
                text += &format!("{},{re}\n", row(world, condition, seed, 500 * block, perf).trim_end());
            }
        }
        let c = curves_from(&text).unwrap();
        let fig = FinalVsAxis::new(&c.axes, 0, &groups(&c));
        assert!(fig.log, "5 to 45 spans a factor 9");
        type Line = (Condition, Vec<(f64, f64, usize)>);
        let lines: Vec<Line> = fig
            .lines
            .iter()
            .map(|l| (l.condition, l.points.iter().map(|(v, i)| (*v, i.mean, i.n)).collect()))
            .collect();
        assert_eq!(
            lines,
            vec![
                (Condition::Extrinsic, vec![(5.0, 1.0, 2)]),
                (Condition::Intrinsic, vec![(5.0, 70.0, 2), (45.0, 90.0, 2)])
            ]
        );
        let expected = interval(&[60.0, 80.0]);
        assert_eq!(fig.lines[1].points[0].1, expected);
        assert_eq!(fig.lines[1].label, "intrinsic");
        assert_eq!(fig.lines[1].seeds, vec![vec![60.0, 80.0], vec![90.0, 90.0]]);
    }
}
