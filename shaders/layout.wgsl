// layout.wgsl: every struct that crosses between host and device, mirroring src/layout.rs
// field for field (tests/layout.rs checks names, types, sizes and offsets with naga).
// Only 4-byte scalars and arrays of them, so the storage layout has no padding.

struct WorldParams {
    table_x_min: f32,
    table_x_max: f32,
    table_y_min: f32,
    table_y_max: f32,
    distractor_x: f32,
    distractor_y: f32,
    distractor_diameter: f32,
    food_diameter: f32,
    hand_diameter: f32,
    mouth_x: f32,
    mouth_y: f32,
    shoulder_x: f32,
    shoulder_y: f32,
    upper_arm: f32,
    forearm: f32,
    joint_min: f32,
    joint_max: f32,
    retina: f32,
    fovea: f32,
    eat_radius: f32,
    eye_max_step: f32,
    joint_max_step: f32,
    max_steps: u32,
}

struct AgentParams {
    eye_noise: f32,
    arm_noise: f32,
    grasp_noise: f32,
    grasp_threshold: f32,
    grasp_cost: f32,
    displacement_range: f32,
    init_weights: f32,
    test_noise: f32,
}

struct LearningParams {
    Re: f32,
    gamma_eye: f32,
    gamma_arm: f32,
    eta_c_eye: f32,
    eta_c_arm: f32,
    eta_a_eye: f32,
    eta_a_arm: f32,
    gamma_p: f32,
    eta_p: f32,
}

struct Params {
    condition: u32,
    seed: u32,
    world: WorldParams,
    agent: AgentParams,
    learning: LearningParams,
}

struct WorldState {
    eye: array<f32, 2>,
    food: array<f32, 2>,
    joints: array<f32, 2>,
    held: u32,
    step: u32,
    trial: u32,
    train_trials: u32,
    test_done: u32,
    phase: u32,
    block_done: u32,
    has_prev: u32,
    event: u32,
    grasp: u32,
    saw_food: u32,
    saw_distr: u32,
    touched: u32,
    eye_in: array<f32, 4>,
    arm_in: array<f32, 4>,
    touch_in: u32,
    pred_in: array<f32, 12>,
    eye_o: array<f32, 2>,
    eye_on: array<f32, 2>,
    arm_o: array<f32, 3>,
    arm_on: array<f32, 3>,
    value: array<f32, 2>,
    pred: array<f32, 3>,
}

struct BlockMetrics {
    train_steps: u32,
    train_trials: u32,
    test_steps: u32,
    test_trials: u32,
    eaten: u32,
    l_food: u32,
    l_distr: u32,
    touch: u32,
    r_food: f32,
    r_distr: f32,
    r_touch: f32,
    train_eaten: u32,
    train_fell: u32,
}

struct BlockSpec {
    train_target: u32,
    test_trials: u32,
}

struct DispatchSpec {
    first_world: u32,
    worlds: u32,
    steps: u32,
    check: u32,
}
