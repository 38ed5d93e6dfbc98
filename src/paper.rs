//! The paper's parameters for unit tests below `experiment::config`: configs/paper.toml's
//! `[grids]`, `[world]`, `[agent]` and `[learning]`, read with `toml` (the config stands above
//! the model and the backends, so their tests do not import it).

use crate::records::{AgentParams, Grids, LearningParams, Params, Terms, WorldParams};

#[derive(serde::Deserialize)]
struct Paper {
    grids: Grids,
    world: WorldParams,
    agent: AgentParams,
    learning: LearningParams,
}

fn paper() -> Paper {
    toml::from_str(include_str!("../configs/paper.toml")).expect("configs/paper.toml's parameters")
}

/// The paper's grids.
pub fn grids() -> Grids {
    paper().grids
}

/// The per-world record of the paper's parameters for a preset condition (`CONDITION_*`) and
/// seed.
pub fn params(condition: u32, seed: u32) -> Params {
    let p = paper();
    let terms = Terms::preset(condition).with_distractor_gain(p.learning.distractor_gain);
    Params { condition, seed, world: p.world, agent: p.agent, learning: p.learning, terms }
}
