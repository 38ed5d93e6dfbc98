"""A run's curves.csv for the scripts beside this one: the sweep axes (the columns after the
fixed ones) and the rows as dicts."""
import csv

FIXED = ["world", "condition", "seed", "trial", "perf", "l_food", "l_distr", "touch", "r_food", "r_distr", "r_touch"]


def read(run_dir):
    """(axes, rows) of RUN_DIR/curves.csv."""
    with open(f"{run_dir}/curves.csv") as f:
        reader = csv.DictReader(f)
        axes = [c for c in reader.fieldnames if c not in FIXED]
        return axes, list(reader)
