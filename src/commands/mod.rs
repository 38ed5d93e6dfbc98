//! The commands, one module or folder each, side by side above the run directory, the
//! backends and the experiment: `train` (and `resume`), `check` (and `compiler`, its `--compiler`), `bench`, `merge`, `report`,
//! `compare`, `plot`, `render`, `slurm`. `signals` (stopping a long run cleanly) and `font`
//! (the figures' text) are what several of them share.

pub mod bench;
pub mod check;
pub mod compare;
pub mod compiler;
pub mod font;
pub mod merge;
pub mod plot;
pub mod render;
pub mod report;
pub mod signals;
pub mod slurm;
pub mod train;
