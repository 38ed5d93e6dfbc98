//! An experiment above the backends: a config (`config`, the embedded paper's and the named
//! ones in `catalog`, its own conditions in `conditions`), the worlds it makes (`batch`, their sweep points in `sweep`, each axis's key and bound in `axis_key`, drawn
//! from `sequence`, a part of them in `shard`), whether they fit the machine (`memory`), the
//! config checked for one run (`resolved`), and successive halving (`halving`) between the
//! blocks of one batch.

pub mod axis_key;
pub mod batch;
pub mod catalog;
pub mod conditions;
pub mod config;
pub mod halving;
pub mod memory;
pub mod resolved;
pub mod sequence;
pub mod shard;
pub mod sweep;
