//! The model of the paper, defined once as plain functions: the CPU backend calls them and
//! the shaders in `shaders/` mirror them line for line.
//!
//! Data flow of one step (docs/model.md §5): `world::observe` → `reinforcement::signal` →
//! `agent` TD updates for t-1 → actors choose a_t → predictors predict → `world::apply`.
//! `step::step` strings them together with the trial protocol.

pub mod agent;
pub mod block;
pub mod fpu;
pub mod geometry;
pub mod kernel;
pub mod libm;
pub mod profile;
pub mod rbf;
pub mod reinforcement;
pub mod rng;
pub mod simd;
pub mod step;
pub mod transcendental;
pub mod world;
