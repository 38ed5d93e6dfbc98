//! How curves.parquet holds a value, and the constants its writer and reader share: a
//! measure's CSV field on the grid or off it (`stored`), and back (`as_in_csv`). The module
//! header of `run_dir::parquet` gives the arithmetic and its bounds.

/// Rows per row group (64 blocks of 65,536 worlds): about 60 MB on disk, and 0.5 GB of memory
/// while writing. Each row group holds a dictionary per sweep axis, 512 kB for 65,536
/// distinct values: three such axes took 1.9 bytes a row with row groups of a million rows,
/// 0.80 with four million (with 4 MB pages).
pub const ROW_GROUP: usize = 1 << 22;
/// The most bytes a data page holds before compression: a page of dictionary indices spans
/// many blocks, so that zstd finds a block's sweep values again in the next (it compresses
/// each page alone). With the crate's default of 20,000 rows a page, three axes of 65,536
/// values took 7.1 bytes a row, with 4 MB pages 1.9 (row groups of a million rows); with 8 MB
/// pages and `ROW_GROUP` 0.73.
pub const PAGE_BYTES: usize = 8 << 20;
/// zstd's level, its default: on a 65,536-world file level 9 saved 1.8% of the bytes and took
/// 15 to 30% longer.
pub const ZSTD_LEVEL: i32 = 3;
/// A Parquet file's first (and last) four bytes.
pub const MAGIC: &[u8; 4] = b"PAR1";
/// The key-value metadata entry that records each measure's CSV decimals.
pub const DECIMALS_KEY: &str = "cumulearn.decimals";

/// The grid's exponent for a measure with `digits` decimals: the least b with 2^-b ≤ 10^-d.
pub fn grid_bits(digits: usize) -> u32 {
    (0..).find(|&b| (1u64 << b) >= 10u64.pow(digits as u32)).expect("a power of two past any power of ten")
}

/// Bound on |m| (the field's digits as an integer) up to which a value is put on the grid.
pub const ON_GRID_BELOW: u64 = 1 << 40;

/// A measure's CSV field as stored, on the grid or not: `None` where the text is not in the
/// form `measures` writes with `digits` decimals (the caller refuses the file).
pub fn stored(field: &[u8], digits: usize, grid: bool) -> Option<f64> {
    let (negative, body) = match field.split_first() {
        Some((b'-', rest)) => (true, rest),
        _ => (false, field),
    };
    let point = body.len().checked_sub(digits + 1)?;
    let (int, frac) = (&body[..point], &body[point + 1..]);
    let digit = |c: &u8| c.is_ascii_digit();
    if body[point] != b'.' || int.is_empty() || (int.len() > 1 && int[0] == b'0') || !int.iter().all(digit) {
        return None;
    }
    if !frac.iter().all(digit) {
        return None;
    }
    // (More than 18 digits are past the grid's range and past u64's.)
    let m = int.iter().chain(frac).take(19).fold(0u64, |m, c| m * 10 + (c - b'0') as u64);
    let small = int.len() + digits <= 18 && m < ON_GRID_BELOW;
    let p = 10u64.pow(digits as u32);
    let magnitude = match (small, grid) {
        (true, true) => {
            let b = grid_bits(digits);
            // round(m·2^b / p), halves away from zero; m·2^(b+1) < 2^61.
            let k = ((m << (b + 1)) + p) / (2 * p);
            k as f64 / (1u64 << b) as f64
        }
        // The double nearest m/p, as parsing the text gives (m and p exact, one rounding).
        (true, false) => m as f64 / p as f64,
        _ => std::str::from_utf8(body).ok()?.parse().ok()?,
    };
    Some(if negative { -magnitude } else { magnitude })
}

/// The double a CSV reader gets from the field that `stored` made `q` of.
pub fn as_in_csv(q: f64, digits: usize) -> f64 {
    let p = 10u64.pow(digits as u32) as f64;
    let scaled = q.abs() * p;
    if scaled < (2 * ON_GRID_BELOW) as f64 {
        let magnitude = scaled.round() / p;
        if q.is_sign_negative() {
            -magnitude
        } else {
            magnitude
        }
    } else {
        q
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A few million numbers of every size a measure takes, from a fixed seed.
    fn numbers() -> Vec<f64> {
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut v: Vec<f64> = (0..200_000).map(|_| next()).collect();
        v.extend((0..100_000).map(|_| 100.0 * next()));
        v.extend((0..100_000).map(|_| -5.0 * next()));
        v.extend((0..50_000).map(|_| 10f64.powf(16.0 * next() - 4.0)));
        // Halves of the CSV's steps and of the grid, and the edges of the grid's range.
        for d in [2, 4, 6] {
            let (step, cell) = (10f64.powi(-(d as i32)), 0.5f64.powi(grid_bits(d) as i32));
            v.extend((0..2000).map(|i| (i as f64 + 0.5) * step));
            v.extend((0..2000).map(|i| (i as f64 + 0.5) * cell));
            let edge = ON_GRID_BELOW as f64 * step;
            v.extend((-3..=3).map(|i| edge + i as f64 * step));
        }
        v.extend([0.0, -0.0, -1e-9, 1e-9, 0.004999, 0.005, 99.995, 100.0, 1e15, -1e15, 123456789.0]);
        v
    }

    #[test]
    fn the_grid_is_the_coarsest_power_of_two_within_the_csvs_step() {
        assert_eq!([2, 4, 6].map(grid_bits), [7, 14, 20]);
        for d in [2, 4, 6] {
            let b = grid_bits(d) as i32;
            assert!(2f64.powi(-b) <= 10f64.powi(-(d as i32)) && 2f64.powi(1 - b) > 10f64.powi(-(d as i32)));
        }
    }

    #[test]
    fn a_stored_value_is_within_half_a_cell_and_gives_the_csvs_double_and_text_back() {
        for d in [2, 4, 6] {
            let half_cell = 0.5f64.powi(grid_bits(d) as i32 + 1);
            for x in numbers() {
                let text = format!("{x:.d$}");
                let csv: f64 = text.parse().unwrap();
                let exact = stored(text.as_bytes(), d, false).unwrap_or_else(|| panic!("`{text}` refused"));
                assert_eq!(exact.to_bits(), csv.to_bits(), "{text}: off the grid it is the CSV's double");
                let q = stored(text.as_bytes(), d, true).unwrap();
                if csv.abs() * 10f64.powi(d as i32) < ON_GRID_BELOW as f64 {
                    assert!((q - csv).abs() <= half_cell, "{text}: {q} is {} off", (q - csv).abs());
                    assert_eq!((q * (1u64 << grid_bits(d)) as f64).fract(), 0.0, "{text}: {q} is off the grid");
                } else {
                    assert_eq!(q.to_bits(), csv.to_bits(), "{text}: a large value is kept as it is");
                }
                assert_eq!(format!("{q:.d$}"), text, "{q} written back");
                let back = as_in_csv(q, d);
                assert_eq!(back.to_bits(), csv.to_bits(), "{text}: {back} is not the CSV's {csv}");
            }
        }
    }

    #[test]
    fn text_in_another_form_is_refused() {
        for (field, d) in [
            ("0.1", 6),
            ("1.500", 2),
            ("+1.50", 2),
            ("01.50", 2),
            (".50", 2),
            ("1e2", 2),
            ("", 2),
            ("-", 2),
            ("1.5x", 2),
            ("NaN", 6),
            ("inf", 6),
        ] {
            for grid in [false, true] {
                assert_eq!(stored(field.as_bytes(), d, grid), None, "`{field}` with {d} decimals");
            }
        }
        for grid in [false, true] {
            assert_eq!(stored(b"-0.00", 2, grid).map(f64::to_bits), Some((-0.0f64).to_bits()));
        }
    }
}
