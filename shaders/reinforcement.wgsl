// reinforcement.wgsl: the reinforcement of each condition (src/model/reinforcement.rs).

// The parts of R_t: Re on eating plus the grasp cost; food fovea, distractor fovea, touch.
struct Reinforcement {
    extrinsic: f32,
    sensors: array<f32, 3>,
}

fn total(r: Reinforcement) -> f32 {
    return r.extrinsic + r.sensors[0] + r.sensors[1] + r.sensors[2];
}

// `sensors`: the sensors A_S at t; `predicted`: O_S(t-1); `eaten`, `grasp`: of the last action.
fn signal(sensors: array<bool, 3>, predicted: array<f32, 3>, eaten: bool, grasp: bool) -> Reinforcement {
    var act = sensors;
    var pred = predicted;
    var r = Reinforcement(select(0.0, p.learning.Re, eaten) - select(0.0, p.agent.grasp_cost, grasp), array<f32, 3>());
    if p.condition != CONDITION_EXTRINSIC {
        for (var k = 0u; k < 3u; k++) {
            let a = f32(act[k]);
            r.sensors[k] = select(a, max(a - pred[k], 0.0), p.condition == CONDITION_INTRINSIC);
        }
    }
    return r;
}
