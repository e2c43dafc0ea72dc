//! The muscle file: `<Muscle>` with one `<Unit name f0 lm lt pen_angle lmax>` per muscle–tendon
//! unit, each with its `<Waypoint body p>` path, positions in skeleton space at rest.

use nalgebra::Vector3;

use super::error::{MassError, MassErrorKind};
use super::xml::Source;

/// A waypoint as read: the body name, its offset (for errors) and the skeleton-space position.
pub(super) struct WaypointSpec {
    pub body: String,
    pub pos: usize,
    pub point: Vector3<f64>,
}

/// One `<Unit>` as read.
pub(super) struct UnitSpec {
    pub name: String,
    pub f0: f64,
    pub lm: f64,
    pub lt: f64,
    pub pen_angle: f64,
    pub lmax: f64,
    pub waypoints: Vec<WaypointSpec>,
}

/// Reads every `<Unit>`, in file order. Errors: f0 ≤ 0, a non-finite parameter, fewer than two
/// waypoints.
pub(super) fn read_units(src: &Source) -> Result<Vec<UnitSpec>, MassError> {
    let mut units = Vec::new();
    for unit in src.doc.root_element().children().filter(|n| n.has_tag_name("Unit")) {
        let name = src.attribute(unit, "name")?.0.to_string();
        let mut waypoints = Vec::new();
        for w in unit.children().filter(|n| n.has_tag_name("Waypoint")) {
            waypoints.push(WaypointSpec {
                body: src.attribute(w, "body")?.0.to_string(),
                pos: w.range().start,
                point: Vector3::from(src.numbers::<3>(w, "p")?),
            });
        }
        if waypoints.len() < 2 {
            return Err(src.error_at(unit, MassErrorKind::TooFewWaypoints(name)));
        }
        units.push(UnitSpec {
            f0: src.positive(unit, "f0")?,
            lm: src.number(unit, "lm")?,
            lt: src.number(unit, "lt")?,
            pen_angle: src.number(unit, "pen_angle")?,
            lmax: src.number(unit, "lmax")?,
            name,
            waypoints,
        });
    }
    Ok(units)
}
