"""A small Optuna study of the arm's learning rate and Re, run as batches of worlds.

    pip install ./python optuna matplotlib    # from the repository's root
    python python/examples/study.py           # about half a minute on two cores

Two batches of 16 trials (two seeds each) of the intrinsic condition, 6,000 trials per world
with a wide mouth so that performance rises within the run; TPE picks the second batch from
the first's values and a median pruner stops the worlds of the trials that fall behind. Prints
a leaderboard and saves a figure of every trial's curve, runs/study/curves.png (where
matplotlib is not installed, cumulearn's own figures of the last batch, runs/study/figures/).
"""

import sys
from pathlib import Path

import optuna

import cumulearn
import cumulearn.optuna as co

OUT = Path(sys.argv[1] if len(sys.argv) > 1 else "runs/study")

config = cumulearn.Config.paper()
config.update(
    {
        "run.conditions": ["intrinsic"],
        "run.trials": 6000,
        "run.test_every": 500,
        "run.test_trials": 20,
        "world.eat_radius": 2.0,
    }
)
space = {
    "learning.Re": optuna.distributions.FloatDistribution(2.0, 50.0, log=True),
    "learning.eta_a_arm": optuna.distributions.FloatDistribution(0.01, 0.5, log=True),
}

optuna.logging.set_verbosity(optuna.logging.WARNING)
# TPE picks the second batch from the first's values; the median pruner stops, from 2,000
# trials on, the second batch's trials whose curves fall below the median of the first's.
study = optuna.create_study(
    direction="maximize",
    sampler=optuna.samplers.TPESampler(seed=1, n_startup_trials=16),
    pruner=optuna.pruners.MedianPruner(n_startup_trials=8, n_warmup_steps=2000),
)
runs = co.optimize(study, space, config=config, batches=2, trials=16, seeds=2, by="auc", out=OUT, force=True,
                   prune=True)

pruned = [t.number for t in study.trials if t.state == optuna.trial.TrialState.PRUNED]
print(f"{len(pruned)} trials pruned: {pruned}")
print("rank  trial  AUC %   learning.Re  learning.eta_a_arm")
for rank, (number, value, params) in enumerate(co.leaderboard(study, 10), 1):
    print(f"{rank:>4}  {number:>5}  {value:5.2f}  {params['learning.Re']:11.3f}  {params['learning.eta_a_arm']:18.4f}")

try:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
except ImportError:
    figures = runs[-1].plot(out=OUT / "figures")
    print(f"matplotlib is not installed: cumulearn's figures of the last batch are in {figures[0].parent}")
else:
    fig, ax = plt.subplots(figsize=(7, 4))
    for b, run in enumerate(runs):
        curves = run.to_pandas()
        mean = curves.groupby(["learning.Re", "learning.eta_a_arm", "trial"])["perf"].mean()
        for _point, curve in mean.groupby(level=[0, 1]):
            ax.plot(curve.index.get_level_values("trial"), curve.values, color=f"C{b}", alpha=0.5)
        ax.plot([], [], color=f"C{b}", label=f"batch {b}")
    ax.set_xlabel("training trials")
    ax.set_ylabel("performance, mean of 2 seeds (%)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(OUT / "curves.png", dpi=120)
    print(f"figure: {OUT / 'curves.png'}")
