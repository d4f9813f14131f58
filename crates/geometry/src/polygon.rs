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

/// Area of the intersection of two convex polygons given counter-clockwise
/// (Sutherland–Hodgman clipping of `subject` by each edge of `clip`).
pub fn convex_intersection_area(subject: &[DVec2], clip: &[DVec2]) -> f64 {
    let mut output: Vec<DVec2> = subject.to_vec();
    let n = clip.len();
    for i in 0..n {
        if output.is_empty() {
            return 0.0;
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
    polygon_area(&output).max(0.0)
}
