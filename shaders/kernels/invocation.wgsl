// invocation.wgsl: the invocation kernel, one invocation per world. Each invocation runs
// step.wgsl's step on its own world, walking every window row alone (docs/gpu.md: the lanes
// of a SIMD group read rows of different worlds): it is always the lead, and every pass is
// rbf.wgsl's eval or learn on its own.

// The world this invocation steps: its parameters are read in place, `params[world]`, not
// copied (a private copy would hold them in registers for the whole dispatch).
var<private> world: u32;
var<private> s: WorldState;
var<private> m: BlockMetrics;
var<private> base: u32;
var<private> kept: Kept;

// The windows the passes coded, which the lead's corrections read back: those of s_t (`ew`,
// `aw`, and `pw` of the predictor last evaluated) and of s_{t-1} (`pe`, `pa`, `pp`), coded
// from the inputs in `kept` and in `s`.
var<private> ew: array<Window2, 2>;
var<private> aw: Window4;
var<private> pw: array<Window2, 2>;
var<private> pe: array<Window2, 2>;
var<private> pa: Window4;
var<private> pp: array<Window2, 2>;

// --- step.wgsl's hooks ---

fn lead() -> bool {
    return true;
}

fn everyone(f: u32) -> u32 {
    return f;
}

fn eval_controllers() {
    ew = eye_windows(kept.eye_in, kept.touch);
    aw = arm_window(kept.arm_in, kept.touch);
    kept.eo = eval2(eye_net(), ew[0], ew[1]);
    kept.ao = eval4(arm_net(), aw);
}

fn learn_controllers() {
    pe = eye_windows(s.eye_in, s.touch_in);
    pa = arm_window(s.arm_in, s.touch_in);
    learn2(eye_net(), pe[0], pe[1], kept.ce);
    learn4(arm_net(), pa, kept.ca);
}

// Each predictor's windows are coded where it is evaluated.
fn code_predictors() {}

fn eval_predictor(k: u32) {
    pw = pred_windows(pin_at(k));
    kept.z = eval2(pred_net(k), pw[0], pw[1]).x;
}

fn learn_predictor(k: u32) {
    pp = pred_windows(pin_of(k));
    learn2(pred_net(k), pp[0], pp[1], vec4<f32>(kept.c, 0.0, 0.0, 0.0));
}

fn eye_windows_at(then: bool) -> array<Window2, 2> {
    if then {
        return pe;
    }
    return ew;
}

fn arm_window_at(then: bool) -> Window4 {
    if then {
        return pa;
    }
    return aw;
}

// Predictor k is the one last evaluated and learned.
fn pred_windows_at(k: u32, then: bool) -> array<Window2, 2> {
    if then {
        return pp;
    }
    return pw;
}

// The loop of step.rs's run_block, at most `chunk.steps` steps per dispatch.
@compute @workgroup_size(WORKGROUP_SIZE)
fn run_steps(@builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) n: vec3<u32>, @builtin(local_invocation_index) l: u32) {
    let i = group_index(wg, n) * WORKGROUP_SIZE + l;
    if i >= chunk.worlds {
        return;
    }
    world = chunk.first_world + i;
    s = states[world];
    if s.block_done == 1u {
        return;
    }
    m = metrics[world];
    base = i * WEIGHTS_PER_WORLD;
    // Bound: the uniform chunk.steps (steps_per_dispatch).
    for (var k = 0u; k < chunk.steps && s.block_done == 0u; k++) {
        step();
    }
    states[world] = s;
    m.term_pay = metrics[world].term_pay; // (reinforcement.wgsl, add_term_pay)
    metrics[world] = m;
    if s.block_done == 0u {
        atomicAdd(&running, 1u);
    }
    check_loops();
}
