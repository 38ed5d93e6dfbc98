//! Every config shipped in configs/ parses and validates, and builds a batch.

use cumulearn::experiment::batch::Batch;
use cumulearn::experiment::config::Config;

#[test]
fn every_config_file_parses() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let c = Config::load(Some(&path), &[]).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let b = Batch::from_config(&c).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert!(!b.worlds.is_empty());
            n += 1;
        }
    }
    assert!(n >= 1, "no configs found in {}", dir.display());
}

#[test]
fn paper_file_equals_embedded_default() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/paper.toml");
    assert_eq!(Config::load(Some(&path), &[]).unwrap(), Config::paper());
}
