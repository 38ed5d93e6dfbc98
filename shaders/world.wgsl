// world.wgsl: the simulated world (src/model/world.rs): what the robot senses, where a trial
// starts, what an action does. The world is `params[world]` and `s`
// (WorldState) of step.wgsl, which the Rust functions take as arguments.

// What the robot senses in a state.
struct Senses {
    // Food, distractor and hand relative to the eye, clamped to the retina.
    food: vec2<f32>,
    distr: vec2<f32>,
    hand_rel: vec2<f32>,
    // The hand in world coordinates.
    hand: vec2<f32>,
    fovea_food: bool,
    fovea_distr: bool,
    touch: bool,
    // The distractor on the fovea whether or not it is seen: the eye's gaze.
    gaze_distr: bool,
}

fn on_retina(w: WorldParams, obj: vec2<f32>, eye: vec2<f32>) -> vec2<f32> {
    let r = 0.5 * w.retina;
    return vec2<f32>(clamp(obj.x - eye.x, -r, r), clamp(obj.y - eye.y, -r, r));
}

fn sense(w: WorldParams) -> Senses {
    let eye = vec2_of(s.eye);
    let food = vec2_of(s.food);
    let hand = hand_position(w, vec2_of(s.joints));
    let distr = vec2<f32>(w.distractor_x, w.distractor_y);
    let gaze_distr = disc_overlaps_square(distr, w.distractor_diameter, eye, w.fovea);
    return Senses(
        on_retina(w, food, eye),
        on_retina(w, distr, eye),
        on_retina(w, hand, eye),
        hand,
        disc_overlaps_square(food, w.food_diameter, eye, w.fovea),
        gaze_distr,
        discs_overlap(hand, w.hand_diameter, food, w.food_diameter),
        gaze_distr,
    );
}

// --- world.rs: the flickering distractor (beyond the paper) ---

// Whether the distractor is hidden at this step of this trial (`world.distractor_flicker`):
// a draw of its own stream. Off (0) draws nothing.
fn distractor_hidden() -> bool {
    let f = params[world].world.distractor_flicker;
    return f > 0.0 && unit(draw(params[world].seed, s.trial, s.step, STREAM_FLICKER).x) < f;
}

// What the robot senses at this step: `sense`, with the distractor's fovea sensor off while
// it flickers out. The distractor stays where it is.
fn observe() -> Senses {
    var sen = sense(params[world].world);
    sen.fovea_distr = sen.fovea_distr && !distractor_hidden();
    return sen;
}

// --- world.rs (continued) ---

// Places food, eye and hand for the trial `s.trial`, redrawn until nothing overlaps (at most
// MAX_RESET_ATTEMPTS draws). Returns the number of draws it took.
fn reset() -> u32 {
    let w = params[world].world;
    let distr = vec2<f32>(w.distractor_x, w.distractor_y);
    var attempt = 0u;
    // Bound: MAX_RESET_ATTEMPTS draws (the break at its end).
    loop {
        let r = draw(params[world].seed, s.trial, attempt, STREAM_RESET);
        let q = draw(params[world].seed, s.trial, attempt, STREAM_RESET_ARM);
        s.food = array<f32, 2>(uniform_in(r.x, w.table_x_min, w.table_x_max), uniform_in(r.y, w.table_y_min, w.table_y_max));
        s.eye = array<f32, 2>(uniform_in(r.z, w.table_x_min, w.table_x_max), uniform_in(r.w, w.table_y_min, w.table_y_max));
        s.joints = array<f32, 2>(uniform_in(q.x, w.joint_min, w.joint_max), uniform_in(q.y, w.joint_min, w.joint_max));
        let hand = hand_position(w, vec2_of(s.joints));
        let food = vec2_of(s.food);
        let eye = vec2_of(s.eye);
        let clear = !discs_overlap(food, w.food_diameter, distr, w.distractor_diameter)
            && !disc_overlaps_square(food, w.food_diameter, eye, w.fovea)
            && !disc_overlaps_square(distr, w.distractor_diameter, eye, w.fovea)
            && !discs_overlap(hand, w.hand_diameter, food, w.food_diameter);
        attempt += 1u;
        if clear || attempt == MAX_RESET_ATTEMPTS {
            break;
        }
    }
    s.held = 0u;
    s.step = 0u;
    s.has_prev = 0u;
    s.event = EVENT_NONE;
    s.grasp = 0u;
    s.saw_food = 0u;
    s.saw_distr = 0u;
    s.touched = 0u;
    return attempt;
}

// The programmed effect of an action: what the predictors are told.
struct Motion {
    // Commanded eye displacement.
    eye: vec2<f32>,
    // Joint angles after the change, clamped to their range.
    joints: vec2<f32>,
    // Change of the hand's position caused by the clamped joint changes.
    hand: vec2<f32>,
}

// What an eye displacement and joint changes (degrees) will do from the sensed state.
fn plan(w: WorldParams, sen: Senses, eye_move: vec2<f32>, joint_move: vec2<f32>) -> Motion {
    let joints = vec2<f32>(
        clamp(s.joints[0] + joint_move.x, w.joint_min, w.joint_max),
        clamp(s.joints[1] + joint_move.y, w.joint_min, w.joint_max),
    );
    let hand = hand_position(w, joints);
    return Motion(eye_move, joints, vec2<f32>(hand.x - sen.hand.x, hand.y - sen.hand.y));
}

// Applies a planned motion and the grasp command, then checks eating, falling and the
// time-out, in that order of precedence. Sets `s.event`.
fn apply(w: WorldParams, sen: Senses, motion: Motion, grasp: bool) {
    s.eye = array<f32, 2>(
        clamp(s.eye[0] + motion.eye.x, w.table_x_min, w.table_x_max),
        clamp(s.eye[1] + motion.eye.y, w.table_y_min, w.table_y_max),
    );
    s.joints = array_of(motion.joints);
    // Grasping while touching holds the food, which then moves with the hand.
    s.held = u32(grasp && sen.touch);
    if s.held == 1u {
        s.food = array<f32, 2>(s.food[0] + motion.hand.x, s.food[1] + motion.hand.y);
    }
    s.grasp = u32(grasp);
    s.step += 1u;
    let mx = s.food[0] - w.mouth_x;
    let my = s.food[1] - w.mouth_y;
    if s.held == 1u && mx * mx + my * my < w.eat_radius * w.eat_radius {
        s.event = EVENT_EATEN;
    } else if s.held == 0u && !on_table(w, vec2_of(s.food)) {
        s.event = EVENT_FELL;
    } else if s.step >= w.max_steps {
        s.event = EVENT_TIMEOUT;
    } else {
        s.event = EVENT_NONE;
    }
}
