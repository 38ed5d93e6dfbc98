//! What a run says on stderr as it trains: a bar on a terminal, a line a minute where stderr
//! is a file or a pipe, and once, after the first block, its size, memory and time to the end.

use crate::experiment::batch::Batch;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::time::Instant;

/// A bar on a terminal; where stderr is a file or a pipe (batch jobs, CI), a line a minute.
pub struct Progress {
    bar: Option<ProgressBar>,
    lines: bool,
    first: u32,
    total: u32,
    start: Instant,
    last_line: Instant,
    /// The size and estimated time, said once after this session's first block.
    estimated: bool,
}

impl Progress {
    pub fn new(enabled: bool, first: u32, total: u32) -> Progress {
        let terminal = std::io::stderr().is_terminal();
        let bar = (enabled && terminal).then(|| {
            let bar = ProgressBar::new(total as u64).with_position(first as u64);
            bar.set_style(
                ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:40}] {pos}/{len} trials ({rate}, {eta} left) {msg}",
                )
                .unwrap()
                .with_key("rate", |s: &indicatif::ProgressState, w: &mut dyn std::fmt::Write| {
                    write!(w, "{:.0} trials/s", s.per_sec()).unwrap()
                })
                .progress_chars("=> "),
            );
            bar.reset_eta();
            bar
        });
        Progress {
            bar,
            lines: enabled && !terminal,
            first,
            total,
            start: Instant::now(),
            last_line: Instant::now(),
            estimated: !enabled,
        }
    }

    /// Once, after the first block: how many worlds, the memory they take and the time the
    /// run will take at the first block's pace (it includes the first block's warm-up).
    pub fn first_block(&mut self, batch: &Batch, secs: f64, done: u32, stop: u32) {
        if std::mem::replace(&mut self.estimated, true) || done >= stop {
            return;
        }
        let run = &batch.run;
        let bytes = batch.worlds.len() as u64 * crate::experiment::memory::per_world_of(&batch.grids, run, false);
        let size = if bytes >= 1 << 30 {
            format!("{:.1} GiB", bytes as f64 / (1u64 << 30) as f64)
        } else {
            format!("{:.1} MiB", bytes as f64 / (1u64 << 20) as f64)
        };
        let blocks_left = (stop - done).div_ceil(run.test_every) as f64;
        let line = format!(
            "{} worlds, {size} in memory; the first block took {secs:.2} s: about {} for the {} trials to go",
            crate::text::with_commas(batch.worlds.len() as u64),
            clock(secs * blocks_left),
            crate::text::with_commas((stop - done) as u64),
        );
        match &self.bar {
            Some(bar) => bar.println(line),
            None => eprintln!("{line}"),
        }
    }

    /// A line beside the bar (or on stderr without one).
    pub fn say(&self, line: String) {
        match &self.bar {
            Some(bar) => bar.println(line),
            None if self.lines => eprintln!("{line}"),
            None => {}
        }
    }

    pub fn update(&mut self, done: u32, mean_perf: f64) {
        if let Some(bar) = &self.bar {
            bar.set_message(format!("mean perf {mean_perf:.1}%"));
            bar.set_position(done as u64);
        } else if self.lines && (self.last_line.elapsed().as_secs() >= 60 || done == self.total) {
            let secs = self.start.elapsed().as_secs_f64();
            let rate = (done - self.first) as f64 / secs.max(1e-9);
            let eta = if rate > 0.0 { (self.total - done) as f64 / rate } else { f64::INFINITY };
            eprintln!(
                "{} {done}/{} trials ({:.0}%), {rate:.0} trials/s, {} left, mean perf {mean_perf:.1}%",
                clock(secs),
                self.total,
                100.0 * done as f64 / self.total as f64,
                clock(eta)
            );
            self.last_line = Instant::now();
        }
    }

    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

/// Seconds as h:mm:ss.
fn clock(secs: f64) -> String {
    if !secs.is_finite() {
        return "?".into();
    }
    let s = secs.round() as u64;
    format!("{}:{:02}:{:02}", s / 3600, s / 60 % 60, s % 60)
}
