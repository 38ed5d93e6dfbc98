"""A run's curves, summary, report, figures, stop and resume, and Ctrl-C."""

import gzip
import os
import signal
import threading

import pyarrow as pa
import pyarrow.csv
import pyarrow.parquet
import pytest

from conftest import REPO, short_config

import cumulearn


def committed_runs():
    return sorted(p.parent for p in (REPO / "results").rglob("summary.json"))


def test_curves_are_the_file_read_by_pyarrow(tmp_path):
    run = cumulearn.train(short_config(), backend="cpu", out=tmp_path / "run", progress=False)
    table = run.curves
    text = pa.csv.read_csv(run.path / "curves.csv")
    assert table.column_names == text.column_names
    assert table.num_rows == text.num_rows == 12
    for name in table.column_names:
        assert table[name].to_pylist() == text[name].to_pylist(), name
    assert table.schema.field("condition").type == pa.dictionary(pa.int32(), pa.string())
    assert table.schema.field("trial").type == pa.int64()
    frame = run.to_pandas()
    assert list(frame["trial"].unique()) == [500, 1000]
    assert frame.groupby("condition", observed=True).size().to_dict() == {"extrinsic": 4, "sub-tasks": 4, "intrinsic": 4}
    polars = pytest.importorskip("polars")
    assert run.to_polars().shape == (12, text.num_columns) and isinstance(run.to_polars(), polars.DataFrame)


def test_summary_report_and_figures(tmp_path):
    run = cumulearn.train(short_config(), backend="cpu", out=tmp_path / "run", progress=False)
    s = run.summary
    assert s["worlds"] == 6 and s["trials"] == 1000
    assert [g["condition"] for g in s["conditions"]] == ["extrinsic", "sub-tasks", "intrinsic"]
    report = run.report()
    assert report.splitlines()[2].startswith("| extrinsic |") and "| intrinsic |" in report
    assert [g["score"] for g in run.scores("final")] == [g["final_perf"]["mean"] for g in s["conditions"]]
    figures = run.plot(out=tmp_path / "figs")
    assert {p.name for p in figures} >= {"fig3_performance.svg", "fig3_performance.png"}
    assert all(p.exists() and p.parent == tmp_path / "figs" for p in figures)
    assert run.config.to_toml() == short_config().to_toml()


@pytest.mark.parametrize("run_dir", committed_runs(), ids=lambda p: str(p.relative_to(REPO / "results")))
def test_every_committed_run_opens(run_dir):
    run = cumulearn.open(run_dir)
    table = run.curves
    if (run_dir / "curves.parquet").exists():
        rows = pa.parquet.ParquetFile(run_dir / "curves.parquet").metadata.num_rows
    else:
        with gzip.open(run_dir / "curves.csv.gz", "rt") as f:
            rows = sum(1 for _ in f) - 1
    assert table.num_rows == rows
    summary = run.summary
    assert len(set(table["world"].to_pylist())) == summary["worlds"] == len(summary["per_world"])
    assert run.report().count("\n") > 2


def test_until_then_resume_is_the_run_in_one_go(tmp_path):
    whole = cumulearn.train(short_config(), backend="cpu", out=tmp_path / "whole", progress=False)
    half = cumulearn.train(short_config(), backend="cpu", out=tmp_path / "half", progress=False, until=500)
    assert half.stopped_at == 500 and half.curves.num_rows == 6
    done = half.resume(progress=False)
    assert done.finished
    assert (done.path / "curves.csv").read_bytes() == (whole.path / "curves.csv").read_bytes()
    lines = (done.path / "COMMAND").read_text().splitlines()
    assert lines == [
        f"cumulearn train --config {half.path}/config.toml --backend cpu --out {half.path} --force --until 500",
        f"cumulearn resume {half.path}",
    ]
    longer = done.resume(trials=1500, progress=False)
    assert longer.summary["trials"] == 1500 and longer.curves.num_rows == 18


def test_ctrl_c_stops_after_the_block_with_a_checkpoint(tmp_path):
    config = short_config()
    config.update({"run.trials": 200_000, "run.seeds": 1, "run.conditions": ["intrinsic"]})
    out = tmp_path / "run"
    # A job started in the background by a non-interactive shell inherits SIGINT ignored, and
    # Python then installs no KeyboardInterrupt handler: Ctrl-C is what an interactive session
    # gets, so the test installs it as such a session has it.
    before = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(1.0, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt) as e:
            cumulearn.train(config, backend="cpu", out=out, progress=False, threads=1)
    finally:
        timer.join()
        signal.signal(signal.SIGINT, before)
    assert f'cumulearn.open("{out}").resume() continues the run in {out}' in str(e.value)
    assert (out / "checkpoint.bin").exists() and not (out / "summary.json").exists()
    stopped = cumulearn.open(out)
    blocks = stopped.curves.num_rows
    assert 0 < blocks < 400
    # Where it stopped: its checkpoint's trials, the last block's (one row a block here).
    assert stopped.stopped_at == blocks * 500 and not stopped.finished
    # The stop request is gone: the run resumes, here to the blocks it has and two more.
    trials = (blocks + 2) * 500
    done = stopped.resume(trials=trials, progress=False)
    assert done.summary["trials"] == trials
    config.set("run.trials", trials)
    again = cumulearn.train(config, backend="cpu", out=tmp_path / "whole", progress=False)
    assert (done.path / "curves.csv").read_bytes() == (again.path / "curves.csv").read_bytes()


def test_weights_are_the_checkpoints_in_named_parts(tmp_path):
    import numpy as np

    run = cumulearn.train(short_config(), backend="cpu", out=tmp_path / "run", progress=False)
    w = run.weights(5)
    assert w["trials"] == 1000
    grids = run.config.to_dict()["grids"]
    eye, arm, pred = grids["eye_grid"], grids["arm_grid"], grids["predictor_grid"]
    # The layout of src/model/agent.rs: units x outputs, then a bias row, network by network.
    assert w["eye"].shape == (2 * eye * eye * 2, 3) and w["eye_bias"].shape == (3,)
    assert w["arm"].shape == (arm**4 * 2, 4) and w["arm_bias"].shape == (4,)
    for name in ("predictor_food", "predictor_distr", "predictor_touch"):
        assert w[name].shape == (2 * pred * pred, 1) and w[name + "_bias"].shape == (1,)
    sizes = sum(v.size for k, v in w.items() if k != "trials")
    assert w["eye"].base is w["arm"].base and w["eye"].base.size == sizes
    assert all(np.isfinite(v).all() for k, v in w.items() if k != "trials")
    assert np.abs(w["arm"]).sum() > 0, "the arm learned something"
    # Worlds differ (their seeds do), and world 6 does not exist.
    assert not np.array_equal(run.weights(4)["arm"], w["arm"])
    with pytest.raises(ValueError, match="`world` = 6 is out of range: the run has 6 worlds"):
        run.weights(6)
    # A negative index is out of range the same way, not an integer overflow.
    with pytest.raises(ValueError, match="`world` = -1 is out of range: the run has 6 worlds"):
        run.weights(-1)


def test_states_are_the_checkpoints_by_field(tmp_path):
    import numpy as np

    run = cumulearn.train(short_config(), backend="cpu", out=tmp_path / "run", progress=False)
    states = run.states()
    assert states.shape == (6,)
    # Every world has trained 1,000 trials and run 2 blocks of 5 test trials; its random key
    # counts the trials it started.
    assert list(states["train_trials"]) == [1000] * 6
    assert list(states["trial"]) == [1010] * 6
    assert list(states["block_done"]) == [1] * 6
    assert states["joints"].shape == (6, 2) and states["pred_in"].shape == (6, 12)
    assert states.dtype.itemsize == 4 * sum(max(1, int(np.prod(states.dtype[n].shape))) for n in states.dtype.names)
    s = run.state(5)
    assert s["trials"] == 1000 and s["train_trials"] == 1000 and np.array_equal(s["eye"], states["eye"][5])
    with pytest.raises(ValueError, match="`world` = 6 is out of range: the run has 6 worlds"):
        run.state(6)


def test_a_session_steps_block_by_block_and_stops_chosen_worlds(tmp_path):
    config = short_config()
    config.set("run.trials", 2000)
    whole = cumulearn.train(config, backend="cpu", out=tmp_path / "whole", progress=False)
    session = cumulearn.Session(config, backend="cpu", out=tmp_path / "steps")
    with pytest.raises(ValueError, match="call step\\(\\) first"):
        session.scores()
    assert session.step() == 500 and not session.done
    assert session.curves.num_rows == 6
    scores = session.scores("final")
    assert [g["worlds"] for g in scores] == [[0, 1], [2, 3], [4, 5]]
    assert session.step(2) == 1500 and session.curves.num_rows == 18
    # Sub-tasks' two worlds stop at 1,500 trials; the others train to the end.
    assert session.stop([2, 3]) == 4
    assert [g["worlds"] for g in session.scores()] == [[0, 1], [4, 5]]
    assert session.step() == 2000 and session.done
    run = session.run
    with pytest.raises(ValueError, match="is complete at 2000 trials"):
        session.step()
    with pytest.raises(ValueError, match="is complete at 2000 trials: no world trains on"):
        session.stop([0])
    table = run.to_pandas()
    assert table[table.world.isin([2, 3])].trial.max() == 1500
    assert len(table) == 6 * 3 + 4
    stopped = {w["world"]: w.get("stopped_at") for w in run.summary["per_world"]}
    assert stopped == {0: None, 1: None, 2: 1500, 3: 1500, 4: None, 5: None}
    # The worlds that trained on are the run in one go, row for row.
    lines = lambda p: [l for l in (p / "curves.csv").read_text().splitlines() if not l.startswith(("2,", "3,"))]
    assert lines(run.path) == lines(whole.path)
    # finish() trains a new session's run in one go: the same curves.
    again = cumulearn.Session(config, backend="cpu", out=tmp_path / "again").finish()
    assert (again.path / "curves.csv").read_bytes() == (whole.path / "curves.csv").read_bytes()
    assert (again.path / "COMMAND").read_text().count("\n") == 1


def test_training_releases_the_gil(tmp_path):
    import time

    config = short_config()
    # About 2 s of one world on one thread (a run of 20,000 trials took 0.5 s on a 2-core Zen 5).
    config.update({"run.trials": 100_000, "run.seeds": 1, "run.conditions": ["intrinsic"], "run.test_every": 5000})
    ticks = []
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(time.monotonic())
            time.sleep(0.005)

    counter = threading.Thread(target=count)
    counter.start()
    start = time.monotonic()
    cumulearn.train(config, backend="cpu", out=tmp_path / "run", progress=False, threads=1)
    took = time.monotonic() - start
    stop.set()
    counter.join()
    during = [t for t in ticks if start <= t <= start + took]
    assert took > 0.5, "a run long enough to tell"
    # Python code ran all along beside the training: a tick every few milliseconds.
    assert len(during) > took / 0.05, (len(during), took)


def test_an_own_condition_set_from_python_runs_under_its_name(tmp_path):
    config = short_config()
    config.set("conditions.mix.unpredicted", 0.5)
    config.set("conditions.mix.progress", 0.5)
    config.set("run.conditions", ["intrinsic", "mix"])
    run = cumulearn.train(config, backend="cpu", out=tmp_path / "run", progress=False)
    frame = run.to_pandas()
    assert frame.groupby("condition", observed=True).size().to_dict() == {"intrinsic": 4, "mix": 4}
    # Half of each term pays a different signal from intrinsic's, so the worlds part ways.
    by = {c: g.drop(columns=["condition"]).reset_index(drop=True) for c, g in frame.groupby("condition", observed=True)}
    assert not by["intrinsic"].equals(by["mix"])
    assert "[conditions.mix]\nprogress = 0.5\nunpredicted = 0.5" in (run.path / "config.toml").read_text()
    with pytest.raises(ValueError, match="conditions.mix.progres: unknown term"):
        config.set("conditions.mix.progres", 0.5)
