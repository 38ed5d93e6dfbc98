//! A curves row as curves.csv's text holds it: the fields `CurvesWriter` writes, each measure
//! with its decimals (`Measure::digits`), an empty field for a measure not known, a sweep
//! value in its shortest form. The one place that text is made, so that the writer,
//! `curves::as_written` and the Parquet conversion (which holds the text it converts against
//! these fields, so that `curves::to_csv` gives its bytes back) agree.

use super::measures::{self, Group, Row};
use super::metrics::BlockRow;

/// A row's measures up to `kept` as curves.csv writes them, in column order, each with its
/// decimals, an unknown one empty.
pub fn measure_fields(b: &BlockRow, kept: Group) -> impl Iterator<Item = String> + '_ {
    measures::kept(kept).map(|m| {
        let digits = m.digits;
        (m.get)(b).map_or(String::new(), |v| format!("{v:.digits$}"))
    })
}

/// Every field of `row` as curves.csv writes it, in column order: `measures::IDS`, the
/// measures up to `kept`, the sweep values.
pub fn fields(row: &Row, kept: Group) -> Vec<String> {
    let mut rec = vec![row.world.to_string(), row.condition.to_string(), row.seed.to_string(), row.trial.to_string()];
    rec.extend(measure_fields(&row.block, kept));
    rec.extend(row.axes.iter().map(|v| v.to_string()));
    rec
}
