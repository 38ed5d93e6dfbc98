// agent.wgsl: the networks' windows and the actor's gradient (src/model/agent.rs).

// One of the eye controller's grids (k: food 0, distractor 1), in the touch half.
fn eye_grid(k: u32, x: f32, y: f32, touch: u32) -> Window2 {
    let n = EYE_GRID;
    let r = 0.5 * params[world].world.retina;
    let half = n * n;
    return grid2(k * 2u * half + touch * half, n, dim(x, -r, r, n), dim(y, -r, r, n));
}

// The eye controller's active units: food and distractor grids, in the touch half.
fn eye_windows(eye_in: array<f32, 4>, touch: u32) -> array<Window2, 2> {
    return array<Window2, 2>(eye_grid(0u, eye_in[0], eye_in[1], touch), eye_grid(1u, eye_in[2], eye_in[3], touch));
}

// The arm controller's active units: alpha × beta × hand on the retina, in the touch half.
fn arm_window(arm_in: array<f32, 4>, touch: u32) -> Window4 {
    let n = ARM_GRID;
    let jl = params[world].world.joint_min;
    let jh = params[world].world.joint_max;
    let r = 0.5 * params[world].world.retina;
    let d = array<Dim, 4>(
        dim(arm_in[0], jl, jh, n),
        dim(arm_in[1], jl, jh, n),
        dim(arm_in[2], -r, r, n),
        dim(arm_in[3], -r, r, n),
    );
    return grid4(touch * n * n * n * n, n, d);
}

// One of a predictor's grids (k: x 0, y 1): position × displacement.
fn pred_grid(k: u32, pos: f32, disp: f32) -> Window2 {
    let n = PRED_GRID;
    let r = 0.5 * params[world].world.retina;
    let m = params[world].agent.displacement_range;
    return grid2(k * n * n, n, dim(pos, -r, r, n), dim(disp, -m, m, n));
}

// A predictor's active units: (position x × displacement x) and (position y × displacement y).
fn pred_windows(x: array<f32, 4>) -> array<Window2, 2> {
    return array<Window2, 2>(pred_grid(0u, x[0], x[1]), pred_grid(1u, x[2], x[3]));
}

// exp is transcendental.wgsl's, not the built-in.
fn sigmoid(x: f32) -> f32 {
    return 1.0 / (1.0 + exp_poly(-x));
}

// The actor's part of the TD update of one output: `(o^n - o) o (1 - o)`.
fn actor_gradient(o: f32, on: f32) -> f32 {
    return (on - o) * o * (1.0 - o);
}
