//! Shader assembly: the stages of `shaders/`, in one table with the Rust each mirrors, after
//! a prelude of constants and struct declarations generated from the Rust definitions.

use crate::model::agent::{ARM_OUT, EYE_OUT, N_PRED, PRED_DISTR, PRED_FOOD, PRED_OUT, PRED_TOUCH};
use crate::model::{geometry, rbf, rng, transcendental as tr, world};
use crate::records::{self, Grids, WIN};
use std::fmt::Write as _;

use super::{DeviceLayout, GpuKernel, GpuVariant};
use crate::error::GpuError;
use crate::Result;

/// The bit of the `running` counter a world sets when the device ended its loops early
/// (step.wgsl's `check_loops`; the backend refuses the results).
pub const LOOPS_CUT: u32 = 1 << 31;

/// One shader stage: `shaders/<name>.wgsl`, the mirror of `src/model/<name>.rs`.
pub struct Stage {
    pub name: &'static str,
    pub mirrors: &'static str,
    pub source: &'static str,
}

/// A stage by its name: the WGSL file and the Rust model file have it both.
macro_rules! stage {
    ($name:literal) => {
        Stage {
            name: $name,
            mirrors: concat!("src/model/", $name, ".rs"),
            source: include_str!(concat!("../../../shaders/", $name, ".wgsl")),
        }
    };
}

/// The stages, in the order they are concatenated after the generated prelude: the data flow
/// of a step (random numbers, the world, the networks, the reinforcement, the step itself).
pub const STAGES: [Stage; 9] = [
    stage!("rng"),
    stage!("transcendental"),
    stage!("geometry"),
    stage!("world"),
    stage!("rbf"),
    stage!("agent"),
    stage!("reinforcement"),
    stage!("block"),
    stage!("step"),
];

/// Files of `src/model/` that no shader mirrors, with the reason (none: the GPU runs the
/// whole model).
pub const NOT_MIRRORED: &[(&str, &str)] = &[
    ("mod.rs", "the module list, not a model file"),
    ("fpu.rs", "the CPU's floating-point control (subnormals flushed for a block); a shader sets none"),
    ("kernel.rs", "the CPU's row loops of rbf per instruction set, which rbf.wgsl runs as plain loops"),
    ("simd.rs", "the CPU step compiled once per instruction set, which the GPU does not choose"),
    ("profile.rs", "the CPU step's per-stage timers (the profile feature); a shader has none"),
    ("libm.rs", "the CPU's expf and sincosf with glibc's bits; the shaders compute transcendental.wgsl's"),
];

/// Invocations per workgroup on a GPU. On a CPU adapter (llvmpipe) each workgroup runs on one
/// thread as SIMD lanes, so smaller groups spread a small batch over the cores.
pub const WORKGROUP_SIZE: u32 = 64;
pub const CPU_WORKGROUP_SIZE: u32 = 8;

/// Lanes of the workgroup kernel's workgroup (one world): a warp on NVIDIA. Lane e takes
/// element e of a window's rows, so a row of the arm (WIN units × ARM_OUT outputs) needs 20.
pub const WORLD_LANES: u32 = 32;
// The arm's rows are the widest (ARM_OUT >= EYE_OUT >= PRED_OUT).
const _: () = assert!(WORLD_LANES as usize >= WIN * ARM_OUT && ARM_OUT >= EYE_OUT);
// A lane codes each dim of a step's windows: the eye's 4, the arm's 4 and each predictor's 4
// (shaders/kernels/workgroup.wgsl, `CODED_DIMS`).
const _: () = assert!(WORLD_LANES as usize >= 4 + 4 + 4 * N_PRED);

/// The entry points of a kernel (`shaders/kernels/`), after the stages.
pub fn kernel_file(kernel: GpuKernel) -> (&'static str, &'static str) {
    match kernel {
        GpuKernel::Invocation => {
            ("shaders/kernels/invocation.wgsl", include_str!("../../../shaders/kernels/invocation.wgsl"))
        }
        GpuKernel::Workgroup => {
            ("shaders/kernels/workgroup.wgsl", include_str!("../../../shaders/kernels/workgroup.wgsl"))
        }
    }
}

/// A constant the shaders share with Rust.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Constant {
    U32(u32),
    F32(f32),
}

/// Every constant the WGSL needs, taken from the Rust definitions; a coefficient array `A` of
/// Rust is `A0`, `A1`, .. in WGSL.
pub fn constants(g: &Grids, workgroup_size: u32) -> Vec<(String, Constant)> {
    use Constant::U32;
    let u = |x: usize| U32(u32::try_from(x).expect("grid sizes fit u32"));
    let arrays: [(&str, &[f32]); 6] = [
        ("EXP2_C", &rbf::EXP2_POLY),
        ("PIO2_", &tr::PIO2),
        ("SIN_C", &tr::SIN_POLY),
        ("COS_C", &tr::COS_POLY),
        ("LN2_", &tr::LN2),
        ("EXP_C", &tr::EXP_POLY),
    ];
    vec![
        ("WORKGROUP_SIZE", U32(workgroup_size)),
        ("WORLD_LANES", U32(WORLD_LANES)),
        ("EYE_GRID", U32(g.eye_grid)),
        ("ARM_GRID", U32(g.arm_grid)),
        ("PRED_GRID", U32(g.predictor_grid)),
        ("EYE_UNITS", u(g.eye_units())),
        ("ARM_UNITS", u(g.arm_units())),
        ("PRED_UNITS", u(g.pred_units())),
        ("EYE_OUT", u(EYE_OUT)),
        ("ARM_OUT", u(ARM_OUT)),
        ("PRED_OUT", u(PRED_OUT)),
        ("N_PRED", u(N_PRED)),
        ("PRED_FOOD", u(PRED_FOOD)),
        ("PRED_DISTR", u(PRED_DISTR)),
        ("PRED_TOUCH", u(PRED_TOUCH)),
        ("ARM_OFFSET", u(g.arm_offset())),
        ("PRED_OFFSET", u(g.pred_offset(0))),
        ("PRED_LEN", u(g.pred_len())),
        ("WEIGHTS_PER_WORLD", u(g.weights_per_world())),
        ("WIN", u(WIN)),
        ("DEG", Constant::F32(geometry::DEG)),
        ("FRAC_2_PI", Constant::F32(tr::FRAC_2_PI)),
        ("LOG2E", Constant::F32(tr::LOG2E)),
        ("EXP_CLAMP", Constant::F32(tr::EXP_CLAMP)),
        ("TERMS", u(records::TERMS.len())),
        ("TD_PREVIOUS_UPDATED", U32(records::TdPrevious::UPDATED.0)),
        ("DISTRACTOR_FROZEN", U32(records::DistractorPredictor::FROZEN.0)),
        ("PHASE_TRAIN", U32(records::PHASE_TRAIN)),
        ("PHASE_TEST", U32(records::PHASE_TEST)),
        ("EVENT_NONE", U32(records::EVENT_NONE)),
        ("EVENT_EATEN", U32(records::EVENT_EATEN)),
        ("EVENT_FELL", U32(records::EVENT_FELL)),
        ("EVENT_TIMEOUT", U32(records::EVENT_TIMEOUT)),
        ("STREAM_ACTION", U32(rng::STREAM_ACTION)),
        ("STREAM_GRASP", U32(rng::STREAM_GRASP)),
        ("STREAM_RESET", U32(rng::STREAM_RESET)),
        ("STREAM_RESET_ARM", U32(rng::STREAM_RESET_ARM)),
        ("STREAM_INIT", U32(rng::STREAM_INIT)),
        ("STREAM_FLICKER", U32(rng::STREAM_FLICKER)),
        ("PCG_MUL", U32(rng::PCG_MUL)),
        ("PCG_INC", U32(rng::PCG_INC)),
        ("MAX_RESET_ATTEMPTS", U32(world::MAX_RESET_ATTEMPTS)),
        ("LOOPS_CUT", U32(LOOPS_CUT)),
    ]
    .into_iter()
    .map(|(name, c)| (name.to_string(), c))
    .chain(arrays.into_iter().flat_map(|(name, values)| {
        values.iter().enumerate().map(move |(k, &v)| (format!("{name}{k}"), Constant::F32(v)))
    }))
    .collect()
}

/// The WGSL declarations of `constants` and of every shared struct (`records::wgsl_structs`).
/// f32 values are written with Rust's shortest round-trip formatting, so the shader gets the
/// same bits.
pub fn prelude(g: &Grids, workgroup_size: u32) -> String {
    let mut s = String::from("// Generated by src/backend/gpu/shader.rs from the Rust definitions.\n");
    for (name, c) in constants(g, workgroup_size) {
        match c {
            Constant::U32(v) => writeln!(s, "const {name}: u32 = {v}u;"),
            Constant::F32(v) => writeln!(s, "const {name}: f32 = {v:?}f;"),
        }
        .expect("writing to a String");
    }
    write!(s, "\n// Every struct shared with the host (src/records.rs).\n{}", records::wgsl_structs())
        .expect("writing to a String");
    s
}

/// The prelude followed by the named stages (in `STAGES` order).
pub fn source(g: &Grids, workgroup_size: u32, stages: &[&str]) -> String {
    let mut s = prelude(g, workgroup_size);
    for st in STAGES.iter().filter(|st| stages.contains(&st.name)) {
        write!(s, "\n// ---- shaders/{}.wgsl (mirrors {}) ----\n{}", st.name, st.mirrors, st.source)
            .expect("writing to a String");
    }
    s
}

/// The whole shader of a kernel in a variant: every stage, where the networks lie
/// (`DeviceLayout`: module constants, which WGSL lets the stages use before their
/// declaration), then the kernel's entry points; or the frozen baseline (`frozen_old`).
/// `check_variant` says first whether the variant has a shader for the kernel and grids.
pub fn shader_source(g: &Grids, kernel: GpuKernel, variant: GpuVariant, workgroup_size: u32) -> String {
    if variant == GpuVariant::Old {
        check_variant(g, kernel, variant).expect("check_variant passed before the shader is assembled");
        return frozen_old(workgroup_size);
    }
    let names: Vec<&str> = STAGES.iter().map(|s| s.name).collect();
    let (path, text) = kernel_file(kernel);
    let layout = DeviceLayout::new(g, variant);
    let mut s = source(g, workgroup_size, &names);
    write!(
        s,
        "\n// ---- where the networks lie (DeviceLayout) ----\nconst NET_EYE: u32 = {}u;\nconst NET_ARM: u32 = {}u;\nconst NET_PRED: u32 = {}u;\n\n// ---- {path} ----\n{text}",
        layout.eye(),
        layout.arm(),
        layout.pred()
    )
    .expect("writing to a String");
    s
}

/// Where the frozen baseline lies, and its text: the `old` workgroup kernel as main 1763410
/// assembled it for the paper's grids, with a workgroup of `FROZEN_WORKGROUP_SIZE`.
pub const FROZEN_OLD: (&str, &str) =
    ("shaders/frozen/workgroup-old.wgsl", include_str!("../../../shaders/frozen/workgroup-old.wgsl"));
const FROZEN_WORKGROUP_SIZE: &str = "const WORKGROUP_SIZE: u32 = 64u;\n";

/// Where the frozen baseline's `Params` ends: `Params` has gained `terms` since, which the
/// baseline declares (and ignores, as it computes its conditions' signals by their ids) so
/// that its array of them has the host's stride.
const FROZEN_PARAMS_END: &str = "    learning: LearningParams,\n}\n";

/// Where the frozen baseline's `BlockMetrics` ends: it has gained `term_pay` since, which the
/// baseline declares (and leaves at 0) so that its array of them has the host's stride.
pub const FROZEN_METRICS_END: &str = "    gaze_last: u32,\n}\n";
/// What `frozen_old` puts in its place.
pub const FROZEN_METRICS_NOW: &str = "    gaze_last: u32,\n    term_pay: array<f32, 5>,\n}\n";
/// Where the frozen baseline's `LearningParams` ends: it has gained the causal tests' keys
/// since (`distractor_predictor` and after), which the baseline declares and ignores, so
/// that its `Params` is laid out as the host's.
const FROZEN_LEARNING_END: &str = "    distractor_gain: f32,\n}\n";

/// The frozen baseline as the device runs it: the file as it is, its workgroup size (of
/// `begin_block` and `init_weights`) the device's, and `Params` and `BlockMetrics` as long as
/// the host's.
pub fn frozen_old(workgroup_size: u32) -> String {
    let text = FROZEN_OLD.1;
    assert_eq!(text.matches(FROZEN_WORKGROUP_SIZE).count(), 1, "{} sets WORKGROUP_SIZE once", FROZEN_OLD.0);
    assert_eq!(text.matches(FROZEN_PARAMS_END).count(), 1, "{} declares Params once", FROZEN_OLD.0);
    assert_eq!(text.matches(FROZEN_METRICS_END).count(), 1, "{} declares BlockMetrics once", FROZEN_OLD.0);
    assert_eq!(text.matches(FROZEN_LEARNING_END).count(), 1, "{} ends LearningParams once", FROZEN_OLD.0);
    let params = format!("    learning: LearningParams,\n    terms: Terms,\n}}\n\n{}", records::Terms::wgsl_struct());
    let learning = records::LearningParams::wgsl_struct();
    let gained = learning.split_once("    distractor_gain: f32,\n").expect("LearningParams has distractor_gain").1;
    text.replacen(FROZEN_WORKGROUP_SIZE, &format!("const WORKGROUP_SIZE: u32 = {workgroup_size}u;\n"), 1)
        .replacen(FROZEN_PARAMS_END, &params, 1)
        .replacen(FROZEN_METRICS_END, FROZEN_METRICS_NOW, 1)
        .replacen(FROZEN_LEARNING_END, &format!("    distractor_gain: f32,\n{gained}"), 1)
}

/// Whether a kernel has a shader in a variant for these grids: the frozen baseline is the
/// workgroup kernel's alone, for the grids it was assembled for (the paper's, which `bench`
/// runs).
pub fn check_variant(g: &Grids, kernel: GpuKernel, variant: GpuVariant) -> Result<()> {
    if variant != GpuVariant::Old {
        return Ok(());
    }
    let (path, text) = FROZEN_OLD;
    if kernel != GpuKernel::Workgroup {
        return Err(GpuError::Limit {
            limit: "--gpu-variant old",
            message: format!(
                "--gpu-variant old: the frozen baseline ({path}) is the workgroup kernel's only; time the {kernel} kernel in `lean-lanes`, or the workgroup kernel in `old`"
            ),
        }
        .into());
    }
    let grids = [("EYE_GRID", g.eye_grid), ("ARM_GRID", g.arm_grid), ("PRED_GRID", g.predictor_grid)];
    if let Some((name, n)) = grids.iter().find(|(name, n)| !text.contains(&format!("\nconst {name}: u32 = {n}u;\n"))) {
        return Err(GpuError::Limit {
            limit: "--gpu-variant old",
            message: format!(
                "--gpu-variant old: the frozen baseline ({path}) was assembled for the paper's grids, not for {name} = {n}; run these grids in `lean-lanes`"
            ),
        }
        .into());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::paper;

    #[test]
    fn stages_concatenate_in_table_order_after_the_prelude() {
        let g = paper::grids();
        let src = shader_source(&g, GpuKernel::Invocation, GpuVariant::default(), 8);
        assert!(src.starts_with("// Generated by src/backend/gpu/shader.rs"));
        assert!(
            src.contains("const WORKGROUP_SIZE: u32 = 8u;")
                && src.contains(&format!("const WEIGHTS_PER_WORLD: u32 = {}u;", g.weights_per_world()))
        );
        let at: Vec<usize> = STAGES
            .iter()
            .map(|s| src.find(&format!("// ---- shaders/{}.wgsl", s.name)).expect("stage included"))
            .collect();
        assert!(at.windows(2).all(|w| w[0] < w[1]), "{at:?}");
        assert!(!source(&g, 8, &["rng"]).contains("shaders/step.wgsl"));
    }
}
