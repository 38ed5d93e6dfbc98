"""A run's curves.csv for the scripts beside this one: the sweep axes (the columns after the
fixed ones) and the rows as dicts. Committed runs keep it gzipped (curves.csv.gz), which is
read where there is no curves.csv."""
import csv
import gzip
import os

FIXED = ["world", "condition", "seed", "trial", "perf", "l_food", "l_distr", "touch", "r_food", "r_distr", "r_touch"]


def read(run_dir):
    """(axes, rows) of RUN_DIR/curves.csv, or of RUN_DIR/curves.csv.gz."""
    path = f"{run_dir}/curves.csv"
    opened = open(path, newline="") if os.path.exists(path) else gzip.open(path + ".gz", "rt", newline="")
    with opened as f:
        reader = csv.DictReader(f)
        axes = [c for c in reader.fieldnames if c not in FIXED]
        return axes, list(reader)
