//! The side view: shapes in world coordinates projected orthographically onto the x–z plane
//! (the camera looks along +y; world z is up, x to the right). Units are metres.

use nalgebra::{Isometry3, Point3, Vector3};

use crate::sim::kinematics::{forward_kinematics, Kinematics};
use crate::sim::model::{Model, ShapeKind};
use crate::sim::state::StateError;

/// A shape's silhouette in the x–z plane (metres).
#[derive(Clone, Debug, PartialEq)]
pub enum Silhouette {
    /// A disc: centre (x, z) and radius.
    Disc { centre: (f64, f64), radius: f64 },
    /// A closed convex polygon, counter-clockwise.
    Polygon(Vec<(f64, f64)>),
}

/// (x, z) of a world point.
fn side(p: &Vector3<f64>) -> (f64, f64) {
    (p.x, p.z)
}

/// The convex hull (Andrew's monotone chain), counter-clockwise, of at least one point.
pub fn convex_hull(mut pts: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    pts.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0);
    let mut hull: Vec<(f64, f64)> = Vec::with_capacity(2 * pts.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &(f64, f64)>> = if pass == 0 { Box::new(pts.iter()) } else { Box::new(pts.iter().rev()) };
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

/// The silhouettes of a capsule of `radius` between world points a and b: the two end discs
/// and the rectangle joining them (their union is the capsule's exact orthographic outline).
fn capsule(a: (f64, f64), b: (f64, f64), radius: f64) -> Vec<Silhouette> {
    let (dx, dz) = (b.0 - a.0, b.1 - a.1);
    let len = (dx * dx + dz * dz).sqrt();
    let mut out = vec![Silhouette::Disc { centre: a, radius }, Silhouette::Disc { centre: b, radius }];
    if len > 1e-9 {
        let (nx, nz) = (-dz / len * radius, dx / len * radius);
        out.push(Silhouette::Polygon(vec![(a.0 + nx, a.1 + nz), (a.0 - nx, a.1 - nz), (b.0 - nx, b.1 - nz), (b.0 + nx, b.1 + nz)]));
    }
    out
}

/// The side-view silhouettes of every shape of `model` at configuration q, in link and shape
/// order, each tagged with its link index.
pub fn silhouettes(model: &Model, q: &[f64]) -> Result<Vec<(usize, Silhouette)>, StateError> {
    let mut kin = Kinematics::<f64>::new(model);
    forward_kinematics(model, q, &mut kin)?;
    let mut out = Vec::new();
    for (i, link) in model.links.iter().enumerate() {
        let x = &kin.pose[i];
        let world = |shape_pose: &Isometry3<f64>, local: Vector3<f64>| {
            let in_link: Point3<f64> = shape_pose.transform_point(&local.into());
            x.transform_point(&in_link.coords)
        };
        for shape in &link.shapes {
            match shape.kind {
                ShapeKind::Sphere { radius } => {
                    out.push((i, Silhouette::Disc { centre: side(&world(&shape.pose, Vector3::zeros())), radius }));
                }
                ShapeKind::Capsule { radius, half_length } => {
                    let a = side(&world(&shape.pose, Vector3::new(-half_length, 0.0, 0.0)));
                    let b = side(&world(&shape.pose, Vector3::new(half_length, 0.0, 0.0)));
                    out.extend(capsule(a, b, radius).into_iter().map(|s| (i, s)));
                }
                ShapeKind::Box { half_extents: h } => {
                    let corners = (0..8)
                        .map(|k| {
                            let s = |bit: usize| if k >> bit & 1 == 1 { 1.0 } else { -1.0 };
                            side(&world(&shape.pose, Vector3::new(s(0) * h.x, s(1) * h.y, s(2) * h.z)))
                        })
                        .collect();
                    out.push((i, Silhouette::Polygon(convex_hull(corners))));
                }
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_square_with_interior_point() {
        let h = convex_hull(vec![(0.0, 0.0), (1.0, 0.0), (0.5, 0.5), (1.0, 1.0), (0.0, 1.0), (1.0, 1.0)]);
        assert_eq!(h, vec![(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]);
    }

    /// The cart-pole at q = 0: the cart box spans x ∈ [−0.25, 0.25], z ∈ 2.5 ± 0.1; the pole
    /// box rises from the hinge at 2.5 m to 3.5 m (half width 0.025).
    #[test]
    fn cartpole_side_view() {
        let model = crate::sim::mjcf::BuiltinModel::Cartpole.load().unwrap();
        let s = silhouettes(&model, &[0.0, 0.0]).unwrap();
        let bounds = |p: &Vec<(f64, f64)>| {
            let f = |g: fn(&(f64, f64)) -> f64, min: bool| p.iter().map(g).fold(if min { f64::INFINITY } else { f64::NEG_INFINITY }, if min { f64::min } else { f64::max });
            [f(|v| v.0, true), f(|v| v.0, false), f(|v| v.1, true), f(|v| v.1, false)]
        };
        let polys: Vec<[f64; 4]> = s.iter().filter_map(|(_, s)| if let Silhouette::Polygon(p) = s { Some(bounds(p)) } else { None }).collect();
        assert_eq!(polys.len(), 2);
        let close = |a: [f64; 4], b: [f64; 4]| a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-12);
        assert!(close(polys[0], [-0.25, 0.25, 2.4, 2.6]), "{:?}", polys[0]);
        assert!(close(polys[1], [-0.025, 0.025, 2.5, 3.5]), "{:?}", polys[1]);
    }
}
