//! Obstacles as parry2d shapes, and the polygon predicates that validation needs.
//!
//! A circle becomes a [`Ball`](parry2d_f64::shape::Ball). A simple polygon, convex or concave and
//! in either orientation, is triangulated (earcut) and the triangles are merged into convex parts
//! (parry's Hertel–Mehlhorn), each a [`ConvexPolygon`](parry2d_f64::shape::ConvexPolygon). A
//! `Polyline` would only be the boundary, and a segment lying wholly inside the solid would not
//! touch it; convex parts make the obstacle solid.

use parry2d_f64::bounding_volume::Aabb;
use parry2d_f64::math::{Pose, Vector};
use parry2d_f64::shape::SharedShape;

/// One convex piece of an obstacle, positioned in the world frame.
#[derive(Clone)]
pub struct ConvexPart {
    /// Where the shape sits (identity for polygons, whose vertices are in world coordinates).
    pub pose: Pose,
    /// A `Ball` or a `ConvexPolygon`.
    pub shape: SharedShape,
    /// The world-frame bounding box of the part.
    pub aabb: Aabb,
}

impl std::fmt::Debug for ConvexPart {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ConvexPart")
            .field("aabb", &self.aabb)
            .finish_non_exhaustive()
    }
}

/// The solid of one static obstacle: its convex parts and the outline it was built from.
#[derive(Clone, Debug)]
pub enum ObstacleShape {
    /// A disc.
    Circle {
        /// Centre.
        center: Vector,
        /// Radius.
        radius: f64,
        /// The single `Ball` part.
        part: ConvexPart,
    },
    /// A simple polygon split into convex parts.
    Polygon {
        /// The vertices, counter-clockwise (reoriented if given clockwise).
        outline: Vec<Vector>,
        /// The convex parts whose union is the polygon.
        parts: Vec<ConvexPart>,
        /// Bounding box of the whole polygon.
        aabb: Aabb,
    },
}

impl ObstacleShape {
    /// A disc of `radius` around `center`.
    pub fn circle(center: Vector, radius: f64) -> Self {
        let pose = Pose::from_translation(center);
        let shape = SharedShape::ball(radius);
        let aabb = shape.compute_aabb(&pose);
        ObstacleShape::Circle {
            center,
            radius,
            part: ConvexPart { pose, shape, aabb },
        }
    }

    /// A simple polygon (convex or concave, either orientation).
    ///
    /// Returns `None` when the polygon cannot be split into convex parts: fewer than three
    /// vertices, zero area, or a triangulation that does not cover its area (a self-intersecting
    /// outline). [`polygon_defect`] tells which.
    pub fn polygon(points: &[Vector]) -> Option<Self> {
        if polygon_defect(points).is_some() {
            return None;
        }
        let mut outline = points.to_vec();
        if signed_area(&outline) < 0.0 {
            outline.reverse();
        }
        let mut triangles: Vec<u32> = Vec::new();
        earcut::Earcut::new().earcut(
            outline.iter().map(|p| [p.x, p.y]),
            &[] as &[u32],
            &mut triangles,
        );
        let tri: Vec<[u32; 3]> = triangles
            .chunks_exact(3)
            .map(|t| [t[0], t[1], t[2]])
            .collect();
        // The triangulation of a simple polygon covers exactly its area.
        let covered: f64 = tri
            .iter()
            .map(|t| {
                signed_area(&[
                    outline[t[0] as usize],
                    outline[t[1] as usize],
                    outline[t[2] as usize],
                ])
                .abs()
            })
            .sum();
        let area = signed_area(&outline);
        if (covered - area).abs() > 1e-9 * area.max(1.0) {
            return None;
        }
        let mut parts = Vec::new();
        for convex in parry2d_f64::transformation::hertel_mehlhorn(&outline, &tri) {
            let shape = parry2d_f64::shape::ConvexPolygon::from_convex_polyline(convex)?;
            let shape = SharedShape::new(shape);
            let pose = Pose::IDENTITY;
            let aabb = shape.compute_aabb(&pose);
            parts.push(ConvexPart { pose, shape, aabb });
        }
        let aabb = Aabb::from_points(outline.iter().copied());
        Some(ObstacleShape::Polygon {
            outline,
            parts,
            aabb,
        })
    }

    /// The convex parts whose union is the obstacle.
    pub fn parts(&self) -> &[ConvexPart] {
        match self {
            ObstacleShape::Circle { part, .. } => std::slice::from_ref(part),
            ObstacleShape::Polygon { parts, .. } => parts,
        }
    }

    /// The polygon's area as triangles (a fan over each convex part), for drawing a filled
    /// shape; empty for a disc.
    pub fn triangles(&self) -> Vec<[Vector; 3]> {
        let ObstacleShape::Polygon { parts, .. } = self else {
            return Vec::new();
        };
        let mut out = Vec::new();
        for part in parts {
            if let Some(poly) = part.shape.as_convex_polygon() {
                let p = poly.points();
                for k in 1..p.len().saturating_sub(1) {
                    out.push([p[0], p[k], p[k + 1]]);
                }
            }
        }
        out
    }

    /// Bounding box of the obstacle.
    pub fn aabb(&self) -> Aabb {
        match self {
            ObstacleShape::Circle { part, .. } => part.aabb,
            ObstacleShape::Polygon { aabb, .. } => *aabb,
        }
    }

    /// Distance from `point` to the solid obstacle: 0 inside or on the boundary.
    pub fn distance_to_point(&self, point: Vector) -> f64 {
        self.parts()
            .iter()
            .map(|p| p.shape.distance_to_point(&p.pose, point, true))
            .fold(f64::INFINITY, f64::min)
    }
}

/// Twice-signed area halved: positive for counter-clockwise vertices.
pub fn signed_area(points: &[Vector]) -> f64 {
    let n = points.len();
    (0..n)
        .map(|i| {
            let (a, b) = (points[i], points[(i + 1) % n]);
            a.x * b.y - b.x * a.y
        })
        .sum::<f64>()
        * 0.5
}

/// Why a vertex list is not a simple polygon, or `None` when it is one.
pub fn polygon_defect(points: &[Vector]) -> Option<String> {
    let n = points.len();
    if n < 3 {
        return Some(format!("a polygon needs at least 3 points, got {n}"));
    }
    if let Some(i) = points
        .iter()
        .position(|p| !p.x.is_finite() || !p.y.is_finite())
    {
        return Some(format!("point {i} is not a finite number"));
    }
    for i in 0..n {
        if points[i] == points[(i + 1) % n] {
            return Some(format!("points {i} and {} coincide", (i + 1) % n));
        }
    }
    for i in 0..n {
        let (a, b) = (points[i], points[(i + 1) % n]);
        for j in i + 1..n {
            let (c, d) = (points[j], points[(j + 1) % n]);
            let adjacent = j == i + 1 || (i == 0 && j == n - 1);
            if adjacent {
                // Adjacent edges share one vertex; they must not fold back onto each other.
                let (shared, p, q) = if j == i + 1 { (b, a, d) } else { (a, b, c) };
                let (u, v) = (p - shared, q - shared);
                if u.perp_dot(v).abs() <= 1e-12 * u.length() * v.length() && u.dot(v) > 0.0 {
                    return Some(format!("edges {i} and {j} overlap"));
                }
            } else if segments_intersect(a, b, c, d) {
                return Some(format!(
                    "edges {i} and {j} intersect: the polygon is not simple"
                ));
            }
        }
    }
    let scale = points
        .iter()
        .fold(0.0f64, |m, p| m.max(p.x.abs()).max(p.y.abs()))
        .max(1.0);
    if signed_area(points).abs() <= 1e-12 * scale * scale {
        return Some("the polygon has zero area".to_owned());
    }
    None
}

/// Distance between segments `ab` and `cd`.
pub fn segment_distance(a: Vector, b: Vector, c: Vector, d: Vector) -> f64 {
    if segments_intersect(a, b, c, d) {
        return 0.0;
    }
    point_segment_distance(a, c, d)
        .min(point_segment_distance(b, c, d))
        .min(point_segment_distance(c, a, b))
        .min(point_segment_distance(d, a, b))
}

/// The distance from `p` to the segment `ab`.
pub fn point_segment_distance(p: Vector, a: Vector, b: Vector) -> f64 {
    let d = b - a;
    let l2 = d.length_squared();
    let t = if l2 > 0.0 {
        ((p - a).dot(d) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + d * t - p).length()
}

/// Whether the closed segments `ab` and `cd` share a point.
pub fn segments_intersect(a: Vector, b: Vector, c: Vector, d: Vector) -> bool {
    fn orient(p: Vector, q: Vector, r: Vector) -> f64 {
        (q - p).perp_dot(r - p)
    }
    fn on_segment(p: Vector, q: Vector, r: Vector) -> bool {
        r.x >= p.x.min(q.x) && r.x <= p.x.max(q.x) && r.y >= p.y.min(q.y) && r.y <= p.y.max(q.y)
    }
    let (d1, d2) = (orient(c, d, a), orient(c, d, b));
    let (d3, d4) = (orient(a, b, c), orient(a, b, d));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    (d1 == 0.0 && on_segment(c, d, a))
        || (d2 == 0.0 && on_segment(c, d, b))
        || (d3 == 0.0 && on_segment(a, b, c))
        || (d4 == 0.0 && on_segment(a, b, d))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64) -> Vector {
        Vector::new(x, y)
    }

    #[test]
    fn concave_u_is_split_into_convex_parts_that_cover_it() {
        // A U open to the top: the pocket (between x 2..8, y 2..10) is free space.
        let u = [
            v(0., 0.),
            v(10., 0.),
            v(10., 10.),
            v(8., 10.),
            v(8., 2.),
            v(2., 2.),
            v(2., 10.),
            v(0., 10.),
        ];
        let shape = ObstacleShape::polygon(&u).expect("simple polygon");
        assert!(shape.parts().len() >= 3);
        assert_eq!(
            shape.distance_to_point(v(1., 5.)),
            0.0,
            "inside the left arm"
        );
        assert!(
            (shape.distance_to_point(v(5., 6.)) - 3.0).abs() < 1e-9,
            "in the pocket"
        );
        // Clockwise input gives the same solid.
        let mut cw = u.to_vec();
        cw.reverse();
        let shape = ObstacleShape::polygon(&cw).expect("simple polygon");
        assert!((shape.distance_to_point(v(5., 6.)) - 3.0).abs() < 1e-9);
        // Its triangles cover its area (100 - 6·8 = 52) and none lies in the pocket.
        let triangles = shape.triangles();
        let area: f64 = triangles.iter().map(|t| signed_area(t).abs()).sum();
        assert!((area - 52.0).abs() < 1e-9, "{area}");
        for t in &triangles {
            let c = (t[0] + t[1] + t[2]) / 3.0;
            assert!(
                !(c.x > 2.0 && c.x < 8.0 && c.y > 2.0),
                "{c:?} is in the pocket"
            );
        }
        assert!(ObstacleShape::circle(v(0., 0.), 1.0).triangles().is_empty());
    }

    #[test]
    fn defects_are_named() {
        assert!(
            polygon_defect(&[v(0., 0.), v(1., 0.)])
                .unwrap()
                .contains("at least 3")
        );
        let bowtie = [v(0., 0.), v(10., 10.), v(10., 0.), v(0., 10.)];
        assert!(polygon_defect(&bowtie).unwrap().contains("not simple"));
        assert!(ObstacleShape::polygon(&bowtie).is_none());
        let flat = [v(0., 0.), v(1., 0.), v(2., 0.)];
        assert!(polygon_defect(&flat).is_some());
        assert!(polygon_defect(&[v(0., 0.), v(4., 0.), v(4., 4.)]).is_none());
    }
}
