// step.wgsl: one step of one world (src/model/step.rs) and the block loop of `run_block`,
// one invocation per world. Each step t: sense s_t -> R_t -> TD updates for t-1 -> actors
// choose a_t -> predictors predict for a_t -> apply a_t -> eat / fall / time-out.
//
// The host binds one chunk of worlds at a time: `params`, `states` and `metrics` hold the
// whole batch, `weights` only the chunk's worlds (a batch may need several buffers).

@group(0) @binding(0) var<storage, read> params: array<Params>;
@group(0) @binding(1) var<storage, read_write> states: array<WorldState>;
@group(0) @binding(2) var<storage, read_write> metrics: array<BlockMetrics>;
@group(0) @binding(3) var<storage, read_write> weights: array<f32>;
@group(0) @binding(4) var<uniform> spec: BlockSpec;
@group(0) @binding(5) var<uniform> chunk: DispatchSpec;
// Worlds of this submission that have not finished the block (and the LOOPS_CUT bit): the
// host's only read-back between submissions.
@group(0) @binding(6) var<storage, read_write> running: atomic<u32>;

// The invocation's world, as step.rs's arguments: parameters, state, what the block
// measured so far, and where its weights start in `weights`.
var<private> p: Params;
var<private> s: WorldState;
var<private> m: BlockMetrics;
var<private> base: u32;

// --- Nets::split ---

fn eye_net() -> Net {
    return Net(base, EYE_UNITS, EYE_OUT);
}

fn arm_net() -> Net {
    return Net(base + ARM_OFFSET, ARM_UNITS, ARM_OUT);
}

fn pred_net(k: u32) -> Net {
    return Net(base + PRED_OFFSET + k * PRED_LEN, PRED_UNITS, PRED_OUT);
}

fn eye_inputs(sen: Senses) -> array<f32, 4> {
    return array<f32, 4>(sen.food.x, sen.food.y, sen.distr.x, sen.distr.y);
}

// One step: learns from the transition into the sensed state, then acts.
fn step() {
    let wp = p.world;
    let lp = p.learning;
    var learning = s.phase == PHASE_TRAIN;
    var sen = observe();
    var act = array<bool, 3>(sen.fovea_food, sen.fovea_distr, sen.touch);
    var r = 0.0;
    if s.has_prev == 1u {
        let parts = signal(act, s.pred, learning_progress(), s.event == EVENT_EATEN, s.grasp == 1u);
        r = total(parts);
        if learning {
            track_errors(act);
        } else {
            m.r_food += parts.sensors[PRED_FOOD];
            m.r_distr += parts.sensors[PRED_DISTR];
            m.r_touch += parts.sensors[PRED_TOUCH];
        }
    }
    s.saw_food |= u32(sen.fovea_food);
    s.saw_distr |= u32(sen.fovea_distr);
    s.touched |= u32(sen.touch);

    if s.has_prev == 1u && s.event != EVENT_NONE {
        if learning {
            // Terminal: V and O after the trial's end are 0.
            learn_controllers(vec2<f32>(r - s.value[0], r - s.value[1]));
            for (var k = 0u; k < N_PRED; k++) {
                learn_predictor(k, f32(act[k]) - s.pred[k]);
            }
        }
        end_trial();
        if s.block_done == 1u {
            return;
        }
        sen = observe();
        // The new trial may be of the other phase (the first test trial of a block).
        learning = s.phase == PHASE_TRAIN;
    }

    // Controllers at s_t: critics' values, actors' outputs.
    let touch = u32(sen.touch);
    let eye_in = eye_inputs(sen);
    let arm_in = array<f32, 4>(s.joints[0], s.joints[1], sen.hand_rel.x, sen.hand_rel.y);
    let ew = eye_windows(eye_in, touch);
    let aw = arm_window(arm_in, touch);
    var eo = eval2(eye_net(), ew[0], ew[1]);
    var ao = eval4(arm_net(), aw);
    // `stored` (docs/model.md §3) keeps every read-out at s_t as evaluated before the update.
    let correct = lp.td_previous == TD_PREVIOUS_UPDATED;
    if s.has_prev == 1u && learning {
        let delta = vec2<f32>(r + lp.gamma_eye * eo[2] - s.value[0], r + lp.gamma_arm * ao[3] - s.value[1]);
        let l = learn_controllers(delta);
        if correct {
            let ke = overlap2(l.pe[0], ew[0]) + overlap2(l.pe[1], ew[1]) + 1.0;
            let ka = overlap4(l.pa, aw) + 1.0;
            for (var j = 0u; j < EYE_OUT; j++) {
                eo[j] += l.ce[j] * ke;
            }
            for (var j = 0u; j < ARM_OUT; j++) {
                ao[j] += l.ca[j] * ka;
            }
        }
    }
    s.value = array<f32, 2>(eo[2], ao[3]);

    // Actors choose a_t.
    let ap = p.agent;
    let scale = select(ap.test_noise, 1.0, learning);
    let noise = draw(p.seed, s.trial, s.step, STREAM_ACTION);
    let grasp_noise = draw(p.seed, s.trial, s.step, STREAM_GRASP).x;
    let eye_o = array<f32, 2>(sigmoid(eo[0]), sigmoid(eo[1]));
    let arm_o = array<f32, 3>(sigmoid(ao[0]), sigmoid(ao[1]), sigmoid(ao[2]));
    let eye_on = array<f32, 2>(
        clamp(eye_o[0] + scale * uniform_in(noise.x, -ap.eye_noise, ap.eye_noise), 0.0, 1.0),
        clamp(eye_o[1] + scale * uniform_in(noise.y, -ap.eye_noise, ap.eye_noise), 0.0, 1.0),
    );
    let arm_on = array<f32, 3>(
        clamp(arm_o[0] + scale * uniform_in(noise.z, -ap.arm_noise, ap.arm_noise), 0.0, 1.0),
        clamp(arm_o[1] + scale * uniform_in(noise.w, -ap.arm_noise, ap.arm_noise), 0.0, 1.0),
        arm_o[2] + scale * uniform_in(grasp_noise, -ap.grasp_noise, ap.grasp_noise),
    );
    let grasp = arm_on[2] > ap.grasp_threshold;
    let eye_move = vec2<f32>((2.0 * eye_on[0] - 1.0) * wp.eye_max_step, (2.0 * eye_on[1] - 1.0) * wp.eye_max_step);
    let joint_move = vec2<f32>((2.0 * arm_on[0] - 1.0) * wp.joint_max_step, (2.0 * arm_on[1] - 1.0) * wp.joint_max_step);
    let motion = plan(wp, sen, eye_move, joint_move);

    // Predictors predict the sensors after a_t.
    var pin = predictor_inputs(sen, vec2_of(s.food), motion);
    for (var k = 0u; k < N_PRED; k++) {
        let pw = pred_windows(pin[k]);
        var z = eval2(pred_net(k), pw[0], pw[1]).x;
        if s.has_prev == 1u && learning {
            let delta = f32(act[k]) + lp.gamma_p * sigmoid(z) - s.pred[k];
            let l = learn_predictor(k, delta);
            if correct {
                z += l.c * (overlap2(l.prev[0], pw[0]) + overlap2(l.prev[1], pw[1]) + 1.0);
            }
        }
        s.pred[k] = sigmoid(z);
    }

    // Remember what the updates at t+1 need, then act.
    s.eye_in = eye_in;
    s.arm_in = arm_in;
    s.touch_in = touch;
    for (var k = 0u; k < N_PRED; k++) {
        for (var i = 0u; i < 4u; i++) {
            s.pred_in[4u * k + i] = pin[k][i];
        }
    }
    s.eye_o = eye_o;
    s.eye_on = eye_on;
    s.arm_o = arm_o;
    s.arm_on = arm_on;
    apply(wp, sen, motion, grasp);
    s.has_prev = 1u;
    if learning {
        m.train_steps += 1u;
    } else {
        m.test_steps += 1u;
    }
}

// Inputs of the three predictors for a planned motion: (position x, displacement x,
// position y, displacement y); the touch predictor sees the hand relative to the food.
fn predictor_inputs(sen: Senses, food: vec2<f32>, motion: Motion) -> array<array<f32, 4>, N_PRED> {
    let r = 0.5 * p.world.retina;
    let d = p.agent.displacement_range;
    let hx = clamp(sen.hand.x - food.x, -r, r);
    let hy = clamp(sen.hand.y - food.y, -r, r);
    return array<array<f32, 4>, N_PRED>(
        array<f32, 4>(sen.food.x, motion.eye.x, sen.food.y, motion.eye.y),
        array<f32, 4>(sen.distr.x, motion.eye.x, sen.distr.y, motion.eye.y),
        array<f32, 4>(hx, clamp(motion.hand.x, -d, d), hy, clamp(motion.hand.y, -d, d)),
    );
}

fn pin_of(k: u32) -> array<f32, 4> {
    return array<f32, 4>(s.pred_in[4u * k], s.pred_in[4u * k + 1u], s.pred_in[4u * k + 2u], s.pred_in[4u * k + 3u]);
}

// The per-output coefficients `c_j` (weight change = c_j a_i) of the eye and the arm, and
// the windows of s_{t-1} they were applied at.
struct Learned {
    ce: vec4<f32>,
    ca: vec4<f32>,
    pe: array<Window2, 2>,
    pa: Window4,
}

// Actor-critic updates for the action taken at t-1 (paper §2.4).
fn learn_controllers(delta: vec2<f32>) -> Learned {
    let lp = p.learning;
    let pe = eye_windows(s.eye_in, s.touch_in);
    let pa = arm_window(s.arm_in, s.touch_in);
    let ae = lp.eta_a_eye * delta.x;
    let ce = vec4<f32>(ae * actor_gradient(s.eye_o[0], s.eye_on[0]), ae * actor_gradient(s.eye_o[1], s.eye_on[1]), lp.eta_c_eye * delta.x, 0.0);
    let aa = lp.eta_a_arm * delta.y;
    let ca = vec4<f32>(
        aa * actor_gradient(s.arm_o[0], s.arm_on[0]),
        aa * actor_gradient(s.arm_o[1], s.arm_on[1]),
        aa * actor_gradient(s.arm_o[2], s.arm_on[2]),
        lp.eta_c_arm * delta.y,
    );
    learn2(eye_net(), pe[0], pe[1], ce);
    learn4(arm_net(), pa, ca);
    return Learned(ce, ca, pe, pa);
}

struct PredLearned {
    c: f32,
    prev: array<Window2, 2>,
}

// TD update of predictor k at its inputs of t-1; returns the coefficient and the windows.
fn learn_predictor(k: u32, delta: f32) -> PredLearned {
    let c = p.learning.eta_p * delta;
    let prev = pred_windows(pin_of(k));
    learn2(pred_net(k), prev[0], prev[1], vec4<f32>(c, 0.0, 0.0, 0.0));
    return PredLearned(c, prev);
}

// Counts the finished trial, advances the protocol and resets the world.
fn end_trial() {
    if s.phase == PHASE_TRAIN {
        m.train_trials += 1u;
        m.train_eaten += u32(s.event == EVENT_EATEN);
        m.train_fell += u32(s.event == EVENT_FELL);
        s.train_trials += 1u;
        if s.train_trials >= spec.train_target {
            s.phase = PHASE_TEST;
            s.test_done = 0u;
        }
    } else {
        m.test_trials += 1u;
        m.eaten += u32(s.event == EVENT_EATEN);
        m.l_food += s.saw_food;
        m.l_distr += s.saw_distr;
        m.touch += s.touched;
        s.test_done += 1u;
    }
    if s.phase == PHASE_TEST && s.test_done >= spec.test_trials {
        s.phase = PHASE_TRAIN;
        s.block_done = 1u;
    }
    s.trial += 1u;
    reset();
}

// --- entry points: one invocation per world of the bound chunk ---

// The start of step.rs's run_block: the block is not done, nothing is measured yet.
@compute @workgroup_size(WORKGROUP_SIZE)
fn begin_block(@builtin(global_invocation_id) id: vec3<u32>) {
    if id.x >= chunk.worlds {
        return;
    }
    let world = chunk.first_world + id.x;
    states[world].block_done = 0u;
    metrics[world] = BlockMetrics();
}

// The loop of step.rs's run_block, at most `chunk.steps` steps per dispatch.
@compute @workgroup_size(WORKGROUP_SIZE)
fn run_steps(@builtin(global_invocation_id) id: vec3<u32>) {
    if id.x >= chunk.worlds {
        return;
    }
    let world = chunk.first_world + id.x;
    s = states[world];
    if s.block_done == 1u {
        return;
    }
    p = params[world];
    m = metrics[world];
    base = id.x * WEIGHTS_PER_WORLD;
    for (var k = 0u; k < chunk.steps && s.block_done == 0u; k++) {
        step();
    }
    states[world] = s;
    metrics[world] = m;
    if s.block_done == 0u {
        atomicAdd(&running, 1u);
    }
    // llvmpipe ends every loop of an invocation, silently, once it has taken 65,535 loop
    // iterations in all; then this loop (its count is a uniform, so it is not unrolled) runs
    // once instead of `chunk.check` times, and the host refuses the results.
    var turns = 0u;
    for (var i = 0u; i < chunk.check; i++) {
        turns += 1u;
    }
    if turns != chunk.check {
        atomicOr(&running, LOOPS_CUT);
    }
}

// step.rs's init_weights: zero, or uniform in ±init_weights from the world's seed.
@compute @workgroup_size(WORKGROUP_SIZE)
fn init_weights(@builtin(global_invocation_id) id: vec3<u32>) {
    if id.x >= chunk.worlds {
        return;
    }
    p = params[chunk.first_world + id.x];
    base = id.x * WEIGHTS_PER_WORLD;
    let a = p.agent.init_weights;
    for (var i = 0u; i < WEIGHTS_PER_WORLD; i++) {
        var x = 0.0;
        if a > 0.0 {
            x = uniform_in(draw(p.seed, 0xffffffffu, i / 4u, STREAM_INIT)[i % 4u], -a, a);
        }
        weights[base + i] = x;
    }
}
