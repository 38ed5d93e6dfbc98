//! A run's curves as Parquet, `curves.parquet`: what a big run's curves.csv becomes when the
//! run ends (`curves::finish`), 5 to 12 times smaller than the text, which pandas and polars
//! read in one call (`pandas.read_parquet`, `polars.read_parquet`). curves.csv stays the
//! journal while the run trains (appended, flushed, cut back by `resume`); this is written
//! from it, and `to_csv` gives its bytes back.
//!
//! Columns: curves.csv's, with its names, in its order. `world`, `seed` and `trial` are
//! unsigned 32-bit integers (delta-encoded), `condition` a string (dictionary), the measures
//! doubles (`measures::MEASURES`: the paper's required, a later group's nullable, an empty
//! CSV field a null), each sweep axis a double (dictionary). zstd, row groups of `ROW_GROUP` rows, data pages of up to
//! `PAGE_BYTES`.
//!
//! The values. The CSV writes each measure with d decimals (`Measure::digits`): 2 for the
//! percentages, 4 for the counts per trial (`fixations`), 6 for the means per step (`r_*`,
//! `p_distr`). The percentages and counts per trial take few values (a percentage of 50 test
//! trials has 51), which a dictionary holds whatever their bits: they are stored as the CSV's
//! doubles. The 6-decimal ones (`Measure::on_grid`) hardly repeat, and the double nearest a decimal has 52 bits of mantissa that no
//! compressor removes (they alone would cost 25 bytes a row). So a field m/10^6 is stored on a
//! grid: q = round(m·2^b / 10^d) / 2^b (exact integer arithmetic, halves away from zero), b
//! the least with 2^-b ≤ 10^-d, 20 for 6 decimals (`grid_bits`). |q − m/10^d| ≤ 2^-(b+1) =
//! 2^-21, under half the CSV's own step (never equal to it: 2^-b is not 10^-d). q has its low
//! mantissa bits zero, and byte-stream-split puts those zero bytes together for zstd: 2.1 to
//! 2.6 bytes a row for each such column, 13 bytes a row in all with the paper's and the trap
//! measures, about 27 with the gaze measures too (docs/outputs.md). A reader
//! outside the project sees q; `round(q, 6)` is the CSV's value. This module's reader gives
//! back exactly the double the CSV's text parses to, round(q·10^d) / 10^d (q·10^d is within
//! 0.48 of the integer m), so curves read from either file are equal bit for bit, and written
//! back as text they are the CSV's bytes. A value with |m| ≥ 2^40 (only a diverging
//! predictor's `p_distr` gets there) is kept as the CSV's double, off the grid; the reader
//! tells the two apart by |q·10^d| < 2^41.
//!
//! Only text in the form this version writes converts (a field with other decimals, an
//! exponent, a leading `+` or zero, an axis value not in its shortest form): anything else is
//! refused, naming the line and the column, so that `to_csv` always gives the bytes back.
//!
//! One job a file: `format` (the constants and how a value is stored), `write` (the rows
//! conversion from curves.csv), `read` (`ParquetCurves`) and `pages` (the page headers'
//! checks); `curves::to_csv` gives the text back.

mod format;
mod pages;
mod read;
mod write;

pub use format::{as_in_csv, grid_bits, stored, MAGIC, ROW_GROUP, ZSTD_LEVEL};
pub use read::{ParquetCurves, READER_BYTES, SLICE};
#[cfg(test)]
pub(crate) use write::from_csv_in_groups;
pub use write::{from_csv, Converted};

use std::fs;
use std::path::Path;

/// Whether the file at `path` starts as a Parquet file does.
pub fn is_parquet(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; 4];
    fs::File::open(path).and_then(|mut f| f.read_exact(&mut head)).is_ok() && &head == MAGIC
}
