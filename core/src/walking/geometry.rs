//! Planar poses of feet on the ground: x, y (m) and yaw (rad) in a parent frame.

use serde::{Deserialize, Serialize};

/// A pose on the ground plane: `parent_from_child` with translation `(x, y)` in m and `yaw` in rad.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose2 {
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
}

impl Pose2 {
    /// The pose `(x, y, yaw)`.
    #[must_use]
    pub const fn new(x: f64, y: f64, yaw: f64) -> Self {
        Self { x, y, yaw }
    }

    /// `parent_from_other = self ∘ child_from_other`.
    #[must_use]
    pub fn compose(&self, child_from_other: &Pose2) -> Pose2 {
        let [x, y] = self.transform_point([child_from_other.x, child_from_other.y]);
        Pose2::new(x, y, self.yaw + child_from_other.yaw)
    }

    /// A point given in the child frame, expressed in the parent frame.
    #[must_use]
    pub fn transform_point(&self, p: [f64; 2]) -> [f64; 2] {
        let [x, y] = self.rotate(p);
        [x + self.x, y + self.y]
    }

    /// A point given in the parent frame, expressed in the child frame.
    #[must_use]
    pub fn inverse_transform_point(&self, p: [f64; 2]) -> [f64; 2] {
        self.inverse_rotate([p[0] - self.x, p[1] - self.y])
    }

    /// A vector given in the child frame, rotated into the parent frame.
    #[must_use]
    pub fn rotate(&self, v: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.yaw.sin_cos();
        [c * v[0] - s * v[1], s * v[0] + c * v[1]]
    }

    /// A vector given in the parent frame, rotated into the child frame.
    #[must_use]
    pub fn inverse_rotate(&self, v: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.yaw.sin_cos();
        [c * v[0] + s * v[1], -s * v[0] + c * v[1]]
    }

    /// `child_from_parent`.
    #[must_use]
    pub fn inverse(&self) -> Pose2 {
        let [x, y] = self.inverse_rotate([-self.x, -self.y]);
        Pose2::new(x, y, -self.yaw)
    }

    /// The pose a share `t` of the way from `self` to `other` (positions linearly, the yaw along
    /// the short way, [`lerp_angle`]).
    #[must_use]
    pub fn lerp(&self, other: &Pose2, t: f64) -> Pose2 {
        Pose2::new(
            self.x + t * (other.x - self.x),
            self.y + t * (other.y - self.y),
            lerp_angle(self.yaw, other.yaw, t),
        )
    }
}

/// The angle a share `t` of the way from `a` to `b` along the short way, rad (not wrapped: `a`
/// at `t = 0`).
#[must_use]
pub fn lerp_angle(a: f64, b: f64, t: f64) -> f64 {
    a + t * wrap_angle(b - a)
}

/// Wraps an angle to (−π, π], rad.
#[must_use]
pub fn wrap_angle(a: f64) -> f64 {
    let w = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    if w <= -std::f64::consts::PI {
        w + std::f64::consts::TAU
    } else {
        w
    }
}

/// An axis-aligned rectangle in a foot frame: `x` in `[x_min, x_max]`, `y` in `[y_min, y_max]`, m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rect {
    pub x_min: f64,
    pub x_max: f64,
    pub y_min: f64,
    pub y_max: f64,
}

impl Rect {
    /// The corners, counter-clockwise from `(x_min, y_min)`.
    #[must_use]
    pub fn corners(&self) -> [[f64; 2]; 4] {
        [
            [self.x_min, self.y_min],
            [self.x_max, self.y_min],
            [self.x_max, self.y_max],
            [self.x_min, self.y_max],
        ]
    }

    /// The rectangle with `margin_m` taken off every side (m; clamped to `[0, half the shorter
    /// side]`, so the result is never inverted).
    #[must_use]
    pub fn shrunk(&self, margin_m: f64) -> Rect {
        let half = 0.5 * (self.x_max - self.x_min).min(self.y_max - self.y_min);
        let m = margin_m.max(0.0).min(half.max(0.0));
        Rect {
            x_min: self.x_min + m,
            x_max: self.x_max - m,
            y_min: self.y_min + m,
            y_max: self.y_max - m,
        }
    }

    /// Whether `p` lies inside or on the border (with `tol_m` slack).
    #[must_use]
    pub fn contains(&self, p: [f64; 2], tol_m: f64) -> bool {
        p[0] >= self.x_min - tol_m
            && p[0] <= self.x_max + tol_m
            && p[1] >= self.y_min - tol_m
            && p[1] <= self.y_max + tol_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shrunk_rect_loses_the_margin_on_every_side_and_never_inverts() {
        let r = Rect {
            x_min: -0.05,
            x_max: 0.05,
            y_min: -0.02,
            y_max: 0.03,
        };
        let s = r.shrunk(0.01);
        assert!((s.x_min + 0.04).abs() < 1e-12 && (s.x_max - 0.04).abs() < 1e-12);
        assert!((s.y_min + 0.01).abs() < 1e-12 && (s.y_max - 0.02).abs() < 1e-12);
        assert_eq!(r.shrunk(0.0), r);
        assert_eq!(r.shrunk(-1.0), r);
        let thin = r.shrunk(1.0);
        assert!((thin.y_min - thin.y_max).abs() < 1e-12 && thin.x_min < thin.x_max);
    }

    #[test]
    fn compose_and_inverse_round_trip() {
        let a = Pose2::new(0.1, -0.2, 0.7);
        let b = Pose2::new(-0.03, 0.05, -0.2);
        let ab = a.compose(&b);
        let back = a.inverse().compose(&ab);
        assert!((back.x - b.x).abs() < 1e-15 && (back.y - b.y).abs() < 1e-15);
        assert!((back.yaw - b.yaw).abs() < 1e-15);
        let p = [0.3, 0.4];
        let q = a.inverse_transform_point(a.transform_point(p));
        assert!((q[0] - p[0]).abs() < 1e-15 && (q[1] - p[1]).abs() < 1e-15);
    }

    #[test]
    fn wraps_angles() {
        assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-15);
    }
}
