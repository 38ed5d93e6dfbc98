//! A finished run's curves turned from the form they are in (curves.csv, curves.csv.gz or
//! curves.parquet) into another, without training (`cumulearn convert`). Each step writes the
//! new file beside the old, syncs it and renames it into place before the old one goes, so
//! that a crash leaves the curves whole, in one form or in both (the reader then takes
//! curves.csv first, `RunDir::curves_path`).

use super::atomic::{commit, remove_file, tmp_path};
use super::curves::{self, CurvesFormat};
use super::parquet::{self, Converted};
use crate::error::{Error, Result, RunDirError};
use std::fs;
use std::path::Path;

/// What `curves` did: the form the curves were in and the form they are in now, with sizes.
#[derive(Debug, PartialEq)]
pub struct Conversion {
    pub from: CurvesFormat,
    pub to: CurvesFormat,
    pub from_bytes: u64,
    pub to_bytes: u64,
}

impl std::fmt::Display for Conversion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mb = |b: u64| b as f64 / 1e6;
        let (a, b) = (file_name(self.from), file_name(self.to));
        if self.from == self.to {
            return write!(f, "{a} kept: the curves are in that form already ({:.1} MB)", mb(self.from_bytes));
        }
        write!(f, "{a} as {b}: {:.1} MB to {:.1} MB", mb(self.from_bytes), mb(self.to_bytes))
    }
}

/// The file a form is held in.
pub fn file_name(format: CurvesFormat) -> &'static str {
    match format {
        CurvesFormat::Csv => "curves.csv",
        CurvesFormat::Gz => "curves.csv.gz",
        CurvesFormat::Parquet => "curves.parquet",
    }
}

/// Turns the curves at `from` (as `RunDir::curves_path` finds them) into `to`, beside them in
/// the same directory. Text that Parquet would not give back byte for byte is refused,
/// naming its line and column, and left as it is.
pub fn curves(from: &Path, to: CurvesFormat) -> Result<Conversion> {
    let size =
        |p: &Path| fs::metadata(p).map(|m| m.len()).map_err(|source| Error::Read { path: p.to_path_buf(), source });
    let from_bytes = size(from)?;
    let dir = from.parent().unwrap_or(Path::new("."));
    let form = CurvesFormat::ALL
        .into_iter()
        .find(|&f| from.file_name().is_some_and(|n| n == file_name(f)))
        .expect("curves_path names one of the three forms");
    let path = |f: CurvesFormat| dir.join(file_name(f));
    let plain = path(CurvesFormat::Csv);
    let done = |to_bytes| Ok(Conversion { from: form, to, from_bytes, to_bytes });
    match (form, to) {
        _ if form == to => done(from_bytes),
        // The text back first (`curves::unpack`, as a resume does), then gzipped.
        (_, CurvesFormat::Csv) => {
            curves::unpack(&plain)?;
            done(size(&plain)?)
        }
        (_, CurvesFormat::Gz) => {
            curves::unpack(&plain)?;
            done(curves::gzip(&plain)?)
        }
        // The reader takes the text plain or gzipped.
        (_, CurvesFormat::Parquet) => {
            let pq = path(CurvesFormat::Parquet);
            let tmp = tmp_path(&pq);
            match parquet::from_csv(from, &tmp) {
                Ok(Converted::Written { .. }) => {
                    let bytes = commit(&tmp, &pq)?;
                    remove_file(from)?;
                    done(bytes)
                }
                Ok(Converted::Refused { line, column, text }) => {
                    let _ = fs::remove_file(&tmp);
                    let message = format!(
                        "column `{column}`: `{text}` is not as this version writes it, so Parquet would not give the text back byte for byte (--curves gz keeps it)"
                    );
                    Err(RunDirError::Curves { path: from.to_path_buf(), line, message }.into())
                }
                Err(e) => {
                    let _ = fs::remove_file(&tmp);
                    Err(e)
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run_dir::curves::testing::{read_text, row, HEADER};
    use crate::run_dir::RunDir;

    fn names(dir: &Path) -> Vec<String> {
        let mut n: Vec<String> =
            fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        n.retain(|f| f != ".cumulearn.lock");
        n.sort();
        n
    }

    #[test]
    fn a_finished_runs_curves_go_through_every_form_and_come_back_as_the_same_bytes() {
        let dir = tempfile::tempdir().unwrap();
        let text = format!("{HEADER}\n{}{}", row(0, "intrinsic", 1, 500, 12.0), row(1, "intrinsic", 2, 500, 14.0));
        fs::write(dir.path().join("curves.csv"), &text).unwrap();
        let run = RunDir::open(dir.path()).unwrap();
        // Every order of the three forms, each step leaving the new file alone.
        for to in [
            CurvesFormat::Parquet,
            CurvesFormat::Gz,
            CurvesFormat::Parquet,
            CurvesFormat::Csv,
            CurvesFormat::Gz,
            CurvesFormat::Csv,
        ] {
            let before = run.curves_path();
            let done = run.convert_curves(to).unwrap();
            assert_eq!(
                (done.from, done.to),
                (CurvesFormat::ALL.into_iter().find(|&f| before.ends_with(file_name(f))).unwrap(), to)
            );
            assert_eq!(names(dir.path()), [file_name(to)], "after {done}");
            assert_eq!(done.to_bytes, fs::metadata(run.curves_path()).unwrap().len());
            let back = if to == CurvesFormat::Parquet {
                let again = dir.path().join("back.csv");
                curves::to_csv(&run.curves_path(), &again).unwrap();
                let t = fs::read_to_string(&again).unwrap();
                fs::remove_file(again).unwrap();
                t
            } else {
                read_text(&run.curves_path()).unwrap()
            };
            assert_eq!(back, text, "{done}");
        }
        // A form the curves are in already is kept as it is.
        let done = run.convert_curves(CurvesFormat::Csv).unwrap();
        assert!(done.from == done.to && done.to_string().contains("in that form already"), "{done}");
    }

    #[test]
    fn text_parquet_would_not_give_back_is_refused_by_line_and_column_and_kept() {
        let dir = tempfile::tempdir().unwrap();
        let text = format!("{HEADER}\n{}", row(0, "intrinsic", 1, 500, 12.0).replace("0.300000", "0.3"));
        fs::write(dir.path().join("curves.csv"), &text).unwrap();
        let run = RunDir::open(dir.path()).unwrap();
        let e = run.convert_curves(CurvesFormat::Parquet).unwrap_err().to_string();
        assert!(
            e.contains("curves.csv")
                && e.contains("line 2")
                && e.contains("`r_touch`: `0.3`")
                && e.contains("--curves gz"),
            "{e}"
        );
        assert_eq!(names(dir.path()), ["curves.csv"]);
        assert_eq!(fs::read_to_string(dir.path().join("curves.csv")).unwrap(), text);
        // A directory without curves names the file it looked for.
        let empty = tempfile::tempdir().unwrap();
        let e = RunDir::open(empty.path()).unwrap().convert_curves(CurvesFormat::Gz).unwrap_err().to_string();
        assert!(e.contains("curves.csv"), "{e}");
    }
}
