"""cumulearn from Python: the robot of "Cumulative learning through intrinsic reinforcements",
trained as batches of independent worlds on the CPU or a GPU.

Everything here calls the Rust library that the ``cumulearn`` command line is built on, so a
run made from Python is the run the CLI makes of the same config, byte for byte::

    import cumulearn

    config = cumulearn.Config.paper()
    config.set("run.trials", 20_000)
    config.set("learning.Re", 10)
    run = cumulearn.train(config, out="runs/re10")
    print(run.report())
    run.curves.to_pandas()

``cumulearn.optuna`` runs an Optuna study's trials as the worlds of one batch.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Dict, List, Optional, Union

from . import _cumulearn
from ._cumulearn import Config, CumulearnError

__all__ = ["Config", "CumulearnError", "Run", "Session", "train", "open", "__version__"]
__version__ = _cumulearn.__version__

PathLike = Union[str, "os.PathLike[str]"]


class Run:
    """A run directory: a finished run, one stopped (``until=``, Ctrl-C) or one still training.

    Made by :func:`train` and :func:`open`. Reading it never changes it; :meth:`resume`
    trains it further.
    """

    def __init__(self, path: PathLike):
        self.path = Path(path)
        #: What the last :meth:`render` replayed: per stage, (training trials, [(trial,
        #: outcome, steps)]).
        self.last_render: Optional[list] = None

    def __repr__(self) -> str:
        state = "finished" if self.finished else "unfinished"
        return f"Run({str(self.path)!r}, {state})"

    def __fspath__(self) -> str:
        return str(self.path)

    @property
    def finished(self) -> bool:
        """Whether the run has its summary.json (it trained all its trials)."""
        return _cumulearn.finished(str(self.path))

    @property
    def stopped_at(self) -> Optional[int]:
        """Training trials at which an unfinished run stopped (``until=``, Ctrl-C, a kill):
        those of its last checkpoint, where :meth:`resume` continues. ``None`` for a finished
        run, and for one that stopped before its first checkpoint."""
        if self.finished:
            return None
        return _cumulearn.checkpoint_trials(str(self.path))

    @property
    def curves(self):
        """The run's curves as a ``pyarrow.Table``: one row per world and test block, in the
        order of curves.csv, with its columns (``condition`` dictionary-encoded). Read from
        whichever of curves.csv, curves.csv.gz or curves.parquet the run holds, straight into
        Arrow's buffers."""
        import pyarrow as pa

        rows, columns = _cumulearn.curves_columns(str(self.path))
        arrays = []
        for _name, kind, data, extra in columns:
            if kind == "dictionary":
                codes = pa.Array.from_buffers(pa.int32(), rows, [None, pa.py_buffer(data)])
                arrays.append(pa.DictionaryArray.from_arrays(codes, pa.array(extra, pa.string())))
            else:
                typ = pa.int64() if kind == "int64" else pa.float64()
                validity = None if extra is None else pa.py_buffer(extra)
                arrays.append(pa.Array.from_buffers(typ, rows, [validity, pa.py_buffer(data)]))
        return pa.Table.from_arrays(arrays, names=[c[0] for c in columns])

    def to_pandas(self):
        """The curves as a pandas DataFrame (pandas must be installed)."""
        _need("pandas")
        return self.curves.to_pandas()

    def to_polars(self):
        """The curves as a polars DataFrame (polars must be installed)."""
        polars = _need("polars")
        return polars.from_arrow(self.curves)

    @property
    def summary(self) -> Dict[str, Any]:
        """The run's summary.json as a dict, as ``cumulearn report`` reads it."""
        return json.loads(_cumulearn.summary_json(str(self.path)))

    @property
    def config(self) -> Optional[Config]:
        """The run's config.toml as a :class:`Config` (``None`` for a merged run)."""
        return _cumulearn.run_config(str(self.path))

    def weights(self, world: int) -> Dict[str, Any]:
        """World ``world``'s weights from the run's checkpoint.bin (its last checkpoint: the
        end of a finished run; a world stopped by halving keeps those of its rung), as float32
        numpy arrays that are views of one buffer: ``eye`` (units x 3 outputs: x, y, critic),
        ``arm`` (units x 4: alpha, beta, grasp, critic), ``predictor_food``,
        ``predictor_distr``, ``predictor_touch`` (units x 1), each with its ``*_bias`` row;
        ``trials`` is the training trials they were saved at."""
        import numpy as np

        trials, data, parts = _cumulearn.world_weights(str(self.path), world)
        flat = np.frombuffer(data, dtype=np.float32)
        out: Dict[str, Any] = {"trials": trials}
        for name, offset, shape in parts:
            size = int(np.prod(shape))
            out[name] = flat[offset : offset + size].reshape(shape)
        return out

    def states(self):
        """Every world's state from the run's checkpoint.bin as a numpy structured array,
        one record per world, with the fields the library declares for it (``eye``,
        ``food``, ``joints``, ``held``, ``trial``, ``train_trials``, ..., ``error_slow``)."""
        import numpy as np

        _trials, data, fields = _cumulearn.world_states(str(self.path))
        dtype = np.dtype([(n, "<f4" if k == "f32" else "<u4", (c,) if c else ()) for n, k, c in fields])
        return np.frombuffer(data, dtype=dtype)

    def state(self, world: int) -> Dict[str, Any]:
        """World ``world``'s state from the run's checkpoint.bin: each field by name (numpy
        values), with ``trials``, the training trials it was saved at."""
        states = self.states()
        if not 0 <= world < len(states):
            raise ValueError(f"`world` = {world} is out of range: the run has {len(states)} worlds")
        record = states[world]
        out: Dict[str, Any] = {"trials": _cumulearn.world_states(str(self.path))[0]}
        out.update({name: record[name] for name in states.dtype.names})
        return out

    def render(
        self,
        world: Optional[int] = None,
        *,
        condition: Optional[str] = None,
        seed: Optional[int] = None,
        out: Optional[PathLike] = None,
        trials: int = 1,
        first_trial: int = 0,
        noise: str = "test",
        from_block: Optional[int] = None,
        step: Optional[int] = None,
        force: bool = False,
    ) -> Path:
        """Replays and draws test trials of one world, as ``cumulearn render``: the world by
        its index or by ``condition`` and ``seed``; ``out``'s extension picks .svg, .gif or
        .png (default ``CONDITION-seedS.svg`` here). Returns the file written; each replayed
        trial's end is in ``Run.last_render`` as (training trials, [(trial, outcome,
        steps)]) per stage."""
        path, stages = _cumulearn.render(
            str(self.path),
            world,
            condition=condition,
            seed=seed,
            out=None if out is None else str(out),
            trials=trials,
            first_trial=first_trial,
            noise=noise,
            from_block=from_block,
            step=step,
            force=force,
        )
        self.last_render = stages
        return Path(path)

    def scores(self, by: str = "final") -> List[Dict[str, Any]]:
        """Each group (condition x sweep point), in the summary's order, with its score by
        ``by`` (``"final"``, ``"auc"`` or ``"t50"``) as ``cumulearn report --by`` ranks it:
        higher is better (``t50``'s score is minus the median trials to 50%)."""
        return _cumulearn.scores(str(self.path), by)

    def report(self, top: Optional[int] = None, by: str = "final", all: bool = False) -> str:
        """What ``cumulearn report`` prints for the run: its table of groups, or with
        ``top`` the leaderboard of the best ``top`` groups by ``by``."""
        return _cumulearn.report(str(self.path), top, by, all)

    def plot(self, out: Optional[PathLike] = None, smooth: int = 1, top: int = 4) -> List[Path]:
        """Draws the run's figures as ``cumulearn plot`` does, into ``out`` (default: the run
        directory); returns the files written."""
        paths = _cumulearn.plot(str(self.path), None if out is None else str(out), smooth, top)
        return [Path(p) for p in paths]

    def resume(
        self,
        trials: Optional[int] = None,
        *,
        backend: Optional[str] = None,
        threads: Optional[int] = None,
        progress: bool = True,
        until: Optional[int] = None,
        checkpoint_every: float = 60.0,
        curves: Optional[str] = None,
    ) -> "Run":
        """Continues the run from its checkpoint, as ``cumulearn resume``: to ``trials``
        training trials if given (else the run's own), on the backend kind that ran it so
        far unless ``backend``; ``until`` and ``curves`` as for :func:`train`. Ctrl-C stops it
        as it stops :func:`train`."""
        path, _stopped = _cumulearn.resume(
            str(self.path),
            trials=trials,
            backend=backend,
            threads=threads,
            progress=progress,
            until=until,
            checkpoint_every=checkpoint_every,
            curves=curves,
        )
        return Run(path)


def train(
    config: Config,
    *,
    backend: str = "auto",
    out: Optional[PathLike] = None,
    threads: Optional[int] = None,
    progress: bool = True,
    force: bool = False,
    until: Optional[int] = None,
    checkpoint_every: float = 60.0,
    curves: Optional[str] = None,
) -> Run:
    """Trains ``config``'s batch into the run directory ``out``, as ``cumulearn train``.

    ``backend``: ``"auto"`` (as ``--backend auto``: a hardware GPU where it is expected to step
    this batch faster than the CPU, else the CPU), ``"cpu"`` or
    ``"gpu"``. ``out``: default ``runs/train-<unix time>``; it must be new or empty unless
    ``force``. ``threads``: the CPU backend's threads (default: one per core). ``progress``:
    a bar on stderr where it is a terminal, else a line a minute; ``False`` is silent.
    ``until``: stop after the block that reaches this many trials, leaving a checkpoint
    (:meth:`Run.resume` continues). ``curves``: what curves.csv becomes when the run
    finishes, ``"csv"``, ``"gz"`` or ``"parquet"`` (default: Parquet from 1 GiB of text).

    The GIL is released while the worlds train. Ctrl-C stops the run after the block in
    progress, with a checkpoint, and raises ``KeyboardInterrupt`` naming the run directory.
    A bad config or argument raises ``ValueError`` before any work.
    """
    if not isinstance(config, Config):
        raise TypeError(f"train: config must be a cumulearn.Config, got {type(config).__name__}")
    path, _stopped = _cumulearn.train(
        config,
        backend=backend,
        out=None if out is None else str(out),
        threads=threads,
        progress=progress,
        force=force,
        until=until,
        checkpoint_every=checkpoint_every,
        curves=curves,
    )
    return Run(path)


class Session:
    """A run under step-by-step control: :meth:`step` trains one test block (or ``blocks``)
    and stops with a checkpoint; between steps the caller reads the curves so far
    (:attr:`curves`), the groups' scores at the last block (:meth:`scores`, as a rung of
    successive halving scores them) and stops chosen worlds (:meth:`stop`): the next step
    trains the others only, on a backend made over them, as halving's rungs do.

    Each step is :func:`train` (the first) or :meth:`Run.resume` with ``until`` one block
    on, so a session's run is the run :func:`train` makes of the config in one go, bit for
    bit, but for the worlds it stopped; it pays a checkpoint and a new backend every step.
    """

    def __init__(
        self,
        config: Config,
        *,
        out: Optional[PathLike] = None,
        backend: str = "auto",
        threads: Optional[int] = None,
        progress: bool = False,
        force: bool = False,
        curves: Optional[str] = None,
    ):
        if not isinstance(config, Config):
            raise TypeError(f"Session: config must be a cumulearn.Config, got {type(config).__name__}")
        self.config = config.copy()
        self._out, self._backend, self._threads = out, backend, threads
        self._progress, self._force, self._curves = progress, force, curves
        #: The run directory's :class:`Run`, once the first step has trained.
        self.run: Optional[Run] = None
        #: Training trials done so far.
        self.trials = 0
        self._every = config["run.test_every"]
        self._total = config["run.trials"]
        self._left: Optional[int] = None

    def __repr__(self) -> str:
        where = "not started" if self.run is None else str(self.run.path)
        return f"Session({where}, {self.trials} of {self._total} trials)"

    @property
    def done(self) -> bool:
        """Whether the run has trained all its trials (its summary is written)."""
        return self.run is not None and self.run.finished

    def step(self, blocks: int = 1) -> int:
        """Trains ``blocks`` more test blocks (fewer at the run's end); returns the training
        trials done. Ctrl-C stops it as it stops :func:`train`."""
        if blocks < 1:
            raise ValueError(f"`blocks` = {blocks} is out of range: must be at least 1")
        if self.done:
            raise ValueError(f"the run in {self.run.path} is complete at {self.trials} trials")
        if self._left == 0:
            raise ValueError(f"every world of the run in {self.run.path} is stopped: nothing trains on")
        until = min(self.trials + blocks * self._every, self._total)
        last = until >= self._total
        curves = self._curves if last else None
        if self.run is None:
            self.run = train(
                self.config,
                backend=self._backend,
                out=self._out,
                threads=self._threads,
                progress=self._progress,
                force=self._force,
                until=until,
                curves=curves,
            )
        else:
            self.run = self.run.resume(threads=self._threads, progress=self._progress, until=until, curves=curves)
        self.trials = self._total if self.run.finished else self.run.stopped_at
        return self.trials

    def finish(self) -> Run:
        """Trains the rest of the run in one go; returns it."""
        if self.run is None:
            self.run = train(
                self.config,
                backend=self._backend,
                out=self._out,
                threads=self._threads,
                progress=self._progress,
                force=self._force,
                curves=self._curves,
            )
        elif not self.done and self._left != 0:
            self.run = self.run.resume(threads=self._threads, progress=self._progress, curves=self._curves)
            self.trials = self._total
        return self.run

    @property
    def curves(self):
        """The curves so far, as :attr:`Run.curves`."""
        return self._started().curves

    def scores(self, by: str = "final") -> List[Dict[str, Any]]:
        """The groups still training with their scores at the last block, as
        :meth:`Run.scores` gives them (a rung of successive halving scores them so)."""
        return _cumulearn.checkpoint_scores(str(self._started().path), by)[1]

    def stop(self, worlds) -> int:
        """Stops ``worlds`` (indices, the curves' ``world``) at the last block, as a rung of
        successive halving stops them; returns how many worlds still train."""
        if self.done:
            raise ValueError(f"the run in {self.run.path} is complete at {self.trials} trials: no world trains on")
        self._left = _cumulearn.stop_worlds(str(self._started().path), sorted(int(w) for w in worlds))
        return self._left

    def _started(self) -> Run:
        if self.run is None:
            raise ValueError("the session has not trained a block yet: call step() first")
        return self.run


def open(run_dir: PathLike) -> Run:  # noqa: A001 - the module's verb, as cumulearn.open(path)
    """Opens a run directory made by ``cumulearn train`` (CLI or Python), ``merge`` or a
    Slurm array: one with a summary.json, curves, a checkpoint, its config.toml or a
    shard.toml."""
    path = Path(run_dir)
    if not path.is_dir():
        raise FileNotFoundError(f"cannot read {path}: no such run directory")
    # The library's one answer to "is this a run directory?", as `merge` asks it.
    is_run, names = _cumulearn.is_run(str(path))
    if not is_run:
        raise FileNotFoundError(f"{path} is not a run directory: it has none of {names}")
    return Run(path)


def _need(module: str):
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise ImportError(f"this needs {module}: pip install {module}") from e
