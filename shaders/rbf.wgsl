// rbf.wgsl: Gaussian population codes over product grids and the windowed read-out and
// learning rule of a network (src/model/rbf.rs). Weights live in the `weights` binding of
// step.wgsl.

// One dimension's code: the factors of preferred values start .. start + WIN.
struct Dim {
    start: u32,
    f: array<f32, WIN>,
}

// rbf::exp2: 2^x for |x| <= 126 (0 below -126): the exponent from the bits, the fraction
// from Cephes' degree-6 polynomial on [-0.5, 0.5]; the same operations as the Rust.
// (Named apart from WGSL's builtin exp2, whose precision is the driver's.)
fn rbf_exp2(x: f32) -> f32 {
    if x < -126.0 {
        return 0.0;
    }
    let t = x + 0.5;
    let n = i32(t) - i32(t < f32(i32(t)));
    let f = x - f32(n);
    let p = ((((EXP2_C0 * f + EXP2_C1) * f + EXP2_C2) * f + EXP2_C3) * f + EXP2_C4) * f + EXP2_C5;
    return (1.0 + f * p) * bitcast<f32>(u32(n + 127) << 23u);
}

// The code of `x` on `n >= WIN` preferred values spread uniformly over [lo, hi]; inputs
// outside the range are coded as its nearest end.
fn dim(x: f32, lo: f32, hi: f32, n: u32) -> Dim {
    let h = (hi - lo) / f32(n - 1u);
    let u = clamp((x - lo) / h, 0.0, f32(n - 1u));
    // Nearest preferred value minus 2, kept inside [0, n - WIN].
    let c = u + 0.5 - f32(WIN / 2u);
    var start = 0u;
    if c > 0.0 {
        start = min(u32(c), n - WIN);
    }
    // f_i = 2^(-4 z_i^2) with z_i = z_0 - i: each factor is the last times r_i, and
    // r_{i+1} = r_i / 256 exactly.
    let z0 = u - f32(start);
    var d = Dim(start, array<f32, WIN>());
    d.f[0] = rbf_exp2(-4.0 * z0 * z0);
    var r = rbf_exp2(8.0 * z0 - 4.0);
    // Bound: WIN - 1 factors after the first.
    for (var i = 1u; i < WIN; i++) {
        d.f[i] = d.f[i - 1u] * r;
        r *= 1.0 / 256.0;
    }
    return d;
}

// Product windows over 2-D and 4-D grids: the unit at window index (i_0, .., i_{D-1}) is
// `base + sum_d (d.start + i_d) * stride_d`, with the last stride 1.
struct Window2 {
    base: u32,
    stride: vec2<u32>,
    d: array<Dim, 2>,
}

struct Window4 {
    base: u32,
    stride: vec4<u32>,
    d: array<Dim, 4>,
}

// A 2-D grid (n × n, row-major) at `base`.
fn grid2(base: u32, n: u32, a: Dim, b: Dim) -> Window2 {
    return Window2(base, vec2<u32>(n, 1u), array<Dim, 2>(a, b));
}

// A 4-D grid (n^4, row-major) at `base`.
fn grid4(base: u32, n: u32, d: array<Dim, 4>) -> Window4 {
    return Window4(base, vec4<u32>(n * n * n, n * n, n, 1u), d);
}

// Row r of a window (Window::for_each_row): WIN consecutive units along the last dimension
// from unit `u`, with activations `a * last.f[i]`.
struct Row {
    u: u32,
    a: f32,
}

const ROWS2: u32 = WIN;
const ROWS4: u32 = WIN * WIN * WIN;

fn row2(w: Window2, r: u32) -> Row {
    let d0 = w.d[0];
    return Row(w.base + (d0.start + r) * w.stride[0] + w.d[1].start, d0.f[r]);
}

// Rows in the order of rbf.rs's nested loops (i0, i1, i2), activations multiplied in that order.
fn row4(w: Window4, r: u32) -> Row {
    let i0 = r / (WIN * WIN);
    let i1 = r / WIN % WIN;
    let i2 = r % WIN;
    let u0 = w.base + (w.d[0].start + i0) * w.stride[0];
    let u1 = u0 + (w.d[1].start + i1) * w.stride[1];
    let a1 = w.d[0].f[i0] * w.d[1].f[i1];
    return Row(u1 + (w.d[2].start + i2) * w.stride[2] + w.d[3].start, a1 * w.d[2].f[i2]);
}

// `sum_i a_i b_i` over the units two codes of one dimension share.
fn dim_dot(da: Dim, db: Dim) -> f32 {
    let lo = max(da.start, db.start);
    let hi = min(da.start + WIN, db.start + WIN);
    var dot = 0.0;
    // Bound: hi - lo <= WIN, the units both windows cover.
    for (var i = lo; i < hi; i++) {
        dot += da.f[i - da.start] * db.f[i - db.start];
    }
    return dot;
}

// rbf::overlap: the change of a read-out at `b` after a learning step at `a`, a product of
// 1-D dot products (the same products as the Rust's running product from 1).
fn overlap2(a: Window2, b: Window2) -> f32 {
    if a.base != b.base {
        return 0.0;
    }
    return dim_dot(a.d[0], b.d[0]) * dim_dot(a.d[1], b.d[1]);
}

fn overlap4(a: Window4, b: Window4) -> f32 {
    if a.base != b.base {
        return 0.0;
    }
    return dim_dot(a.d[0], b.d[0]) * dim_dot(a.d[1], b.d[1]) * dim_dot(a.d[2], b.d[2]) * dim_dot(a.d[3], b.d[3]);
}

// One network's weights: `units` units of `outs` outputs each (unit-major), then one bias
// per output, from `off` in `weights`. Plays the role of rbf.rs's slice and const N.
struct Net {
    off: u32,
    units: u32,
    outs: u32,
}

// The biases: the read-outs before any unit is added.
fn eval_bias(net: Net) -> vec4<f32> {
    var acc = vec4<f32>(0.0);
    // Bound: net.outs <= 4 outputs (a constant once inlined).
    for (var j = 0u; j < net.outs; j++) {
        acc[j] = weights[net.off + net.units * net.outs + j];
    }
    return acc;
}

// Per-unit sums along the last dimension: entry i of a row holds output j in component j.
alias RowSums = array<vec4<f32>, WIN>;

// One row's weights from `w` in `weights`, output j of unit i in component j of entry i.
fn load_row(net: Net, w: u32) -> RowSums {
    var x = RowSums();
    // Bound: WIN units along the last dimension.
    for (var i = 0u; i < WIN; i++) {
        // Bound: net.outs <= 4 outputs (a constant once inlined).
        for (var j = 0u; j < net.outs; j++) {
            x[i][j] = weights[w + i * net.outs + j];
        }
    }
    return x;
}

// Adds `a w_ji` over one row's units to the row sums. The row's weights are all loaded before
// the first is used, so their loads are in flight together; the sums are rbf::eval's, in its
// order.
fn eval_row(net: Net, row: Row, acc: ptr<function, RowSums>) {
    let x = load_row(net, net.off + row.u * net.outs);
    // Bound: WIN units along the last dimension.
    for (var i = 0u; i < WIN; i++) {
        // Bound: net.outs <= 4 outputs (a constant once inlined).
        for (var j = 0u; j < net.outs; j++) {
            (*acc)[i][j] += row.a * x[i][j];
        }
    }
}

// The last dimension's factors, applied once to the row sums (the same for every row).
fn eval_last(net: Net, last: array<f32, WIN>, acc: RowSums, out: ptr<function, vec4<f32>>) {
    var f = last;
    var sums = acc;
    // Bound: WIN units along the last dimension.
    for (var i = 0u; i < WIN; i++) {
        // Bound: net.outs <= 4 outputs (a constant once inlined).
        for (var j = 0u; j < net.outs; j++) {
            (*out)[j] += f[i] * sums[i][j];
        }
    }
}

// `c_j f_i`: the change per unit activation along the last dimension.
fn learn_factors(c: vec4<f32>, last: array<f32, WIN>) -> RowSums {
    var f = last;
    var cf = RowSums();
    // Bound: WIN units along the last dimension.
    for (var i = 0u; i < WIN; i++) {
        cf[i] = c * f[i];
    }
    return cf;
}

// `w_ji += a c_j f_i` over one row's units. The row's WIN * outs weights are loaded first,
// then each gets its one `+ a c_j f_i` and is stored: one wait for memory per row, where one
// weight at a time each load waits for the store before it (the compiler cannot tell that
// the addresses differ).
fn learn_row(net: Net, row: Row, cf: RowSums) {
    var k = cf;
    let w = net.off + row.u * net.outs;
    let x = load_row(net, w);
    // Bound: WIN units along the last dimension.
    for (var i = 0u; i < WIN; i++) {
        // Bound: net.outs <= 4 outputs (a constant once inlined).
        for (var j = 0u; j < net.outs; j++) {
            weights[w + i * net.outs + j] = x[i][j] + row.a * k[i][j];
        }
    }
}

// `b_j += c_j` for the biases, all loaded before the first is stored.
fn learn_bias(net: Net, c: vec4<f32>) {
    let at = net.off + net.units * net.outs;
    let b = eval_bias(net);
    // Bound: net.outs <= 4 outputs (a constant once inlined).
    for (var j = 0u; j < net.outs; j++) {
        weights[at + j] = b[j] + c[j];
    }
}

// rbf::eval over two 2-D windows (eye, predictors) and over one 4-D window (arm).
fn eval_window2(net: Net, win: Window2, out: ptr<function, vec4<f32>>) {
    var acc = RowSums();
    // Bound: ROWS2 = WIN rows of a 2-D window.
    for (var r = 0u; r < ROWS2; r++) {
        eval_row(net, row2(win, r), &acc);
    }
    eval_last(net, win.d[1].f, acc, out);
}

fn eval2(net: Net, a: Window2, b: Window2) -> vec4<f32> {
    var out = eval_bias(net);
    eval_window2(net, a, &out);
    eval_window2(net, b, &out);
    return out;
}

fn eval4(net: Net, a: Window4) -> vec4<f32> {
    var out = eval_bias(net);
    var acc = RowSums();
    // Bound: ROWS4 = WIN^3 rows of a 4-D window.
    for (var r = 0u; r < ROWS4; r++) {
        eval_row(net, row4(a, r), &acc);
    }
    eval_last(net, a.d[3].f, acc, &out);
    return out;
}

// rbf::learn over the same windows.
fn learn_window2(net: Net, win: Window2, c: vec4<f32>) {
    let cf = learn_factors(c, win.d[1].f);
    // Bound: ROWS2 = WIN rows of a 2-D window.
    for (var r = 0u; r < ROWS2; r++) {
        learn_row(net, row2(win, r), cf);
    }
}

fn learn2(net: Net, a: Window2, b: Window2, c: vec4<f32>) {
    learn_window2(net, a, c);
    learn_window2(net, b, c);
    learn_bias(net, c);
}

fn learn4(net: Net, a: Window4, c: vec4<f32>) {
    let cf = learn_factors(c, a.d[3].f);
    // Bound: ROWS4 = WIN^3 rows of a 4-D window.
    for (var r = 0u; r < ROWS4; r++) {
        learn_row(net, row4(a, r), cf);
    }
    learn_bias(net, c);
}
