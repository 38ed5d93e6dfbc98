//! The WGSL declarations of every shared struct (generated into the shader prelude from
//! src/layout.rs) as naga lays them out, against the Rust `#[repr(C)]` definitions: same
//! members in the same order, same types, offsets and sizes; and the constants injected into
//! the WGSL equal the Rust ones. Also the counts of docs/gpu.md's cost model, walked through
//! naga's IR (barriers per step, words held across a barrier).
//!
//! Over 450 lines: every check of the WGSL against the Rust and the docs in one place, with
//! the IR walks they share (statements, constant branches, barriers, liveness).

use cumulearn::backend::gpu::{self, Constant, GpuKernel, GpuVariant};
use cumulearn::experiment::config::Config;
use cumulearn::records::{
    AgentParams, BlockMetrics, BlockSpec, DispatchSpec, LearningParams, Params, Terms, WorldParams, WorldState,
};
use naga::{ArraySize, Module, Scalar, TypeInner};
use std::mem::{offset_of, size_of};

/// The WGSL type a field should have, from its Rust type's name (independently of the
/// generator's `records::Field`): `f32`, `u32`, `[f32; 4]` -> `array<f32, 4>`, a struct's name.
fn wgsl_of<S, T>(_: fn(&S) -> &T) -> String {
    wgsl_name(std::any::type_name::<T>())
}

fn wgsl_name(rust: &str) -> String {
    if let Some((t, n)) = rust.strip_prefix('[').and_then(|r| r.strip_suffix(']')).and_then(|r| r.split_once("; ")) {
        return format!("array<{}, {n}>", wgsl_name(t));
    }
    match rust.rsplit("::").next().expect("a type name") {
        // A `#[repr(transparent)]` u32 (a named choice: "updated" or "stored").
        "TdPrevious" | "DistractorPredictor" => "u32".to_string(),
        name => name.to_string(),
    }
}

/// (name, offset, WGSL type) of each member of a Rust struct, and its size.
type Layout = (Vec<(String, usize, String)>, usize);

macro_rules! rust_layout {
    ($t:ident { $($f:ident),* $(,)? }) => {
        (vec![$((stringify!($f).to_string(), offset_of!($t, $f), wgsl_of::<$t, _>(|s| &s.$f))),*], size_of::<$t>())
    };
}

/// The parameter sections list their fields themselves.
macro_rules! section_layout {
    ($t:ident) => {{
        let members = $t::FIELDS
            .iter()
            .zip($t::OFFSETS)
            .zip($t::TYPES)
            .map(|((n, o), t)| (n.to_string(), *o, wgsl_name(t)))
            .collect();
        (members, size_of::<$t>())
    }};
}

fn type_name(m: &Module, ty: naga::Handle<naga::Type>) -> String {
    let t = &m.types[ty];
    match &t.inner {
        TypeInner::Scalar(Scalar::F32) => "f32".into(),
        TypeInner::Scalar(Scalar::U32) => "u32".into(),
        TypeInner::Array { base, size: ArraySize::Constant(n), stride } => {
            assert_eq!(*stride, 4, "array stride of a {} array", type_name(m, *base));
            format!("array<{}, {n}>", type_name(m, *base))
        }
        TypeInner::Struct { .. } => t.name.clone().expect("named struct"),
        other => format!("{other:?}"),
    }
}

fn wgsl_layout(m: &Module, name: &str) -> Layout {
    let (_, ty) = m
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("no struct {name} in the WGSL"));
    let TypeInner::Struct { members, span } = &ty.inner else { panic!("{name} is not a struct") };
    let members = members
        .iter()
        .map(|mb| (mb.name.clone().expect("member name"), mb.offset as usize, type_name(m, mb.ty)))
        .collect();
    (members, *span as usize)
}

/// The backend's shader (the invocation kernel), parsed and validated as wgpu would (no
/// adapter needed).
fn module() -> Module {
    kernel_module(GpuKernel::Invocation, GpuVariant::default())
}

fn kernel_module(kernel: GpuKernel, variant: GpuVariant) -> Module {
    kernel_module_info(kernel, variant).0
}

/// The kernels and forms that have a shader: both kernels as they are, and the frozen `old`
/// baseline of the workgroup kernel.
fn every_shader() -> Vec<(GpuKernel, GpuVariant)> {
    let g = Config::paper().grids;
    let all = [GpuKernel::Invocation, GpuKernel::Workgroup].into_iter().flat_map(|k| GpuVariant::ALL.map(|v| (k, v)));
    all.filter(|&(k, v)| gpu::check_variant(&g, k, v).is_ok()).collect()
}

/// The module and what validation found out about it (each expression's type).
fn kernel_module_info(kernel: GpuKernel, variant: GpuVariant) -> (Module, naga::valid::ModuleInfo) {
    let src = gpu::shader_source(&Config::paper().grids, kernel, variant, gpu::WORKGROUP_SIZE);
    let m = naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| panic!("{}", e.emit_to_string(&src)));
    let info = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), naga::valid::Capabilities::default())
        .validate(&m)
        .unwrap_or_else(|e| panic!("{}", e.emit_to_string(&src)));
    (m, info)
}

/// Every shader the host may run holds the structs it uploads and reads back: the kernels', and
/// the frozen baseline's, which no one regenerates when src/records.rs changes.
#[test]
fn shared_structs_have_the_rust_layout() {
    for (kernel, variant) in every_shader() {
        shared_structs_of(&kernel_module(kernel, variant), &format!("{kernel} kernel, {variant}"));
    }
}

fn shared_structs_of(m: &Module, shader: &str) {
    let rust: Vec<(&str, Layout)> = vec![
        ("WorldParams", section_layout!(WorldParams)),
        ("AgentParams", section_layout!(AgentParams)),
        ("LearningParams", section_layout!(LearningParams)),
        ("Terms", rust_layout!(Terms { on, unpredicted, error, progress, novelty, gain })),
        ("Params", rust_layout!(Params { condition, seed, world, agent, learning, terms })),
        (
            "WorldState",
            rust_layout!(WorldState {
                eye,
                food,
                joints,
                held,
                step,
                trial,
                train_trials,
                test_done,
                phase,
                block_done,
                has_prev,
                event,
                grasp,
                saw_food,
                saw_distr,
                touched,
                eye_in,
                arm_in,
                touch_in,
                pred_in,
                eye_o,
                eye_on,
                arm_o,
                arm_on,
                value,
                pred,
                fired,
                error_fast,
                error_slow,
            }),
        ),
        (
            "BlockMetrics",
            rust_layout!(BlockMetrics {
                train_steps,
                train_trials,
                test_steps,
                test_trials,
                eaten,
                l_food,
                l_distr,
                touch,
                r_food,
                r_distr,
                r_touch,
                train_eaten,
                train_fell,
                distr_fixations,
                distr_steps,
                distr_predicted,
                distr_last,
                gaze_arrivals,
                gaze_steps,
                arrival_steps,
                arrival_predicted,
                held_steps,
                held_predicted,
                gaze_last,
                term_pay
            }),
        ),
        ("BlockSpec", rust_layout!(BlockSpec { train_target, test_trials })),
        ("DispatchSpec", rust_layout!(DispatchSpec { first_world, worlds, steps, check })),
    ];
    for (name, (members, size)) in rust {
        let (wgsl_members, wgsl_size) = wgsl_layout(m, name);
        assert_eq!(
            wgsl_members, members,
            "{shader}, {name}: members (name, offset, type) differ between the WGSL and src/records.rs"
        );
        assert_eq!(wgsl_size, size, "{shader}, {name}: size");
    }
}

#[test]
fn injected_constants_equal_the_rust_ones() {
    let m = module();
    let g = Config::paper().grids;
    let consts = gpu::constants(&g, gpu::WORKGROUP_SIZE);
    assert!(consts.len() > 30);
    for (name, want) in consts {
        let (_, c) = m
            .constants
            .iter()
            .find(|(_, c)| c.name.as_deref() == Some(name.as_str()))
            .unwrap_or_else(|| panic!("constant {name} missing"));
        let got = match m.global_expressions[c.init] {
            naga::Expression::Literal(naga::Literal::U32(v)) => Constant::U32(v),
            naga::Expression::Literal(naga::Literal::F32(v)) => Constant::F32(v),
            ref e => panic!("{name} = {e:?}"),
        };
        // Bit equality: the f32 literals must round-trip exactly.
        let bits = |c: Constant| match c {
            Constant::U32(v) => v as u64,
            Constant::F32(v) => v.to_bits() as u64 | 1 << 40,
        };
        assert_eq!(bits(got), bits(want), "{name}: WGSL {got:?}, Rust {want:?}");
    }
}

#[test]
fn every_stage_parses_with_the_prelude_alone_or_after_its_dependencies() {
    // The RNG kernel of the tests needs only the prelude and rng.wgsl.
    let g = Config::paper().grids;
    let src = gpu::source(&g, gpu::WORKGROUP_SIZE, &["rng"]);
    naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| panic!("{}", e.emit_to_string(&src)));
    for st in &gpu::STAGES {
        assert!(
            st.source.starts_with(&format!("// {}.wgsl: ", st.name)),
            "shaders/{}.wgsl should open with a line naming itself and what it mirrors",
            st.name
        );
    }
}

#[test]
fn every_shader_pairs_with_the_model_file_of_its_name() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let names = |dir: &str, ext: &str| -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(root.join(dir))
            .unwrap()
            .filter_map(|e| e.ok()?.file_name().into_string().ok())
            .filter_map(|f| f.strip_suffix(ext).map(str::to_string))
            .collect();
        v.sort();
        v
    };
    let mut staged: Vec<String> = gpu::STAGES.iter().map(|s| s.name.to_string()).collect();
    staged.sort();
    // Every shader is a stage (shaders/kernels/ holds the entry points, shaders/frozen/ the
    // generated baseline, which pairs with nothing), and every stage has its shader and its model file.
    assert_eq!(names("shaders", ".wgsl"), staged, "shaders/*.wgsl against the STAGES table");
    for st in &gpu::STAGES {
        assert!(root.join(st.mirrors).is_file(), "shaders/{}.wgsl mirrors {}, which is missing", st.name, st.mirrors);
        // Each file names the other in its opening lines, so a reader of either finds its mirror.
        let wgsl = format!("shaders/{}.wgsl", st.name);
        let opening = |path: &str| -> String {
            std::fs::read_to_string(root.join(path)).unwrap().lines().take(6).collect::<Vec<_>>().join("\n")
        };
        assert!(opening(&wgsl).contains(st.mirrors), "{wgsl} does not name {} in its opening lines", st.mirrors);
        assert!(opening(st.mirrors).contains(&wgsl), "{} does not name {wgsl} in its opening lines", st.mirrors);
    }
    // Every model file has its shader, or is listed with the reason it has none.
    for name in names("src/model", ".rs") {
        let listed = gpu::NOT_MIRRORED.iter().any(|(f, _)| *f == format!("{name}.rs"));
        assert!(
            staged.contains(&name) != listed,
            "src/model/{name}.rs: a shaders/{name}.wgsl, or an entry in gpu::NOT_MIRRORED saying why not (not both)"
        );
    }
}

#[test]
fn both_kernels_validate_with_the_same_entry_points() {
    let shaders = every_shader();
    assert_eq!(
        shaders,
        [
            (GpuKernel::Invocation, GpuVariant::LeanLanes),
            (GpuKernel::Workgroup, GpuVariant::Old),
            (GpuKernel::Workgroup, GpuVariant::LeanLanes)
        ],
        "the frozen baseline is the workgroup kernel's alone"
    );
    for (kernel, variant) in shaders {
        let m = kernel_module(kernel, variant);
        let mut entries: Vec<&str> = m.entry_points.iter().map(|e| e.name.as_str()).collect();
        entries.sort();
        assert_eq!(entries, ["begin_block", "init_weights", "run_steps"], "{kernel}, {variant}");
    }
    let err = gpu::check_variant(&Config::paper().grids, GpuKernel::Invocation, GpuVariant::Old).unwrap_err();
    assert!(err.to_string().contains("--gpu-variant old") && err.to_string().contains(gpu::FROZEN_OLD.0), "{err}");
    let g = cumulearn::records::Grids { eye_grid: 5, ..Config::paper().grids };
    let err = gpu::check_variant(&g, GpuKernel::Workgroup, GpuVariant::Old).unwrap_err().to_string();
    assert!(err.contains("EYE_GRID = 5") && err.contains("the paper's grids"), "{err}");
}

/// The frozen baseline runs at the device's workgroup size, with `Params` as long as the
/// host's (its `terms` and the causal tests' learning keys, which it ignores), `BlockMetrics`
/// too (its `term_pay`, left at 0), and is otherwise main 1763410's text: its WORKGROUP_SIZE
/// line alone differs.
#[test]
fn the_frozen_baseline_is_loaded_as_it_is_at_the_devices_workgroup_size() {
    let (path, text) = gpu::FROZEN_OLD;
    let at8 = gpu::frozen_old(8);
    assert!(at8.contains("\nconst WORKGROUP_SIZE: u32 = 8u;\n") && !at8.contains("WORKGROUP_SIZE: u32 = 64u"));
    let terms = format!("    terms: Terms,\n}}\n\n{}", Terms::wgsl_struct());
    assert!(at8.contains(&format!("    learning: LearningParams,\n{terms}")), "{path}: Params ends with the terms");
    let at8 = at8.replacen(&terms, "}\n", 1).replacen(gpu::FROZEN_METRICS_NOW, gpu::FROZEN_METRICS_END, 1);
    // And its `LearningParams` as long as the host's (the causal tests' keys, which it ignores).
    let learning = LearningParams::wgsl_struct();
    let gained = learning.split_once("    distractor_gain: f32,\n").expect("distractor_gain").1;
    assert!(at8.contains(&format!("    distractor_gain: f32,\n{gained}")), "{path}: LearningParams as the host's");
    let at8 = at8.replacen(gained, "}\n", 1);
    let differ: Vec<(&str, &str)> = text.lines().zip(at8.lines()).filter(|(a, b)| a != b).collect();
    assert_eq!(differ, [("const WORKGROUP_SIZE: u32 = 64u;", "const WORKGROUP_SIZE: u32 = 8u;")], "{path}");
    assert!(text.starts_with(&format!("// {path}: generated")), "{path} opens saying what it is");
    assert!(text.contains("fn co_step(") && text.contains("const LEAN_LANES: bool = false;"), "{path}: the old step");
}

/// One copy of the step's control flow on the device: both kernels run step.wgsl's `step()`,
/// the kernel files only its hooks; `co_step` and `co_step_lean` are gone, and `step()` alone
/// calls `sense_step`.
#[test]
fn one_step_function_calls_sense_step_in_both_kernels() {
    for kernel in [GpuKernel::Invocation, GpuKernel::Workgroup] {
        let m = kernel_module(kernel, GpuVariant::default());
        let name = |h: naga::Handle<naga::Function>| m.functions[h].name.clone().unwrap_or_default();
        let names: Vec<String> = m.functions.iter().map(|(h, _)| name(h)).collect();
        assert!(!names.iter().any(|n| n.starts_with("co_step")), "{kernel}: {names:?}");
        let sense = m.functions.iter().find(|(h, _)| name(*h) == "sense_step").expect("sense_step").0;
        let callers: Vec<String> = m
            .functions
            .iter()
            .filter(|(_, f)| {
                let mut all = Vec::new();
                statements(&f.body, &mut all);
                all.iter().any(|s| matches!(s, naga::Statement::Call { function, .. } if *function == sense))
            })
            .map(|(h, _)| name(h))
            .collect();
        assert_eq!(callers, ["step"], "{kernel}: the functions that call sense_step");
        assert_eq!(name(step_function(&m)), "step", "{kernel}: what run_steps' loop calls");
        let (_, text) = gpu::kernel_file(kernel);
        assert!(!text.contains("sense_step") && !text.contains("fn step("), "{kernel}: the kernel file only hooks");
    }
}

/// A u32 constant of a module, by name.
fn const_u32(m: &Module, name: &str) -> u32 {
    let (_, c) = m
        .constants
        .iter()
        .find(|(_, c)| c.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("constant {name} missing"));
    match m.global_expressions[c.init] {
        naga::Expression::Literal(naga::Literal::U32(v)) => v,
        ref e => panic!("{name} = {e:?}"),
    }
}

/// Each shader finds the networks where the host puts them (`DeviceLayout`, which converts the
/// weights on upload and read-back): the arm first, but in the frozen `old` baseline.
#[test]
fn each_shaders_network_offsets_are_the_device_layouts() {
    let g = Config::paper().grids;
    for (kernel, variant) in every_shader() {
        let m = kernel_module(kernel, variant);
        let l = gpu::DeviceLayout::new(&g, variant);
        let offsets = ["NET_EYE", "NET_ARM", "NET_PRED"].map(|n| const_u32(&m, n) as usize);
        assert_eq!(offsets, [l.eye(), l.arm(), l.pred()], "{kernel}, {variant}");
        let arm_first = offsets[1] == 0 && offsets[0] == g.arm_len();
        assert_eq!(arm_first, variant.arm_first(), "{kernel}, {variant}: {offsets:?}");
    }
}

/// Every statement of a block, nested ones included, in order.
fn statements<'a>(block: &'a naga::Block, out: &mut Vec<&'a naga::Statement>) {
    use naga::Statement as S;
    for st in block.iter() {
        out.push(st);
        match st {
            S::Block(b) => statements(b, out),
            S::If { accept, reject, .. } => {
                statements(accept, out);
                statements(reject, out);
            }
            S::Switch { cases, .. } => cases.iter().for_each(|c| statements(&c.body, out)),
            S::Loop { body, continuing, .. } => {
                statements(body, out);
                statements(continuing, out);
            }
            _ => {}
        }
    }
}

/// The step shader is created without naga's loop countdown (but in the frozen `old` baseline),
/// which is sound only where every loop ends: each loop of shaders/ says on the line above it
/// what bounds it, and naga finds no loop the text search missed.
#[test]
fn every_loop_says_what_bounds_it() {
    let header = |l: &str| ["for (", "loop {", "while "].iter().any(|k| l.trim_start().starts_with(k));
    let loops_in = |path: &str, text: &str| -> usize {
        let lines: Vec<&str> = text.lines().collect();
        let mut n = 0;
        for (i, l) in lines.iter().enumerate().filter(|(_, l)| header(l)) {
            let above = if i > 0 { lines[i - 1].trim_start() } else { "" };
            assert!(
                above.starts_with("// Bound: "),
                "{path}:{}: `{}` has no `// Bound: ` line above it",
                i + 1,
                l.trim()
            );
            n += 1;
        }
        n
    };
    let staged: usize = gpu::STAGES.iter().map(|s| loops_in(&format!("shaders/{}.wgsl", s.name), s.source)).sum();
    for kernel in [GpuKernel::Invocation, GpuKernel::Workgroup] {
        let (path, text) = gpu::kernel_file(kernel);
        let m = kernel_module(kernel, GpuVariant::default());
        let mut all = Vec::new();
        m.functions.iter().for_each(|(_, f)| statements(&f.body, &mut all));
        m.entry_points.iter().for_each(|e| statements(&e.function.body, &mut all));
        let naga_loops = all.iter().filter(|s| matches!(s, naga::Statement::Loop { .. })).count();
        assert_eq!(staged + loops_in(path, text), naga_loops, "{kernel}: loops in the text against naga's");
    }
}

/// Barriers by kind that one path through the workgroup kernel's step executes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Barriers {
    storage: u32,
    workgroup: u32,
    uniform_loads: u32,
}

/// Whether `block` (or a function it calls) holds a barrier.
fn has_barrier(m: &Module, block: &naga::Block) -> bool {
    let mut all = Vec::new();
    statements(block, &mut all);
    all.iter().any(|s| match s {
        naga::Statement::ControlBarrier(_)
        | naga::Statement::MemoryBarrier(_)
        | naga::Statement::WorkGroupUniformLoad { .. } => true,
        naga::Statement::Call { function, .. } => has_barrier(m, &m.functions[*function].body),
        _ => false,
    })
}

/// The trip count of a `for (var i = 0u; i < N; i++)` loop whose N is a constant: its body's
/// first `if` breaks unless `i < N`.
fn trip_count(m: &Module, f: &naga::Function, body: &naga::Block) -> Option<u32> {
    use naga::{BinaryOperator, Expression as E, Literal, Statement as S};
    let cond = body.iter().find_map(|s| match s {
        S::If { condition, accept, reject } if accept.is_empty() && matches!(reject.first(), Some(S::Break)) => {
            Some(*condition)
        }
        _ => None,
    })?;
    let E::Binary { op: BinaryOperator::Less, right, .. } = f.expressions[cond] else { return None };
    let literal = match &f.expressions[right] {
        E::Literal(l) => *l,
        E::Constant(c) => match m.global_expressions[m.constants[*c].init] {
            E::Literal(l) => l,
            _ => return None,
        },
        _ => return None,
    };
    match literal {
        Literal::U32(n) => Some(n),
        _ => None,
    }
}

/// The value of a condition made of constants (a variant's switch), if it is one.
fn const_bool(m: &Module, f: &naga::Function, e: naga::Handle<naga::Expression>) -> Option<bool> {
    use naga::{Expression as E, Literal, UnaryOperator};
    let global = |e: &E| match e {
        E::Literal(Literal::Bool(b)) => Some(*b),
        _ => None,
    };
    match &f.expressions[e] {
        E::Literal(Literal::Bool(b)) => Some(*b),
        E::Constant(c) => global(&m.global_expressions[m.constants[*c].init]),
        E::Unary { op: UnaryOperator::LogicalNot, expr } => const_bool(m, f, *expr).map(|b| !b),
        _ => None,
    }
}

/// Walks one path through `block`, `times` over, adding its barriers to `n`. Calls are
/// followed; a loop holding barriers runs its constant trip count; an `if` holding barriers
/// takes its branch where its condition is a constant, else (barriers in its first branch
/// only) is entered as `taken`, in the order the ifs come.
fn walk(
    m: &Module,
    f: &naga::Function,
    block: &naga::Block,
    times: u32,
    taken: &mut std::slice::Iter<bool>,
    n: &mut Barriers,
) {
    use naga::{Barrier, Statement as S};
    for st in block.iter() {
        match st {
            S::ControlBarrier(b) | S::MemoryBarrier(b) if b.contains(Barrier::STORAGE) => n.storage += times,
            S::ControlBarrier(b) | S::MemoryBarrier(b) if b.contains(Barrier::WORK_GROUP) => n.workgroup += times,
            S::WorkGroupUniformLoad { .. } => n.uniform_loads += times,
            S::Call { function, .. } => {
                let g = &m.functions[*function];
                walk(m, g, &g.body, times, taken, n);
            }
            S::Block(b) => walk(m, f, b, times, taken, n),
            S::If { condition, accept, reject } if has_barrier(m, accept) || has_barrier(m, reject) => {
                if let Some(c) = const_bool(m, f, *condition) {
                    walk(m, f, if c { accept } else { reject }, times, taken, n);
                    continue;
                }
                assert!(!has_barrier(m, reject), "a barrier in an else branch: give the walk a way to choose");
                if *taken.next().expect("a choice for every if that holds a barrier") {
                    walk(m, f, accept, times, taken, n);
                }
            }
            S::Loop { body, continuing, .. } if has_barrier(m, body) || has_barrier(m, continuing) => {
                let trips = trip_count(m, f, body).expect("a loop holding barriers runs a constant count");
                walk(m, f, body, times * trips, taken, n);
                walk(m, f, continuing, times * trips, taken, n);
            }
            S::Switch { cases, .. } => assert!(cases.iter().all(|c| !has_barrier(m, &c.body))),
            _ => {}
        }
    }
}

/// One turn of `run_steps`' step loop in the workgroup kernel, the ifs that hold barriers
/// entered as `taken` says (in the step: the trial's end, then the two TD updates).
fn step_barriers(m: &Module, taken: &[bool]) -> Barriers {
    let run = &m.entry_points.iter().find(|e| e.name == "run_steps").expect("run_steps").function;
    let steps = run
        .body
        .iter()
        .find_map(|s| match s {
            naga::Statement::Loop { body, .. } if has_barrier(m, body) => Some(body),
            _ => None,
        })
        .expect("the step loop");
    let (mut n, mut taken) = (Barriers::default(), taken.iter());
    walk(m, run, steps, 1, &mut taken, &mut n);
    assert!(taken.next().is_none(), "every choice was used");
    n
}

/// The step function the step loop of `run_steps` calls (step.wgsl's `step`, or `co_step` in
/// the frozen baseline), the branches a constant condition rules out skipped.
fn step_function(m: &Module) -> naga::Handle<naga::Function> {
    fn find(m: &Module, f: &naga::Function, block: &naga::Block) -> Option<naga::Handle<naga::Function>> {
        use naga::Statement as S;
        block.iter().find_map(|st| match st {
            S::Call { function, .. }
                if m.functions[*function].name.as_deref().is_some_and(|n| n == "step" || n.starts_with("co_step")) =>
            {
                Some(*function)
            }
            S::Block(b) => find(m, f, b),
            S::If { condition, accept, reject } => match const_bool(m, f, *condition) {
                Some(true) => find(m, f, accept),
                Some(false) => find(m, f, reject),
                None => find(m, f, accept).or_else(|| find(m, f, reject)),
            },
            S::Loop { body, .. } => find(m, f, body),
            _ => None,
        })
    }
    let run = &m.entry_points.iter().find(|e| e.name == "run_steps").expect("run_steps").function;
    find(m, run, &run.body).expect("a step function in run_steps")
}

/// Words (4 bytes) of the step function's variables: what the lead keeps across the step's
/// barriers, at most, where its `let`s add nothing (the next count is closer).
fn co_step_words(m: &Module) -> u32 {
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(m.to_ctx()).expect("layouts");
    let f = &m.functions[step_function(m)];
    f.local_variables.iter().map(|(_, v)| layouter[v.ty].size / 4).sum()
}
/// The operands of an expression (those a step shader uses; any other kind fails the count).
fn operands(e: &naga::Expression) -> Vec<naga::Handle<naga::Expression>> {
    use naga::Expression as E;
    match *e {
        E::Literal(_)
        | E::Constant(_)
        | E::Override(_)
        | E::ZeroValue(_)
        | E::FunctionArgument(_)
        | E::GlobalVariable(_)
        | E::LocalVariable(_)
        | E::CallResult(_)
        | E::AtomicResult { .. }
        | E::WorkGroupUniformLoadResult { .. } => vec![],
        E::Compose { ref components, .. } => components.clone(),
        E::Access { base, index } => vec![base, index],
        E::AccessIndex { base, .. } => vec![base],
        E::Splat { value, .. } => vec![value],
        E::Swizzle { vector, .. } => vec![vector],
        E::Load { pointer } => vec![pointer],
        E::Unary { expr, .. } | E::As { expr, .. } => vec![expr],
        E::Binary { left, right, .. } => vec![left, right],
        E::Select { condition, accept, reject } => vec![condition, accept, reject],
        E::Relational { argument, .. } => vec![argument],
        E::Math { arg, arg1, arg2, arg3, .. } => [Some(arg), arg1, arg2, arg3].into_iter().flatten().collect(),
        E::ArrayLength(a) => vec![a],
        ref other => panic!("an expression the liveness count does not know: {other:?}"),
    }
}

/// Where each value of a function is evaluated and used, in the order of its statements (one
/// position per statement, the branches a constant condition rules out skipped), and where
/// its barriers are (calls of functions that hold one included).
#[derive(Default)]
struct Uses {
    pos: usize,
    defined: std::collections::HashMap<naga::Handle<naga::Expression>, usize>,
    used: std::collections::HashMap<naga::Handle<naga::Expression>, Vec<usize>>,
    /// Positions where a variable (its LocalVariable expression) is stored whole.
    stored: std::collections::HashMap<naga::Handle<naga::Expression>, Vec<usize>>,
    barriers: Vec<usize>,
    /// (first, last) positions of each loop that holds a barrier.
    loops: Vec<(usize, usize)>,
    calls: Vec<naga::Handle<naga::Function>>,
}

impl Uses {
    fn of(m: &Module, f: &naga::Function) -> Uses {
        let mut u = Uses::default();
        u.block(m, f, &f.body);
        u
    }

    fn use_at(&mut self, e: naga::Handle<naga::Expression>, p: usize) {
        self.used.entry(e).or_default().push(p);
    }

    fn block(&mut self, m: &Module, f: &naga::Function, block: &naga::Block) {
        use naga::Statement as S;
        for st in block.iter() {
            self.pos += 1;
            let p = self.pos;
            match st {
                S::Emit(range) => {
                    for e in range.clone() {
                        self.defined.insert(e, p);
                        for o in operands(&f.expressions[e]) {
                            self.use_at(o, p);
                        }
                    }
                }
                S::Block(b) => self.block(m, f, b),
                S::If { condition, accept, reject } => {
                    self.use_at(*condition, p);
                    match const_bool(m, f, *condition) {
                        Some(true) => self.block(m, f, accept),
                        Some(false) => self.block(m, f, reject),
                        None => {
                            self.block(m, f, accept);
                            self.block(m, f, reject);
                        }
                    }
                }
                S::Switch { selector, cases } => {
                    self.use_at(*selector, p);
                    cases.iter().for_each(|c| self.block(m, f, &c.body));
                }
                S::Loop { body, continuing, break_if } => {
                    self.block(m, f, body);
                    self.block(m, f, continuing);
                    if let Some(b) = break_if {
                        self.use_at(*b, self.pos);
                    }
                    if has_barrier(m, body) || has_barrier(m, continuing) {
                        self.loops.push((p, self.pos));
                    }
                }
                S::Return { value: Some(v) } => self.use_at(*v, p),
                S::Store { pointer, value } => {
                    self.use_at(*value, p);
                    // A store to a whole variable reads nothing of it; into a part of it, it
                    // keeps the rest.
                    if matches!(f.expressions[*pointer], naga::Expression::LocalVariable(_)) {
                        self.stored.entry(*pointer).or_default().push(p);
                    } else {
                        self.use_at(*pointer, p);
                    }
                }
                S::Call { function, arguments, result } => {
                    arguments.iter().for_each(|&a| self.use_at(a, p));
                    if let Some(r) = result {
                        self.defined.insert(*r, p);
                    }
                    if has_barrier(m, &m.functions[*function].body) {
                        self.barriers.push(p);
                        self.calls.push(*function);
                    }
                }
                S::WorkGroupUniformLoad { pointer, result } => {
                    self.use_at(*pointer, p);
                    self.defined.insert(*result, p);
                    self.barriers.push(p);
                }
                S::ControlBarrier(_) | S::MemoryBarrier(_) => self.barriers.push(p),
                S::Atomic { pointer, value, result, .. } => {
                    self.use_at(*pointer, p);
                    self.use_at(*value, p);
                    if let Some(r) = result {
                        self.defined.insert(*r, p);
                    }
                }
                S::Return { value: None } | S::Break | S::Continue | S::Kill => {}
                other => panic!("a statement the liveness count does not know: {other:?}"),
            }
        }
    }

    /// Whether a value is held across a barrier: some barrier lies inside one of its live
    /// ranges, each from a definition (`def`, or a whole store of a variable, `stored`) to its
    /// last use before the next; a value used inside a loop that holds a barrier, and not
    /// stored whole there before its first use, is live over the whole loop when it was
    /// defined before it (its value goes round the loop).
    fn across(&self, def: Option<usize>, used: &[usize], stored: &[usize], variable: bool) -> bool {
        let mut events: Vec<(usize, bool)> =
            used.iter().map(|&p| (p, false)).chain(stored.iter().map(|&p| (p, true))).collect();
        if let Some(d) = def {
            events.push((d, true));
        }
        // A store and a use at one position (`x = f(x)`): the use first.
        events.sort();
        let mut ranges: Vec<(usize, usize)> = Vec::new();
        let mut open: Option<(usize, usize)> = None;
        for &(p, whole) in &events {
            match (whole, open) {
                (true, Some(r)) => {
                    ranges.push(r);
                    open = Some((p, p));
                }
                (true, None) => open = Some((p, p)),
                (false, Some((s, _))) => open = Some((s, p)),
                // A variable's first write (its zero value, if any, needs no register); an
                // argument, or a constant, is live from the function's start.
                (false, None) => open = Some((if variable { p } else { 0 }, p)),
            }
        }
        ranges.extend(open);
        let first = events.first().map(|e| e.0);
        for &(start, end) in &self.loops {
            let inside = events.iter().find(|e| (start..=end).contains(&e.0));
            if let (Some(&(_, whole)), Some(first)) = (inside, first) {
                if !whole && first < start {
                    ranges.push((start.min(first), end));
                }
            }
        }
        ranges.iter().any(|&(lo, hi)| self.barriers.iter().any(|&b| lo < b && b < hi))
    }
}

/// Words of a function's values held across one of its barriers (its variables, and its
/// `let`s: naga's named expressions), plus the most that any function it calls holding a
/// barrier adds while it runs (which run inside the caller's lifetime).
fn words_across_barriers(m: &Module, info: &naga::valid::ModuleInfo, h: naga::Handle<naga::Function>) -> u32 {
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(m.to_ctx()).expect("layouts");
    let f = &m.functions[h];
    let u = Uses::of(m, f);
    let size = |e: naga::Handle<naga::Expression>| -> u32 {
        match &info[h][e].ty {
            naga::proc::TypeResolution::Handle(t) => match m.types[*t].inner {
                TypeInner::Pointer { .. } | TypeInner::ValuePointer { .. } => 0,
                _ => layouter[*t].size.div_ceil(4),
            },
            naga::proc::TypeResolution::Value(TypeInner::Pointer { .. } | TypeInner::ValuePointer { .. }) => 0,
            naga::proc::TypeResolution::Value(inner) => inner.size(m.to_ctx()).div_ceil(4),
        }
    };
    let none = Vec::new();
    let mut words = 0;
    // Variables: every LocalVariable expression of one is a use of it.
    for (v, var) in f.local_variables.iter() {
        let exprs: Vec<_> = f
            .expressions
            .iter()
            .filter(|(_, e)| matches!(e, naga::Expression::LocalVariable(x) if *x == v))
            .map(|(e, _)| e)
            .collect();
        let used: Vec<usize> = exprs.iter().flat_map(|e| u.used.get(e).unwrap_or(&none).clone()).collect();
        let stored: Vec<usize> = exprs.iter().flat_map(|e| u.stored.get(e).unwrap_or(&none).clone()).collect();
        if u.across(None, &used, &stored, true) {
            words += layouter[var.ty].size.div_ceil(4);
        }
    }
    for (&e, _) in f.named_expressions.iter() {
        if u.across(u.defined.get(&e).copied(), u.used.get(&e).unwrap_or(&none), &[], false) {
            words += size(e);
        }
    }
    let mut calls = u.calls.clone();
    calls.sort();
    calls.dedup();
    words + calls.into_iter().map(|g| words_across_barriers(m, info, g)).max().unwrap_or(0)
}

/// The cost model's first table in docs/gpu.md ("Cost model per world-step"): a column per
/// form of the workgroup kernel, in `GpuVariant::ALL`'s order (the frozen baseline, the kernel
/// as it is); its rows counted from the WGSL hold the counts. The ladder's table below it is
/// history, measured at main 1763410.
#[test]
fn the_cost_models_counts_are_the_wgsls() {
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/gpu.md")).unwrap();
    let section = doc.split("## Cost model per world-step").nth(1).expect("the section in docs/gpu.md");
    let table: Vec<Vec<String>> = section
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .map(|l| l.trim_matches('|').split('|').map(|c| c.trim().to_string()).collect())
        .collect();
    let names: Vec<String> = GpuVariant::ALL.iter().map(|v| format!("`{v}`")).collect();
    assert_eq!(table[0][1..], names[..], "a column per form, the frozen one first");
    let row = |name: &str| -> Vec<String> {
        let r = table.iter().find(|r| r[0] == name).unwrap_or_else(|| panic!("no row `{name}` in the cost model"));
        r[1..].iter().map(|c| c.split_whitespace().next().unwrap_or("").replace(',', "")).collect()
    };
    let learning = [false, true, true];
    let testing = [false, false, false];
    for (i, variant) in GpuVariant::ALL.into_iter().enumerate() {
        let (m, info) = kernel_module_info(GpuKernel::Workgroup, variant);
        let (l, t) = (step_barriers(&m, &learning), step_barriers(&m, &testing));
        let counted = [
            ("storageBarrier, learning step", l.storage),
            ("workgroupBarrier, learning step", l.workgroup),
            ("workgroupUniformLoad, learning step", l.uniform_loads),
            ("storageBarrier, test step", t.storage),
            ("workgroupBarrier, test step", t.workgroup),
            ("words in the step function's variables", co_step_words(&m)),
            ("words held across a barrier", words_across_barriers(&m, &info, step_function(&m))),
        ];
        for (name, n) in counted {
            assert_eq!(row(name)[i], n.to_string(), "{name}, {variant}: docs/gpu.md against the WGSL");
        }
    }
}

/// docs/outputs.md's table of the curves' measures is `MEASURES`: a row per measure, in column
/// order, with its group, what it is and its decimals.
#[test]
fn the_outputs_docs_measures_table_is_the_measures_table() {
    use cumulearn::run_dir::measures::MEASURES;
    let doc = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/outputs.md")).unwrap();
    let heading = "| column | group | what it is | decimals |";
    let table = doc.split(heading).nth(1).expect("the measures table in docs/outputs.md");
    let rows: Vec<Vec<String>> = table
        .lines()
        .skip(2)
        .map(str::trim)
        .take_while(|l| l.starts_with('|'))
        .map(|l| l.trim_matches('|').split(" | ").map(|c| c.trim().to_string()).collect())
        .collect();
    let want: Vec<Vec<String>> = MEASURES
        .iter()
        .map(|m| {
            let group = format!("{:?}", m.group).to_lowercase();
            vec![format!("`{}`", m.name), group, m.what.to_string(), m.digits.to_string()]
        })
        .collect();
    assert_eq!(rows, want, "docs/outputs.md's measures table against src/run_dir/measures.rs");
}

#[test]
fn no_source_file_has_over_450_lines_of_code_before_its_tests() {
    // src/, the bindings and the shaders: a file long because it does several jobs is split by
    // job. The code counted is what comes before the file's `#[cfg(test)]`; the declaration
    // tables (records.rs, cli.rs) and the generated frozen baseline (shaders/frozen/, kept by
    // no one) are the exceptions.
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    let mut dirs = vec![root.join("src"), root.join("python/src"), root.join("shaders")];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                if p.file_name().is_some_and(|n| n != "frozen") {
                    dirs.push(p);
                }
            } else if p.extension().is_some_and(|x| x == "rs" || x == "wgsl") {
                files.push(p);
            }
        }
    }
    assert!(files.len() > 40, "{} source files", files.len());
    let exempt = ["src/records.rs", "src/cli.rs"];
    let long: Vec<String> = files
        .iter()
        .filter_map(|p| {
            let name = p.strip_prefix(root).unwrap().display().to_string();
            let text = std::fs::read_to_string(p).unwrap();
            let code = text.lines().take_while(|l| !l.starts_with("#[cfg(test)]")).count();
            (code > 450 && !exempt.contains(&name.as_str())).then(|| format!("{name} ({code})"))
        })
        .collect();
    assert!(long.is_empty(), "over 450 lines of code before the tests: {long:?}");
}

#[test]
fn no_run_directory_name_is_joined_outside_run_dir() {
    // `RunDir` is the run directory's layout: outside src/run_dir/ code asks it for a file's
    // reader, writer or path and never joins a name itself (tests, which build damaged runs
    // by hand, may). Python's package asks the library too.
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let names = [
        "COMMAND",
        "config.toml",
        "curves.csv",
        "curves.csv.gz",
        "curves.parquet",
        "summary.json",
        "checkpoint.bin",
        "snapshots.bin",
        "shard.toml",
        "jobs.toml",
        ".cumulearn.lock",
    ];
    let mut files = Vec::new();
    let mut dirs = vec![root.join("src"), root.join("python/src"), root.join("python/cumulearn")];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                if !p.ends_with("src/run_dir") {
                    dirs.push(p);
                }
            } else if p.extension().is_some_and(|x| x == "rs" || x == "py") {
                files.push(p);
            }
        }
    }
    assert!(files.len() > 40, "{} source files", files.len());
    let mut joined = Vec::new();
    for p in &files {
        let text = std::fs::read_to_string(p).unwrap();
        // The code before the unit tests.
        let code = text.split("#[cfg(test)]").next().unwrap();
        for (i, line) in code.lines().enumerate() {
            let line = line.trim_start();
            if line.starts_with("//") || line.starts_with('#') {
                continue;
            }
            for n in names {
                let quoted = format!("\"{n}\"");
                let by_hand = [format!("join({quoted}"), format!("/ {quoted}"), format!("/{quoted}")];
                if by_hand.iter().any(|j| line.contains(j.as_str()))
                    || line.contains(&format!("dir::{}", n.to_uppercase()))
                {
                    joined.push(format!("{}:{}: {line}", p.strip_prefix(root).unwrap().display(), i + 1));
                }
            }
        }
    }
    assert!(joined.is_empty(), "run-directory names joined outside src/run_dir/ (ask `RunDir`): {joined:#?}");
    // And the test sees one where there is one.
    let sample = "let p = dir.join(\"summary.json\");";
    assert!(names.iter().any(|n| sample.contains(&format!("join(\"{n}\""))));
}

#[test]
fn every_model_function_the_step_calls_is_inlined_into_its_copies() {
    // `model::simd` compiles the step once per instruction set: a function the step calls that
    // is not `#[inline(always)]` is compiled once, for the baseline, and called out of line
    // from every copy (the reinforcement and the world's update were, once). Each function of
    // src/model/ that step.rs calls by name must be `#[inline(always)]`, but for those run
    // once a trial or a block, named here.
    const ONCE: [&str; 2] = ["reset", "flush"];
    let model = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src/model");
    let code = |p: &std::path::Path| {
        let text = std::fs::read_to_string(p).unwrap();
        text.split("#[cfg(test)]").next().unwrap().to_string()
    };
    let step = code(&model.join("step.rs"));
    // Names called as `name(` or `path::name(`, not `.name(` (methods: the kernel's).
    let mut called = std::collections::BTreeSet::new();
    for line in step.lines().filter(|l| !l.trim_start().starts_with("//")) {
        let b = line.as_bytes();
        for (i, _) in line.match_indices('(') {
            let start = line[..i].rfind(|c: char| !(c.is_ascii_alphanumeric() || c == '_')).map_or(0, |j| j + 1);
            let name = &line[start..i];
            if !name.is_empty()
                && name.starts_with(|c: char| c.is_ascii_lowercase())
                && (start == 0 || b[start - 1] != b'.')
            {
                called.insert(name.to_string());
            }
        }
    }
    // step.rs's own functions (its `observe`, not world.rs's).
    called.retain(|n| !step.contains(&format!("fn {n}(")) && !step.contains(&format!("fn {n}<")));
    let mut files = Vec::new();
    let mut dirs = vec![model.clone()];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") && !p.ends_with("step.rs") {
                files.push(p);
            }
        }
    }
    let (mut found, mut outlined) = (Vec::new(), Vec::new());
    for p in &files {
        let text = code(p);
        let lines: Vec<&str> = text.lines().collect();
        for (i, line) in lines.iter().enumerate() {
            let t = line.trim_start();
            // Free functions only (an `impl`'s methods are indented).
            let Some(rest) =
                t.strip_prefix("pub fn ").or(t.strip_prefix("pub(super) fn ")).or(t.strip_prefix("pub(crate) fn "))
            else {
                continue;
            };
            let name: String = rest.chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '_').collect();
            if !called.contains(&name) || ONCE.contains(&name.as_str()) || line.starts_with(' ') {
                continue;
            }
            let attrs = lines[..i].iter().rev().take_while(|l| l.starts_with("#[") || l.starts_with("///"));
            let inlined = attrs.into_iter().any(|l| l.starts_with("#[inline(always)]"));
            let at = format!("{}::{name}", p.file_stem().unwrap().to_string_lossy());
            found.push(at.clone());
            if !inlined {
                outlined.push(at);
            }
        }
    }
    for f in ["reinforcement::signal", "world::apply", "rbf::eval_with", "agent::controller_windows_with"] {
        assert!(found.iter().any(|x| x == f), "{f} not found among the step's calls: {found:?}");
    }
    assert!(outlined.is_empty(), "called by the step and not #[inline(always)]: {outlined:?}");
}
