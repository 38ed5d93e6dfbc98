// step.wgsl: one step of one world (src/model/step.rs), written once for both kernels
// (shaders/kernels/; the bindings and the entry points they share are block.wgsl's). Each
// step t: sense s_t -> R_t -> TD updates for t-1 -> actors choose a_t -> predictors predict
// for a_t -> apply a_t -> eat / fall / time-out.
//
// `step()` is the device's one copy of the step's control flow, run by every lane of a kernel
// (the invocation kernel's one, a workgroup's): the scalar parts on the lead lane, the
// networks' passes on every lane, through hooks each kernel file defines (below). Barriers
// need uniform control flow, so a branch that holds a pass tests a flag every lane has
// (`everyone`), and what the lead keeps across a pass lives in `kept`, not in variables.

// --- the kernel's hooks. Each kernel file (shaders/kernels/) declares the world being stepped,
// as step.rs's arguments: `world` (its index in `params`, `states` and `metrics`; the
// parameters are read in place, `params[world]`, never copied), and, private to an invocation
// or shared by a workgroup, `s` (WorldState), `m` (what the block measured so far), `base`
// (where its weights start in `weights`) and `kept: Kept`; and defines:
// - lead() -> bool: whether this lane runs the scalar parts (and holds every pass's result);
// - everyone(f: u32) -> u32: the lead's `f` (GO_* bits) on every lane;
// - eval_controllers(): the eye's and arm's read-outs at kept's inputs, into kept.eo, kept.ao;
// - learn_controllers(): their update by kept.ce, kept.ca at the windows of s_{t-1};
// - code_predictors(): once kept.pin holds the predictors' inputs, before their passes;
// - eval_predictor(k): predictor k's read-out at kept.pin[k], into kept.z;
// - learn_predictor(k): its update by kept.c at its windows of s_{t-1};
// - eye_windows_at(then), arm_window_at(then), pred_windows_at(k, then): for the lead, the
//   windows the last passes used, of s_{t-1} (`then`) or of s_t.

// The lead's GO_* bits: a terminal transition, a training trial, an update, the block's end.
const GO_TERMINAL: u32 = 1u;
const GO_LEARN: u32 = 2u;
const GO_UPDATE: u32 = 4u;
const GO_DONE: u32 = 8u;

// What the lead keeps across a step's passes: the senses and sensors at s_t, R_t, whether the
// trial learns, the inputs at s_t, the read-outs, the coefficients of the updates, the action,
// and the predictor in hand's read-out and coefficient.
struct Kept {
    sen: Senses,
    act: array<bool, 3>,
    r: f32,
    learning: bool,
    eye_in: array<f32, 4>,
    arm_in: array<f32, 4>,
    touch: u32,
    pin: array<array<f32, 4>, N_PRED>,
    eo: vec4<f32>,
    ao: vec4<f32>,
    ce: vec4<f32>,
    ca: vec4<f32>,
    a: Action,
    z: f32,
    c: f32,
}

// One step: learns from the transition into the sensed state, then acts.
fn step() {
    var f = 0u;
    if lead() {
        kept.learning = s.phase == PHASE_TRAIN;
        let now = sense_step(kept.learning);
        kept.sen = now.sen;
        kept.act = now.act;
        kept.r = now.r;
        f = select(0u, GO_TERMINAL, s.has_prev == 1u && s.event != EVENT_NONE) | select(0u, GO_LEARN, kept.learning);
    }
    var go = everyone(f);

    if (go & GO_TERMINAL) != 0u {
        if (go & GO_LEARN) != 0u {
            // Terminal: V and O after the trial's end are 0.
            if lead() {
                controller_coefficients(vec2<f32>(kept.r - s.value[0], kept.r - s.value[1]));
            }
            learn_controllers();
            // Bound: N_PRED predictors.
            for (var k = 0u; k < N_PRED; k++) {
                if lead() {
                    kept.c = predictor_rate(k) * (act_of(k) - pred_of(k));
                }
                learn_predictor(k);
            }
        }
        f = 0u;
        if lead() {
            end_trial();
            if s.block_done == 0u {
                kept.sen = observe();
                // The new trial may be of the other phase (the first test trial of a block).
                kept.learning = s.phase == PHASE_TRAIN;
            }
            f = select(0u, GO_DONE, s.block_done == 1u);
        }
        if (everyone(f) & GO_DONE) != 0u {
            return;
        }
    }

    // Controllers at s_t: critics' values, actors' outputs.
    f = 0u;
    if lead() {
        let sen = kept.sen;
        kept.eye_in = array<f32, 4>(sen.food.x, sen.food.y, sen.distr.x, sen.distr.y);
        kept.arm_in = array<f32, 4>(s.joints[0], s.joints[1], sen.hand_rel.x, sen.hand_rel.y);
        kept.touch = u32(sen.touch);
        f = select(0u, GO_UPDATE, s.has_prev == 1u && kept.learning);
    }
    go = everyone(f);
    eval_controllers();
    if (go & GO_UPDATE) != 0u {
        if lead() {
            let r = kept.r;
            let lp = params[world].learning;
            controller_coefficients(vec2<f32>(r + lp.gamma_eye * kept.eo[2] - s.value[0], r + lp.gamma_arm * kept.ao[3] - s.value[1]));
        }
        learn_controllers();
        if lead() {
            correct_read_outs();
        }
    }

    // Actors choose a_t; predictors predict the sensors after it.
    if lead() {
        s.value = array<f32, 2>(kept.eo[2], kept.ao[3]);
        kept.a = choose(kept.sen, kept.eo, kept.ao, kept.learning);
        kept.pin = predictor_inputs(kept.sen, vec2_of(s.food), kept.a.motion);
    }
    code_predictors();
    // Bound: N_PRED predictors.
    for (var k = 0u; k < N_PRED; k++) {
        eval_predictor(k);
        if (go & GO_UPDATE) != 0u {
            if lead() {
                kept.c = predictor_rate(k) * (act_of(k) + params[world].learning.gamma_p * sigmoid(kept.z) - pred_of(k));
            }
            learn_predictor(k);
            if lead() {
                let prev = pred_windows_at(k, true);
                let pw = pred_windows_at(k, false);
                kept.z += corrected(kept.c * (overlap2(prev[0], pw[0]) + overlap2(prev[1], pw[1]) + 1.0));
            }
        }
        if lead() {
            set_pred(k, sigmoid(kept.z));
        }
    }
    if lead() {
        finish(kept.sen, kept.a, kept.eye_in, kept.arm_in, kept.touch, kept.pin, kept.learning);
    }
}

// Predictor k's values in the loops over the predictors, read with constant indices and a
// select on k: the driver does not unroll those loops (their passes are long), and a private
// array indexed at run time (`kept.pin[k]` in the invocation kernel) lives in scratch memory.
const_assert N_PRED == 3u;

fn pick(a: array<f32, N_PRED>, k: u32) -> f32 {
    return select(select(a[2], a[1], k == 1u), a[0], k == 0u);
}

// Whether sensor k fired at s_t.
fn act_of(k: u32) -> f32 {
    return pick(array<f32, N_PRED>(f32(kept.act[0]), f32(kept.act[1]), f32(kept.act[2])), k);
}

// Predictor k's output O_k(t-1), and its new one.
fn pred_of(k: u32) -> f32 {
    return pick(s.pred, k);
}

fn set_pred(k: u32, o: f32) {
    s.pred = array<f32, N_PRED>(select(s.pred[0], o, k == 0u), select(s.pred[1], o, k == 1u), select(s.pred[2], o, k == 2u));
}

// Predictor k's inputs at s_t (kept.pin), and at s_{t-1} (s.pred_in).
fn pin_at(k: u32) -> array<f32, 4> {
    let q = kept.pin;
    return array<f32, 4>(
        pick(array<f32, N_PRED>(q[0][0], q[1][0], q[2][0]), k),
        pick(array<f32, N_PRED>(q[0][1], q[1][1], q[2][1]), k),
        pick(array<f32, N_PRED>(q[0][2], q[1][2], q[2][2]), k),
        pick(array<f32, N_PRED>(q[0][3], q[1][3], q[2][3]), k),
    );
}

fn pin_of(k: u32) -> array<f32, 4> {
    let q = s.pred_in;
    return array<f32, 4>(
        pick(array<f32, N_PRED>(q[0], q[4], q[8]), k),
        pick(array<f32, N_PRED>(q[1], q[5], q[9]), k),
        pick(array<f32, N_PRED>(q[2], q[6], q[10]), k),
        pick(array<f32, N_PRED>(q[3], q[7], q[11]), k),
    );
}

// The actors' outputs, their noisy versions and the planned motion for a_t.
struct Action {
    eye_o: array<f32, 2>,
    eye_on: array<f32, 2>,
    arm_o: array<f32, 3>,
    arm_on: array<f32, 3>,
    grasp: bool,
    motion: Motion,
}

// The actors choose a_t from their read-outs at s_t.
fn choose(sen: Senses, eo: vec4<f32>, ao: vec4<f32>, learning: bool) -> Action {
    let wp = params[world].world;
    let ap = params[world].agent;
    let scale = select(ap.test_noise, 1.0, learning);
    let noise = draw(params[world].seed, s.trial, s.step, STREAM_ACTION);
    let grasp_noise = draw(params[world].seed, s.trial, s.step, STREAM_GRASP).x;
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
    return Action(eye_o, eye_on, arm_o, arm_on, grasp, plan(wp, sen, eye_move, joint_move));
}

// Remembers what the updates at t+1 need, then acts.
fn finish(sen: Senses, a: Action, eye_in: array<f32, 4>, arm_in: array<f32, 4>, touch: u32, pin: array<array<f32, 4>, N_PRED>, learning: bool) {
    s.eye_in = eye_in;
    s.arm_in = arm_in;
    s.touch_in = touch;
    var q = pin;
    // Bound: N_PRED predictors.
    for (var k = 0u; k < N_PRED; k++) {
        // Bound: 4 inputs of a predictor.
        for (var i = 0u; i < 4u; i++) {
            s.pred_in[4u * k + i] = q[k][i];
        }
    }
    s.eye_o = a.eye_o;
    s.eye_on = a.eye_on;
    s.arm_o = a.arm_o;
    s.arm_on = a.arm_on;
    apply(params[world].world, sen, a.motion, a.grasp);
    s.has_prev = 1u;
    if learning {
        m.train_steps += 1u;
    } else {
        m.test_steps += 1u;
    }
}

// What a step senses at s_t, and the reinforcement R_t of the transition into it (0 at a
// trial's first step).
struct Sensed {
    sen: Senses,
    act: array<bool, 3>,
    r: f32,
}

// Senses s_t, computes R_t (adding the test block's sums) and notes what the trial saw.
fn sense_step(learning: bool) -> Sensed {
    let sen = observe();
    var act = array<bool, 3>(sen.fovea_food, sen.fovea_distr, sen.touch);
    var r = 0.0;
    if s.has_prev == 1u {
        let lp = learning_progress();
        var parts = signal(act, s.pred, lp, s.event == EVENT_EATEN, s.grasp == 1u);
        if learning {
            parts = clamp_distractor_pay(parts, sen.gaze_distr);
        }
        r = total(parts);
        if learning {
            track_errors(act);
        } else {
            m.r_food += parts.sensors[PRED_FOOD];
            m.r_distr += parts.sensors[PRED_DISTR];
            m.r_touch += parts.sensors[PRED_TOUCH];
            add_term_pay(act, s.pred, lp);
        }
    }
    s.saw_food |= u32(sen.fovea_food);
    s.saw_distr |= u32(sen.fovea_distr);
    s.touched |= u32(sen.touch);
    if !learning {
        count_trap(sen.fovea_distr, sen.gaze_distr);
    }
    return Sensed(sen, act, r);
}

// Inputs of the three predictors for a planned motion: (position x, displacement x,
// position y, displacement y); the touch predictor sees the hand relative to the food.
fn predictor_inputs(sen: Senses, food: vec2<f32>, motion: Motion) -> array<array<f32, 4>, N_PRED> {
    let r = 0.5 * params[world].world.retina;
    let d = params[world].agent.displacement_range;
    let hx = clamp(sen.hand.x - food.x, -r, r);
    let hy = clamp(sen.hand.y - food.y, -r, r);
    return array<array<f32, 4>, N_PRED>(
        array<f32, 4>(sen.food.x, motion.eye.x, sen.food.y, motion.eye.y),
        array<f32, 4>(sen.distr.x, motion.eye.x, sen.distr.y, motion.eye.y),
        array<f32, 4>(hx, clamp(motion.hand.x, -d, d), hy, clamp(motion.hand.y, -d, d)),
    );
}

// The actor-critic coefficients of the update for the action taken at t-1 (paper §2.4), for
// the TD errors `delta`, into kept.ce and kept.ca.
fn controller_coefficients(delta: vec2<f32>) {
    let lp = params[world].learning;
    let ae = lp.eta_a_eye * delta.x;
    kept.ce = vec4<f32>(ae * actor_gradient(s.eye_o[0], s.eye_on[0]), ae * actor_gradient(s.eye_o[1], s.eye_on[1]), lp.eta_c_eye * delta.x, 0.0);
    let aa = lp.eta_a_arm * delta.y;
    kept.ca = vec4<f32>(
        aa * actor_gradient(s.arm_o[0], s.arm_on[0]),
        aa * actor_gradient(s.arm_o[1], s.arm_on[1]),
        aa * actor_gradient(s.arm_o[2], s.arm_on[2]),
        lp.eta_c_arm * delta.y,
    );
}

// The read-outs at s_t corrected by the change the update at s_{t-1} made there
// (rbf::overlap): kept.ce and kept.ca at the windows of s_{t-1}, read at those of s_t.
fn correct_read_outs() {
    // `stored` (docs/model.md §3) keeps every read-out at s_t as evaluated before the update.
    if params[world].learning.td_previous != TD_PREVIOUS_UPDATED {
        return;
    }
    let pe = eye_windows_at(true);
    let ew = eye_windows_at(false);
    let ke = overlap2(pe[0], ew[0]) + overlap2(pe[1], ew[1]) + 1.0;
    let ka = overlap4(arm_window_at(true), arm_window_at(false)) + 1.0;
    // Bound: EYE_OUT outputs.
    for (var j = 0u; j < EYE_OUT; j++) {
        kept.eo[j] += kept.ce[j] * ke;
    }
    // Bound: ARM_OUT outputs.
    for (var j = 0u; j < ARM_OUT; j++) {
        kept.ao[j] += kept.ca[j] * ka;
    }
}

// The change `c` an update at t-1 made to a read-out at s_t, or 0 where the TD errors use the
// stored read-outs (`learning.td_previous`, docs/model.md §3).
fn corrected(c: f32) -> f32 {
    return select(0.0, c, params[world].learning.td_previous == TD_PREVIOUS_UPDATED);
}

// The trap measures of a test step: a fixation where the distractor comes onto the fovea, an
// arrival where the eye's gaze does (seen or hidden), and the prediction it had been given
// where it is seen, split into steps the eye had just arrived at and steps it was held there.
fn count_trap(on_fovea: bool, gaze_distr: bool) {
    let on = u32(on_fovea);
    let gaze = u32(gaze_distr);
    m.distr_fixations += on & (1u - m.distr_last);
    m.distr_last = on;
    m.gaze_arrivals += gaze & (1u - m.gaze_last);
    if s.has_prev == 1u {
        m.gaze_steps += gaze;
        if on == 1u {
            let o = s.pred[PRED_DISTR];
            m.distr_steps += 1u;
            m.distr_predicted += o;
            if m.gaze_last == 0u {
                m.arrival_steps += 1u;
                m.arrival_predicted += o;
            } else {
                m.held_steps += 1u;
                m.held_predicted += o;
            }
        }
    }
    m.gaze_last = gaze;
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
    m.distr_last = 0u;
    m.gaze_last = 0u;
    if s.phase == PHASE_TEST && s.test_done >= spec.test_trials {
        s.phase = PHASE_TRAIN;
        s.block_done = 1u;
    }
    s.trial += 1u;
    reset();
}
