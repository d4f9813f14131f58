//! Convex polygon area and intersection in the plane (for rotated BEV overlap).

use glam::DVec2;

/// Signed shoelace area: positive for counter-clockwise vertices.
pub fn polygon_area(poly: &[DVec2]) -> f64 {
    let n = poly.len();
    if n < 3 {
        return 0.0;
    }
    let twice: f64 = (0..n).map(|i| poly[i].perp_dot(poly[(i + 1) % n])).sum();
    0.5 * twice
}

/// Area of the intersection of two convex polygons given counter-clockwise.
pub fn convex_intersection_area(subject: &[DVec2], clip: &[DVec2]) -> f64 {
    polygon_area(&convex_clip(subject, clip)).max(0.0)
}

/// The convex hull of `points`, counter-clockwise (positive [`polygon_area`]), without collinear
/// points (Andrew's monotone chain over the points sorted by x, then y).
pub fn convex_hull(points: &[DVec2]) -> Vec<DVec2> {
    let mut pts = points.to_vec();
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    let cross = |o: DVec2, a: DVec2, b: DVec2| (a - o).perp_dot(b - o);
    let mut hull: Vec<DVec2> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &DVec2>> =
            if pass == 0 { Box::new(pts.iter()) } else { Box::new(pts.iter().rev()) };
        for &p in iter {
            while hull.len() >= start + 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

/// The part of convex polygon `subject` inside convex polygon `clip`, both counter-clockwise
/// (Sutherland–Hodgman clipping by each edge of `clip`); empty when they do not overlap.
pub fn convex_clip(subject: &[DVec2], clip: &[DVec2]) -> Vec<DVec2> {
    let mut output: Vec<DVec2> = subject.to_vec();
    let n = clip.len();
    for i in 0..n {
        if output.is_empty() {
            return output;
        }
        let (a, b) = (clip[i], clip[(i + 1) % n]);
        let edge = b - a;
        let inside = |p: DVec2| edge.perp_dot(p - a) >= 0.0;
        let input = std::mem::take(&mut output);
        let m = input.len();
        for j in 0..m {
            let (p, q) = (input[j], input[(j + 1) % m]);
            let (p_in, q_in) = (inside(p), inside(q));
            if p_in {
                output.push(p);
            }
            if p_in != q_in {
                let dp = edge.perp_dot(p - a);
                let dq = edge.perp_dot(q - a);
                let t = dp / (dp - dq);
                output.push(p + (q - p) * t);
            }
        }
    }
    output
}
