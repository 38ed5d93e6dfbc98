//! A sweep axis's key: the declared bound of its values and how a world holds one. A key is a
//! per-world parameter (`world.`, `agent.`, `learning.`; `records`) or an own condition's
//! weight or gain (`conditions.`; `conditions::WeightAxis`).

use super::conditions::WeightAxis;
use crate::error::{ConfigError, Result};
use crate::records::{Bound, Params, Scalar};

/// The declared bound of a sweep axis's key: a per-world parameter's, or a condition's weight
/// or gain's (`conditions::WeightAxis`); refused, naming the key, where it is neither.
pub fn axis_bound(key: &str) -> Result<Bound> {
    if let Some(axis) = WeightAxis::parse(key) {
        return Ok(axis?.bound());
    }
    bound_of(key).ok_or_else(|| {
        let known = Params::keys().collect::<Vec<_>>().join(", ");
        ConfigError::Sweep(format!("unknown axis `{key}`; sweepable keys are {known}, and an own condition's conditions.NAME.TERM, conditions.NAME.TERM.SENSOR, conditions.NAME.gain and conditions.NAME.gain.SENSOR (conditions and seeds are not axes: every point runs each of run.conditions with run.seeds seeds)")).into()
    })
}

/// `v` as a world holds it at `key` (an f32's shortest decimal), or the type it is not: a
/// per-world parameter's type, or a condition's weight or gain (an f32).
pub fn held(key: &str, v: f64, base: &Params) -> std::result::Result<f64, &'static str> {
    if WeightAxis::parse(key).is_some() {
        let weight = f32::from_f64(v).filter(|w| w.is_finite());
        return weight.map(Scalar::to_f64).ok_or("a number an f32 holds (within ±3.4e38)");
    }
    let mut q = *base;
    q.set(key, v)?;
    Ok(q.get(key).expect("a known key"))
}

/// The declared bound of a sweepable key; `None` for a key no world has.
fn bound_of(key: &str) -> Option<Bound> {
    use crate::records::{AgentParams, LearningParams, WorldParams};
    let (section, field) = key.split_once('.')?;
    let (fields, bounds) = match section {
        "world" => (WorldParams::FIELDS, WorldParams::BOUNDS),
        "agent" => (AgentParams::FIELDS, AgentParams::BOUNDS),
        "learning" => (LearningParams::FIELDS, LearningParams::BOUNDS),
        _ => return None,
    };
    fields.iter().position(|f| *f == field).map(|i| bounds[i])
}
