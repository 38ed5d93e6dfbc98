//! A config resolved for one run: the raw config (`config::Config`, deserialized with
//! `deny_unknown_fields` and field-checked as it is layered) validated against the run's
//! options and the machine, with a sampled sweep's points drawn, before any work starts.
//! `train` runs only this type, so nothing past its start meets an unchecked config.

use crate::error::Result;
use crate::experiment::config::Config;
use crate::experiment::shard::Shard;

/// A config ready to run as one shard: its checks passed and its sweep's points listed
/// (`method = "list"`), which is what the run records in config.toml, so that `--config` on
/// that file reruns the same points. Made only by `Resolved::new`.
#[derive(Clone, Debug, PartialEq)]
pub struct Resolved(Config);

impl Resolved {
    /// `config` for the part `shard` of its batch: refused first if the shard's worlds do not
    /// fit the machine's memory (from the counts alone, before a sampled sweep draws a point),
    /// then validated, then its points drawn.
    pub fn new(config: &Config, shard: Shard) -> Result<Resolved> {
        crate::experiment::memory::check(config, shard, false)?;
        config.validate()?;
        config.resolved().map(Resolved)
    }
}

impl std::ops::Deref for Resolved {
    type Target = Config;
    fn deref(&self) -> &Config {
        &self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::sweep::Method;

    #[test]
    fn a_sampled_sweep_is_resolved_into_its_listed_points() {
        let text = "[sweep]\nmethod = \"sobol\"\npoints = 4\nseed = 1\n[sweep.axes]\n\"learning.Re\" = { uniform = [5.0, 25.0] }\n";
        let config = Config::layered(Some((text, "test")), &[]).unwrap();
        let r = Resolved::new(&config, Shard::WHOLE).unwrap();
        assert_eq!(r.sweep.method, Method::List);
        let points = config.sweep.points(&config.params(0, 0)).unwrap();
        assert_eq!(r.sweep.points(&r.params(0, 0)).unwrap(), points, "the listed points are the drawn ones");
        assert_eq!(points.len(), 4);
    }

    #[test]
    fn a_config_built_by_hand_is_validated() {
        let mut config = Config::paper();
        config.run.trials = 0;
        let e = Resolved::new(&config, Shard::WHOLE).unwrap_err().to_string();
        assert!(e.contains("run.trials"), "{e}");
    }
}
