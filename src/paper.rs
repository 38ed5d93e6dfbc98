//! The paper's parameters for unit tests below `experiment::config`: configs/paper.toml's
//! `[grids]`, `[world]`, `[agent]` and `[learning]`, read with `toml` (the config stands above
//! the model and the backends, so their tests do not import it).

use crate::records::{AgentParams, Grids, LearningParams, Params, WorldParams};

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

/// The per-world record of the paper's parameters for a condition and seed.
pub fn params(condition: u32, seed: u32) -> Params {
    let p = paper();
    Params { condition, seed, world: p.world, agent: p.agent, learning: p.learning }
}
