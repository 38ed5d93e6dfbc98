//! The paper's experiments as named configs (in `configs/`, embedded so the binary runs
//! them from anywhere): `cumulearn reproduce <name>`.

/// (name, config text).
pub const EXPERIMENTS: [(&str, &str); 7] = [
    ("fig3", include_str!("../configs/fig3.toml")),
    ("fig6", include_str!("../configs/fig6.toml")),
    ("sens-geometry", include_str!("../configs/sens-geometry.toml")),
    ("sens-eat-radius", include_str!("../configs/sens-eat-radius.toml")),
    ("sens-hand", include_str!("../configs/sens-hand.toml")),
    ("sens-fovea", include_str!("../configs/sens-fovea.toml")),
    ("sens-test-noise", include_str!("../configs/sens-test-noise.toml")),
];

/// The experiments' names, in the order of `EXPERIMENTS`.
pub fn names() -> impl Iterator<Item = &'static str> {
    EXPERIMENTS.iter().map(|(n, _)| *n)
}

/// The config text of a named experiment.
pub fn config_text(name: &str) -> Option<&'static str> {
    EXPERIMENTS.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    #[test]
    fn every_experiment_loads() {
        for (name, text) in EXPERIMENTS {
            let c = Config::layered(Some((text, name)), &[]).unwrap_or_else(|e| panic!("{name}: {e}"));
            crate::batch::Batch::from_config(&c).unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    }
}
