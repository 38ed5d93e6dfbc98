"""Optuna studies run as batches: the trials asked from a study are the points of one sweep,
so that a batch of them trains as the worlds of one run, on the CPU or a GPU.

Each batch asks ``trials`` trials from the study (any sampler: TPE, CMA-ES, random), writes
their parameters as the points of a ``list`` sweep (``[sweep] method = "list"``: point i is the
i-th value of every axis) over ``config``, trains it, and tells the study each trial's value,
its group's score as ``cumulearn report --by`` computes it: ``"final"`` (the mean over its
seeds of the final performance, %), ``"auc"`` (the mean area under the performance curve, %)
or ``"t50"`` (the median trials to 50%; ``inf`` where fewer than half the seeds got there).
Maximize ``final`` and ``auc``, minimize ``t50``.

The parameters' names are config keys (``"learning.Re"``), an own condition's weights and
gains among them (``"conditions.mix.progress"``, ``"conditions.mix.gain.distractor"``, with
the condition the config's one); a value the config's bound for that key refuses raises
``ValueError`` before the batch trains. Optuna is needed only here::

    import optuna, cumulearn, cumulearn.optuna as co

    study = optuna.create_study(direction="maximize")
    space = {"learning.Re": optuna.distributions.FloatDistribution(2.0, 50.0, log=True)}
    runs = co.optimize(study, space, config=cumulearn.Config.paper(), batches=4, trials=64)

With ``prune=True`` the study's pruner (``optuna.pruners.MedianPruner``, say) sees each
trial's score at every test block and the worlds of a pruned trial stop there.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import cumulearn

__all__ = ["optimize", "batch_config", "leaderboard", "space_of", "VALUE_OF"]

#: What each ``by`` tells the study, from a group's score (``Run.scores``, higher is better).
VALUE_OF = {
    "final": lambda score: score,
    "auc": lambda score: score,
    "t50": lambda score: -score,
}


def space_of(config: "cumulearn.Config") -> Dict[str, Any]:
    """The search space a config's ``[sweep.axes]`` declares, as Optuna distributions:
    ``uniform`` and ``log_uniform`` become ``FloatDistribution`` (``log=True``), ``int``
    ``IntDistribution``, ``choice`` and a value list ``CategoricalDistribution``."""
    from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution

    axes = config.to_dict().get("sweep", {}).get("axes", {})
    if not axes:
        raise ValueError("the config has no [sweep.axes] to take a space from")
    space: Dict[str, Any] = {}
    for key, axis in axes.items():
        if isinstance(axis, list):
            space[key] = CategoricalDistribution(axis)
        elif "uniform" in axis:
            space[key] = FloatDistribution(*axis["uniform"])
        elif "log_uniform" in axis:
            space[key] = FloatDistribution(*axis["log_uniform"], log=True)
        elif "int" in axis:
            space[key] = IntDistribution(*axis["int"])
        else:
            space[key] = CategoricalDistribution(axis["choice"])
    return space


def batch_config(config: "cumulearn.Config", points: Sequence[Mapping[str, float]], seeds: int) -> "cumulearn.Config":
    """``config`` with ``points`` (each a dict of config key to value, every point with the
    same keys) as a ``list`` sweep, each run with ``seeds`` seeds; the config's own
    ``[sweep]`` is replaced."""
    if not points:
        raise ValueError("a batch needs at least one point")
    keys = sorted(points[0])
    for p in points:
        if sorted(p) != keys:
            raise ValueError(f"every point needs the same keys: {keys} and {sorted(p)}")
    axes = {k: [float(p[k]) for p in points] for k in keys}
    out = config.copy()
    out.set("run.seeds", int(seeds))
    out.set("sweep", {"method": "list", "axes": axes})
    return out


def _numbers(params: Mapping[str, Any]) -> Dict[str, float]:
    out = {}
    for k, v in params.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ValueError(f"parameter `{k}` = {v!r}: a sweep axis takes numbers only")
        out[k] = float(v)
    return out


def _close(a: float, b: float) -> bool:
    # A sweep's values are kept as the config's f64; an f32 field may round them.
    return abs(a - b) <= 1e-6 * max(1.0, abs(a), abs(b))


def _group_of(point: Mapping[str, float], groups: List[Dict[str, Any]]) -> Dict[str, Any]:
    for g in groups:
        if g["axes"].keys() == point.keys() and all(_close(point[k], g["axes"][k]) for k in point):
            return g
    raise RuntimeError(f"the run has no group at {dict(point)}")


def optimize(
    study,
    space: Mapping[str, Any],
    *,
    config: "cumulearn.Config",
    batches: int = 1,
    trials: int = 8,
    seeds: int = 1,
    by: str = "final",
    out: str = "runs/optuna",
    backend: str = "auto",
    threads: Optional[int] = None,
    progress: bool = False,
    force: bool = False,
    prune: bool = False,
    curves: Optional[str] = None,
) -> List["cumulearn.Run"]:
    """Runs ``batches`` batches of ``trials`` trials of ``study`` over ``space`` (config key
    to Optuna distribution), each trial ``seeds`` worlds of ``config``'s one condition;
    batch b trains into ``out/batch-b`` (its curves finished as ``curves``, as for
    :func:`cumulearn.train`). Returns the runs, in order; each told trial has user
    attributes ``cumulearn_run`` (its run directory) and ``cumulearn_worlds`` (its worlds).

    With ``prune``, the batch trains one test block at a time (a :class:`cumulearn.Session`):
    after each, every trial still training reports its score at that block (as a rung of
    successive halving scores it, from the checkpoint) to the study, and the worlds of the
    trials the study's pruner prunes stop there, as halving stops worlds; those trials end
    PRUNED. Every block is then checkpointed, and the backend made again for the next."""
    if by not in VALUE_OF:
        raise ValueError(f"`by` = {by!r} is out of range: choose \"final\", \"auc\" or \"t50\"")
    if batches < 1 or trials < 1 or seeds < 1:
        raise ValueError("batches, trials and seeds must each be at least 1")
    conditions = config["run.conditions"]
    if len(conditions) != 1:
        raise ValueError(
            f"`run.conditions` = {conditions}: a study's trial is one group, so run one condition"
        )
    if not space:
        raise ValueError("the space has no parameters")
    runs = []
    for b in range(batches):
        asked = [study.ask(dict(space)) for _ in range(trials)]
        # Trials at the same point share its worlds: a list sweep's points are its groups.
        points: List[Dict[str, float]] = []
        index: List[int] = []
        for t in asked:
            p = _numbers(t.params)
            at = next((i for i, q in enumerate(points) if q == p), None)
            if at is None:
                points.append(p)
                at = len(points) - 1
            index.append(at)
        total = config["run.trials"]
        pruned: Dict[int, int] = {}
        try:
            # A point out of a key's bound is refused at the first step, before any training.
            session = cumulearn.Session(
                batch_config(config, points, seeds),
                out=Path(out) / f"batch-{b}",
                backend=backend,
                threads=threads,
                progress=progress,
                force=force,
                curves=curves,
            )
            if prune:
                while session.step() < total:
                    if _prune_block(session, study, asked, index, points, pruned, by) == 0:
                        break
            else:
                session.finish()
        except BaseException:
            # (KeyboardInterrupt included: the batch's trials end failed, the run resumable.)
            for t in asked:
                study.tell(t, state=_fail())
            raise
        run = session.run
        groups = run.scores(by) if run.finished else []
        for t, i in zip(asked, index):
            t.set_user_attr("cumulearn_run", str(run.path))
            if t.number in pruned:
                study.tell(t, state=_pruned())
                continue
            g = _group_of(points[i], groups)
            t.set_user_attr("cumulearn_worlds", g["worlds"])
            if g["score"] is None:
                study.tell(t, state=_fail())
            else:
                if prune:
                    # The last block's report, as every block before it had one.
                    t.report(_value(by, g["score"]), total)
                study.tell(t, _value(by, g["score"]))
        runs.append(run)
    return runs


def _prune_block(session, study, asked, index, points, pruned, by) -> int:
    """Reports every live trial's score at the session's last block, prunes what the
    study's pruner prunes and stops the worlds of the points left without a live trial;
    returns how many worlds still train."""
    groups = session.scores(by)
    live = [(t, i) for t, i in zip(asked, index) if t.number not in pruned]
    for t, i in live:
        g = _group_of(points[i], groups)
        t.set_user_attr("cumulearn_worlds", g["worlds"])
        if g["score"] is not None:
            t.report(_value(by, g["score"]), session.trials)
            if t.should_prune():
                pruned[t.number] = session.trials
    alive = {i for t, i in zip(asked, index) if t.number not in pruned}
    stopping = []
    for i in {i for _, i in live} - alive:
        stopping += _group_of(points[i], groups)["worlds"]
    if not stopping:
        return len([w for g in groups for w in g["worlds"]])
    return session.stop(stopping)


def _value(by: str, score: float) -> float:
    v = VALUE_OF[by](score)
    return math.inf if v == math.inf else float(v)


def _pruned():
    import optuna

    return optuna.trial.TrialState.PRUNED


def _fail():
    import optuna

    return optuna.trial.TrialState.FAIL


def leaderboard(study, top: int = 10) -> List[Tuple[int, float, Dict[str, Any]]]:
    """The ``top`` best complete trials of ``study`` as (number, value, params), best first."""
    import optuna

    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    maximize = study.direction == optuna.study.StudyDirection.MAXIMIZE
    done.sort(key=lambda t: t.value, reverse=maximize)
    return [(t.number, t.value, dict(t.params)) for t in done[:top]]
