//! The records a world is made of, each defined once: its parameters (the config's
//! `[grids]`, `[world]`, `[agent]` and `[learning]` tables), its state, and what a block asks
//! of it and measures. Every parameter is declared here with its bound: the TOML schema
//! (serde), the range check (`check`), the name-based access of overrides and sweeps
//! (`FIELDS`/`get`/`set`) and the WGSL struct all come from that one declaration.
//!
//! The structs that cross to the GPU are `#[repr(C)]`, bytemuck `Pod`, only 4-byte scalars
//! and arrays of them (so WGSL's layout rules add no padding). Their WGSL declarations are
//! generated (`wgsl_structs`, part of the shader prelude); `tests/layout.rs` checks with naga
//! that WGSL lays them out at the same offsets.
//!
//! Over 450 lines on purpose: every record and parameter is declared here once, with its bound,
//! and the schema, the checks and the WGSL come from that one place.

use bytemuck::{Pod, Zeroable};
use serde::{Deserialize, Serialize};

/// A per-world scalar parameter: f32 or u32.
pub trait Scalar: Copy {
    const TYPE: &'static str;
    fn to_f64(self) -> f64;
    fn from_f64(v: f64) -> Option<Self>;
    /// As a config value: an f32 as its shortest decimal (`0.9`, not `0.8999999761581421`).
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error>;
}

impl Scalar for f32 {
    const TYPE: &'static str = "a number";
    /// The shortest decimal that reads back as the same f32 (0.05, not 0.05000000074505806),
    /// so sweep values print as they were written.
    fn to_f64(self) -> f64 {
        self.to_string().parse().expect("an f32 prints as a number")
    }
    fn from_f64(v: f64) -> Option<Self> {
        v.is_finite().then_some(v as f32)
    }
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_f64(self.to_f64())
    }
}

impl Scalar for u32 {
    const TYPE: &'static str = "a non-negative integer";
    fn to_f64(self) -> f64 {
        self as f64
    }
    fn from_f64(v: f64) -> Option<Self> {
        (v >= 0.0 && v.fract() == 0.0 && v <= u32::MAX as f64).then_some(v as u32)
    }
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u32(*self)
    }
}

/// Which value of V(s_{t-1}) and O_p(t-1) the TD errors use (docs/model.md §3): `updated`
/// (0, the default) corrects the stored read-outs by the change the update at t-1 made, so
/// both sides of delta use the current weights; `stored` (1) keeps them as computed before
/// that update, as a plain implementation that evaluates each state once does. In TOML a
/// string; as a sweep value or curves.csv column, 0 or 1.
#[repr(transparent)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Pod, Zeroable)]
pub struct TdPrevious(pub u32);

impl TdPrevious {
    pub const UPDATED: TdPrevious = TdPrevious(0);
    pub const STORED: TdPrevious = TdPrevious(1);
    const NAMES: [&'static str; 2] = ["updated", "stored"];
}

impl Scalar for TdPrevious {
    const TYPE: &'static str = "\"updated\" or \"stored\" (0 or 1 as a sweep value)";
    fn to_f64(self) -> f64 {
        self.0 as f64
    }
    fn from_f64(v: f64) -> Option<Self> {
        [0.0, 1.0].iter().position(|&x| x == v).map(|i| TdPrevious(i as u32))
    }
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(Self::NAMES[self.0 as usize])
    }
}

impl<'de> Deserialize<'de> for TdPrevious {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        match Self::NAMES.iter().position(|&n| n == name) {
            Some(i) => Ok(TdPrevious(i as u32)),
            None => Err(serde::de::Error::custom(format!("`{name}` is not one of \"updated\", \"stored\""))),
        }
    }
}

impl Field for TdPrevious {
    fn wgsl() -> String {
        "u32".into()
    }
    fn finite(&self) -> bool {
        true
    }
}

/// Where the distractor predictor's weights come from and whether they learn (beyond the
/// paper; docs/model.md, "Causal tests of the trap"): `learned` (0, the default: from the
/// world's initial weights, learning as every predictor), `pretrained` (1: at trial 0 they are
/// those a pretraining run of the same world at flicker 0 reached, `model::pretrain`, then
/// they learn), `frozen` (2: the pretrained weights, never updated). In TOML a string; as a
/// sweep value or curves.csv column, 0, 1 or 2.
#[repr(transparent)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct DistractorPredictor(pub u32);

impl DistractorPredictor {
    pub const LEARNED: DistractorPredictor = DistractorPredictor(0);
    pub const PRETRAINED: DistractorPredictor = DistractorPredictor(1);
    pub const FROZEN: DistractorPredictor = DistractorPredictor(2);
    const NAMES: [&'static str; 3] = ["learned", "pretrained", "frozen"];

    pub fn name(self) -> &'static str {
        Self::NAMES[self.0 as usize]
    }

    /// The default, which config.toml leaves out (its runs' files stay as they were).
    pub fn is_learned(&self) -> bool {
        *self == Self::LEARNED
    }
}

impl Scalar for DistractorPredictor {
    const TYPE: &'static str = "\"learned\", \"pretrained\" or \"frozen\" (0, 1 or 2 as a sweep value)";
    fn to_f64(self) -> f64 {
        self.0 as f64
    }
    fn from_f64(v: f64) -> Option<Self> {
        [0.0, 1.0, 2.0].iter().position(|&x| x == v).map(|i| DistractorPredictor(i as u32))
    }
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for DistractorPredictor {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        match Self::NAMES.iter().position(|&n| n == name) {
            Some(i) => Ok(DistractorPredictor(i as u32)),
            None => {
                Err(serde::de::Error::custom(format!("`{name}` is not one of \"learned\", \"pretrained\", \"frozen\"")))
            }
        }
    }
}

impl Field for DistractorPredictor {
    fn wgsl() -> String {
        "u32".into()
    }
    fn finite(&self) -> bool {
        true
    }
}

/// 0, the value config.toml leaves out for the keys that are off at 0.
pub fn is_zero(v: &u32) -> bool {
    *v == 0
}

/// A field of a struct shared with the device: how WGSL declares it, and whether its floats
/// are finite.
pub trait Field {
    fn wgsl() -> String;
    fn finite(&self) -> bool;
}

impl Field for f32 {
    fn wgsl() -> String {
        "f32".into()
    }
    fn finite(&self) -> bool {
        self.is_finite()
    }
}

impl Field for u32 {
    fn wgsl() -> String {
        "u32".into()
    }
    fn finite(&self) -> bool {
        true
    }
}

impl<T: Field, const N: usize> Field for [T; N] {
    fn wgsl() -> String {
        format!("array<{}, {N}>", T::wgsl())
    }
    fn finite(&self) -> bool {
        self.iter().all(Field::finite)
    }
}

/// A shared struct as a `Field` (of a struct that holds it), and its WGSL declaration.
macro_rules! wgsl_struct {
    ($name:ident { $($field:ident : $ty:ty),* }) => {
        impl Field for $name {
            fn wgsl() -> String {
                stringify!($name).into()
            }
            fn finite(&self) -> bool {
                true $(&& self.$field.finite())*
            }
        }

        impl $name {
            /// `struct Name { field: type, ... }` in WGSL.
            pub fn wgsl_struct() -> String {
                let mut s = format!("struct {} {{\n", stringify!($name));
                $(s += &format!("    {}: {},\n", stringify!($field), <$ty as Field>::wgsl());)*
                s + "}\n"
            }
        }
    };
}

/// A struct shared with the device: `#[repr(C)]`, Pod, and its WGSL declaration.
macro_rules! shared {
    ($(#[doc = $sdoc:literal])* #[derive($($d:ident),*)] $name:ident { $( $(#[doc = $doc:literal])* $field:ident : $ty:ty ),* $(,)? }) => {
        $(#[doc = $sdoc])*
        #[repr(C)]
        #[derive($($d),*)]
        pub struct $name { $( $(#[doc = $doc])* pub $field: $ty, )* }
        wgsl_struct!($name { $($field: $ty),* });
    };
}

/// The valid range of a parameter, declared beside it (`field: f32 [nonneg]`). Every value
/// must also be finite.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Bound {
    /// Any finite value.
    Any,
    /// At least 0.
    NonNeg,
    /// Above 0.
    Positive,
    /// In [0, 1]: a discount factor.
    Discount,
    /// In [0, 1]: a probability.
    Probability,
    /// At least 1: a time constant counted in events.
    Events,
    /// A grid's preferred values per dimension: the code's window (`WIN`) to 1024.
    Grid,
}

/// The bounds by the names declarations use.
#[allow(non_upper_case_globals)]
impl Bound {
    pub const any: Bound = Bound::Any;
    pub const nonneg: Bound = Bound::NonNeg;
    pub const positive: Bound = Bound::Positive;
    pub const discount: Bound = Bound::Discount;
    pub const probability: Bound = Bound::Probability;
    pub const events: Bound = Bound::Events;
    pub const grid: Bound = Bound::Grid;

    /// Why `v` is out of this range, or `None` where it is in.
    pub fn violation(self, v: f64) -> Option<String> {
        let win = WIN as f64;
        match self {
            _ if !v.is_finite() => Some("must be a finite number".into()),
            Bound::NonNeg if v < 0.0 => Some("must not be negative".into()),
            Bound::Positive if v <= 0.0 => Some("must be positive".into()),
            Bound::Discount if !(0.0..=1.0).contains(&v) => Some("a discount factor lies in [0, 1]".into()),
            Bound::Probability if !(0.0..=1.0).contains(&v) => Some("a probability lies in [0, 1]".into()),
            Bound::Events if v < 1.0 => Some("a time constant in events is at least 1".into()),
            Bound::Grid if !(win..=1024.0).contains(&v) => {
                Some(format!("a grid needs {win} to 1024 preferred values per dimension"))
            }
            _ => None,
        }
    }
}

/// A config table's fields by name: what overrides, sweeps and the range checks go through.
macro_rules! named_fields {
    ($name:ident { $( $field:ident : $ty:ty [$bound:ident] ),* }) => {
        impl $name {
            /// Field names, in declaration (and memory) order.
            pub const FIELDS: &'static [&'static str] = &[$(stringify!($field)),*];
            /// The fields' bounds, in the same order.
            pub const BOUNDS: &'static [Bound] = &[$(Bound::$bound),*];
            /// The fields' Rust types (`f32`, `u32`).
            pub const TYPES: &'static [&'static str] = &[$(stringify!($ty)),*];

            pub fn get(&self, field: &str) -> Option<f64> {
                match field { $(stringify!($field) => Some(Scalar::to_f64(self.$field)),)* _ => None }
            }

            /// Sets a field by name; `Err` carries the expected type when the value does not fit.
            pub fn set(&mut self, field: &str, v: f64) -> Result<bool, &'static str> {
                match field {
                    $(stringify!($field) => {
                        self.$field = <$ty as Scalar>::from_f64(v).ok_or(<$ty as Scalar>::TYPE)?;
                        Ok(true)
                    })*
                    _ => Ok(false),
                }
            }

            /// The first field (in declaration order) outside its bound: (name, value, why).
            pub fn check(&self) -> Option<(&'static str, f64, String)> {
                let values = [$(Scalar::to_f64(self.$field)),*];
                Self::FIELDS.iter().zip(Self::BOUNDS).zip(values).find_map(|((&f, b), v)| Some((f, v, b.violation(v)?)))
            }
        }
    };
}

/// A table of per-world parameters: a config section that is also a struct of the GPU's
/// `Params`.
macro_rules! section {
    ($(#[doc = $sdoc:literal])* $name:ident { $( $(#[$meta:meta])* $field:ident : $ty:ty [$bound:ident] ),* $(,)? }) => {
        $(#[doc = $sdoc])*
        #[repr(C)]
        #[allow(non_snake_case)]
        #[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable, Serialize, Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct $name { $( $(#[$meta])* #[serde(serialize_with = "Scalar::serialize")] pub $field: $ty, )* }
        wgsl_struct!($name { $($field: $ty),* });
        named_fields!($name { $($field: $ty [$bound]),* });

        impl $name {
            /// Byte offsets of the fields, for the layout test.
            pub const OFFSETS: &'static [usize] = &[$(std::mem::offset_of!($name, $field)),*];
        }
    };
}

/// A table of batch-wide parameters: a config section the host alone reads.
macro_rules! host_section {
    ($(#[doc = $sdoc:literal])* $name:ident { $( $(#[doc = $doc:literal])* $field:ident : $ty:ty [$bound:ident] ),* $(,)? }) => {
        $(#[doc = $sdoc])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct $name { $( $(#[doc = $doc])* pub $field: $ty, )* }
        named_fields!($name { $($field: $ty [$bound]),* });
    };
}

/// Preferred values the Gaussian codes keep per dimension (`model::rbf`); grids need at
/// least this many (`Bound::Grid`).
pub const WIN: usize = 5;

host_section! {
    /// Grid resolutions (paper §2.3). They fix buffer sizes, so they are the same for a whole
    /// batch and are injected into the WGSL as constants; `model::agent` sizes the networks
    /// from them.
    Grids {
        /// Preferred values per dimension of the eye controller's two grids (7).
        eye_grid: u32 [grid],
        /// Preferred values per dimension of the arm controller's grid (7).
        arm_grid: u32 [grid],
        /// Preferred values per dimension of each predictor's two grids (35).
        predictor_grid: u32 [grid],
    }
}

section! {
    /// The world: geometry, sensors and events (paper §2.1, docs/model.md §1 and §5). Lengths in
    /// the paper's units, angles in degrees.
    WorldParams {
        /// Table rectangle, x range (7 wide, centred in front of the robot).
        table_x_min: f32 [any],
        table_x_max: f32 [any],
        /// Table rectangle, y range (4 deep).
        table_y_min: f32 [any],
        table_y_max: f32 [any],
        /// Distractor centre: fixed at the table's centre.
        distractor_x: f32 [any],
        distractor_y: f32 [any],
        distractor_diameter: f32 [positive],
        food_diameter: f32 [positive],
        /// The hand is a disc; touch = hand disc overlaps food disc.
        hand_diameter: f32 [positive],
        mouth_x: f32 [any],
        mouth_y: f32 [any],
        shoulder_x: f32 [any],
        shoulder_y: f32 [any],
        /// Arm segment lengths.
        upper_arm: f32 [positive],
        forearm: f32 [positive],
        /// Both joints move within [joint_min, joint_max] degrees.
        joint_min: f32 [any],
        joint_max: f32 [any],
        /// Side of the square retina centred on the eye.
        retina: f32 [positive],
        /// Side of the square fovea centred on the eye.
        fovea: f32 [positive],
        /// The held food's centre within this distance of the mouth is eaten.
        eat_radius: f32 [positive],
        /// Largest eye displacement per axis and step.
        eye_max_step: f32 [positive],
        /// Largest joint change per step, degrees.
        joint_max_step: f32 [positive],
        /// Time-out: a trial ends after this many steps.
        max_steps: u32 [positive],
        /// Beyond the paper: the probability that the distractor is not seen at a step (its
        /// fovea sensor reads 0 even when foveated); 0, the paper's world, switches it off.
        distractor_flicker: f32 [probability],
    }
}

section! {
    /// The controllers and predictors (paper §2.2–2.3, docs/model.md §1–2).
    AgentParams {
        /// Half-width of the uniform noise on each eye command.
        eye_noise: f32 [nonneg],
        /// Half-width of the uniform noise on each joint command.
        arm_noise: f32 [nonneg],
        /// Half-width of the uniform noise on the grasp unit.
        grasp_noise: f32 [nonneg],
        /// Grasp is on when the noisy grasp unit exceeds this.
        grasp_threshold: f32 [any],
        /// Reinforcement paid (as a negative) for every step with grasp on.
        grasp_cost: f32 [nonneg],
        /// Predictor grids encode displacements on [-displacement_range, displacement_range].
        displacement_range: f32 [positive],
        /// Initial weights drawn uniformly in [-init_weights, init_weights] (0: all zero).
        init_weights: f32 [nonneg],
        /// Scale of the action noise in test trials (1: as in training, 0: none).
        test_noise: f32 [nonneg],
    }
}

section! {
    /// Learning (paper §2.2 and §2.4, docs/model.md §3).
    LearningParams {
        /// Extrinsic reinforcement for eating the food.
        Re: f32 [any],
        /// Discount factors of the eye and arm critics.
        gamma_eye: f32 [discount],
        gamma_arm: f32 [discount],
        /// Critic learning rates.
        eta_c_eye: f32 [nonneg],
        eta_c_arm: f32 [nonneg],
        /// Actor learning rates.
        eta_a_eye: f32 [nonneg],
        eta_a_arm: f32 [nonneg],
        /// Discount factor of the TD predictors.
        gamma_p: f32 [discount],
        /// Learning rate of the predictors.
        eta_p: f32 [nonneg],
        /// V(s_{t-1}) and O_p(t-1) in the TD errors: "updated" or "stored" (`TdPrevious`).
        td_previous: TdPrevious [any],
        /// Beyond the paper (the `progress` condition): time constants, in firing events of a
        /// sensor, of the fast and the slow running average of its prediction error.
        progress_fast: f32 [events],
        progress_slow: f32 [events],
        /// What a rising error pays, as a fraction of its relative size (0: nothing, only
        /// a falling error is progress; 1: the absolute progress).
        progress_rising: f32 [probability],
        /// The error level below which a fall no longer pays in full: progress is
        /// `(slow - fast) / (slow + progress_floor)`, so a sensor whose error reaches 0 stops
        /// paying once its slow average falls below this.
        progress_floor: f32 [positive],
        /// Beyond the paper: a gain on the distractor fovea sensor's part of R_t, in every
        /// condition (1: the paper's signal).
        distractor_gain: f32 [nonneg],
        /// Beyond the paper, the causal tests of the trap (docs/model.md): where the distractor
        /// predictor's weights come from, and whether they learn (`DistractorPredictor`).
        /// Left out of config.toml at its default, `learned`.
        #[serde(default, skip_serializing_if = "DistractorPredictor::is_learned")]
        distractor_predictor: DistractorPredictor [any],
        /// The pretraining run's length in training trials, read with `pretrained` and
        /// `frozen` only (1,000 to 200,000 there; 0, left out of config.toml, otherwise).
        #[serde(default, skip_serializing_if = "is_zero")]
        distractor_pretrain_trials: u32 [nonneg],
        /// From this many training trials on, the distractor sensor's pay is 0 at training
        /// steps where the eye arrives on the distractor (off it at the step before); 0: off.
        /// At most `run.trials`.
        #[serde(default, skip_serializing_if = "is_zero")]
        arrival_pay_from: u32 [nonneg],
        /// The control: the same for the steps the eye was held on it; 0: off.
        #[serde(default, skip_serializing_if = "is_zero")]
        held_pay_from: u32 [nonneg],
    }
}

/// The reinforcement's terms (docs/model.md §3), in the order `Terms` holds their weights and
/// `signal` adds them: a sensor S pays `gain_S · Σ_T w_{T,S} · term_T(S)`.
/// - `on`: A_S, the sensor's activation (the paper's sub-tasks);
/// - `unpredicted`: max(A_S − O_S, 0), the positive prediction error (the paper's intrinsic);
/// - `error`: |A_S − O_S|, the two-sided prediction error, which also pays a predicted sensor
///   that does not fire (Schmidhuber 1991, "curious model-building control systems");
/// - `progress`: A_S · LP_S, the learning progress (Oudeyer, Kaplan and Hafner 2007);
/// - `novelty`: A_S / sqrt(N_S), a count-based bonus on the sensor's training firings so far
///   (`WorldState::fired`; Strehl and Littman 2008, Bellemare et al. 2016).
pub const TERMS: [&str; 5] = ["on", "unpredicted", "error", "progress", "novelty"];

shared! {
    /// The composition of one world's reinforcement (docs/model.md §3): each term's weight
    /// per sensor (food fovea, distractor fovea, touch; `TERMS`), and each sensor's gain (the
    /// condition's, times `learning.distractor_gain` for the distractor). A weight of 0 leaves
    /// its term out, NaN or not.
    #[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
    Terms {
        on: [f32; 3],
        unpredicted: [f32; 3],
        error: [f32; 3],
        progress: [f32; 3],
        novelty: [f32; 3],
        gain: [f32; 3],
    }
}

impl Terms {
    /// Every term's weights, in `TERMS`' order.
    pub fn weights(&self) -> [[f32; 3]; 5] {
        [self.on, self.unpredicted, self.error, self.progress, self.novelty]
    }

    /// Sets the weights of term `t` (an index into `TERMS`).
    pub fn set_weights(&mut self, t: usize, w: [f32; 3]) {
        *[&mut self.on, &mut self.unpredicted, &mut self.error, &mut self.progress, &mut self.novelty][t] = w;
    }

    /// No term and a gain of 1 on every sensor: the extrinsic preset.
    pub const NONE: Terms = Terms {
        on: [0.0; 3],
        unpredicted: [0.0; 3],
        error: [0.0; 3],
        progress: [0.0; 3],
        novelty: [0.0; 3],
        gain: [1.0; 3],
    };

    /// A preset's terms (`CONDITION_*`): one term of weight 1 on every sensor, or none.
    pub fn preset(id: u32) -> Terms {
        let mut t = Terms::NONE;
        match id {
            CONDITION_SUB_TASKS => t.on = [1.0; 3],
            CONDITION_INTRINSIC => t.unpredicted = [1.0; 3],
            CONDITION_PROGRESS => t.progress = [1.0; 3],
            _ => {}
        }
        t
    }

    /// The terms as a world runs them: the distractor's gain times `distractor_gain` (a
    /// product with 1 is exact, so a preset at gain 1 keeps its bits).
    pub fn with_distractor_gain(mut self, distractor_gain: f32) -> Terms {
        self.gain[1] *= distractor_gain;
        self
    }
}

/// The presets' ids in `Params::condition`: the paper's three compositions of the
/// reinforcement signal (§2.2), and `progress`, beyond the paper. A config's own condition
/// has `CONDITION_OWN`.
pub const CONDITION_EXTRINSIC: u32 = 0;
pub const CONDITION_SUB_TASKS: u32 = 1;
pub const CONDITION_INTRINSIC: u32 = 2;
pub const CONDITION_PROGRESS: u32 = 3;
pub const CONDITION_OWN: u32 = 4;

/// A condition, by its name: one of the four presets (the paper's three, §2.2, and
/// `progress`, which pays each sensor's learning progress; docs/model.md) or one a config
/// defines in `[conditions.NAME]`. A name is interned once per process, so a condition is
/// `Copy` and compares by its text. Presets order first, in `ALL`'s order, then own names
/// alphabetically.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct Condition(&'static str);

static OWN_NAMES: std::sync::Mutex<Vec<&'static str>> = std::sync::Mutex::new(Vec::new());

#[allow(non_upper_case_globals)]
impl Condition {
    pub const Extrinsic: Condition = Condition("extrinsic");
    pub const SubTasks: Condition = Condition("sub-tasks");
    pub const Intrinsic: Condition = Condition("intrinsic");
    pub const Progress: Condition = Condition("progress");
    /// The presets, in the order of their ids.
    pub const ALL: [Condition; 4] =
        [Condition::Extrinsic, Condition::SubTasks, Condition::Intrinsic, Condition::Progress];
    /// The paper's conditions (the default `run.conditions`).
    pub const PAPER: [Condition; 3] = [Condition::Extrinsic, Condition::SubTasks, Condition::Intrinsic];

    /// The condition of this name: a preset's, or an own one's (interned).
    pub fn named(name: &str) -> Condition {
        if let Some(&c) = Condition::ALL.iter().find(|c| c.0 == name) {
            return c;
        }
        let mut own = OWN_NAMES.lock().expect("the condition names' lock");
        if let Some(&n) = own.iter().find(|&&n| n == name) {
            return Condition(n);
        }
        let n: &'static str = Box::leak(name.to_owned().into_boxed_str());
        own.push(n);
        Condition(n)
    }

    /// The preset's id (`CONDITION_*`), or `CONDITION_OWN`.
    pub fn id(self) -> u32 {
        Condition::ALL.iter().position(|&c| c == self).map_or(CONDITION_OWN, |i| i as u32)
    }

    /// Whether it is one of the four presets.
    pub fn is_preset(self) -> bool {
        self.id() != CONDITION_OWN
    }

    pub fn name(self) -> &'static str {
        self.0
    }
}

impl PartialOrd for Condition {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Condition {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        (self.id(), self.0).cmp(&(other.id(), other.0))
    }
}

impl std::fmt::Display for Condition {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.0)
    }
}

impl std::fmt::Debug for Condition {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:?}", self.0)
    }
}

impl std::str::FromStr for Condition {
    type Err = String;
    /// Any name made of letters, digits, `-` and `_` (a config's `[conditions.NAME]` says
    /// what an own one pays).
    fn from_str(s: &str) -> Result<Condition, String> {
        if s.is_empty() || !s.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_') {
            return Err(format!("`{s}` is not a condition name: use letters, digits, `-` and `_`"));
        }
        Ok(Condition::named(s))
    }
}

impl Serialize for Condition {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.0)
    }
}

impl<'de> Deserialize<'de> for Condition {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        String::deserialize(d)?.parse().map_err(serde::de::Error::custom)
    }
}

shared! {
    /// Everything one world needs: a sweep is a batch of these.
    #[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
    Params {
        condition: u32,
        seed: u32,
        world: WorldParams,
        agent: AgentParams,
        learning: LearningParams,
        /// What the world's reinforcement pays (its condition's terms).
        terms: Terms,
    }
}

impl Params {
    /// Every sweepable parameter as `section.field`.
    pub fn keys() -> impl Iterator<Item = String> {
        let w = WorldParams::FIELDS.iter().map(|f| format!("world.{f}"));
        let a = AgentParams::FIELDS.iter().map(|f| format!("agent.{f}"));
        let l = LearningParams::FIELDS.iter().map(|f| format!("learning.{f}"));
        w.chain(a).chain(l)
    }

    pub fn get(&self, key: &str) -> Option<f64> {
        let (section, field) = key.split_once('.')?;
        match section {
            "world" => self.world.get(field),
            "agent" => self.agent.get(field),
            "learning" => self.learning.get(field),
            _ => None,
        }
    }

    /// `Ok(false)` when no such key exists.
    pub fn set(&mut self, key: &str, v: f64) -> Result<bool, &'static str> {
        let Some((section, field)) = key.split_once('.') else { return Ok(false) };
        match section {
            "world" => self.world.set(field, v),
            "agent" => self.agent.set(field, v),
            "learning" => self.learning.set(field, v),
            _ => Ok(false),
        }
    }
}

/// Trial phases.
pub const PHASE_TRAIN: u32 = 0;
pub const PHASE_TEST: u32 = 1;

/// How the last action ended the trial (0: it did not).
pub const EVENT_NONE: u32 = 0;
pub const EVENT_EATEN: u32 = 1;
pub const EVENT_FELL: u32 = 2;
pub const EVENT_TIMEOUT: u32 = 3;

shared! {
    /// The dynamic state of one world and what its learning rules remember of the last step.
    #[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
    WorldState {
        eye: [f32; 2],
        food: [f32; 2],
        /// Joint angles alpha, beta, degrees.
        joints: [f32; 2],
        /// 1 while the food is held.
        held: u32,
        /// Actions taken in this trial.
        step: u32,
        /// Trials started so far, training and test: the random key.
        trial: u32,
        /// Training trials completed.
        train_trials: u32,
        /// Test trials completed in the current block.
        test_done: u32,
        phase: u32,
        /// 1 once the world has finished the current block.
        block_done: u32,
        /// 1 when the fields below describe the previous step of this trial.
        has_prev: u32,
        /// EVENT_* of the last action.
        event: u32,
        /// Grasp command of the last action (pays the grasp cost).
        grasp: u32,
        /// Per test trial: food foveated, distractor foveated, food touched at some step.
        saw_food: u32,
        saw_distr: u32,
        touched: u32,
        /// Eye inputs at t-1: food and distractor positions on the retina (x, y, x, y).
        eye_in: [f32; 4],
        /// Arm inputs at t-1: alpha, beta, hand on the retina (x, y).
        arm_in: [f32; 4],
        /// Touch at t-1 (selects the grid half of both controllers).
        touch_in: u32,
        /// Predictor inputs at t-1: per predictor (food, distractor, touch) position x,
        /// displacement x, position y, displacement y.
        pred_in: [f32; 12],
        /// Eye outputs at t-1 and the noisy commands taken.
        eye_o: [f32; 2],
        eye_on: [f32; 2],
        /// Arm outputs at t-1 (joint alpha, joint beta, grasp) and the noisy commands taken.
        arm_o: [f32; 3],
        arm_on: [f32; 3],
        /// Critic values V(s_{t-1}) of the eye and the arm.
        value: [f32; 2],
        /// Predictions O_p(t-1) (food fovea, distractor fovea, touch).
        pred: [f32; 3],
        /// Per sensor: training steps at which it fired so far, and the fast and slow running
        /// averages of the prediction error 1 - O_p(t-1) at them (`reinforcement::track_errors`).
        fired: [u32; 3],
        error_fast: [f32; 3],
        error_slow: [f32; 3],
    }
}

shared! {
    /// What one world measured during one block (summed; turned into rates on the host).
    #[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
    BlockMetrics {
        train_steps: u32,
        train_trials: u32,
        test_steps: u32,
        test_trials: u32,
        eaten: u32,
        l_food: u32,
        l_distr: u32,
        touch: u32,
        /// Sums over test steps of the reinforcement from each sensor source.
        r_food: f32,
        r_distr: f32,
        r_touch: f32,
        /// Training trials that ended by eating, and by falling.
        train_eaten: u32,
        train_fell: u32,
        /// The trap measures (test steps): fixations of the distractor (steps where the
        /// distractor comes onto the fovea after a step without it, or at a trial's first
        /// sensed state), steps after an action with the distractor on the fovea, and the sum
        /// of the distractor predictor's O(t-1) at those steps.
        distr_fixations: u32,
        distr_steps: u32,
        distr_predicted: f32,
        /// 1 while the distractor was on the fovea at the last sensed test step of this trial
        /// (scratch for `distr_fixations`; 0 at each trial's start).
        distr_last: u32,
        /// The gaze measures (test steps), which the flicker cannot fake: arrivals of the eye
        /// on the distractor (steps where the fovea comes onto it, seen or hidden), steps after
        /// an action with the eye on it, and the distractor predictor's O(t-1) at the steps
        /// with the distractor seen, split by whether the eye had just arrived (off it at the
        /// last sensed step) or was held there: their counts and sums.
        gaze_arrivals: u32,
        gaze_steps: u32,
        arrival_steps: u32,
        arrival_predicted: f32,
        held_steps: u32,
        held_predicted: f32,
        /// 1 while the eye was on the distractor at the last sensed test step of this trial
        /// (scratch for `gaze_arrivals`; 0 at each trial's start).
        gaze_last: u32,
        /// Sums over test steps of each term's pay (`TERMS`' order), over the sensors with
        /// their gains (`reinforcement::add_term_pay`).
        term_pay: [f32; 5],
    }
}

shared! {
    /// What one block asks of every world (a uniform on the GPU).
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Pod, Zeroable)]
    BlockSpec {
        /// Train until this many training trials are done in total...
        train_target: u32,
        /// ...then run this many test trials with learning off.
        test_trials: u32,
    }
}

shared! {
    /// Which worlds one GPU dispatch steps and for how long: a uniform per chunk of worlds
    /// (`shaders/step.wgsl`).
    #[derive(Clone, Copy, Debug, PartialEq, Eq, Pod, Zeroable)]
    DispatchSpec {
        /// Index in the batch of the chunk's first world.
        first_world: u32,
        /// Worlds in the chunk.
        worlds: u32,
        /// Most steps a world runs per dispatch.
        steps: u32,
        /// Turns of the loop that checks the device ran every loop to its end (`LOOPS_CUT`).
        check: u32,
    }
}

/// The WGSL declarations of every shared struct, in dependency order (part of the shader
/// prelude).
pub fn wgsl_structs() -> String {
    [
        WorldParams::wgsl_struct(),
        AgentParams::wgsl_struct(),
        LearningParams::wgsl_struct(),
        Terms::wgsl_struct(),
        Params::wgsl_struct(),
        WorldState::wgsl_struct(),
        BlockMetrics::wgsl_struct(),
        BlockSpec::wgsl_struct(),
        DispatchSpec::wgsl_struct(),
    ]
    .join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f32_parameters_survive_the_config_round_trip_bit_for_bit() {
        // As config.toml writes and reads them: the shortest decimal, a TOML float (f64),
        // then narrowed to f32. Every 4,099th bit pattern: all exponents, many mantissas.
        let mut checked = 0;
        for bits in (0..=u32::MAX).step_by(4099).chain([1, 0x0080_0000, 0x7f7f_ffff, 0x3f66_6666, 0x38a7_c5ac]) {
            let x = f32::from_bits(bits);
            if !x.is_finite() {
                continue;
            }
            let text = toml::Value::Float(x.to_f64()).to_string();
            let back = text.parse::<f64>().expect("TOML floats parse") as f32;
            assert_eq!(back.to_bits(), x.to_bits(), "{x:e} written as {text}");
            checked += 1;
        }
        assert!(checked > 1_000_000, "{checked}");
    }
}
