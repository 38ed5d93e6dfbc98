//! The world state as `check` compares it: its 4-byte words named as the WGSL declaration
//! names them (`state_words`), and its discrete parts and a block's event counts, which two
//! backends must give exactly (`discrete`, `counts`).

use crate::records::{BlockMetrics, WorldState};

/// One 4-byte word of `WorldState`, named as the WGSL declaration (generated from the Rust
/// struct, `records::WorldState::wgsl_struct`) names it: `held`, `arm_on[2]`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StateWord {
    pub name: String,
    pub float: bool,
    /// One of the running error averages, never redrawn at a trial's start (compared at a
    /// fixed tolerance, not one per step of a trial: `check::STATE_TOL`).
    pub average: bool,
}

/// `WorldState`'s words in memory order: every field is an `f32`, a `u32` or an array of
/// them, so the struct is its declaration's words without padding (`tests/layout.rs` checks
/// the offsets against the WGSL).
pub fn state_words() -> Vec<StateWord> {
    let mut words = Vec::new();
    for line in WorldState::wgsl_struct().lines().skip(1) {
        let Some((name, ty)) = line.trim().trim_end_matches(',').split_once(": ") else { continue };
        let (float, n) = match ty.strip_prefix("array<").and_then(|t| t.strip_suffix('>')) {
            Some(t) => {
                let (elem, n) = t.split_once(", ").expect("array<T, N>");
                (elem == "f32", n.parse().expect("an array's length"))
            }
            None => (ty == "f32", 0),
        };
        let average = name.starts_with("error_");
        if n == 0 {
            words.push(StateWord { name: name.into(), float, average });
        }
        for k in 0..n {
            words.push(StateWord { name: format!("{name}[{k}]"), float, average });
        }
    }
    assert_eq!(words.len() * 4, std::mem::size_of::<WorldState>(), "WorldState is words of f32 and u32");
    words
}

/// The state's words as bits, in `state_words` order.
pub(crate) fn bits(s: &WorldState) -> &[u32] {
    bytemuck::cast_slice(bytemuck::bytes_of(s))
}

pub fn counts(m: &BlockMetrics) -> [u32; 16] {
    [
        m.train_steps,
        m.train_trials,
        m.test_steps,
        m.test_trials,
        m.eaten,
        m.l_food,
        m.l_distr,
        m.touch,
        m.train_eaten,
        m.train_fell,
        m.distr_fixations,
        m.distr_steps,
        m.gaze_arrivals,
        m.gaze_steps,
        m.arrival_steps,
        m.held_steps,
    ]
}

pub fn discrete(s: &WorldState) -> [u32; 17] {
    [
        s.held,
        s.step,
        s.trial,
        s.train_trials,
        s.test_done,
        s.phase,
        s.block_done,
        s.has_prev,
        s.event,
        s.grasp,
        s.saw_food,
        s.saw_distr,
        s.touched,
        s.touch_in,
        s.fired[0],
        s.fired[1],
        s.fired[2],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_state_words_are_the_fields_by_name() {
        let words = state_words();
        assert_eq!(words[0], StateWord { name: "eye[0]".into(), float: true, average: false });
        let held = words.iter().position(|w| w.name == "held").unwrap();
        assert_eq!(held * 4, std::mem::offset_of!(WorldState, held));
        assert!(!words[held].float);
        let arm_on = words.iter().position(|w| w.name == "arm_on[2]").unwrap();
        assert_eq!(arm_on * 4, std::mem::offset_of!(WorldState, arm_on) + 8);
        assert!(words.iter().filter(|w| w.average).all(|w| w.float && w.name.starts_with("error_")));
        assert_eq!(words.iter().filter(|w| !w.float).count(), discrete(&bytemuck::Zeroable::zeroed()).len());
    }
}
