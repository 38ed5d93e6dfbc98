// workgroup.wgsl: the cooperative kernel, one workgroup of WORLD_LANES lanes per world.
//
// The world (`p`, `s`, `m`, `base`) lives in workgroup memory. The lead lane (0) runs the
// scalar parts of step.wgsl's step (sensing, reinforcement, random draws, actors, the world's
// update) and hands the lanes each window and coefficient through `handoff`; all lanes share
// the rows of each window in `eval` and `learn`: lane e takes element e of every row (unit
// e / outs, output e % outs), so neighbouring lanes read neighbouring addresses, and sums it
// over the rows in the order of rbf.wgsl's loop; the lead then adds the lanes' sums in
// rbf.wgsl's order (`eval_last`). Every weight and every read-out gets the operations of the
// invocation kernel in the same order, so no result depends on timing.
//
// Over 450 lines: the kernel in every form of the variant ladder (GpuVariant), each switched
// by a constant so that one GPU run times each change against its old form; `co_step` and
// `co_step_lean` are the step before and after the register diet.

var<workgroup> p: Params;
var<workgroup> s: WorldState;
var<workgroup> m: BlockMetrics;
var<workgroup> base: u32;

// What the lead lane hands every lane: the windows and coefficients of the next eval or learn.
struct Handoff {
    w2: array<Window2, 2>,
    w4: Window4,
    c: vec4<f32>,
}

var<workgroup> handoff: Handoff;

// With CACHED_DIMS (GpuVariant::CachedDims) the windows live in a cache instead, coded by the
// lanes (lane l codes `dim` l of the CODED_DIMS a step codes, `code_dim`): generation `gen`
// holds those of s_t, gen ^ 1 those of s_{t-1}, which the CPU keeps and the other variants
// recompute from the inputs stored in WorldState. `SLOTS2` 2-D windows per generation (the
// eye's at 0 and 1, predictor k's at 2 + 2k and 3 + 2k) and one 4-D window (the arm's). The
// cache lasts a dispatch: its first step finds those of s_{t-1} coded from the stored inputs.
const SLOTS2: u32 = 2u + 2u * N_PRED;
const CODED_DIMS: u32 = 4u + 4u + 4u * N_PRED;
var<workgroup> win2: array<Window2, 2u * SLOTS2>;
var<workgroup> win4: array<Window4, 2>;
var<workgroup> gen: u32;

// With LEAN_LANES (GpuVariant::LeanLanes) what the lead keeps across a step's barriers lives
// here, in workgroup memory, instead of in co_step's variables (the registers of every lane):
// the step's senses and sensors, R_t, whether it learns, the read-outs at s_t, the
// controllers' coefficients at s_{t-1} and the action. The inputs and the windows are in `s`
// and the cache already (CACHED_DIMS).
struct Kept {
    sen: Senses,
    act: array<bool, 3>,
    r: f32,
    learning: bool,
    eo: vec4<f32>,
    ao: vec4<f32>,
    ce: vec4<f32>,
    ca: vec4<f32>,
    a: Action,
}

var<workgroup> kept: Kept;
// GO_* bits the lead sets for the whole workgroup, read with workgroupUniformLoad.
var<workgroup> flags: u32;
// Each lane's sum over a window's rows (two windows for a 2-D network).
var<workgroup> sums: array<array<f32, WORLD_LANES>, 2>;

const GO_TERMINAL: u32 = 1u;
const GO_LEARN: u32 = 2u;
const GO_UPDATE: u32 = 4u;
const GO_DONE: u32 = 8u;

// Dim l of the CODED_DIMS of a step's windows (the eye's 4, the arm's 4, each predictor's 4)
// from the inputs in `s` (eye_in, arm_in, touch_in, pred_in), into generation g of the cache,
// as agent.wgsl's eye_windows, arm_window and pred_windows code them; the lane of a window's
// first dim writes its base and strides too.
fn code_dim(l: u32, g: u32) {
    let r = 0.5 * p.world.retina;
    if l < 4u {
        let n = EYE_GRID;
        let half = n * n;
        let at = g * SLOTS2 + l / 2u;
        win2[at].d[l % 2u] = dim(s.eye_in[l], -r, r, n);
        if l % 2u == 0u {
            win2[at].base = l / 2u * 2u * half + s.touch_in * half;
            win2[at].stride = vec2<u32>(n, 1u);
        }
    } else if l < 8u {
        let n = ARM_GRID;
        let i = l - 4u;
        var lo = -r;
        var hi = r;
        if i < 2u {
            lo = p.world.joint_min;
            hi = p.world.joint_max;
        }
        win4[g].d[i] = dim(s.arm_in[i], lo, hi, n);
        if i == 0u {
            win4[g].base = s.touch_in * n * n * n * n;
            win4[g].stride = vec4<u32>(n * n * n, n * n, n, 1u);
        }
    } else if l < CODED_DIMS {
        let n = PRED_GRID;
        let m = p.agent.displacement_range;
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
        win2[at].d[i % 2u] = dim(s.pred_in[q], lo, hi, n);
        if i % 2u == 0u {
            win2[at].base = i / 2u * n * n;
            win2[at].stride = vec2<u32>(n, 1u);
        }
    }
}

// Window k of the 2-D pair an eval or learn runs over: the handoff's, or with CACHED_DIMS the
// cache's at `at` (and at + 1).
fn hand2(at: u32, k: u32) -> Window2 {
    if CACHED_DIMS {
        return win2[at + k];
    }
    return handoff.w2[k];
}

fn hand4(at: u32) -> Window4 {
    if CACHED_DIMS {
        return win4[at];
    }
    return handoff.w4;
}

// The lead's writes to workgroup memory and every lane's weight updates, visible to all lanes.
// With OWNED_WEIGHTS (GpuVariant::OwnedWeights) each weight is read and written by one lane
// alone (`element`), so no lane reads another's global writes and no device-scope fence is
// needed: the workgroup barrier orders the workgroup memory.
fn sync() {
    if !OWNED_WEIGHTS {
        storageBarrier();
    }
    workgroupBarrier();
}

// The element of each row of a window (last dimension from `start`) that lane `lane` takes:
// element `lane`; with OWNED_WEIGHTS the unit whose last coordinate is `lane / outs` mod WIN
// (a window's WIN consecutive coordinates have each residue once), so a weight always has the
// same lane, whatever the window. A lane still takes one position of every row of a window,
// so its sum over the rows is the same sum, in the same order.
fn element(lane: u32, start: u32, outs: u32) -> u32 {
    if !OWNED_WEIGHTS {
        return lane;
    }
    return (lane / outs + WIN - start % WIN) % WIN * outs + lane % outs;
}

// Rows of a 4-D window per batch of ROW_BATCHES: a plane (i0 fixed) of WIN x WIN rows.
const PLANE4: u32 = WIN * WIN;

// Element e of every row of a window, weighted by the row's activation, summed in row order.
// With ROW_BATCHES (GpuVariant::BatchedRows) a batch of rows is loaded before the first is
// used, so the loads are in flight together; the same sums in the same order.
fn rows2_sum(net: Net, w: Window2, e: u32) -> f32 {
    var acc = 0.0;
    if ROW_BATCHES {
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
    // Bound: ROWS2 = WIN rows of a 2-D window.
    for (var r = 0u; r < ROWS2; r++) {
        let row = row2(w, r);
        acc += row.a * weights[net.off + row.u * net.outs + e];
    }
    return acc;
}

fn rows4_sum(net: Net, w: Window4, e: u32) -> f32 {
    var acc = 0.0;
    if ROW_BATCHES {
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
    // Bound: ROWS4 = WIN^3 rows of a 4-D window.
    for (var r = 0u; r < ROWS4; r++) {
        let row = row4(w, r);
        acc += row.a * weights[net.off + row.u * net.outs + e];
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

// eval2 of rbf.wgsl over handoff.w2 (the cache's at `slot`); the read-outs are the lead's.
fn co_eval2(net: Net, lane: u32, slot: u32) -> vec4<f32> {
    sync();
    if lane < WIN * net.outs {
        let e0 = element(lane, hand2(slot, 0u).d[1].start, net.outs);
        let e1 = element(lane, hand2(slot, 1u).d[1].start, net.outs);
        sums[0][e0] = rows2_sum(net, hand2(slot, 0u), e0);
        sums[1][e1] = rows2_sum(net, hand2(slot, 1u), e1);
    }
    workgroupBarrier();
    var out = vec4<f32>(0.0);
    if lane == 0u {
        out = eval_bias(net);
        eval_last(net, hand2(slot, 0u).d[1].f, gathered(net, 0u), &out);
        eval_last(net, hand2(slot, 1u).d[1].f, gathered(net, 1u), &out);
    }
    return out;
}

// eval4 of rbf.wgsl over handoff.w4 (the cache's at `slot`); the read-outs are the lead's.
fn co_eval4(net: Net, lane: u32, slot: u32) -> vec4<f32> {
    sync();
    if lane < WIN * net.outs {
        let e = element(lane, hand4(slot).d[3].start, net.outs);
        sums[0][e] = rows4_sum(net, hand4(slot), e);
    }
    workgroupBarrier();
    var out = vec4<f32>(0.0);
    if lane == 0u {
        out = eval_bias(net);
        eval_last(net, hand4(slot).d[3].f, gathered(net, 0u), &out);
    }
    return out;
}

// learn2 of rbf.wgsl with handoff.w2 and handoff.c: lane e adds `a c_j f_i` to element e of
// every row (learn_factors' product), the lead updates the biases. One row at a time, each
// load waits for the store before it (the compiler cannot tell that the addresses differ);
// with ROW_BATCHES a lane loads its element of a batch of rows (both windows here, a plane in
// co_learn4), then adds and stores each: one wait for memory per batch. No two rows of a
// batch share a weight, so every weight still gets its one `+ a * cf`.
fn co_learn2(net: Net, lane: u32, slot: u32) {
    sync();
    if ROW_BATCHES && lane < WIN * net.outs {
        let c = handoff.c[lane % net.outs];
        var x: array<f32, 2 * ROWS2>;
        // Bound: the 2 windows of a 2-D network.
        for (var k = 0u; k < 2u; k++) {
            let e = element(lane, hand2(slot, k).d[1].start, net.outs);
            // Bound: ROWS2 = WIN rows of a 2-D window.
            for (var r = 0u; r < ROWS2; r++) {
                x[k * ROWS2 + r] = weights[net.off + row2(hand2(slot, k), r).u * net.outs + e];
            }
        }
        // Bound: the 2 windows of a 2-D network.
        for (var k = 0u; k < 2u; k++) {
            let w = hand2(slot, k);
            let e = element(lane, w.d[1].start, net.outs);
            let cf = c * hand2(slot, k).d[1].f[e / net.outs];
            // Bound: ROWS2 = WIN rows of a 2-D window.
            for (var r = 0u; r < ROWS2; r++) {
                let row = row2(w, r);
                weights[net.off + row.u * net.outs + e] = x[k * ROWS2 + r] + row.a * cf;
            }
        }
    } else if lane < WIN * net.outs {
        let c = handoff.c[lane % net.outs];
        // Bound: the 2 windows of a 2-D network.
        for (var k = 0u; k < 2u; k++) {
            let w = hand2(slot, k);
            let cf = c * hand2(slot, k).d[1].f[lane / net.outs];
            // Bound: ROWS2 = WIN rows of a 2-D window.
            for (var r = 0u; r < ROWS2; r++) {
                let row = row2(w, r);
                let at = net.off + row.u * net.outs + lane;
                weights[at] += row.a * cf;
            }
        }
    }
    if lane == 0u {
        learn_bias(net, handoff.c);
    }
    workgroupBarrier();
}

fn co_learn4(net: Net, lane: u32, slot: u32) {
    sync();
    if ROW_BATCHES && lane < WIN * net.outs {
        let w = hand4(slot);
        let e = element(lane, w.d[3].start, net.outs);
        let cf = handoff.c[lane % net.outs] * hand4(slot).d[3].f[e / net.outs];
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
    } else if lane < WIN * net.outs {
        let w = hand4(slot);
        let cf = handoff.c[lane % net.outs] * hand4(slot).d[3].f[lane / net.outs];
        // Bound: ROWS4 = WIN^3 rows of a 4-D window.
        for (var r = 0u; r < ROWS4; r++) {
            let row = row4(w, r);
            let at = net.off + row.u * net.outs + lane;
            weights[at] += row.a * cf;
        }
    }
    if lane == 0u {
        learn_bias(net, handoff.c);
    }
    workgroupBarrier();
}

// learn_controllers of step.wgsl, cooperatively, at the windows of s_{t-1} (with CACHED_DIMS
// the cache's generation gen ^ 1); the result is the lead's.
fn co_learn_controllers(lane: u32, delta: vec2<f32>) -> Learned {
    let prev = gen ^ 1u;
    var l: Learned;
    if lane == 0u {
        if CACHED_DIMS {
            let at = prev * SLOTS2;
            l = controller_update_at(delta, array<Window2, 2>(win2[at], win2[at + 1u]), win4[prev]);
        } else {
            l = controller_update(delta);
            handoff.w2 = l.pe;
        }
        handoff.c = l.ce;
    }
    co_learn2(eye_net(), lane, prev * SLOTS2);
    if lane == 0u {
        if !CACHED_DIMS {
            handoff.w4 = l.pa;
        }
        handoff.c = l.ca;
    }
    co_learn4(arm_net(), lane, prev);
    return l;
}

// learn_predictor of step.wgsl, cooperatively; the result is the lead's.
fn co_learn_predictor(lane: u32, k: u32, delta: f32) -> PredLearned {
    let at = (gen ^ 1u) * SLOTS2 + 2u + 2u * k;
    var l: PredLearned;
    if lane == 0u {
        if CACHED_DIMS {
            l = PredLearned(p.learning.eta_p * delta, array<Window2, 2>(win2[at], win2[at + 1u]));
        } else {
            l = predictor_update(k, delta);
            handoff.w2 = l.prev;
        }
        handoff.c = vec4<f32>(l.c, 0.0, 0.0, 0.0);
    }
    co_learn2(pred_net(k), lane, at);
    return l;
}

// The predictors' inputs into `s` (as `finish` stores them), for the lanes to code.
fn store_pred_in(pin: array<array<f32, 4>, N_PRED>) {
    var q = pin;
    // Bound: N_PRED predictors.
    for (var k = 0u; k < N_PRED; k++) {
        // Bound: 4 inputs of a predictor.
        for (var i = 0u; i < 4u; i++) {
            s.pred_in[4u * k + i] = q[k][i];
        }
    }
}

// step.wgsl's step, its scalar parts on the lead lane, its networks on every lane. Every
// value below is the lead's; the other lanes only take part in the co_ calls.
fn co_step(lane: u32) {
    let lead = lane == 0u;
    let wp = p.world;
    let lp = p.learning;
    var learning = false;
    var sen: Senses;
    var act = array<bool, 3>();
    var r = 0.0;
    if lead {
        learning = s.phase == PHASE_TRAIN;
        let now = sense_step(learning);
        sen = now.sen;
        act = now.act;
        r = now.r;
        flags = select(0u, GO_TERMINAL, s.has_prev == 1u && s.event != EVENT_NONE) | select(0u, GO_LEARN, learning);
    }
    var go = workgroupUniformLoad(&flags);

    if (go & GO_TERMINAL) != 0u {
        if (go & GO_LEARN) != 0u {
            // Terminal: V and O after the trial's end are 0.
            var delta = vec2<f32>(0.0);
            if lead {
                delta = vec2<f32>(r - s.value[0], r - s.value[1]);
            }
            co_learn_controllers(lane, delta);
            // Bound: N_PRED predictors.
            for (var k = 0u; k < N_PRED; k++) {
                var dp = 0.0;
                if lead {
                    dp = f32(act[k]) - s.pred[k];
                }
                co_learn_predictor(lane, k, dp);
            }
        }
        if lead {
            end_trial();
            if s.block_done == 0u {
                sen = observe();
                // The new trial may be of the other phase (the first test trial of a block).
                learning = s.phase == PHASE_TRAIN;
            }
            flags = select(0u, GO_DONE, s.block_done == 1u);
        }
        if (workgroupUniformLoad(&flags) & GO_DONE) != 0u {
            return;
        }
    }

    // Controllers at s_t: critics' values, actors' outputs.
    var touch = 0u;
    var eye_in = array<f32, 4>();
    var arm_in = array<f32, 4>();
    var ew: array<Window2, 2>;
    var aw: Window4;
    if lead {
        touch = u32(sen.touch);
        eye_in = eye_inputs(sen);
        arm_in = array<f32, 4>(s.joints[0], s.joints[1], sen.hand_rel.x, sen.hand_rel.y);
        if CACHED_DIMS {
            // The lanes code the windows from the inputs (`finish` stores them again).
            s.eye_in = eye_in;
            s.arm_in = arm_in;
            s.touch_in = touch;
        } else {
            ew = eye_windows(eye_in, touch);
            aw = arm_window(arm_in, touch);
            handoff.w2 = ew;
            handoff.w4 = aw;
        }
        flags = select(0u, GO_UPDATE, s.has_prev == 1u && learning);
    }
    go = workgroupUniformLoad(&flags);
    let now = gen;
    if CACHED_DIMS && lane < 8u {
        code_dim(lane, now);
    }
    var eo = co_eval2(eye_net(), lane, now * SLOTS2);
    var ao = co_eval4(arm_net(), lane, now);
    if (go & GO_UPDATE) != 0u {
        var delta = vec2<f32>(0.0);
        if lead {
            delta = vec2<f32>(r + lp.gamma_eye * eo[2] - s.value[0], r + lp.gamma_arm * ao[3] - s.value[1]);
        }
        let l = co_learn_controllers(lane, delta);
        if lead {
            if CACHED_DIMS {
                ew = array<Window2, 2>(win2[now * SLOTS2], win2[now * SLOTS2 + 1u]);
                aw = win4[now];
            }
            correct(l, ew, aw, &eo, &ao);
        }
    }

    // Actors choose a_t; predictors predict the sensors after it.
    var a: Action;
    var pin: array<array<f32, 4>, N_PRED>;
    if lead {
        s.value = array<f32, 2>(eo[2], ao[3]);
        a = choose(sen, eo, ao, learning);
        pin = predictor_inputs(sen, vec2_of(s.food), a.motion);
        if CACHED_DIMS {
            store_pred_in(pin);
        }
    }
    if CACHED_DIMS {
        // The predictors' 4 N_PRED dims, one a lane.
        workgroupBarrier();
        if lane < 4u * N_PRED {
            code_dim(8u + lane, now);
        }
    }
    // Bound: N_PRED predictors.
    for (var k = 0u; k < N_PRED; k++) {
        let at = now * SLOTS2 + 2u + 2u * k;
        var pw: array<Window2, 2>;
        if !CACHED_DIMS {
            if lead {
                pw = pred_windows(pin[k]);
                handoff.w2 = pw;
            }
        }
        var z = co_eval2(pred_net(k), lane, at).x;
        if (go & GO_UPDATE) != 0u {
            var dp = 0.0;
            if lead {
                dp = f32(act[k]) + lp.gamma_p * sigmoid(z) - s.pred[k];
            }
            let l = co_learn_predictor(lane, k, dp);
            if lead {
                if CACHED_DIMS {
                    pw = array<Window2, 2>(win2[at], win2[at + 1u]);
                }
                z += corrected(l.c * (overlap2(l.prev[0], pw[0]) + overlap2(l.prev[1], pw[1]) + 1.0));
            }
        }
        if lead {
            s.pred[k] = sigmoid(z);
        }
    }
    if lead {
        finish(sen, a, eye_in, arm_in, touch, pin, learning);
        // The windows of s_t are those of s_{t-1} at the next step.
        gen ^= 1u;
    }
}

// co_learn_controllers with LEAN_LANES: the coefficients go to `kept`, the windows stay in the
// cache, and nothing is returned (held across the barriers).
fn co_learn_controllers_lean(lane: u32, delta: vec2<f32>) {
    let prev = gen ^ 1u;
    if lane == 0u {
        let at = prev * SLOTS2;
        let l = controller_update_at(delta, array<Window2, 2>(win2[at], win2[at + 1u]), win4[prev]);
        kept.ce = l.ce;
        kept.ca = l.ca;
        handoff.c = l.ce;
    }
    co_learn2(eye_net(), lane, prev * SLOTS2);
    if lane == 0u {
        handoff.c = kept.ca;
    }
    co_learn4(arm_net(), lane, prev);
}

// co_learn_predictor with LEAN_LANES: its coefficient stays in handoff.c[0] for the lead.
fn co_learn_predictor_lean(lane: u32, k: u32, delta: f32) {
    if lane == 0u {
        handoff.c = vec4<f32>(p.learning.eta_p * delta, 0.0, 0.0, 0.0);
    }
    co_learn2(pred_net(k), lane, (gen ^ 1u) * SLOTS2 + 2u + 2u * k);
}

// step.wgsl's correct of the kept read-outs, from the kept coefficients and the cache's windows.
fn correct_kept() {
    let now = gen * SLOTS2;
    let prev = (gen ^ 1u) * SLOTS2;
    let l = Learned(kept.ce, kept.ca, array<Window2, 2>(win2[prev], win2[prev + 1u]), win4[gen ^ 1u]);
    var eo = kept.eo;
    var ao = kept.ao;
    correct(l, array<Window2, 2>(win2[now], win2[now + 1u]), win4[gen], &eo, &ao);
    kept.eo = eo;
    kept.ao = ao;
}

// The predictors' inputs as `finish` takes them, from `s` (store_pred_in).
fn stored_pin() -> array<array<f32, 4>, N_PRED> {
    var q: array<array<f32, 4>, N_PRED>;
    // Bound: N_PRED predictors.
    for (var k = 0u; k < N_PRED; k++) {
        q[k] = pin_of(k);
    }
    return q;
}

// co_step with LEAN_LANES (and CACHED_DIMS): the same operations in the same order, what the
// lead keeps across the barriers in `kept`, `s` and the cache, so that every lane's registers
// hold little more than its own share of the rows.
fn co_step_lean(lane: u32) {
    let lead = lane == 0u;
    if lead {
        kept.learning = s.phase == PHASE_TRAIN;
        let now = sense_step(kept.learning);
        kept.sen = now.sen;
        kept.act = now.act;
        kept.r = now.r;
        flags = select(0u, GO_TERMINAL, s.has_prev == 1u && s.event != EVENT_NONE) | select(0u, GO_LEARN, kept.learning);
    }
    var go = workgroupUniformLoad(&flags);

    if (go & GO_TERMINAL) != 0u {
        if (go & GO_LEARN) != 0u {
            // Terminal: V and O after the trial's end are 0.
            var delta = vec2<f32>(0.0);
            if lead {
                delta = vec2<f32>(kept.r - s.value[0], kept.r - s.value[1]);
            }
            co_learn_controllers_lean(lane, delta);
            // Bound: N_PRED predictors.
            for (var k = 0u; k < N_PRED; k++) {
                var dp = 0.0;
                if lead {
                    dp = f32(kept.act[k]) - s.pred[k];
                }
                co_learn_predictor_lean(lane, k, dp);
            }
        }
        if lead {
            end_trial();
            if s.block_done == 0u {
                kept.sen = observe();
                // The new trial may be of the other phase (the first test trial of a block).
                kept.learning = s.phase == PHASE_TRAIN;
            }
            flags = select(0u, GO_DONE, s.block_done == 1u);
        }
        if (workgroupUniformLoad(&flags) & GO_DONE) != 0u {
            return;
        }
    }

    // Controllers at s_t: critics' values, actors' outputs.
    if lead {
        let sen = kept.sen;
        // The lanes code the windows from the inputs (`finish` stores them again).
        s.eye_in = eye_inputs(sen);
        s.arm_in = array<f32, 4>(s.joints[0], s.joints[1], sen.hand_rel.x, sen.hand_rel.y);
        s.touch_in = u32(sen.touch);
        flags = select(0u, GO_UPDATE, s.has_prev == 1u && kept.learning);
    }
    go = workgroupUniformLoad(&flags);
    if lane < 8u {
        code_dim(lane, gen);
    }
    let eo = co_eval2(eye_net(), lane, gen * SLOTS2);
    if lead {
        kept.eo = eo;
    }
    let ao = co_eval4(arm_net(), lane, gen);
    if lead {
        kept.ao = ao;
    }
    if (go & GO_UPDATE) != 0u {
        var delta = vec2<f32>(0.0);
        if lead {
            let r = kept.r;
            delta = vec2<f32>(r + p.learning.gamma_eye * kept.eo[2] - s.value[0], r + p.learning.gamma_arm * kept.ao[3] - s.value[1]);
        }
        co_learn_controllers_lean(lane, delta);
        if lead {
            correct_kept();
        }
    }

    // Actors choose a_t; predictors predict the sensors after it.
    if lead {
        s.value = array<f32, 2>(kept.eo[2], kept.ao[3]);
        let a = choose(kept.sen, kept.eo, kept.ao, kept.learning);
        kept.a = a;
        store_pred_in(predictor_inputs(kept.sen, vec2_of(s.food), a.motion));
    }
    // The predictors' 4 N_PRED dims, one a lane.
    workgroupBarrier();
    if lane < 4u * N_PRED {
        code_dim(8u + lane, gen);
    }
    // Bound: N_PRED predictors.
    for (var k = 0u; k < N_PRED; k++) {
        let at = gen * SLOTS2 + 2u + 2u * k;
        var z = co_eval2(pred_net(k), lane, at).x;
        if (go & GO_UPDATE) != 0u {
            var dp = 0.0;
            if lead {
                dp = f32(kept.act[k]) + p.learning.gamma_p * sigmoid(z) - s.pred[k];
            }
            co_learn_predictor_lean(lane, k, dp);
            if lead {
                let prev = (gen ^ 1u) * SLOTS2 + 2u + 2u * k;
                let c = handoff.c[0];
                z += corrected(c * (overlap2(win2[prev], win2[at]) + overlap2(win2[prev + 1u], win2[at + 1u]) + 1.0));
            }
        }
        if lead {
            s.pred[k] = sigmoid(z);
        }
    }
    if lead {
        finish(kept.sen, kept.a, s.eye_in, s.arm_in, s.touch_in, stored_pin(), kept.learning);
        // The windows of s_t are those of s_{t-1} at the next step.
        gen ^= 1u;
    }
}

// The loop of step.rs's run_block for the workgroup's world, at most `chunk.steps` steps.
@compute @workgroup_size(WORLD_LANES)
fn run_steps(@builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) n: vec3<u32>, @builtin(local_invocation_index) lane: u32) {
    let i = group_index(wg, n);
    if i >= chunk.worlds {
        return;
    }
    let world = chunk.first_world + i;
    if lane == 0u {
        s = states[world];
        p = params[world];
        m = metrics[world];
        base = i * WEIGHTS_PER_WORLD;
        gen = 0u;
        flags = select(0u, GO_DONE, s.block_done == 1u);
    }
    if (workgroupUniformLoad(&flags) & GO_DONE) != 0u {
        return;
    }
    if CACHED_DIMS {
        // The windows of s_{t-1}, from the inputs the last dispatch stored (unused where the
        // world has no previous step).
        if lane < CODED_DIMS {
            code_dim(lane, 1u);
        }
        workgroupBarrier();
    }
    // Bound: the uniform chunk.steps (steps_per_dispatch).
    for (var k = 0u; k < chunk.steps; k++) {
        if LEAN_LANES {
            co_step_lean(lane);
        } else {
            co_step(lane);
        }
        if lane == 0u {
            flags = select(0u, GO_DONE, s.block_done == 1u);
        }
        if (workgroupUniformLoad(&flags) & GO_DONE) != 0u {
            break;
        }
    }
    if lane == 0u {
        states[world] = s;
        metrics[world] = m;
        if s.block_done == 0u {
            atomicAdd(&running, 1u);
        }
        check_loops();
    }
}
