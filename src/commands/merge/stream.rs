//! A merge's rows: each input's curves checked in a first pass (the order training writes,
//! every world the same blocks) and then streamed into the merged curves, run after run or,
//! for shards, interleaved by a k-way merge on trial and world. One row (a Parquet slice) per
//! input is in memory at a time.

use super::input::{merge_error, Input, Order};
use crate::error::Result;
use crate::run_dir::reader::CurvesReader;
use crate::run_dir::{CurvesWriter, Row, RunDir, Summary};
use std::path::Path;

/// A run's curves opened row by row, refused past the rows its summary allows (a world
/// tests at most once a trial).
pub(super) fn open_rows(run: &RunDir, summary: &Summary) -> Result<CurvesReader> {
    run.curves_reader(Some(summary.size()))
}

/// The training trials of a run's test blocks, checked as its rows pass: in the order
/// training writes them (by test block, then world), every world with the first's blocks.
pub(super) fn block_trials(mut reader: CurvesReader, dir: &Path) -> Result<Vec<u32>> {
    let (mut trials, mut first, mut last) = (Vec::new(), None, None);
    let mut count: std::collections::HashMap<usize, usize> = std::collections::HashMap::new();
    while let Some(row) = reader.next_row()? {
        let key = (row.trial, row.world);
        if last.is_some_and(|l| l >= key) {
            let message = "its rows are not in the order training writes them (by test block, then world)".into();
            return Err(reader.error(reader.line(), message));
        }
        last = Some(key);
        let first = *first.get_or_insert(row.world);
        let k = count.entry(row.world).or_insert(0);
        if row.world == first {
            trials.push(row.trial);
        } else if trials.get(*k) != Some(&row.trial) {
            return Err(merge_error(format!(
                "{}: world {} has other test blocks than world {first} (an unfinished run?)",
                dir.display(),
                row.world
            )));
        }
        *k += 1;
    }
    if let Some((w, _)) = count.iter().find(|(_, &k)| k != trials.len()) {
        return Err(merge_error(format!(
            "{}: world {w} has other test blocks than world {} (an unfinished run?)",
            dir.display(),
            first.expect("a world was read")
        )));
    }
    if trials.is_empty() {
        return Err(reader.error(1, "no test blocks yet".into()));
    }
    Ok(trials)
}

/// The inputs' rows streamed into `out` in `order`, a batch at a time: one row (a slice of a
/// Parquet file) per input in memory, however large the runs.
pub(super) fn write_rows(inputs: &[Input], order: Order, out: &mut CurvesWriter) -> Result<()> {
    const BATCH: usize = 4096;
    let mut batch: Vec<Row> = Vec::with_capacity(BATCH);
    let flush = |batch: &mut Vec<Row>, out: &mut CurvesWriter| -> Result<()> {
        out.write_rows(batch)?;
        batch.clear();
        Ok(())
    };
    match order {
        Order::RunByRun => {
            let mut offset = 0;
            for i in inputs {
                let mut reader = open_rows(&i.run, &i.summary)?;
                while let Some(row) = reader.next_row()? {
                    batch.push(Row { world: row.world + offset, ..row });
                    if batch.len() == BATCH {
                        flush(&mut batch, out)?;
                    }
                }
                offset += i.summary.worlds;
            }
        }
        Order::ByBlockThenWorld => {
            raise_open_files(inputs.len());
            let mut readers = inputs.iter().map(|i| open_rows(&i.run, &i.summary)).collect::<Result<Vec<_>>>()?;
            // The next row of each shard, smallest (trial, world) first.
            let mut heads = Heads { heap: std::collections::BinaryHeap::new(), rows: vec![None; inputs.len()] };
            for (k, r) in readers.iter_mut().enumerate() {
                heads.pull(r, k)?;
            }
            while let Some((_, k)) = heads.heap.pop() {
                batch.push(heads.rows[k].take().expect("a head has its row"));
                if batch.len() == BATCH {
                    flush(&mut batch, out)?;
                }
                heads.pull(&mut readers[k], k)?;
            }
        }
    }
    flush(&mut batch, out)
}

/// The next row of each shard's reader, and a heap of their keys, smallest first.
struct Heads {
    heap: std::collections::BinaryHeap<(std::cmp::Reverse<(u32, usize)>, usize)>,
    rows: Vec<Option<Row>>,
}

impl Heads {
    /// Reader `k`'s next row, if it has one, among the heads.
    fn pull(&mut self, reader: &mut CurvesReader, k: usize) -> Result<()> {
        if let Some(r) = reader.next_row()? {
            self.heap.push((std::cmp::Reverse((r.trial, r.world)), k));
            self.rows[k] = Some(r);
        }
        Ok(())
    }
}

/// Lets the process hold a file open per shard and a few more, as far as the hard limit
/// allows (a batch of thousands of shards passes the usual soft limit of 1,024).
fn raise_open_files(files: usize) {
    let mut limit = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
    // SAFETY: getrlimit and setrlimit read and write the struct given, nothing else.
    unsafe {
        if libc::getrlimit(libc::RLIMIT_NOFILE, &mut limit) == 0 && (limit.rlim_cur as usize) < files + 64 {
            limit.rlim_cur = limit.rlim_max.min((files + 64) as libc::rlim_t);
            libc::setrlimit(libc::RLIMIT_NOFILE, &limit);
        }
    }
}
