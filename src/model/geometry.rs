//! Kinematics and overlap tests of the simulated robot (paper §2.1, docs/model.md §5).
//! Mirrored in `shaders/geometry.wgsl`.

use super::kernel::{Kernel, Portable};
use crate::records::WorldParams;

pub const DEG: f32 = std::f32::consts::PI / 180.0;

/// Hand position for joint angles (degrees): beta = 0 is a straight arm.
pub fn hand_position(w: &WorldParams, joints: [f32; 2]) -> [f32; 2] {
    hand_position_with(Portable, w, joints)
}

/// `hand_position` with the sine, cosine and multiply-adds of `k`.
#[inline(always)]
pub fn hand_position_with<K: Kernel>(k: K, w: &WorldParams, joints: [f32; 2]) -> [f32; 2] {
    let [sa, ca] = k.sin_cos(joints[0] * DEG);
    let [sab, cab] = k.sin_cos((joints[0] + joints[1]) * DEG);
    [
        k.madd(w.forearm, cab, k.madd(w.upper_arm, ca, w.shoulder_x)),
        k.madd(w.forearm, sab, k.madd(w.upper_arm, sa, w.shoulder_y)),
    ]
}

/// Two discs (centres, diameters) overlap.
pub fn discs_overlap(a: [f32; 2], da: f32, b: [f32; 2], db: f32) -> bool {
    let dx = a[0] - b[0];
    let dy = a[1] - b[1];
    let r = 0.5 * (da + db);
    dx * dx + dy * dy < r * r
}

/// A disc (centre, diameter) overlaps the axis-aligned square (centre, side).
pub fn disc_overlaps_square(c: [f32; 2], d: f32, sq: [f32; 2], side: f32) -> bool {
    let h = 0.5 * side;
    let dx = ((c[0] - sq[0]).abs() - h).max(0.0);
    let dy = ((c[1] - sq[1]).abs() - h).max(0.0);
    let r = 0.5 * d;
    dx * dx + dy * dy < r * r
}

pub fn on_table(w: &WorldParams, p: [f32; 2]) -> bool {
    p[0] >= w.table_x_min && p[0] <= w.table_x_max && p[1] >= w.table_y_min && p[1] <= w.table_y_max
}

/// Joint angles (degrees) that put the hand on `p`, if any lie within the joint range.
/// With beta in [0, 180] the elbow solution is unique.
pub fn inverse_kinematics(w: &WorldParams, p: [f32; 2]) -> Option<[f32; 2]> {
    let (x, y) = ((p[0] - w.shoulder_x) as f64, (p[1] - w.shoulder_y) as f64);
    let (l1, l2) = (w.upper_arm as f64, w.forearm as f64);
    let c = (x * x + y * y - l1 * l1 - l2 * l2) / (2.0 * l1 * l2);
    if !(-1.0..=1.0).contains(&c) {
        return None;
    }
    let b = c.acos();
    let mut a = y.atan2(x) - (l2 * b.sin()).atan2(l1 + l2 * b.cos());
    if a < -1e-9 {
        a += std::f64::consts::TAU;
    }
    let (a, b) = (a.to_degrees() as f32, b.to_degrees() as f32);
    let ok = |v: f32| v >= w.joint_min - 1e-3 && v <= w.joint_max + 1e-3;
    (ok(a) && ok(b)).then_some([a, b])
}

/// Fraction of the table's area the hand can reach (a 200 × 200 grid of cell centres).
pub fn reachable_fraction(w: &WorldParams) -> f64 {
    let n = 200;
    let mut hit = 0;
    for i in 0..n {
        for j in 0..n {
            let x = w.table_x_min + (w.table_x_max - w.table_x_min) * (i as f32 + 0.5) / n as f32;
            let y = w.table_y_min + (w.table_y_max - w.table_y_min) * (j as f32 + 0.5) / n as f32;
            hit += inverse_kinematics(w, [x, y]).is_some() as usize;
        }
    }
    hit as f64 / (n * n) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paper's world, configs/paper.toml's `[world]` (read here, not through
    /// `experiment::config`, which stands above the model).
    fn world() -> WorldParams {
        #[derive(serde::Deserialize)]
        struct Paper {
            world: WorldParams,
        }
        toml::from_str::<Paper>(include_str!("../../configs/paper.toml")).expect("configs/paper.toml's [world]").world
    }

    fn close(a: [f32; 2], b: [f32; 2]) -> bool {
        (a[0] - b[0]).abs() < 1e-5 && (a[1] - b[1]).abs() < 1e-5
    }

    #[test]
    fn forward_kinematics_known_poses() {
        let w = world();
        // Straight arm along +x: shoulder + 8.
        assert!(close(hand_position(&w, [0.0, 0.0]), [9.5, 0.0]));
        // Upper arm up, forearm bent back to the right angle: (1.5, 4) + (-4, 0).
        assert!(close(hand_position(&w, [90.0, 90.0]), [-2.5, 4.0]));
        // Fully folded: the hand is on the shoulder.
        assert!(close(hand_position(&w, [37.0, 180.0]), [1.5, 0.0]));
        // Straight up.
        assert!(close(hand_position(&w, [90.0, 0.0]), [1.5, 8.0]));
    }

    #[test]
    fn inverse_kinematics_round_trips() {
        let w = world();
        for &(a, b) in &[(10.0, 20.0), (90.0, 45.0), (150.0, 100.0), (45.0, 170.0)] {
            let p = hand_position(&w, [a, b]);
            let q = inverse_kinematics(&w, p).expect("reachable");
            assert!((q[0] - a).abs() < 1e-2 && (q[1] - b).abs() < 1e-2, "{a},{b} -> {q:?}");
        }
        assert!(inverse_kinematics(&w, [20.0, 0.0]).is_none());
    }

    #[test]
    fn paper_table_is_mostly_reachable() {
        // docs/model.md §5: about 95% from a shoulder at (1.5, 0); the front-right corner is not.
        let f = reachable_fraction(&world());
        assert!((0.90..0.99).contains(&f), "reachable {f}");
        assert!(inverse_kinematics(&world(), [3.5, 2.0]).is_none());
    }

    #[test]
    fn overlaps() {
        assert!(discs_overlap([0.0, 0.0], 0.5, [0.39, 0.0], 0.3));
        assert!(!discs_overlap([0.0, 0.0], 0.5, [0.41, 0.0], 0.3));
        // A disc of radius 0.15 beside a unit square (half side 0.5).
        assert!(disc_overlaps_square([0.64, 0.0], 0.3, [0.0, 0.0], 1.0));
        assert!(!disc_overlaps_square([0.66, 0.0], 0.3, [0.0, 0.0], 1.0));
        // Near a corner the distance is Euclidean: (0.6, 0.6) is 0.141 from the corner.
        assert!(disc_overlaps_square([0.6, 0.6], 0.3, [0.0, 0.0], 1.0));
        assert!(!disc_overlaps_square([0.62, 0.62], 0.3, [0.0, 0.0], 1.0));
    }
}
