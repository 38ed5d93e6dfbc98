// workgroup.wgsl: the cooperative kernel, one workgroup of WORLD_LANES lanes per world.
//
// The world (`s`, `m`, `base`, `kept`) lives in workgroup memory, its parameters in `params`. The lead lane (0) runs
// the scalar parts of step.wgsl's step (sensing, reinforcement, random draws, actors, the
// world's update); all lanes share the rows of each window in the passes: lane e takes one
// element of every row (`element`), so neighbouring lanes read neighbouring addresses, and
// sums it over the rows in the order of rbf.wgsl's loop; lane j then adds the lanes' sums of
// output j in rbf.wgsl's order (`eval_last`, here `add_last`), for the lead. Every weight and
// every read-out gets the operations of the invocation kernel in the same order, so no result
// depends on timing.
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
// A read-out's outputs, output j from lane j, for the lead.
var<workgroup> outputs: array<f32, 4>;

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
            win4[g].stride = STRIDE4;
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

// A window's rows written out: WIN of them a 2-D window, WIN of WIN a 4-D window's plane.
const_assert WIN == 5u;

// Where element e of a window's rows lies in `weights`: the first row's, then the step from
// one row to the next along each dimension but the last (the rows of row2 and row4, whose
// units are `base + sum_d (d.start + i_d) stride_d`, folded into one sum).
fn rows2_at(net: Net, w: Window2, e: u32) -> vec2<u32> {
    return vec2<u32>(net.off + (w.base + w.d[0].start * w.stride[0] + w.d[1].start) * net.outs + e, w.stride[0] * net.outs);
}

// The only 4-D window is the arm's, on its grid: strides known to the driver, which folds the
// rows' offsets into its loads.
const STRIDE4: vec4<u32> = vec4<u32>(ARM_GRID * ARM_GRID * ARM_GRID, ARM_GRID * ARM_GRID, ARM_GRID, 1u);

fn rows4_at(net: Net, w: Window4, e: u32) -> vec4<u32> {
    let s = STRIDE4;
    let u = w.base + w.d[0].start * s[0] + w.d[1].start * s[1] + w.d[2].start * s[2] + w.d[3].start;
    return vec4<u32>(net.off + u * net.outs + e, s[0] * net.outs, s[1] * net.outs, s[2] * net.outs);
}

// Element e of a 2-D window's WIN rows (rows2_at's), loaded together.
fn load_rows2(at: vec2<u32>) -> array<f32, ROWS2> {
    let s = at.y;
    return array<f32, ROWS2>(weights[at.x], weights[at.x + s], weights[at.x + 2u * s], weights[at.x + 3u * s], weights[at.x + 4u * s]);
}

// Element e of a 4-D window's plane of rows, from `at` (rows4_at's steps in `s`, the last
// dimension's multiples in `o`), loaded before the first is used, so the loads are in flight
// together.
alias Plane4 = array<array<f32, WIN>, WIN>;

fn load_plane4(x: ptr<function, Plane4>, at: u32, s: u32, o: vec4<u32>) {
    // Bound: WIN rows of a plane's lines.
    for (var i = 0u; i < WIN; i++) {
        let r = at + i * s;
        (*x)[i] = array<f32, WIN>(weights[r], weights[r + o.x], weights[r + o.y], weights[r + o.z], weights[r + o.w]);
    }
}

// Element e of every row of a window, weighted by the row's activation, summed in row order:
// each row's activation multiplied as row2 and row4 multiply it.
fn rows2_sum(net: Net, w: Window2, e: u32) -> f32 {
    let x = load_rows2(rows2_at(net, w, e));
    let a = w.d[0].f;
    return 0.0 + a[0] * x[0] + a[1] * x[1] + a[2] * x[2] + a[3] * x[3] + a[4] * x[4];
}

fn rows4_sum(net: Net, w: Window4, e: u32) -> f32 {
    let at = rows4_at(net, w, e);
    let o = vec4<u32>(1u, 2u, 3u, 4u) * at.w;
    let f = w.d[2].f;
    var acc = 0.0;
    var x: Plane4;
    // From the first dimension's start, a bound the driver cannot unroll, so each plane's
    // rows are scheduled on their own (docs/gpu.md).
    // Bound: WIN planes of a 4-D window.
    for (var i0 = w.d[0].start; i0 < w.d[0].start + WIN; i0++) {
        let b = i0 - w.d[0].start;
        load_plane4(&x, at.x + b * at.y, at.z, o);
        let a0 = w.d[0].f[b];
        // Bound: WIN lines of a plane.
        for (var i = 0u; i < WIN; i++) {
            let a = a0 * w.d[1].f[i];
            let y = x[i];
            acc = acc + a * f[0] * y[0] + a * f[1] * y[1] + a * f[2] * y[2] + a * f[3] * y[3] + a * f[4] * y[4];
        }
    }
    return acc;
}

// Output `lane` of a read-out, from every lane below net.outs: its bias plus window k's
// lanes' sums times the last dimension's factors `f`, added in eval_last's order.
fn add_last(net: Net, k: u32, f: array<f32, WIN>, o: f32) -> f32 {
    let s = net.outs;
    let j = lane;
    return o + f[0] * sums[k][j] + f[1] * sums[k][s + j] + f[2] * sums[k][2u * s + j] + f[3] * sums[k][3u * s + j] + f[4] * sums[k][4u * s + j];
}

fn bias_of(net: Net) -> f32 {
    return weights[net.off + net.units * net.outs + lane];
}

// The lanes' outputs as the lead's read-outs (eval_bias and eval_last of rbf.wgsl: the same
// sums, each output on its own lane).
fn read_outs(net: Net) -> vec4<f32> {
    workgroupBarrier();
    var out = vec4<f32>(0.0);
    if lane == 0u {
        // Bound: net.outs <= 4 outputs (a constant once inlined).
        for (var j = 0u; j < net.outs; j++) {
            out[j] = outputs[j];
        }
    }
    return out;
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
    if lane < net.outs {
        outputs[lane] = add_last(net, 1u, win2[slot + 1u].d[1].f, add_last(net, 0u, win2[slot].d[1].f, bias_of(net)));
    }
    return read_outs(net);
}

// eval4 of rbf.wgsl over the cache's 4-D window at `slot`; the read-outs are the lead's.
fn co_eval4(net: Net, slot: u32) -> vec4<f32> {
    workgroupBarrier();
    if lane < WIN * net.outs {
        let e = element(win4[slot].d[3].start, net.outs);
        sums[0][e] = rows4_sum(net, win4[slot], e);
    }
    workgroupBarrier();
    if lane < net.outs {
        outputs[lane] = add_last(net, 0u, win4[slot].d[3].f, bias_of(net));
    }
    return read_outs(net);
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
        let w0 = win2[slot];
        let w1 = win2[slot + 1u];
        let e0 = element(w0.d[1].start, net.outs);
        let e1 = element(w1.d[1].start, net.outs);
        let at0 = rows2_at(net, w0, e0);
        let at1 = rows2_at(net, w1, e1);
        let x0 = load_rows2(at0);
        let x1 = load_rows2(at1);
        learn_rows2(at0, x0, w0.d[0].f, c * w0.d[1].f[e0 / net.outs]);
        learn_rows2(at1, x1, w1.d[0].f, c * w1.d[1].f[e1 / net.outs]);
    }
    if lane == 0u {
        learn_bias(net, coefficients);
    }
    workgroupBarrier();
}

// Stores element e of a 2-D window's rows (`x`, loaded from `at`) plus `a_r cf`.
fn learn_rows2(at: vec2<u32>, x: array<f32, ROWS2>, a: array<f32, WIN>, cf: f32) {
    let s = at.y;
    weights[at.x] = x[0] + a[0] * cf;
    weights[at.x + s] = x[1] + a[1] * cf;
    weights[at.x + 2u * s] = x[2] + a[2] * cf;
    weights[at.x + 3u * s] = x[3] + a[3] * cf;
    weights[at.x + 4u * s] = x[4] + a[4] * cf;
}

fn co_learn4(net: Net, slot: u32) {
    workgroupBarrier();
    if lane < WIN * net.outs {
        let w = win4[slot];
        let e = element(w.d[3].start, net.outs);
        let cf = coefficients[lane % net.outs] * w.d[3].f[e / net.outs];
        let at = rows4_at(net, w, e);
        let o = vec4<u32>(1u, 2u, 3u, 4u) * at.w;
        let f = w.d[2].f;
        var x: Plane4;
        // From the first dimension's start, a bound the driver cannot unroll, so each plane's
        // rows are scheduled on their own (docs/gpu.md).
        // Bound: WIN planes of a 4-D window.
        for (var i0 = w.d[0].start; i0 < w.d[0].start + WIN; i0++) {
            let b = i0 - w.d[0].start;
            let p = at.x + b * at.y;
            load_plane4(&x, p, at.z, o);
            let a0 = w.d[0].f[b];
            // Bound: WIN lines of a plane.
            for (var i = 0u; i < WIN; i++) {
                let a = a0 * w.d[1].f[i];
                let r = p + i * at.z;
                let y = x[i];
                weights[r] = y[0] + a * f[0] * cf;
                weights[r + o.x] = y[1] + a * f[1] * cf;
                weights[r + o.y] = y[2] + a * f[2] * cf;
                weights[r + o.z] = y[3] + a * f[3] * cf;
                weights[r + o.w] = y[4] + a * f[4] * cf;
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
