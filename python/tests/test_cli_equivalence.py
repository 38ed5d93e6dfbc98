"""A config trained by the module is the run the CLI makes of it, byte for byte."""

from conftest import REPO, SHORT, short_config, summary_sans_wall

import cumulearn


def same_run(a, b):
    assert (a / "curves.csv").read_bytes() == (b / "curves.csv").read_bytes()
    assert summary_sans_wall(a) == summary_sans_wall(b)
    assert (a / "config.toml").read_text() == (b / "config.toml").read_text()


def test_short_run_equals_the_cli_run(tmp_path, cli):
    cli("train", "--backend", "cpu", *SHORT, "--out", tmp_path / "cli", "-q")
    run = cumulearn.train(short_config(), backend="cpu", out=tmp_path / "py", progress=False)
    assert run.finished and run.path == tmp_path / "py"
    same_run(tmp_path / "cli", tmp_path / "py")
    rows = (tmp_path / "py" / "curves.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * 6, "a header, 2 blocks x 3 conditions x 2 seeds"


def test_a_sampled_sweep_with_halving_equals_the_cli_run(tmp_path, cli):
    # configs/sweep-example.toml cut down: 8 Sobol points, ranked once at 1,000 trials.
    sets = {"run.trials": 2000, "run.test_trials": 5, "sweep.points": 8, "sweep.halving.rungs": [1000]}
    cli_sets = ["--set", "run.trials=2000", "--set", "run.test_trials=5", "--set", "sweep.points=8",
                "--set", "sweep.halving.rungs=[1000]"]
    example = REPO / "configs" / "sweep-example.toml"
    cli("sweep", "--config", example, *cli_sets, "--backend", "cpu", "--out", tmp_path / "cli", "-q")
    config = cumulearn.Config.from_toml(example)
    config.update(sets)
    run = cumulearn.train(config, backend="cpu", out=tmp_path / "py", progress=False)
    same_run(tmp_path / "cli", tmp_path / "py")
    stopped = [g for g in run.summary["conditions"] if g.get("stopped_at") == 1000]
    assert len(stopped) == 4, "halving kept the better half of the 8 points at the rung"


def test_the_recorded_command_reruns_the_run(tmp_path, cli):
    run = cumulearn.train(short_config(), backend="cpu", out=tmp_path / "py", progress=False)
    line = (run.path / "COMMAND").read_text().strip()
    assert line == f"cumulearn train --config {run.path}/config.toml --backend cpu --out {run.path} --force"
    before = (run.path / "curves.csv").read_bytes()
    # The line itself, run by the CLI into the same directory, makes the same curves again.
    cli(*line.split()[1:], "-q")
    assert (run.path / "curves.csv").read_bytes() == before


def test_a_dict_a_toml_file_and_sets_layer_alike(tmp_path):
    toml = tmp_path / "c.toml"
    toml.write_text('[run]\ntrials = 1000\nseeds = 2\n\n[learning]\nRe = 10\n')
    from_file = cumulearn.Config.from_toml(toml)
    nested = cumulearn.Config({"run": {"trials": 1000, "seeds": 2}, "learning": {"Re": 10}})
    dotted = cumulearn.Config({"run.trials": 1000, "run.seeds": 2, "learning.Re": 10})
    by_set = cumulearn.Config.paper()
    by_set.update({"run.trials": 1000, "run.seeds": 2})
    by_set.set("learning.Re", 10)
    texts = {c.to_toml() for c in (from_file, nested, dotted, by_set)}
    assert len(texts) == 1
    assert by_set["learning.Re"] == 10.0 and by_set["run.trials"] == 1000
    assert by_set["run.conditions"] == ["extrinsic", "sub-tasks", "intrinsic"]
    assert cumulearn.Config.paper()["run.trials"] == 500_000
    assert by_set.worlds == 6


def test_render_draws_what_the_cli_draws(tmp_path, cli):
    run = cumulearn.train(short_config(), backend="cpu", out=tmp_path / "run", progress=False)
    done = cli("render", run.path, "--world", "5", "--trials", "2", "--out", tmp_path / "cli.svg")
    svg = run.render(5, trials=2, out=tmp_path / "py.svg")
    assert svg == tmp_path / "py.svg"
    assert svg.read_bytes() == (tmp_path / "cli.svg").read_bytes()
    # The CLI's stderr says each replayed trial's end; the module returns the same.
    said = [f"after {t} trials, trial {k}: {outcome} in {steps} steps" for t, traces in run.last_render
            for k, outcome, steps in traces]
    assert said == done.stderr.strip().splitlines() and len(said) == 2
    by_seed = run.render(condition="intrinsic", seed=2, trials=2, out=tmp_path / "again.svg")
    assert by_seed.read_bytes() == svg.read_bytes(), "world 5 is intrinsic's seed 2"


def test_curves_finish_as_asked_as_the_cli_finishes_them(tmp_path, cli):
    import gzip

    cli("train", "--backend", "cpu", *SHORT, "--curves", "gz", "--out", tmp_path / "cli", "-q")
    run = cumulearn.train(short_config(), backend="cpu", out=tmp_path / "py", progress=False, curves="gz")
    assert not (run.path / "curves.csv").exists()
    text = gzip.decompress((run.path / "curves.csv.gz").read_bytes())
    assert text == gzip.decompress((tmp_path / "cli" / "curves.csv.gz").read_bytes())
    assert run.curves.num_rows == 12
    pq = cumulearn.train(short_config(), backend="cpu", out=tmp_path / "pq", progress=False, curves="parquet")
    assert (pq.path / "curves.parquet").exists() and pq.curves.equals(run.curves)
