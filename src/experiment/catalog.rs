//! The paper's experiments (and `noisy-distractor` and the trap runs, beyond it) as named configs (in `configs/`, embedded so the binary runs
//! them from anywhere): `cumulearn reproduce <name>`.

use crate::error::{ConfigError, Result};
use crate::experiment::config::{parse_override, Config};
use crate::run_dir::backend_id::BackendKind;
use std::path::PathBuf;

/// The backend `reproduce` runs on unless `--backend` names another: the CPU backend, which
/// made every run in results/ (their summary.json says so) and gives the same bits on every
/// instruction set and thread count.
pub const BACKEND: BackendKind = BackendKind::Cpu;

/// What `reproduce` says of running on `kind` against the committed results/.
pub fn backend_note(kind: BackendKind) -> String {
    match kind {
        BackendKind::Cpu => "reproduce: on the CPU backend, which made the committed results/ (the same bits on any instruction set and thread count); --backend gpu runs it on a GPU".into(),
        kind => format!("reproduce: --backend {}: the committed results/ were made on the CPU backend; a GPU's run agrees with them within `cumulearn check`'s tolerances (docs/gpu.md), not bit for bit", kind.name()),
    }
}

/// (name, config text).
pub const EXPERIMENTS: [(&str, &str); 17] = [
    ("fig3", include_str!("../../configs/fig3.toml")),
    ("fig6", include_str!("../../configs/fig6.toml")),
    ("shoulder-at-mouth", include_str!("../../configs/shoulder-at-mouth.toml")),
    ("td-previous", include_str!("../../configs/td-previous.toml")),
    ("td-previous-at-mouth", include_str!("../../configs/td-previous-at-mouth.toml")),
    ("sens-geometry", include_str!("../../configs/sens-geometry.toml")),
    ("sens-eat-radius", include_str!("../../configs/sens-eat-radius.toml")),
    ("sens-hand", include_str!("../../configs/sens-hand.toml")),
    ("sens-fovea", include_str!("../../configs/sens-fovea.toml")),
    ("sens-test-noise", include_str!("../../configs/sens-test-noise.toml")),
    ("noisy-distractor", include_str!("../../configs/noisy-distractor.toml")),
    ("trap-flicker", include_str!("../../configs/trap-flicker.toml")),
    ("trap-salience", include_str!("../../configs/trap-salience.toml")),
    ("trap-horizon", include_str!("../../configs/trap-horizon.toml")),
    ("trap-progress", include_str!("../../configs/trap-progress.toml")),
    ("trap-progress-rising", include_str!("../../configs/trap-progress-rising.toml")),
    ("sub-tasks-re", include_str!("../../configs/sub-tasks-re.toml")),
];

/// The experiments' names, in the order of `EXPERIMENTS`.
pub fn names() -> impl Iterator<Item = &'static str> {
    EXPERIMENTS.iter().map(|(n, _)| *n)
}

/// A named experiment's config with `--set` overrides (`KEY=VALUE`) applied.
pub fn config(name: &str, overrides: &[String]) -> Result<Config> {
    let text = config_text(name).ok_or_else(|| ConfigError::Invalid {
        message: format!("no experiment `{name}`; the experiments are {}", names().collect::<Vec<_>>().join(", ")),
    })?;
    let sets = overrides.iter().map(|a| parse_override(a)).collect::<Result<Vec<_>>>()?;
    Config::layered(Some((text, &format!("configs/{name}.toml"))), &sets)
}

/// Where `reproduce NAME` writes its run unless told otherwise.
pub fn default_dir(name: &str) -> PathBuf {
    PathBuf::from("results").join(name)
}

/// The config text of a named experiment.
pub fn config_text(name: &str) -> Option<&'static str> {
    EXPERIMENTS.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_experiment_loads() {
        for (name, text) in EXPERIMENTS {
            let c = Config::layered(Some((text, name)), &[]).unwrap_or_else(|e| panic!("{name}: {e}"));
            crate::experiment::batch::Batch::from_config(&c).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }

    #[test]
    fn the_committed_results_were_made_on_the_backend_reproduce_takes() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let mut seen = 0;
        for name in names() {
            let dir = root.join(default_dir(name));
            if !dir.join("summary.json").exists() {
                continue;
            }
            let s = crate::run_dir::RunDir::read(&dir).summary().unwrap_or_else(|e| panic!("{name}: {e}"));
            // A run from before the backend was recorded as data names it in `backend` alone.
            assert!(s.backend.starts_with(&format!("{} ", BACKEND.name())), "{name}: {}", s.backend);
            assert!(s.backend_ids.iter().all(|id| id.kind() == BACKEND), "{name}: {:?}", s.backend_ids);
            seen += 1;
        }
        assert!(seen >= 10, "only {seen} of the experiments have a run in results/");
        assert!(backend_note(BackendKind::Gpu).contains("not bit for bit"));
    }
}
