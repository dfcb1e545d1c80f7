//! Geometry and coordinate frames: points, angles, homographies between pixel frames and
//! the similarity that maps reference-frame pixels to world metres.
//!
//! Transforms are named `<to>_from_<from>` so that a product reads right to left:
//! `frame_from_ref * ref_from_world` maps world points into a video frame.

use nalgebra::{Matrix3, Vector2, Vector3};

/// A 2-D point or vector (pixels or metres, as the name of the binding says).
pub type Vec2 = Vector2<f64>;

/// A plane projective transform, applied to column vectors `(x, y, 1)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Homography(pub Matrix3<f64>);

impl Homography {
    pub fn identity() -> Self {
        Homography(Matrix3::identity())
    }

    /// From the nine entries in row-major order (h11, h12, …, h33).
    pub fn from_row_major(h: [f64; 9]) -> Self {
        Homography(Matrix3::from_row_slice(&h))
    }

    /// The nine entries in row-major order, normalised so that h33 = 1 where possible.
    pub fn to_row_major(&self) -> [f64; 9] {
        let m = self.normalized().0;
        [
            m[(0, 0)],
            m[(0, 1)],
            m[(0, 2)],
            m[(1, 0)],
            m[(1, 1)],
            m[(1, 2)],
            m[(2, 0)],
            m[(2, 1)],
            m[(2, 2)],
        ]
    }

    /// The same transform scaled so that h33 = 1 (left alone when h33 is ~0).
    pub fn normalized(&self) -> Self {
        let s = self.0[(2, 2)];
        if s.abs() > 1e-12 {
            Homography(self.0 / s)
        } else {
            *self
        }
    }

    /// Maps a point; `None` when it lands on the line at infinity.
    pub fn apply(&self, p: Vec2) -> Option<Vec2> {
        let v = self.0 * Vector3::new(p.x, p.y, 1.0);
        (v.z.abs() > 1e-12).then(|| Vec2::new(v.x / v.z, v.y / v.z))
    }

    pub fn inverse(&self) -> Option<Self> {
        self.0.try_inverse().map(Homography)
    }

    /// `self * other`: first `other`, then `self`.
    pub fn compose(&self, other: &Homography) -> Self {
        Homography(self.0 * other.0)
    }

    /// A translation by `(tx, ty)`.
    pub fn translation(tx: f64, ty: f64) -> Self {
        Homography(Matrix3::new(1.0, 0.0, tx, 0.0, 1.0, ty, 0.0, 0.0, 1.0))
    }
}

/// Maps reference-frame pixels (y down) to world metres (origin at the intersection
/// centre, x right, y up in the reference image) and back: a pure scale and flip.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldFromRef {
    /// Metres per reference-frame pixel.
    pub m_per_px: f64,
    /// The intersection centre in reference-frame pixels.
    pub center_ref_px: Vec2,
}

impl WorldFromRef {
    pub fn world_from_ref(&self, p_ref: Vec2) -> Vec2 {
        Vec2::new(
            (p_ref.x - self.center_ref_px.x) * self.m_per_px,
            (self.center_ref_px.y - p_ref.y) * self.m_per_px,
        )
    }

    pub fn ref_from_world(&self, p_world: Vec2) -> Vec2 {
        Vec2::new(
            self.center_ref_px.x + p_world.x / self.m_per_px,
            self.center_ref_px.y - p_world.y / self.m_per_px,
        )
    }

    /// The homography ref_from_world.
    pub fn ref_from_world_h(&self) -> Homography {
        let k = 1.0 / self.m_per_px;
        Homography(Matrix3::new(
            k,
            0.0,
            self.center_ref_px.x,
            0.0,
            -k,
            self.center_ref_px.y,
            0.0,
            0.0,
            1.0,
        ))
    }
}

/// Wraps an angle to (-π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut x = a % t;
    if x <= -std::f64::consts::PI {
        x += t;
    } else if x > std::f64::consts::PI {
        x -= t;
    }
    x
}

/// Unit vector at `angle_rad` counter-clockwise from +x.
pub fn unit(angle_rad: f64) -> Vec2 {
    Vec2::new(angle_rad.cos(), angle_rad.sin())
}

/// The left-hand normal (rotated +90°, counter-clockwise in a y-up frame).
pub fn left_normal(v: Vec2) -> Vec2 {
    Vec2::new(-v.y, v.x)
}

/// The four corners of an oriented rectangle (front-left, front-right, rear-right,
/// rear-left) in the frame of `center`, with `heading_rad` measured in that frame.
pub fn box_corners(center: Vec2, heading_rad: f64, length: f64, width: f64) -> [Vec2; 4] {
    let f = unit(heading_rad) * (length / 2.0);
    let l = left_normal(unit(heading_rad)) * (width / 2.0);
    [
        center + f + l,
        center + f - l,
        center - f - l,
        center - f + l,
    ]
}

/// Whether `p` lies inside the convex polygon `poly` (either winding).
pub fn point_in_convex(poly: &[Vec2], p: Vec2) -> bool {
    let mut sign = 0.0f64;
    for i in 0..poly.len() {
        let a = poly[i];
        let b = poly[(i + 1) % poly.len()];
        let cross = (b - a).perp(&(p - a));
        if cross.abs() < 1e-12 {
            continue;
        }
        if sign == 0.0 {
            sign = cross.signum();
        } else if cross.signum() != sign {
            return false;
        }
    }
    true
}

/// The convex hull of `pts`, counter-clockwise in a y-up frame (Andrew's monotone chain).
pub fn convex_hull(pts: &[Vec2]) -> Vec<Vec2> {
    let mut p: Vec<Vec2> = pts.to_vec();
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let mut hull: Vec<Vec2> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let seq: Box<dyn Iterator<Item = &Vec2>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for q in seq {
            while hull.len() >= start + 2 {
                let (a, b) = (hull[hull.len() - 2], hull[hull.len() - 1]);
                if (b - a).perp(&(q - a)) > 0.0 {
                    break;
                }
                hull.pop();
            }
            hull.push(*q);
        }
        hull.pop();
    }
    hull
}

/// Whether two convex polygons overlap (separating-axis test; touching counts).
pub fn convex_overlap(p: &[Vec2], q: &[Vec2]) -> bool {
    let project = |poly: &[Vec2], n: Vec2| {
        poly.iter()
            .map(|x| n.dot(x))
            .fold((f64::MAX, f64::MIN), |(lo, hi), v| (lo.min(v), hi.max(v)))
    };
    for poly in [p, q] {
        for i in 0..poly.len() {
            let e = poly[(i + 1) % poly.len()] - poly[i];
            let n = Vec2::new(-e.y, e.x);
            let ((pa, pb), (qa, qb)) = (project(p, n), project(q, n));
            if pb < qa || qb < pa {
                return false;
            }
        }
    }
    true
}

/// The signed area of a polygon (positive when counter-clockwise in a y-up frame).
pub fn polygon_area(poly: &[Vec2]) -> f64 {
    (0..poly.len())
        .map(|i| poly[i].perp(&poly[(i + 1) % poly.len()]))
        .sum::<f64>()
        / 2.0
}

/// The intersection of two convex polygons (Sutherland–Hodgman clipping of `subject` by
/// each edge of `clip`); either winding, empty when they do not overlap.
pub fn convex_intersection(subject: &[Vec2], clip: &[Vec2]) -> Vec<Vec2> {
    if subject.len() < 3 || clip.len() < 3 {
        return Vec::new();
    }
    let orient = polygon_area(clip).signum();
    let mut out: Vec<Vec2> = subject.to_vec();
    for i in 0..clip.len() {
        let (a, b) = (clip[i], clip[(i + 1) % clip.len()]);
        let side = |p: &Vec2| (b - a).perp(&(p - a)) * orient;
        let input = std::mem::take(&mut out);
        for j in 0..input.len() {
            let (p, q) = (input[j], input[(j + 1) % input.len()]);
            let (sp, sq) = (side(&p), side(&q));
            if sp >= 0.0 {
                out.push(p);
            }
            if (sp >= 0.0) != (sq >= 0.0) {
                let t = sp / (sp - sq);
                out.push(p + (q - p) * t);
            }
        }
        if out.is_empty() {
            break;
        }
    }
    out
}

/// Intersection over union of two convex polygons, 0..1.
pub fn convex_iou(p: &[Vec2], q: &[Vec2]) -> f64 {
    let inter = polygon_area(&convex_intersection(p, q)).abs();
    let union = polygon_area(p).abs() + polygon_area(q).abs() - inter;
    if union <= 0.0 { 0.0 } else { inter / union }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn homography_inverse_round_trips() {
        let h = Homography::from_row_major([1.01, 0.02, 5.0, -0.01, 0.99, -3.0, 1e-6, -2e-6, 1.0]);
        let inv = h.inverse().unwrap();
        let p = Vec2::new(400.0, 300.0);
        let q = inv.apply(h.apply(p).unwrap()).unwrap();
        assert!((p - q).norm() < 1e-9);
        assert_eq!(h.to_row_major()[8], 1.0);
    }

    #[test]
    fn world_frame_is_y_up() {
        let w = WorldFromRef {
            m_per_px: 0.1,
            center_ref_px: Vec2::new(960.0, 540.0),
        };
        let up = w.world_from_ref(Vec2::new(960.0, 440.0));
        assert!((up - Vec2::new(0.0, 10.0)).norm() < 1e-12);
        let back = w.ref_from_world(up);
        assert!((back - Vec2::new(960.0, 440.0)).norm() < 1e-12);
        let viah = w.ref_from_world_h().apply(up).unwrap();
        assert!((viah - back).norm() < 1e-9);
    }

    #[test]
    fn angles_wrap() {
        assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-12);
    }

    #[test]
    fn hull_keeps_the_outside_points() {
        let pts = [
            Vec2::new(0.0, 0.0),
            Vec2::new(2.0, 0.0),
            Vec2::new(1.0, 1.0),
            Vec2::new(2.0, 2.0),
            Vec2::new(0.0, 2.0),
            Vec2::new(0.0, 0.0),
        ];
        let h = convex_hull(&pts);
        assert_eq!(h.len(), 4);
        assert!(!h.contains(&Vec2::new(1.0, 1.0)));
        let area: f64 = (0..h.len())
            .map(|i| h[i].perp(&h[(i + 1) % h.len()]))
            .sum::<f64>()
            / 2.0;
        assert!(
            (area - 4.0).abs() < 1e-12,
            "counter-clockwise, area 4: {area}"
        );
    }

    #[test]
    fn boxes_overlap_only_when_they_do() {
        let a = box_corners(Vec2::new(0.0, 0.0), 0.3, 4.0, 2.0);
        let b = box_corners(Vec2::new(3.0, 0.5), -0.4, 4.0, 2.0);
        let c = box_corners(Vec2::new(9.0, 0.0), 0.0, 4.0, 2.0);
        assert!(convex_overlap(&a, &b));
        assert!(!convex_overlap(&a, &c));
    }

    #[test]
    fn box_contains_its_centre() {
        let c = box_corners(Vec2::new(1.0, 2.0), 0.7, 4.5, 1.8);
        assert!(point_in_convex(&c, Vec2::new(1.0, 2.0)));
        assert!(!point_in_convex(&c, Vec2::new(5.0, 2.0)));
        assert!(((c[0] - c[3]).norm() - 4.5).abs() < 1e-12);
    }

    #[test]
    fn iou_of_boxes() {
        let a = box_corners(Vec2::new(0.0, 0.0), 0.0, 4.0, 2.0);
        assert!((convex_iou(&a, &a) - 1.0).abs() < 1e-12);
        // Shifted by half its length: overlap 2x2 of a union 4x2 + 4x2 - 4.
        let b = box_corners(Vec2::new(2.0, 0.0), 0.0, 4.0, 2.0);
        assert!((convex_iou(&a, &b) - 4.0 / 12.0).abs() < 1e-12);
        // Winding does not matter.
        let mut r = b.to_vec();
        r.reverse();
        assert!((convex_iou(&a, &r) - 4.0 / 12.0).abs() < 1e-12);
        let far = box_corners(Vec2::new(9.0, 0.0), 0.0, 4.0, 2.0);
        assert_eq!(convex_iou(&a, &far), 0.0);
        // A square and the same square turned 45 degrees: the octagon 8(sqrt2-1) of 4.
        let s = box_corners(Vec2::new(0.0, 0.0), 0.0, 2.0, 2.0);
        let t = box_corners(Vec2::new(0.0, 0.0), std::f64::consts::FRAC_PI_4, 2.0, 2.0);
        let inter = 8.0 * (2f64.sqrt() - 1.0);
        assert!((convex_iou(&s, &t) - inter / (8.0 - inter)).abs() < 1e-9);
    }
}
