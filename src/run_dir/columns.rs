//! The layout of a run's curves, which curves.csv and curves.parquet share: the columns, the
//! decimals each measure is written with, and one row.

use crate::records::Condition;
use crate::run_dir::metrics::BlockRow;

/// The columns every curves.csv starts with.
pub const COLUMNS: [&str; 11] =
    ["world", "condition", "seed", "trial", "perf", "l_food", "l_distr", "touch", "r_food", "r_distr", "r_touch"];

/// The trap measures' columns, next after `COLUMNS` (`BlockRow::fixations`, `p_distr`; the
/// latter empty in a block without a test step on the distractor). Curves written before
/// they were kept lack them, and a run continued keeps its file's columns.
pub const TRAP_COLUMNS: [&str; 2] = ["fixations", "p_distr"];

/// The decimals of each measure as curves.csv writes it, in column order (after `COLUMNS`'
/// first four): percentages 2, mean reinforcements 6, fixations 4, p_distr 6.
pub const DIGITS: [usize; 9] = [2, 2, 2, 2, 6, 6, 6, 4, 6];

/// One row of curves.csv: one world's measures in one test block.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub world: usize,
    pub condition: Condition,
    pub seed: u32,
    /// Training trials done before the block.
    pub trial: u32,
    pub block: BlockRow,
    /// Values of the sweep axes, in the header's order.
    pub axes: Vec<f64>,
}
