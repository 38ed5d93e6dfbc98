// geometry.wgsl: the arm's kinematics and the overlap tests of the sensors (src/model/geometry.rs).

fn vec2_of(a: array<f32, 2>) -> vec2<f32> {
    return vec2<f32>(a[0], a[1]);
}

fn array_of(v: vec2<f32>) -> array<f32, 2> {
    return array<f32, 2>(v.x, v.y);
}

// Hand position for joint angles (degrees): beta = 0 is a straight arm. The sine and cosine
// are transcendental.wgsl's, not the built-ins.
fn hand_position(w: WorldParams, joints: vec2<f32>) -> vec2<f32> {
    let a = sin_cos(joints.x * DEG);
    let ab = sin_cos((joints.x + joints.y) * DEG);
    return vec2<f32>(
        w.shoulder_x + w.upper_arm * a.y + w.forearm * ab.y,
        w.shoulder_y + w.upper_arm * a.x + w.forearm * ab.x,
    );
}

// Two discs (centres, diameters) overlap.
fn discs_overlap(a: vec2<f32>, da: f32, b: vec2<f32>, db: f32) -> bool {
    let dx = a.x - b.x;
    let dy = a.y - b.y;
    let r = 0.5 * (da + db);
    return dx * dx + dy * dy < r * r;
}

// A disc (centre, diameter) overlaps the axis-aligned square (centre, side).
fn disc_overlaps_square(c: vec2<f32>, d: f32, sq: vec2<f32>, side: f32) -> bool {
    let h = 0.5 * side;
    let dx = max(abs(c.x - sq.x) - h, 0.0);
    let dy = max(abs(c.y - sq.y) - h, 0.0);
    let r = 0.5 * d;
    return dx * dx + dy * dy < r * r;
}

fn on_table(w: WorldParams, q: vec2<f32>) -> bool {
    return q.x >= w.table_x_min && q.x <= w.table_x_max && q.y >= w.table_y_min && q.y <= w.table_y_max;
}
