// transcendental.wgsl: sin, cos and exp by polynomials whose precision Vulkan fixes, in place
// of the built-ins that it lets drift by 2^-11 and 3 + 2|x| ulp (src/model/transcendental.rs,
// which mirrors this operation for operation and bounds every contraction of it).

// [sin x, cos x]: x reduced by k pi/2 in three exact-product parts, then Cephes' sinf/cosf.
fn sin_cos(x: f32) -> vec2<f32> {
    let k = round(x * FRAC_2_PI);
    let r = -k * PIO2_1 + (-k * PIO2_0 + x);
    let rr = -k * PIO2_2 + r;
    let z = rr * rr;
    let s = ((SIN_C0 * z + SIN_C1) * z + SIN_C2) * (rr * z) + rr;
    let c = ((COS_C0 * z + COS_C1) * z + COS_C2) * (z * z) + (-0.5 * z + 1.0);
    switch i32(k) & 3 {
        case 0: { return vec2<f32>(s, c); }
        case 1: { return vec2<f32>(c, -s); }
        case 2: { return vec2<f32>(-s, -c); }
        default: { return vec2<f32>(-c, s); }
    }
}

// e^x: x clamped so that the result stays normal, reduced by k ln2 in two parts, Cephes'
// expf, scaled by 2^k through its exponent bits.
fn exp_poly(x: f32) -> f32 {
    let t = clamp(x, -EXP_CLAMP, EXP_CLAMP);
    let k = round(t * LOG2E);
    let r = -k * LN2_1 + (-k * LN2_0 + t);
    let p = ((((EXP_C0 * r + EXP_C1) * r + EXP_C2) * r + EXP_C3) * r + EXP_C4) * r + EXP_C5;
    let y = p * (r * r) + (r + 1.0);
    return y * bitcast<f32>(u32(i32(k) + 127) << 23u);
}
