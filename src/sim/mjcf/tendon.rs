//! `<tendon>`: fixed tendons (`<fixed>` with `<joint joint coef>` children) and spatial tendons
//! through sites (`<spatial>` with `<site site>` children) become [`Tendon`]s; a spatial
//! tendon's wrapping around geoms (`<geom>`) and pulleys (`<pulley>`) are refused.

use std::collections::HashMap;

use nalgebra::{Isometry3, Point3, Vector3};
use roxmltree::Node;

use super::attrs::{Reader, MAIN_CLASS};
use super::error::{MjcfError, MjcfErrorKind};
use crate::sim::model::{JointType, Link};
use crate::sim::tendon::{Site, Tendon, TendonJoint, TendonPath};

/// A named `<site>` as the body walk found it: its element, the default class in force there,
/// the link its body moves with (`None`: a static body) and the body frame in that link's frame
/// (in the world for a static body).
pub(super) struct SiteRef<'a, 'input> {
    pub node: Node<'a, 'input>,
    pub class: &'a str,
    pub link: Option<usize>,
    pub frame: Isometry3<f64>,
}

/// A parsed tendon, and whether its spring length is MuJoCo's default (`springlength`
/// unspecified or "-1 -1": the length at `qpos_spring`, which the caller computes once the
/// model is built).
pub(super) struct ParsedTendon {
    pub tendon: Tendon,
    pub default_springlength: bool,
}

/// The tendons of one `<tendon>` section. `links` are the model's links (joints by name),
/// `sites` the named sites; `autolimits` is the compiler's flag.
pub(super) fn parse_tendons<'a, 'input>(
    reader: &Reader<'a, 'input>,
    section: Node<'a, 'input>,
    links: &[Link],
    sites: &HashMap<String, SiteRef<'a, 'input>>,
    autolimits: bool,
) -> Result<Vec<ParsedTendon>, MjcfError> {
    let mut out = Vec::new();
    for node in section.children().filter(Node::is_element) {
        let path = match node.tag_name().name() {
            "fixed" => TendonPath::Fixed(fixed_path(reader, node, links)?),
            "spatial" => TendonPath::Spatial(spatial_path(reader, node, sites)?),
            other => {
                return Err(reader.src.error_node(
                    node,
                    MjcfErrorKind::UnsupportedElement { element: other.into(), parent: "tendon".into() },
                ))
            }
        };
        out.push(tendon(reader, node, path, autolimits)?);
    }
    Ok(out)
}

/// The attributes fixed and spatial tendons share (MuJoCo reads both from one table).
fn tendon<'a, 'input>(
    reader: &Reader<'a, 'input>,
    node: Node<'a, 'input>,
    path: TendonPath,
    autolimits: bool,
) -> Result<ParsedTendon, MjcfError> {
    let el = reader.element(node, &["tendon"], MAIN_CLASS)?;
    reader.reject_nonzero(&el, "frictionloss")?;
    reader.reject_nonzero(&el, "armature")?;
    let name = reader.own(&el, "name").map_or(String::new(), |r| r.value.to_string());
    let (lengthspring, default_springlength) = match reader.raw(&el, "springlength") {
        None => ((0.0, 0.0), true),
        Some(raw) => match reader.interval(&raw, 1)? {
            (lo, hi) if lo == -1.0 && hi == -1.0 => ((0.0, 0.0), true),
            band => (band, false),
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
    let tendon = Tendon {
        name,
        path,
        stiffness: reader.nonnegative(&el, "stiffness", 0.0)?,
        damping: reader.nonnegative(&el, "damping", 0.0)?,
        lengthspring,
        range,
        limit_ke: 0.0,
        limit_kd: 0.0,
    };
    Ok(ParsedTendon { tendon, default_springlength })
}

/// A `<fixed>` tendon's `<joint joint coef>` terms.
fn fixed_path<'a, 'input>(reader: &Reader<'a, 'input>, node: Node<'a, 'input>, links: &[Link]) -> Result<Vec<TendonJoint>, MjcfError> {
    let mut joints = Vec::new();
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
        joints.push(TendonJoint { q_index: link.joint.q_start, dof: link.joint.v_start, coef });
    }
    Ok(joints)
}

/// A `<spatial>` tendon's `<site site>` sequence (at least two), each placed on its body's link.
fn spatial_path<'a, 'input>(
    reader: &Reader<'a, 'input>,
    node: Node<'a, 'input>,
    sites: &HashMap<String, SiteRef<'a, 'input>>,
) -> Result<Vec<Site>, MjcfError> {
    let mut path = Vec::new();
    for child in node.children().filter(Node::is_element) {
        let refused = match child.tag_name().name() {
            "site" => None,
            "geom" => Some("spatial tendons wrapping around geoms (<geom> in <spatial>; only sites)"),
            "pulley" => Some("pulleys in spatial tendons (<pulley> in <spatial>; only sites)"),
            other => {
                return Err(reader.src.error_node(
                    child,
                    MjcfErrorKind::UnsupportedElement { element: other.into(), parent: "spatial".into() },
                ))
            }
        };
        if let Some(feature) = refused {
            return Err(reader.src.error_node(child, MjcfErrorKind::Unsupported(feature.into())));
        }
        let sel = reader.element(child, &[], MAIN_CLASS)?;
        let sname = reader.own(&sel, "site").ok_or_else(|| reader.missing(&sel, "site"))?;
        let site = sites.get(sname.value).ok_or_else(|| {
            reader.error(&sname, MjcfErrorKind::Invalid(format!("no site named \"{}\"", sname.value)))
        })?;
        let el = reader.element(site.node, &["site"], site.class)?;
        if let Some(raw) = reader.raw(&el, "fromto") {
            return Err(reader.error(&raw, MjcfErrorKind::Unsupported("a site placed by fromto in a spatial tendon (only pos)".into())));
        }
        let pos = reader.array::<3>(&el, "pos")?.map_or(Vector3::zeros(), Vector3::from);
        let local = (site.frame * Point3::from(pos)).coords;
        if !local.iter().all(|x| x.is_finite()) {
            return Err(reader.src.error_node(site.node, MjcfErrorKind::Invalid("the site's position overflows".into())));
        }
        path.push(Site { name: sname.value.to_string(), link: site.link, local });
    }
    if path.len() < 2 {
        return Err(reader.src.error_node(node, MjcfErrorKind::Invalid("a spatial tendon needs at least two sites".into())));
    }
    Ok(path)
}
