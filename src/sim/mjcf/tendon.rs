//! `<tendon>`: fixed tendons (`<fixed>` with `<joint joint coef>` children) become
//! [`Tendon`]s; spatial tendons are refused.

use roxmltree::Node;

use super::attrs::{Reader, MAIN_CLASS};
use super::error::{MjcfError, MjcfErrorKind};
use crate::sim::model::{JointType, Link};
use crate::sim::tendon::{Tendon, TendonJoint};

/// The tendons of one `<tendon>` section. `links` are the model's links (joints by name);
/// `autolimits` is the compiler's flag.
pub(super) fn parse_tendons<'a, 'input>(
    reader: &Reader<'a, 'input>,
    section: Node<'a, 'input>,
    links: &[Link],
    autolimits: bool,
) -> Result<Vec<Tendon>, MjcfError> {
    let mut out = Vec::new();
    for node in section.children().filter(Node::is_element) {
        match node.tag_name().name() {
            "fixed" => out.push(fixed(reader, node, links, autolimits)?),
            "spatial" => {
                return Err(reader.src.error_node(
                    node,
                    MjcfErrorKind::Unsupported("spatial tendons (only fixed tendons)".into()),
                ))
            }
            other => {
                return Err(reader.src.error_node(
                    node,
                    MjcfErrorKind::UnsupportedElement { element: other.into(), parent: "tendon".into() },
                ))
            }
        }
    }
    Ok(out)
}

fn fixed<'a, 'input>(
    reader: &Reader<'a, 'input>,
    node: Node<'a, 'input>,
    links: &[Link],
    autolimits: bool,
) -> Result<Tendon, MjcfError> {
    let el = reader.element(node, &["tendon"], MAIN_CLASS)?;
    reader.reject_nonzero(&el, "frictionloss")?;
    reader.reject_nonzero(&el, "armature")?;
    let name = reader.own(&el, "name").map_or(String::new(), |r| r.value.to_string());
    let mut joints = Vec::new();
    let mut springref_length = 0.0;
    for child in node.children().filter(Node::is_element) {
        if !child.has_tag_name("joint") {
            return Err(reader.src.error_node(
                child,
                MjcfErrorKind::UnsupportedElement { element: child.tag_name().name().into(), parent: "fixed".into() },
            ));
        }
        let jel = reader.element(child, &[], MAIN_CLASS)?;
        let jname = reader.own(&jel, "joint").ok_or_else(|| reader.missing(&jel, "joint"))?;
        let coef = reader.number(&jel, "coef", 0.0)?;
        let link = links.iter().find(|l| l.joint.name == jname.value).ok_or_else(|| {
            reader.error(&jname, MjcfErrorKind::Invalid(format!("no joint named \"{}\"", jname.value)))
        })?;
        if !matches!(link.joint.kind, JointType::Revolute | JointType::Prismatic) {
            return Err(reader.error(
                &jname,
                MjcfErrorKind::Invalid("a fixed tendon can only use hinge and slide joints".into()),
            ));
        }
        springref_length += coef * link.joint.target;
        joints.push(TendonJoint { q_index: link.joint.q_start, dof: link.joint.v_start, coef });
    }
    let lengthspring = match reader.raw(&el, "springlength") {
        None => (springref_length, springref_length),
        Some(raw) => match reader.interval(&raw, 1)? {
            // MuJoCo's default: the length at qpos_spring (the joints' springref).
            (lo, hi) if lo == -1.0 && hi == -1.0 => (springref_length, springref_length),
            band => band,
        },
    };
    let limited = match reader.keyword(&el, "limited", &["false", "true", "auto"], 2)? {
        0 => false,
        1 => true,
        _ => autolimits && reader.raw(&el, "range").is_some(),
    };
    let range = match (limited, reader.raw(&el, "range")) {
        (false, _) => None,
        (true, None) => {
            return Err(reader.src.error_node(node, MjcfErrorKind::Invalid("a limited tendon needs a range".into())))
        }
        (true, Some(raw)) => Some(reader.interval(&raw, 2)?),
    };
    Ok(Tendon {
        name,
        joints,
        stiffness: reader.nonnegative(&el, "stiffness", 0.0)?,
        damping: reader.nonnegative(&el, "damping", 0.0)?,
        lengthspring,
        range,
        limit_ke: 0.0,
        limit_kd: 0.0,
    })
}
