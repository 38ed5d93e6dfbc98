//! The paper's experiments (and `noisy-distractor` and the trap runs, beyond it) as named configs (in `configs/`, embedded so the binary runs
//! them from anywhere): `cumulearn reproduce <name>`.

use crate::error::{ConfigError, Result};
use crate::experiment::config::{parse_override, Config};
use std::path::PathBuf;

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
}
