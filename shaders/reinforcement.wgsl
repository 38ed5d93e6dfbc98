// reinforcement.wgsl: the reinforcement signal as weighted terms, and the learning progress
// the `progress` term pays (src/model/reinforcement.rs).

// The parts of R_t: Re on eating plus the grasp cost; food fovea, distractor fovea, touch.
struct Reinforcement {
    extrinsic: f32,
    sensors: array<f32, 3>,
}

fn total(r: Reinforcement) -> f32 {
    return r.extrinsic + r.sensors[0] + r.sensors[1] + r.sensors[2];
}

// Term `t` (TERMS' order) of a sensor: `a` its activation, `o` its prediction O_S(t-1), `lp`
// its learning progress, `n` its training firings before this step.
fn term(t: u32, a: f32, o: f32, lp: f32, n: u32) -> f32 {
    switch t {
        case 0u: { return a; }                             // on
        case 1u: { return max(a - o, 0.0); }               // unpredicted
        case 2u: { return abs(a - o); }                    // error
        case 3u: { return a * lp; }                        // progress
        default: { return a / sqrt(f32(n) + 1.0); }        // novelty
    }
}

// Term `t`'s weight on sensor `k`, read where it lies in `params[world].terms`.
fn weight(t: u32, k: u32) -> f32 {
    switch t {
        case 0u: { return params[world].terms.on[k]; }
        case 1u: { return params[world].terms.unpredicted[k]; }
        case 2u: { return params[world].terms.error[k]; }
        case 3u: { return params[world].terms.progress[k]; }
        default: { return params[world].terms.novelty[k]; }
    }
}

// `sensors`: the sensors A_S at t; `predicted`: O_S(t-1); `progress`: each sensor's
// `learning_progress`; `eaten`, `grasp`: of the last action. Each sensor's sum starts from its
// first term of nonzero weight, the gain after it; a weight of 0 is skipped (0 * NaN).
fn signal(sensors: array<bool, 3>, predicted: array<f32, 3>, progress: array<f32, 3>, eaten: bool, grasp: bool) -> Reinforcement {
    var act = sensors;
    var pred = predicted;
    var lp = progress;
    var r = Reinforcement(select(0.0, params[world].learning.Re, eaten) - select(0.0, params[world].agent.grasp_cost, grasp), array<f32, 3>());
    // Bound: the 3 sensors.
    for (var k = 0u; k < 3u; k++) {
        let a = f32(act[k]);
        var sum = 0.0;
        var any = false;
        // Bound: the TERMS terms.
        for (var t = 0u; t < TERMS; t++) {
            let w = weight(t, k);
            if w != 0.0 {
                let x = w * term(t, a, pred[k], lp[k], s.fired[k]);
                sum = select(x, sum + x, any);
                any = true;
            }
        }
        r.sensors[k] = select(0.0, sum * params[world].terms.gain[k], any);
    }
    return r;
}

// What each term paid at one step (TERMS' order), over the sensors with their gains, added
// to the block's sums: the products `signal` adds, times the sensor's gain, a weight of 0
// skipped as there. The sums stay in `metrics[world]`, not in the kernel's copy `m`: five more
// words of `m` took the invocation kernel from 252 VGPRs to 256 and from 6 waves to 4 on
// RDNA3 (`check --compiler`, navi31); each kernel takes them into `m` before storing it.
fn add_term_pay(sensors: array<bool, 3>, predicted: array<f32, 3>, progress: array<f32, 3>) {
    var act = sensors;
    var pred = predicted;
    var lp = progress;
    // Bound: the TERMS terms.
    for (var t = 0u; t < TERMS; t++) {
        // Bound: the 3 sensors.
        for (var k = 0u; k < 3u; k++) {
            let w = weight(t, k);
            if w != 0.0 {
                metrics[world].term_pay[t] += w * term(t, f32(act[k]), pred[k], lp[k], s.fired[k]) * params[world].terms.gain[k];
            }
        }
    }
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

// The causal tests of the trap (beyond the paper; src/model/reinforcement.rs,
// `clamp_distractor_pay`, and step.rs's `learn_predictor`).

// At a training step into a state with the eye's `gaze` on the distractor or not: once
// `arrival_pay_from` training trials are done the distractor sensor pays 0 where the eye has
// just arrived on it, once `held_pay_from` are where it was held there (0: off). The gaze at
// the step before is the distractor's place on the retina then (`eye_in`), tested as `sense`
// tests it.
fn clamp_distractor_pay(parts: Reinforcement, gaze: bool) -> Reinforcement {
    let lp = params[world].learning;
    var r = parts;
    if (lp.arrival_pay_from == 0u && lp.held_pay_from == 0u) || !gaze {
        return r;
    }
    let w = params[world].world;
    let before = disc_overlaps_square(vec2<f32>(s.eye_in[2], s.eye_in[3]), w.distractor_diameter, vec2<f32>(0.0, 0.0), w.fovea);
    let onset = select(lp.arrival_pay_from, lp.held_pay_from, before);
    if onset != 0u && s.train_trials >= onset {
        r.sensors[PRED_DISTR] = 0.0;
    }
    return r;
}

// Predictor k's learning rate: 0 for a frozen distractor predictor (its update then adds
// +0 or -0 to every weight and to the read-out, which changes no value: the CPU skips it).
fn predictor_rate(k: u32) -> f32 {
    let lp = params[world].learning;
    return select(lp.eta_p, 0.0, k == PRED_DISTR && lp.distractor_predictor == DISTRACTOR_FROZEN);
}
