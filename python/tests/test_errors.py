"""Every bad key, value, argument or path raises a Python exception before any work, with the
CLI's words."""

import pytest

from conftest import SHORT, short_config

import cumulearn


@pytest.mark.parametrize(
    "key, value, flag",
    [
        ("learning.Rx", 1, "learning.Rx=1"),
        ("world.eat_radius", "far", "world.eat_radius=far"),
        ("learning.eta_p", -0.1, "learning.eta_p=-0.1"),
        ("run.test_every", 0, "run.test_every=0"),
        ("world.fovea", 20, "world.fovea=20"),
        ("grids.arm_grid", 4, "grids.arm_grid=4"),
        ("learning.progress_slow", 10, "learning.progress_slow=10"),
    ],
)
def test_a_bad_set_raises_the_cli_error_and_changes_nothing(tmp_path, cli, key, value, flag):
    config = short_config()
    before = config.to_toml()
    with pytest.raises(ValueError) as e:
        config.set(key, value)
    assert f"`{key}`" in str(e.value)
    assert config.to_toml() == before
    done = cli("train", "--backend", "cpu", *SHORT, "--set", flag, "--out", tmp_path / "run", "-q", check=False)
    assert done.returncode == 1
    assert done.stderr.strip() == f"error: {e.value}"
    assert not (tmp_path / "run").exists(), "refused before any work"


def test_a_bad_dict_or_file_names_its_origin(tmp_path):
    with pytest.raises(ValueError, match=r"unknown config key `world.bogus` in the dict given to Config"):
        cumulearn.Config({"world": {"food_diameter": 0.3, "bogus": 1}})
    with pytest.raises(ValueError, match=r"config key `run.seeds` in the dict given to Config must be an integer"):
        cumulearn.Config({"run.seeds": 1.5})
    broken = tmp_path / "broken.toml"
    broken.write_text("[world\n")
    with pytest.raises(ValueError, match="broken.toml is not valid TOML"):
        cumulearn.Config.from_toml(broken)
    with pytest.raises(FileNotFoundError, match="/no/such/file.toml"):
        cumulearn.Config.from_toml("/no/such/file.toml")
    with pytest.raises(TypeError, match="`run.seeds`: a NoneType is not a config value"):
        cumulearn.Config({"run.seeds": None})


def test_bad_arguments_of_train(tmp_path):
    config = short_config()
    with pytest.raises(ValueError, match='`backend` = "tpu" is out of range'):
        cumulearn.train(config, backend="tpu", out=tmp_path / "a")
    with pytest.raises(ValueError, match="`threads` = 0"):
        cumulearn.train(config, backend="cpu", out=tmp_path / "b", threads=0)
    with pytest.raises(ValueError, match='`curves` = "zip" is out of range'):
        cumulearn.train(config, backend="cpu", out=tmp_path / "d", curves="zip")
    with pytest.raises(TypeError, match="must be a cumulearn.Config"):
        cumulearn.train({"run.trials": 10}, out=tmp_path / "c")
    assert not any((tmp_path / n).exists() for n in "abcd")


def test_a_non_empty_output_directory_is_refused(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(FileExistsError, match="is not empty .*pass --force"):
        cumulearn.train(short_config(), backend="cpu", out=out, progress=False)
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


def test_reading_what_is_not_a_run(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such run directory"):
        cumulearn.open(tmp_path / "missing")
    with pytest.raises(FileNotFoundError, match="is not a run directory"):
        cumulearn.open(tmp_path)
    run = cumulearn.train(short_config(), backend="cpu", out=tmp_path / "run", progress=False, until=500)
    assert run.stopped_at == 500 and not run.finished
    with pytest.raises(cumulearn.CumulearnError, match="has no summary.json: the run has not finished"):
        run.summary
    with pytest.raises(ValueError, match='`by` = "best" is out of range'):
        cumulearn.open(run.path).scores("best")
    done = run.resume(progress=False)
    with pytest.raises(cumulearn.CumulearnError, match="the run is complete at 1000 trials"):
        done.resume(progress=False)


def test_bad_arguments_of_render_and_weights(tmp_path):
    run = cumulearn.train(short_config(), backend="cpu", out=tmp_path / "run", progress=False)
    with pytest.raises(ValueError, match="give the world's index, or its condition and seed"):
        run.render()
    with pytest.raises(ValueError, match='`noise` = "loud" is out of range'):
        run.render(0, noise="loud", out=tmp_path / "a.svg")
    # Any name may be a condition (a config defines its own), so an unknown one is a world the
    # run does not hold, and the refusal lists the conditions it does.
    with pytest.raises(
        cumulearn.CumulearnError, match=r"--condition curious --seed 1: no such world in the run \(its conditions: extrinsic, sub-tasks, intrinsic"
    ):
        run.render(condition="curious", seed=1, out=tmp_path / "b.svg")
    with pytest.raises(ValueError, match="`world` = -1 is out of range: a world's index is 0 or more"):
        run.render(-1, out=tmp_path / "d.svg")
    run.render(0, out=tmp_path / "c.svg")
    with pytest.raises(FileExistsError, match="exists; choose another path or pass --force"):
        run.render(0, out=tmp_path / "c.svg")
    assert not any((tmp_path / n).exists() for n in ("a.svg", "b.svg", "d.svg"))
