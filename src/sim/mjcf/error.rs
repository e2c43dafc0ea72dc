//! The loader's error: which file, which line and column, and why.

/// What went wrong, without the position (see [`MjcfError`]).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum MjcfErrorKind {
    /// The file could not be read.
    #[error("cannot read the file: {0}")]
    Io(String),
    /// The text is not well-formed XML.
    #[error("not well-formed XML: {0}")]
    Xml(String),
    /// The root element is not `<mujoco>`.
    #[error("the root element is <{0}>, expected <mujoco>")]
    NotMujoco(String),
    /// An element this loader does not know, or does not support, in this place.
    #[error("unsupported element <{element}> inside <{parent}>")]
    UnsupportedElement { element: String, parent: String },
    /// A feature of MJCF outside the supported subset.
    #[error("unsupported: {0}")]
    Unsupported(String),
    /// A joint `type` other than free, ball, hinge and slide.
    #[error("unknown joint type \"{0}\" (expected free, ball, hinge or slide)")]
    UnknownJointType(String),
    /// A geom `type` other than sphere, capsule, box, cylinder, ellipsoid, mesh (and plane on
    /// static bodies).
    #[error(
        "unsupported geom type \"{0}\" (expected sphere, capsule, box, cylinder, ellipsoid or mesh)"
    )]
    UnknownGeomType(String),
    /// A required attribute is absent (also from the default classes).
    #[error("<{element}> needs the attribute \"{attribute}\"")]
    MissingAttribute { element: String, attribute: String },
    /// An attribute is not a finite number, or has the wrong count of numbers.
    #[error("attribute \"{attribute}\" = \"{value}\": {expected}")]
    BadNumber {
        attribute: String,
        value: String,
        expected: String,
    },
    /// An attribute's value is not one of the allowed keywords.
    #[error("attribute \"{attribute}\" = \"{value}\": expected {expected}")]
    BadKeyword {
        attribute: String,
        value: String,
        expected: String,
    },
    /// A quaternion (or rotation axis) of zero length.
    #[error("attribute \"{attribute}\" = \"{value}\": {reason}")]
    BadOrientation {
        attribute: String,
        value: String,
        reason: String,
    },
    /// A `class` or `childclass` naming no `<default>` class.
    #[error("unknown default class \"{0}\"")]
    UnknownClass(String),
    /// A joint placed directly on `<worldbody>`.
    #[error("the world body cannot have joints")]
    JointOnWorld,
    /// A mesh file (or inline mesh) that cannot be read or that MuJoCo's compiler would refuse.
    #[error("mesh {file}: {reason}")]
    Mesh { file: String, reason: String },
    /// Input that is well formed but physically or structurally invalid.
    #[error("{0}")]
    Invalid(String),
}

/// A loader error: the source name (file path or the name given to
/// [`load_str`](super::load_str)), the 1-based line and column, and the reason.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{source_name}:{line}:{column}: {kind}")]
pub struct MjcfError {
    /// The file path, or the name the caller gave the text.
    pub source_name: String,
    /// 1-based line of the offending element or attribute value (0 when there is no position,
    /// as for an unreadable file).
    pub line: u32,
    /// 1-based column.
    pub column: u32,
    /// The reason.
    pub kind: MjcfErrorKind,
}
