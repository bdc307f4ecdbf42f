//! Small convex polygons on the ground (support polygons), without allocation.

/// Most vertices a polygon here has: the hull of two rectangular soles.
pub const MAX_VERTICES: usize = 8;

/// A convex polygon, vertices counter-clockwise, world frame, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConvexPolygon {
    vertices: [[f64; 2]; MAX_VERTICES],
    len: usize,
}

/// The axis-aligned box around `points`, `[x_min, x_max, y_min, y_max]` (in their frame; the
/// infinities for none).
#[must_use]
pub fn bounding_box(points: &[[f64; 2]]) -> [f64; 4] {
    points.iter().fold(
        [
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ],
        |b, p| {
            [
                b[0].min(p[0]),
                b[1].max(p[0]),
                b[2].min(p[1]),
                b[3].max(p[1]),
            ]
        },
    )
}

fn cross(o: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

impl ConvexPolygon {
    /// The convex hull of up to [`MAX_VERTICES`] points (Andrew's monotone chain); extra points
    /// are ignored.
    #[must_use]
    pub fn hull(points: &[[f64; 2]]) -> Self {
        let n = points.len().min(MAX_VERTICES);
        let mut p = [[0.0; 2]; MAX_VERTICES];
        p[..n].copy_from_slice(&points[..n]);
        p[..n].sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
        let mut h = [[0.0; 2]; 2 * MAX_VERTICES];
        let mut k = 0;
        for &q in &p[..n] {
            while k >= 2 && cross(h[k - 2], h[k - 1], q) <= 0.0 {
                k -= 1;
            }
            h[k] = q;
            k += 1;
        }
        let lower = k + 1;
        for &q in p[..n].iter().rev().skip(1) {
            while k >= lower && cross(h[k - 2], h[k - 1], q) <= 0.0 {
                k -= 1;
            }
            h[k] = q;
            k += 1;
        }
        let len = if n > 1 { (k - 1).min(MAX_VERTICES) } else { n };
        let mut vertices = [[0.0; 2]; MAX_VERTICES];
        vertices[..len].copy_from_slice(&h[..len]);
        Self { vertices, len }
    }

    /// The vertices, counter-clockwise.
    #[must_use]
    pub fn vertices(&self) -> &[[f64; 2]] {
        &self.vertices[..self.len]
    }

    /// Whether `p` is inside or on the border.
    #[must_use]
    pub fn contains(&self, p: [f64; 2]) -> bool {
        let v = self.vertices();
        (0..v.len()).all(|i| cross(v[i], v[(i + 1) % v.len()], p) >= -1e-15)
    }

    /// `p` if inside, else the closest point of the border.
    #[must_use]
    pub fn clip(&self, p: [f64; 2]) -> [f64; 2] {
        if self.len < 3 || self.contains(p) {
            return p;
        }
        let v = self.vertices();
        let mut best = v[0];
        let mut best_d = f64::INFINITY;
        for i in 0..v.len() {
            let (a, b) = (v[i], v[(i + 1) % v.len()]);
            let ab = [b[0] - a[0], b[1] - a[1]];
            let len2 = ab[0] * ab[0] + ab[1] * ab[1];
            let t = if len2 > 0.0 {
                (((p[0] - a[0]) * ab[0] + (p[1] - a[1]) * ab[1]) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let q = [a[0] + t * ab[0], a[1] + t * ab[1]];
            let d = (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2);
            if d < best_d {
                best_d = d;
                best = q;
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounding_box_of_points() {
        assert_eq!(
            bounding_box(&[[0.1, -0.2], [-0.3, 0.4], [0.0, 0.0]]),
            [-0.3, 0.1, -0.2, 0.4]
        );
    }

    #[test]
    fn hull_of_two_rectangles_and_clipping() {
        let pts = [
            [0.0, 0.0],
            [1.0, 0.0],
            [1.0, 1.0],
            [0.0, 1.0],
            [0.5, 0.5],
            [2.0, 0.2],
            [2.0, 0.8],
            [0.2, 0.3],
        ];
        let h = ConvexPolygon::hull(&pts);
        assert_eq!(h.vertices().len(), 6);
        assert!(h.contains([1.5, 0.5]));
        assert!(!h.contains([1.5, 0.95]));
        let c = h.clip([0.5, 2.0]);
        assert!((c[0] - 0.5).abs() < 1e-12 && (c[1] - 1.0).abs() < 1e-12);
        assert_eq!(h.clip([0.4, 0.4]), [0.4, 0.4]);
    }
}
