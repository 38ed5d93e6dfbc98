"""A run's curves for the scripts beside this one: the sweep axes (the columns after the
fixed ones) and the rows as dicts of the CSV's text. Committed runs keep them gzipped
(curves.csv.gz), a big run's end as curves.parquet (read with pyarrow); either is read where
there is no curves.csv."""
import csv
import gzip
import os

FIXED = ["world", "condition", "seed", "trial", "perf", "l_food", "l_distr", "touch", "r_food", "r_distr", "r_touch"]
# The later groups' measures (trap, then gaze), which older curves lack.
TRAP = ["fixations", "p_distr", "arrivals", "arrival_rate", "dwell", "o_arrival", "o_held", "distr_pay"]
# Each measure's decimals in curves.csv: the table of src/run_dir/measures.rs (MEASURES).
DIGITS = {
    "perf": 2, "l_food": 2, "l_distr": 2, "touch": 2, "r_food": 6, "r_distr": 6, "r_touch": 6,
    "fixations": 4, "p_distr": 6,
    "arrivals": 4, "arrival_rate": 6, "dwell": 4, "o_arrival": 6, "o_held": 6, "distr_pay": 6,
}


def _shortest(v):
    """A sweep value as curves.csv writes it: Rust's shortest round-trip digits, positional
    (5, not 5.0; 0.00001, not 1e-05; 10000000000000000, not 1e+16)."""
    import decimal

    text = format(decimal.Decimal(repr(float(v))), "f")
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    return text


def _parquet_rows(path):
    import pyarrow.parquet

    table = pyarrow.parquet.read_table(path).to_pydict()
    columns = list(table)
    text = {}
    for c, values in table.items():
        if c in DIGITS:
            text[c] = ["" if v is None else f"{v:.{DIGITS[c]}f}" for v in values]
        elif c in ("world", "condition", "seed", "trial"):
            text[c] = [str(v) for v in values]
        else:
            text[c] = [_shortest(v) for v in values]
    rows = [dict(zip(columns, r)) for r in zip(*(text[c] for c in columns))]
    return columns, rows


def read(run_dir):
    """(axes, rows) of RUN_DIR/curves.csv, else curves.parquet or curves.csv.gz."""
    path = f"{run_dir}/curves.csv"
    if not os.path.exists(path) and os.path.exists(f"{run_dir}/curves.parquet"):
        columns, rows = _parquet_rows(f"{run_dir}/curves.parquet")
    else:
        opened = open(path, newline="") if os.path.exists(path) else gzip.open(path + ".gz", "rt", newline="")
        with opened as f:
            reader = csv.DictReader(f)
            columns, rows = reader.fieldnames, list(reader)
    axes = [c for c in columns if c not in FIXED + TRAP]
    return axes, rows
