"""An Optuna study run as batches: every trial told its group's value from the run's summary."""

import json
import math

import pytest

import cumulearn
from conftest import REPO

optuna = pytest.importorskip("optuna")
import cumulearn.optuna as co  # noqa: E402


def study_config():
    # A wide mouth makes eating easy: performance is above 0 within a few blocks, so the
    # trials' values differ.
    return cumulearn.Config(
        {
            "run": {"conditions": ["intrinsic"], "trials": 3000, "test_every": 500, "test_trials": 20},
            "world": {"eat_radius": 2.0},
        }
    )


SPACE = {
    "learning.Re": optuna.distributions.FloatDistribution(2.0, 50.0, log=True),
    "learning.eta_a_arm": optuna.distributions.FloatDistribution(0.01, 0.5, log=True),
}


def test_two_batches_of_eight_trials_tell_the_summary_values(tmp_path):
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="maximize", sampler=optuna.samplers.TPESampler(seed=3, n_startup_trials=8))
    runs = co.optimize(study, SPACE, config=study_config(), batches=2, trials=8, seeds=2, by="auc",
                       out=tmp_path, backend="cpu")
    assert [r.path for r in runs] == [tmp_path / "batch-0", tmp_path / "batch-1"]
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert len(done) == 16
    values = set()
    for t in done:
        summary = json.loads((tmp_path / f"batch-{t.number // 8}" / "summary.json").read_text())
        assert t.user_attrs["cumulearn_run"] == str(tmp_path / f"batch-{t.number // 8}")
        worlds = [w for w in summary["per_world"] if w["world"] in t.user_attrs["cumulearn_worlds"]]
        assert len(worlds) == 2, "two seeds a trial"
        for w in worlds:
            for key, value in t.params.items():
                assert math.isclose(w["axes"][key], value, rel_tol=1e-6)
        # auc as report --by auc computes it: the mean over the trial's seeds.
        assert t.value == pytest.approx(sum(w["auc"] for w in worlds) / 2, abs=1e-12)
        values.add(t.value)
    assert len(values) > 1, "the trials' values differ"
    best = co.leaderboard(study, 3)
    assert [b[1] for b in best] == sorted((t.value for t in done), reverse=True)[:3]
    # The second batch's points came from the sampler after it was told the first's.
    assert runs[1].config["sweep.method"] == "list"
    assert runs[1].config["sweep.axes"]["learning.Re"] == pytest.approx([t.params["learning.Re"] for t in done[8:]])


def test_a_point_out_of_the_configs_bounds_is_refused_before_training(tmp_path):
    study = optuna.create_study()
    space = {"learning.eta_p": optuna.distributions.FloatDistribution(-1.0, -0.5)}
    with pytest.raises(ValueError, match="`learning.eta_p` = -0.[0-9]+ is out of range: must not be negative"):
        co.optimize(study, space, config=study_config(), trials=2, out=tmp_path, backend="cpu")
    assert not (tmp_path / "batch-0").exists()
    assert [t.state for t in study.trials] == [optuna.trial.TrialState.FAIL] * 2


def test_a_study_runs_one_condition(tmp_path):
    with pytest.raises(ValueError, match="run one condition"):
        co.optimize(optuna.create_study(), SPACE, config=cumulearn.Config.paper(), out=tmp_path)


def test_a_median_pruner_stops_the_worlds_of_the_trials_it_prunes(tmp_path):
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(
        direction="maximize",
        sampler=optuna.samplers.TPESampler(seed=3, n_startup_trials=8),
        pruner=optuna.pruners.MedianPruner(n_startup_trials=4, n_warmup_steps=1000),
    )
    runs = co.optimize(study, SPACE, config=study_config(), batches=2, trials=8, seeds=2, by="auc",
                       out=tmp_path, backend="cpu", prune=True)
    states = [t.state for t in study.trials]
    pruned = [t for t in study.trials if t.state == optuna.trial.TrialState.PRUNED]
    complete = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert len(states) == 16 and len(pruned) >= 1 and len(pruned) + len(complete) == 16
    assert all(t.number >= 8 for t in pruned), "the first batch has no complete trials to compare with"
    for t in study.trials:
        run = cumulearn.open(t.user_attrs["cumulearn_run"])
        summary = run.summary
        worlds = [w for w in summary["per_world"] if w["world"] in t.user_attrs["cumulearn_worlds"]]
        assert len(worlds) == 2
        steps = sorted(t.intermediate_values)
        assert steps[0] == 500 and all(b - a == 500 for a, b in zip(steps, steps[1:]))
        if t in pruned:
            # Its worlds stopped at the last block it reported, and their curves end there.
            assert {w["stopped_at"] for w in worlds} == {steps[-1]}
            curves = run.to_pandas()
            assert curves[curves.world.isin(t.user_attrs["cumulearn_worlds"])].trial.max() == steps[-1]
        else:
            assert all("stopped_at" not in w for w in worlds) and steps[-1] == 3000
            assert t.value == pytest.approx(sum(w["auc"] for w in worlds) / 2, abs=1e-12)
            # The value reported at the last block is the value told.
            assert t.intermediate_values[3000] == pytest.approx(t.value, abs=1e-12)
    # A batch trained block by block is the batch trained in one go, but for its stopped worlds.
    whole = cumulearn.train(runs[0].config, backend="cpu", out=tmp_path / "whole", progress=False)
    assert (whole.path / "curves.csv").read_bytes() == (runs[0].path / "curves.csv").read_bytes()


def test_the_space_is_the_one_the_config_declares():
    config = cumulearn.Config.from_toml(REPO / "configs" / "sweep-example.toml")
    space = co.space_of(config)
    assert space == {
        "learning.Re": optuna.distributions.FloatDistribution(2.0, 50.0, log=True),
        "learning.eta_a_arm": optuna.distributions.FloatDistribution(0.01, 0.5, log=True),
        "learning.eta_c_arm": optuna.distributions.FloatDistribution(0.005, 0.2, log=True),
    }
    grid = cumulearn.Config({"sweep": {"axes": {"learning.Re": [5.0, 15.0], "world.max_steps": {"int": [20, 40]}}}})
    assert co.space_of(grid) == {
        "learning.Re": optuna.distributions.CategoricalDistribution([5.0, 15.0]),
        "world.max_steps": optuna.distributions.IntDistribution(20, 40),
    }
    with pytest.raises(ValueError, match="no \\[sweep.axes\\]"):
        co.space_of(cumulearn.Config.paper())


def test_a_study_over_a_conditions_weights_reaches_its_worlds(tmp_path):
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    config = cumulearn.Config(
        {
            "run": {"conditions": ["mix"], "trials": 1000, "test_every": 500, "test_trials": 10},
            "world": {"eat_radius": 2.0},
            "conditions": {"mix": {"unpredicted": 1.0}},
        }
    )
    space = {
        "conditions.mix.progress": optuna.distributions.FloatDistribution(0.0, 1.0),
        "conditions.mix.gain.distractor": optuna.distributions.CategoricalDistribution([0.0, 2.0]),
    }
    study = optuna.create_study(direction="maximize", sampler=optuna.samplers.RandomSampler(seed=5))
    # Both gains asked for certain, then two trials as the sampler draws them.
    study.enqueue_trial({"conditions.mix.progress": 0.25, "conditions.mix.gain.distractor": 0.0})
    study.enqueue_trial({"conditions.mix.progress": 0.25, "conditions.mix.gain.distractor": 2.0})
    runs = co.optimize(study, space, config=config, trials=4, seeds=2, out=tmp_path, backend="cpu")
    assert runs[0].config["sweep.axes"]["conditions.mix.progress"][:2] == [0.25, 0.25]
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    assert len(done) == 4
    summary = runs[0].summary
    curves = runs[0].curves.to_pylist()
    pay = {}
    for t in done:
        worlds = [w for w in summary["per_world"] if w["world"] in t.user_attrs["cumulearn_worlds"]]
        assert len(worlds) == 2 and all(w["condition"] == "mix" for w in worlds)
        for w in worlds:
            for key, value in t.params.items():
                assert math.isclose(w["axes"][key], value, rel_tol=1e-6)
        rows = [r for r in curves if r["world"] in t.user_attrs["cumulearn_worlds"]]
        assert len(rows) == 4, "two seeds x two blocks"
        pay[t.number] = [r["r_distr"] for r in rows]
    # The known answer that the weights reached the worlds: a distractor gain of 0 pays the
    # distractor sensor nothing, in every block, where the same point with gain 2 pays it.
    assert pay[0] == [0.0] * 4
    assert any(p > 0.0 for p in pay[1]), pay[1]
