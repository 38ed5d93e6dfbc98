// workgroup.wgsl: the cooperative kernel, one workgroup of WORLD_LANES lanes per world.
//
// The world (`s`, `m`, `base`, `kept`) lives in workgroup memory, its parameters in `params`. The lead lane (0) runs
// the scalar parts of step.wgsl's step (sensing, reinforcement, random draws, actors, the
// world's update); all lanes share the rows of each window in the passes: lane e takes one
// element of every row (`element`), so neighbouring lanes read neighbouring addresses, and
// sums it over the rows in the order of rbf.wgsl's loop; the lead then adds the lanes' sums
// in rbf.wgsl's order (`eval_last`). Every weight and every read-out gets the operations of
// the invocation kernel in the same order, so no result depends on timing.
//
// The windows live in a cache, coded by the lanes (lane l codes `dim` l of the CODED_DIMS a
// step codes, `code_dim`): generation `gen` holds those of s_t, gen ^ 1 those of s_{t-1},
// which the CPU keeps too (step.rs's PrevWindows). `SLOTS2` 2-D windows per generation (the
// eye's at 0 and 1, predictor k's at 2 + 2k and 3 + 2k) and one 4-D window (the arm's). The
// cache lasts a dispatch: its first step finds those of s_{t-1} coded from the stored inputs.

// The world this workgroup steps: its parameters are read in place, `params[world]`, the same
// address on every lane.
var<private> world: u32;
var<workgroup> s: WorldState;
var<workgroup> m: BlockMetrics;
var<workgroup> base: u32;
var<workgroup> kept: Kept;
// This invocation's lane of the workgroup.
var<private> lane: u32;

const SLOTS2: u32 = 2u + 2u * N_PRED;
const CODED_DIMS: u32 = 4u + 4u + 4u * N_PRED;
var<workgroup> win2: array<Window2, 2u * SLOTS2>;
var<workgroup> win4: array<Window4, 2>;
var<workgroup> gen: u32;

// The coefficients of the next learn pass, from the lead to every lane.
var<workgroup> coefficients: vec4<f32>;
// The lead's GO_* bits for every lane, read with workgroupUniformLoad.
var<workgroup> flags: u32;
// Each lane's sum over a window's rows (two windows for a 2-D network).
var<workgroup> sums: array<array<f32, WORLD_LANES>, 2>;

// Dim l of the CODED_DIMS of a step's windows (the eye's 4, the arm's 4, each predictor's 4)
// from the inputs in `kept` (eye_in, arm_in, touch, pin), into generation g of the cache,
// as agent.wgsl's eye_windows, arm_window and pred_windows code them; the lane of a window's
// first dim writes its base and strides too.
fn code_dim(l: u32, g: u32) {
    let r = 0.5 * params[world].world.retina;
    if l < 4u {
        let n = EYE_GRID;
        let half = n * n;
        let at = g * SLOTS2 + l / 2u;
        win2[at].d[l % 2u] = dim(kept.eye_in[l], -r, r, n);
        if l % 2u == 0u {
            win2[at].base = l / 2u * 2u * half + kept.touch * half;
            win2[at].stride = vec2<u32>(n, 1u);
        }
    } else if l < 8u {
        let n = ARM_GRID;
        let i = l - 4u;
        var lo = -r;
        var hi = r;
        if i < 2u {
            lo = params[world].world.joint_min;
            hi = params[world].world.joint_max;
        }
        win4[g].d[i] = dim(kept.arm_in[i], lo, hi, n);
        if i == 0u {
            win4[g].base = kept.touch * n * n * n * n;
            win4[g].stride = vec4<u32>(n * n * n, n * n, n, 1u);
        }
    } else if l < CODED_DIMS {
        let n = PRED_GRID;
        let m = params[world].agent.displacement_range;
        // Input i of predictor k: position (even i) or displacement (odd i) of window i / 2.
        let q = l - 8u;
        let i = q % 4u;
        var lo = -r;
        var hi = r;
        if i % 2u == 1u {
            lo = -m;
            hi = m;
        }
        let at = g * SLOTS2 + 2u + 2u * (q / 4u) + i / 2u;
        win2[at].d[i % 2u] = dim(kept.pin[q / 4u][i], lo, hi, n);
        if i % 2u == 0u {
            win2[at].base = i / 2u * n * n;
            win2[at].stride = vec2<u32>(n, 1u);
        }
    }
}

// The element of each row of a window (last dimension from `start`) that lane `lane` takes:
// the unit whose last coordinate is `lane / outs` mod WIN (a window's WIN consecutive
// coordinates have each residue once), so a weight always has the same lane, whatever the
// window, and no lane reads another's global writes: a workgroupBarrier orders each pass's
// workgroup memory, with no device-scope fence. A lane still takes one position of every row
// of a window, so its sum over the rows is the same sum, in the same order.
fn element(start: u32, outs: u32) -> u32 {
    return (lane / outs + WIN - start % WIN) % WIN * outs + lane % outs;
}

// Rows of a 4-D window per batch: a plane (i0 fixed) of WIN x WIN rows.
const PLANE4: u32 = WIN * WIN;

// Element e of every row of a window, weighted by the row's activation, summed in row order.
// A batch of rows is loaded before the first is used, so the loads are in flight together.
fn rows2_sum(net: Net, w: Window2, e: u32) -> f32 {
    var acc = 0.0;
    var x: array<f32, ROWS2>;
    // Bound: ROWS2 = WIN rows of a 2-D window.
    for (var r = 0u; r < ROWS2; r++) {
        x[r] = weights[net.off + row2(w, r).u * net.outs + e];
    }
    // Bound: ROWS2 = WIN rows of a 2-D window.
    for (var r = 0u; r < ROWS2; r++) {
        acc += row2(w, r).a * x[r];
    }
    return acc;
}

fn rows4_sum(net: Net, w: Window4, e: u32) -> f32 {
    var acc = 0.0;
    // Bound: WIN planes of a 4-D window.
    for (var b = 0u; b < WIN; b++) {
        var x: array<f32, PLANE4>;
        // Bound: PLANE4 = WIN^2 rows of a plane.
        for (var q = 0u; q < PLANE4; q++) {
            x[q] = weights[net.off + row4(w, b * PLANE4 + q).u * net.outs + e];
        }
        // Bound: PLANE4 = WIN^2 rows of a plane.
        for (var q = 0u; q < PLANE4; q++) {
            acc += row4(w, b * PLANE4 + q).a * x[q];
        }
    }
    return acc;
}

// The lanes' sums of window k as rbf.wgsl's row sums.
fn gathered(net: Net, k: u32) -> RowSums {
    var acc = RowSums();
    // Bound: WIN units along the last dimension.
    for (var i = 0u; i < WIN; i++) {
        // Bound: net.outs <= 4 outputs (a constant once inlined).
        for (var j = 0u; j < net.outs; j++) {
            acc[i][j] = sums[k][i * net.outs + j];
        }
    }
    return acc;
}

// eval2 of rbf.wgsl over the cache's windows at `slot` and slot + 1; the read-outs are the lead's.
fn co_eval2(net: Net, slot: u32) -> vec4<f32> {
    workgroupBarrier();
    if lane < WIN * net.outs {
        let e0 = element(win2[slot].d[1].start, net.outs);
        let e1 = element(win2[slot + 1u].d[1].start, net.outs);
        sums[0][e0] = rows2_sum(net, win2[slot], e0);
        sums[1][e1] = rows2_sum(net, win2[slot + 1u], e1);
    }
    workgroupBarrier();
    var out = vec4<f32>(0.0);
    if lane == 0u {
        out = eval_bias(net);
        eval_last(net, win2[slot].d[1].f, gathered(net, 0u), &out);
        eval_last(net, win2[slot + 1u].d[1].f, gathered(net, 1u), &out);
    }
    return out;
}

// eval4 of rbf.wgsl over the cache's 4-D window at `slot`; the read-outs are the lead's.
fn co_eval4(net: Net, slot: u32) -> vec4<f32> {
    workgroupBarrier();
    if lane < WIN * net.outs {
        let e = element(win4[slot].d[3].start, net.outs);
        sums[0][e] = rows4_sum(net, win4[slot], e);
    }
    workgroupBarrier();
    var out = vec4<f32>(0.0);
    if lane == 0u {
        out = eval_bias(net);
        eval_last(net, win4[slot].d[3].f, gathered(net, 0u), &out);
    }
    return out;
}

// learn2 of rbf.wgsl with `coefficients`: a lane loads its element of a batch of rows (both
// windows here, a plane in co_learn4), then adds `a c_j f_i` to each and stores it (one wait
// for memory per batch, where one row at a time each load waits for the store before it);
// the lead updates the biases. No two rows of a batch share a weight, so every weight still
// gets its one `+ a * cf`.
fn co_learn2(net: Net, slot: u32) {
    workgroupBarrier();
    if lane < WIN * net.outs {
        let c = coefficients[lane % net.outs];
        var x: array<f32, 2 * ROWS2>;
        // Bound: the 2 windows of a 2-D network.
        for (var k = 0u; k < 2u; k++) {
            let e = element(win2[slot + k].d[1].start, net.outs);
            // Bound: ROWS2 = WIN rows of a 2-D window.
            for (var r = 0u; r < ROWS2; r++) {
                x[k * ROWS2 + r] = weights[net.off + row2(win2[slot + k], r).u * net.outs + e];
            }
        }
        // Bound: the 2 windows of a 2-D network.
        for (var k = 0u; k < 2u; k++) {
            let w = win2[slot + k];
            let e = element(w.d[1].start, net.outs);
            let cf = c * win2[slot + k].d[1].f[e / net.outs];
            // Bound: ROWS2 = WIN rows of a 2-D window.
            for (var r = 0u; r < ROWS2; r++) {
                let row = row2(w, r);
                weights[net.off + row.u * net.outs + e] = x[k * ROWS2 + r] + row.a * cf;
            }
        }
    }
    if lane == 0u {
        learn_bias(net, coefficients);
    }
    workgroupBarrier();
}

fn co_learn4(net: Net, slot: u32) {
    workgroupBarrier();
    if lane < WIN * net.outs {
        let w = win4[slot];
        let e = element(w.d[3].start, net.outs);
        let cf = coefficients[lane % net.outs] * win4[slot].d[3].f[e / net.outs];
        // Bound: WIN planes of a 4-D window.
        for (var b = 0u; b < WIN; b++) {
            var x: array<f32, PLANE4>;
            // Bound: PLANE4 = WIN^2 rows of a plane.
            for (var q = 0u; q < PLANE4; q++) {
                x[q] = weights[net.off + row4(w, b * PLANE4 + q).u * net.outs + e];
            }
            // Bound: PLANE4 = WIN^2 rows of a plane.
            for (var q = 0u; q < PLANE4; q++) {
                let row = row4(w, b * PLANE4 + q);
                weights[net.off + row.u * net.outs + e] = x[q] + row.a * cf;
            }
        }
    }
    if lane == 0u {
        learn_bias(net, coefficients);
    }
    workgroupBarrier();
}

// --- step.wgsl's hooks ---

fn lead() -> bool {
    return lane == 0u;
}

fn everyone(f: u32) -> u32 {
    if lane == 0u {
        flags = f;
    }
    return workgroupUniformLoad(&flags);
}

// The lanes code the windows of s_t (the eye's and the arm's 8 dims, one a lane), then
// evaluate.
fn eval_controllers() {
    if lane < 8u {
        code_dim(lane, gen);
    }
    let eo = co_eval2(eye_net(), gen * SLOTS2);
    if lane == 0u {
        kept.eo = eo;
    }
    let ao = co_eval4(arm_net(), gen);
    if lane == 0u {
        kept.ao = ao;
    }
}

fn learn_controllers() {
    let prev = gen ^ 1u;
    if lane == 0u {
        coefficients = kept.ce;
    }
    co_learn2(eye_net(), prev * SLOTS2);
    if lane == 0u {
        coefficients = kept.ca;
    }
    co_learn4(arm_net(), prev);
}

// The predictors' 4 N_PRED dims, one a lane.
fn code_predictors() {
    workgroupBarrier();
    if lane < 4u * N_PRED {
        code_dim(8u + lane, gen);
    }
}

fn eval_predictor(k: u32) {
    let z = co_eval2(pred_net(k), gen * SLOTS2 + 2u + 2u * k).x;
    if lane == 0u {
        kept.z = z;
    }
}

fn learn_predictor(k: u32) {
    if lane == 0u {
        coefficients = vec4<f32>(kept.c, 0.0, 0.0, 0.0);
    }
    co_learn2(pred_net(k), (gen ^ 1u) * SLOTS2 + 2u + 2u * k);
}

// The cache's generation of s_{t-1} (`then`) or of s_t.
fn generation(then: bool) -> u32 {
    return select(gen, gen ^ 1u, then);
}

fn eye_windows_at(then: bool) -> array<Window2, 2> {
    let at = generation(then) * SLOTS2;
    return array<Window2, 2>(win2[at], win2[at + 1u]);
}

fn arm_window_at(then: bool) -> Window4 {
    return win4[generation(then)];
}

fn pred_windows_at(k: u32, then: bool) -> array<Window2, 2> {
    let at = generation(then) * SLOTS2 + 2u + 2u * k;
    return array<Window2, 2>(win2[at], win2[at + 1u]);
}

// The loop of step.rs's run_block for the workgroup's world, at most `chunk.steps` steps.
@compute @workgroup_size(WORLD_LANES)
fn run_steps(@builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) n: vec3<u32>, @builtin(local_invocation_index) l: u32) {
    lane = l;
    let i = group_index(wg, n);
    if i >= chunk.worlds {
        return;
    }
    world = chunk.first_world + i;
    if lane == 0u {
        s = states[world];
        m = metrics[world];
        base = i * WEIGHTS_PER_WORLD;
        gen = 0u;
        // The inputs of s_{t-1}, which the last dispatch stored, for the lanes to code
        // (unused where the world has no previous step).
        kept.eye_in = s.eye_in;
        kept.arm_in = s.arm_in;
        kept.touch = s.touch_in;
        // Bound: N_PRED predictors.
        for (var k = 0u; k < N_PRED; k++) {
            kept.pin[k] = pin_of(k);
        }
        flags = select(0u, GO_DONE, s.block_done == 1u);
    }
    if (workgroupUniformLoad(&flags) & GO_DONE) != 0u {
        return;
    }
    if lane < CODED_DIMS {
        code_dim(lane, 1u);
    }
    workgroupBarrier();
    // Bound: the uniform chunk.steps (steps_per_dispatch).
    for (var k = 0u; k < chunk.steps; k++) {
        step();
        if lane == 0u {
            // The windows of s_t are those of s_{t-1} at the next step.
            gen ^= 1u;
            flags = select(0u, GO_DONE, s.block_done == 1u);
        }
        if (workgroupUniformLoad(&flags) & GO_DONE) != 0u {
            break;
        }
    }
    if lane == 0u {
        states[world] = s;
        m.term_pay = metrics[world].term_pay; // (reinforcement.wgsl, add_term_pay)
        metrics[world] = m;
        if s.block_done == 0u {
            atomicAdd(&running, 1u);
        }
        check_loops();
    }
}
