//! curves.csv's header and rows as the unit tests write them, in a leaf of its own so that the
//! tests of the curves' reader (rows.rs) and of its writer (curves.rs) share them without
//! importing each other.

pub const HEADER: &str = "world,condition,seed,trial,perf,l_food,l_distr,touch,r_food,r_distr,r_touch";

/// One row with the given performance and fixed other measures.
pub fn row(world: usize, condition: &str, seed: u32, trial: u32, perf: f64) -> String {
    format!("{world},{condition},{seed},{trial},{perf:.2},1.00,2.00,3.00,0.100000,0.200000,0.300000\n")
}
