//! The skeleton file: `<Skeleton>` with one `<Node name parent>` per body, each holding a
//! `<Body type="Box" mass size>` and a `<Joint type [axis lower upper]>`, both with a
//! `<Transformation>` giving their frame in skeleton space at rest.

use nalgebra::{Isometry3, Vector3};
use roxmltree::Node;

use super::error::{MassError, MassErrorKind};
use super::xml::Source;
use crate::sim::model::JointType;

/// One `<Node>` as read, frames still in MASS skeleton space (y-up).
pub(super) struct NodeSpec {
    pub name: String,
    /// `None` for `parent="None"`.
    pub parent: Option<String>,
    /// Byte offset of the node, for errors found while assembling.
    pub pos: usize,
    /// Body mass (kg).
    pub mass: f64,
    /// Full box extents along the body frame's axes (m).
    pub size: Vector3<f64>,
    /// The body (box) frame in skeleton space.
    pub body_frame: Isometry3<f64>,
    pub joint_kind: JointType,
    /// Axis in the joint frame (revolute/prismatic; zero when absent).
    pub axis: Vector3<f64>,
    /// First value of `lower`/`upper` (used for revolute and prismatic joints only).
    pub lower: Option<f64>,
    pub upper: Option<f64>,
    /// The joint frame in skeleton space.
    pub joint_frame: Isometry3<f64>,
}

fn joint_kind(src: &Source, joint: Node) -> Result<JointType, MassError> {
    let (value, pos) = src.attribute(joint, "type")?;
    Ok(match value {
        "Free" => JointType::Free,
        "Ball" => JointType::Ball,
        "Revolute" => JointType::Revolute,
        "Prismatic" => JointType::Prismatic,
        "Fixed" | "Weld" => JointType::Fixed,
        other => return Err(src.error_pos(pos, MassErrorKind::UnknownJointType(other.into()))),
    })
}

/// The first number of an optional `lower`/`upper` attribute (MASS writes three for ball
/// joints; the reference ignores those).
fn first_number(src: &Source, joint: Node, name: &'static str) -> Result<Option<f64>, MassError> {
    let Some(attribute) = joint.attribute_node(name) else { return Ok(None) };
    let word = attribute.value().split_ascii_whitespace().next().unwrap_or("");
    match word.parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(Some(x)),
        _ => Err(src.error_pos(
            attribute.range_value().start,
            MassErrorKind::BadNumber {
                attribute: name,
                value: attribute.value().into(),
                expected: format!("\"{word}\" is not a finite number"),
            },
        )),
    }
}

/// Reads every `<Node>` of the skeleton, in file order.
pub(super) fn read_nodes(src: &Source) -> Result<Vec<NodeSpec>, MassError> {
    let mut nodes = Vec::new();
    for node in src.doc.root_element().children().filter(|n| n.has_tag_name("Node")) {
        let name = src.attribute(node, "name")?.0.to_string();
        let parent = match src.attribute(node, "parent")?.0 {
            "None" => None,
            p => Some(p.to_string()),
        };
        let body = src.child(node, "Body")?;
        let (body_type, pos) = src.attribute(body, "type")?;
        if body_type != "Box" {
            return Err(src.error_pos(pos, MassErrorKind::UnsupportedBodyType(body_type.into())));
        }
        let mass = src.positive(body, "mass")?;
        let size = src.numbers::<3>(body, "size")?;
        src.check_positive(body, "size", &size)?;
        let joint = src.child(node, "Joint")?;
        let joint_kind = joint_kind(src, joint)?;
        let axis = match joint.attribute_node("axis") {
            Some(_) => Vector3::from(src.numbers::<3>(joint, "axis")?),
            None => Vector3::zeros(),
        };
        nodes.push(NodeSpec {
            pos: node.range().start,
            mass,
            size: Vector3::from(size),
            body_frame: src.transformation(body)?,
            joint_kind,
            axis,
            lower: first_number(src, joint, "lower")?,
            upper: first_number(src, joint, "upper")?,
            joint_frame: src.transformation(joint)?,
            name,
            parent,
        });
    }
    Ok(nodes)
}
