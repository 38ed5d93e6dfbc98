// reinforcement.wgsl: the reinforcement of each condition, and the learning progress the
// progress condition pays (src/model/reinforcement.rs).

// The parts of R_t: Re on eating plus the grasp cost; food fovea, distractor fovea, touch.
struct Reinforcement {
    extrinsic: f32,
    sensors: array<f32, 3>,
}

fn total(r: Reinforcement) -> f32 {
    return r.extrinsic + r.sensors[0] + r.sensors[1] + r.sensors[2];
}

// `sensors`: the sensors A_S at t; `predicted`: O_S(t-1); `progress`: each sensor's
// `learning_progress` (paid in the progress condition); `eaten`, `grasp`: of the last action.
fn signal(sensors: array<bool, 3>, predicted: array<f32, 3>, progress: array<f32, 3>, eaten: bool, grasp: bool) -> Reinforcement {
    var act = sensors;
    var pred = predicted;
    var lp = progress;
    var r = Reinforcement(select(0.0, params[world].learning.Re, eaten) - select(0.0, params[world].agent.grasp_cost, grasp), array<f32, 3>());
    if params[world].condition != CONDITION_EXTRINSIC {
        // Bound: the 3 sensors.
        for (var k = 0u; k < 3u; k++) {
            let a = f32(act[k]);
            if params[world].condition == CONDITION_INTRINSIC {
                r.sensors[k] = max(a - pred[k], 0.0);
            } else if params[world].condition == CONDITION_PROGRESS {
                r.sensors[k] = a * lp[k];
            } else {
                r.sensors[k] = a;
            }
        }
        // Beyond the paper: the distractor's salience (1 leaves the signal as it is).
        r.sensors[1] *= params[world].learning.distractor_gain;
    }
    return r;
}

// Learning progress (beyond the paper).

// The relative learning progress of one predictor: (slow - fast) / (slow + floor) while the
// error falls; a rising error pays `rising` times (fast - slow) / (fast + floor); equal
// averages pay 0. The floor makes an error that has reached 0 stop paying.
fn relative_progress(fast: f32, slow: f32, rising: f32, floor: f32) -> f32 {
    if slow > fast {
        return (slow - fast) / (slow + floor);
    } else if fast > slow {
        return rising * ((fast - slow) / (fast + floor));
    }
    return 0.0;
}

// Each sensor's learning progress from the running averages in the state.
fn learning_progress() -> array<f32, 3> {
    let r = params[world].learning.progress_rising;
    let fl = params[world].learning.progress_floor;
    return array<f32, 3>(
        relative_progress(s.error_fast[0], s.error_slow[0], r, fl),
        relative_progress(s.error_fast[1], s.error_slow[1], r, fl),
        relative_progress(s.error_fast[2], s.error_slow[2], r, fl),
    );
}

// After a training transition into a state where sensor k fired: its prediction error
// |A_k - O_k(t-1)| enters the fast and the slow running average (the mean of the first
// events until their count reaches the time constant, then an exponential average).
fn track_errors(sensors: array<bool, 3>) {
    let lp = params[world].learning;
    var act = sensors;
    // Bound: the 3 sensors.
    for (var k = 0u; k < 3u; k++) {
        if act[k] {
            s.fired[k] += 1u;
            let n = f32(s.fired[k]);
            let e = abs(1.0 - s.pred[k]);
            s.error_fast[k] += (e - s.error_fast[k]) / min(n, lp.progress_fast);
            s.error_slow[k] += (e - s.error_slow[k]) / min(n, lp.progress_slow);
        }
    }
}
