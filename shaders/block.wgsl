// block.wgsl: what a world's block works on (src/model/block.rs): the bindings, the world's
// networks in `weights` (`Nets::split`), and the entry points both kernels share, the start of
// `run_block` and `init_weights`. The kernels' `run_steps` (shaders/kernels/) runs step.wgsl's
// `step`.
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

// --- Nets::split, at the device's offsets (NET_*, `DeviceLayout`: the arm first) ---

fn eye_net() -> Net {
    return Net(base + NET_EYE, EYE_UNITS, EYE_OUT);
}

fn arm_net() -> Net {
    return Net(base + NET_ARM, ARM_UNITS, ARM_OUT);
}

fn pred_net(k: u32) -> Net {
    return Net(base + NET_PRED + k * PRED_LEN, PRED_UNITS, PRED_OUT);
}

// Where weight k of a world in the CPU's layout (eye, arm, predictors: src/model/agent.rs)
// lies in the world's block on the device.
fn device_index(k: u32) -> u32 {
    if k < ARM_OFFSET {
        return NET_EYE + k;
    }
    if k < PRED_OFFSET {
        return NET_ARM + (k - ARM_OFFSET);
    }
    return NET_PRED + (k - PRED_OFFSET);
}

// --- entry points of both kernels: one invocation per world of the bound chunk ---

// The index of a workgroup in a dispatch of `n` workgroups: the host dispatches in 2-D when
// there are more groups than max_compute_workgroups_per_dimension (65,535 on Vulkan).
fn group_index(wg: vec3<u32>, n: vec3<u32>) -> u32 {
    return wg.y * n.x + wg.x;
}

// llvmpipe ends every loop of an invocation, silently, once it has taken 65,535 loop
// iterations in all; then this loop (its count is a uniform, so it is not unrolled) runs once
// instead of `chunk.check` times, and the host refuses the results.
fn check_loops() {
    var turns = 0u;
    // Bound: the uniform chunk.check (2).
    for (var i = 0u; i < chunk.check; i++) {
        turns += 1u;
    }
    if turns != chunk.check {
        atomicOr(&running, LOOPS_CUT);
    }
}

// The start of step.rs's run_block: the block is not done, nothing is measured yet.
@compute @workgroup_size(WORKGROUP_SIZE)
fn begin_block(@builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) n: vec3<u32>, @builtin(local_invocation_index) l: u32) {
    let i = group_index(wg, n) * WORKGROUP_SIZE + l;
    if i >= chunk.worlds {
        return;
    }
    let world = chunk.first_world + i;
    states[world].block_done = 0u;
    metrics[world] = BlockMetrics();
}

// step.rs's init_weights: zero, or uniform in ±init_weights from the world's seed, weight k
// of the CPU's layout drawn as there and stored where the device keeps it.
@compute @workgroup_size(WORKGROUP_SIZE)
fn init_weights(@builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) n: vec3<u32>, @builtin(local_invocation_index) l: u32) {
    let i = group_index(wg, n) * WORKGROUP_SIZE + l;
    if i >= chunk.worlds {
        return;
    }
    let q = params[chunk.first_world + i];
    let at = i * WEIGHTS_PER_WORLD;
    let a = q.agent.init_weights;
    // Bound: WEIGHTS_PER_WORLD weights of a world.
    for (var k = 0u; k < WEIGHTS_PER_WORLD; k++) {
        var x = 0.0;
        if a > 0.0 {
            x = uniform_in(draw(q.seed, 0xffffffffu, k / 4u, STREAM_INIT)[k % 4u], -a, a);
        }
        weights[at + device_index(k)] = x;
    }
}
