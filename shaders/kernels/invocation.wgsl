// invocation.wgsl: the invocation kernel, one invocation per world. Each invocation runs
// step.wgsl's step on its own world, walking every window row alone (docs/gpu.md: the lanes
// of a SIMD group read rows of different worlds).

var<private> p: Params;
var<private> s: WorldState;
var<private> m: BlockMetrics;
var<private> base: u32;

// The loop of step.rs's run_block, at most `chunk.steps` steps per dispatch.
@compute @workgroup_size(WORKGROUP_SIZE)
fn run_steps(@builtin(workgroup_id) wg: vec3<u32>, @builtin(num_workgroups) n: vec3<u32>, @builtin(local_invocation_index) l: u32) {
    let i = group_index(wg, n) * WORKGROUP_SIZE + l;
    if i >= chunk.worlds {
        return;
    }
    let world = chunk.first_world + i;
    s = states[world];
    if s.block_done == 1u {
        return;
    }
    p = params[world];
    m = metrics[world];
    base = i * WEIGHTS_PER_WORLD;
    // Bound: the uniform chunk.steps (steps_per_dispatch).
    for (var k = 0u; k < chunk.steps && s.block_done == 0u; k++) {
        step();
    }
    states[world] = s;
    metrics[world] = m;
    if s.block_done == 0u {
        atomicAdd(&running, 1u);
    }
    check_loops();
}
