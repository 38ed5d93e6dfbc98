"""Optuna's TPE with a median pruner against the Sobol sweep with successive halving, on the
same search: configs/sweep-example.toml (Re, eta_a_arm, eta_c_arm; intrinsic; 50,000 trials;
256 points x 1 seed, ranked by AUC). results/sweep-halving is the Sobol run; this script makes
results/optuna-tpe (4 batches of 64 trials, each batch one run) and compares the two: the
world-trials each spent and the best points each found. About 10 minutes on two cores.

    python python/examples/tpe_vs_sobol.py [OUT]     # from the repository's root
"""

import sys
from pathlib import Path

import optuna

import cumulearn
import cumulearn.optuna as co

REPO = Path(__file__).resolve().parents[2]
OUT = Path(sys.argv[1] if len(sys.argv) > 1 else "results/optuna-tpe")

config = cumulearn.Config.from_toml(REPO / "configs" / "sweep-example.toml")
space = co.space_of(config)  # the bounds the config declares for its axes
rung = config["sweep.halving.rungs"][0]

optuna.logging.set_verbosity(optuna.logging.WARNING)
study = optuna.create_study(
    direction="maximize",
    sampler=optuna.samplers.TPESampler(seed=1, n_startup_trials=64),
    # From the halving's first rung on, a trial below the median of the complete trials'
    # AUC at the same block stops.
    pruner=optuna.pruners.MedianPruner(n_startup_trials=16, n_warmup_steps=rung),
)
runs = co.optimize(study, space, config=config, batches=4, trials=64, seeds=1, by="auc", out=OUT,
                   backend="cpu", force=True, prune=True, curves="gz")


def spent(summary):
    """World-trials trained: each world to the end or to where it stopped."""
    return sum(w.get("stopped_at") or summary["trials"] for w in summary["per_world"])


def best(runs, k=5):
    """The k best points that trained to the end, by final performance."""
    done = [(g, r) for r in runs for g in r.summary["conditions"] if g.get("stopped_at") is None]
    done.sort(key=lambda x: -x[0]["final_perf"]["mean"])
    return done[:k]


sobol = cumulearn.open(REPO / "results" / "sweep-halving")
states = [t.state for t in study.trials]
print(f"TPE + median pruner: {len(states)} trials, {states.count(optuna.trial.TrialState.PRUNED)} pruned, "
      f"{sum(spent(r.summary) for r in runs):,} world-trials, "
      f"{sum(r.summary['wall_seconds'] for r in runs):.0f} s of training")
print(f"Sobol + halving: 256 points, {sum(1 for w in sobol.summary['per_world'] if w.get('stopped_at'))} stopped, "
      f"{spent(sobol.summary):,} world-trials, {sobol.summary['wall_seconds']:.0f} s")
for name, found in (("TPE", best(runs)), ("Sobol", best([sobol]))):
    print(f"\n{name}: the 5 best points trained to the end, by final performance")
    print("| final perf % | AUC % | learning.Re | learning.eta_a_arm | learning.eta_c_arm |")
    print("|---|---|---|---|---|")
    for g, r in found:
        auc = next(s["score"] for s in r.scores("auc") if s["axes"] == g["axes"])
        a = g["axes"]
        print(f"| {g['final_perf']['mean']:.1f} | {auc:.1f} | {a['learning.Re']:.2f} | "
              f"{a['learning.eta_a_arm']:.3f} | {a['learning.eta_c_arm']:.3f} |")
learned = sum(1 for r in runs for g in r.summary["conditions"] if g["final_perf"]["mean"] >= 50 and g.get("stopped_at") is None)
print(f"\npoints that trained to the end and learned (final >= 50%): TPE {learned}, "
      f"Sobol {sum(1 for g in sobol.summary['conditions'] if g['final_perf']['mean'] >= 50 and g.get('stopped_at') is None)}")
