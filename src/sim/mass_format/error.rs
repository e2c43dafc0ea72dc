//! The MASS loader's error: which file, which line and column, and why.

/// What went wrong, without the position (see [`MassError`]).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum MassErrorKind {
    /// The file could not be read.
    #[error("cannot read the file: {0}")]
    Io(String),
    /// The text is not well-formed XML.
    #[error("not well-formed XML: {0}")]
    Xml(String),
    /// The root element is not the expected one (`<Skeleton>` or `<Muscle>`).
    #[error("the root element is <{found}>, expected <{expected}>")]
    WrongRoot { found: String, expected: &'static str },
    /// A required child element is absent.
    #[error("<{element}> needs a <{child}> child")]
    MissingElement { element: String, child: &'static str },
    /// A required attribute is absent.
    #[error("<{element}> needs the attribute \"{attribute}\"")]
    MissingAttribute { element: String, attribute: &'static str },
    /// An attribute is not a finite number, or has the wrong count of numbers.
    #[error("attribute \"{attribute}\" = \"{value}\": {expected}")]
    BadNumber { attribute: &'static str, value: String, expected: String },
    /// A number outside its allowed range (a mass, a size, f0 that is not positive).
    #[error("attribute \"{attribute}\" = \"{value}\": {reason}")]
    OutOfRange { attribute: &'static str, value: String, reason: &'static str },
    /// A joint `type` other than Free, Ball, Revolute, Prismatic and Fixed.
    #[error("unknown joint type \"{0}\" (expected Free, Ball, Revolute, Prismatic or Fixed)")]
    UnknownJointType(String),
    /// A body `type` other than Box.
    #[error("unsupported body type \"{0}\" (only Box is supported)")]
    UnsupportedBodyType(String),
    /// A `linear` matrix that is not (close to) a rotation.
    #[error("attribute \"linear\" = \"{value}\": {reason}")]
    NotARotation { value: String, reason: String },
    /// A revolute or prismatic joint without a usable axis.
    #[error("joint of \"{0}\" needs a non-zero \"axis\"")]
    BadAxis(String),
    /// A node whose parent is not an earlier node.
    #[error("node \"{node}\": parent \"{parent}\" is not a node defined before it")]
    UnknownParent { node: String, parent: String },
    /// A kept node whose parent the body filter removes (the tree would fall apart).
    #[error("node \"{node}\" is kept but its parent \"{parent}\" is filtered out")]
    OrphanedNode { node: String, parent: String },
    /// Two nodes with the same name.
    #[error("node \"{0}\" is defined twice")]
    DuplicateNode(String),
    /// A free joint below the root.
    #[error("node \"{0}\": a Free joint is only allowed on a root node")]
    FreeJointNotRoot(String),
    /// A waypoint on a body the skeleton does not have.
    #[error("waypoint on body \"{0}\", which is not a node of the skeleton")]
    UnknownBody(String),
    /// A muscle unit with fewer than two waypoints.
    #[error("muscle \"{0}\" has fewer than two waypoints")]
    TooFewWaypoints(String),
    /// The skeleton has no node.
    #[error("the skeleton has no <Node>")]
    EmptySkeleton,
}

/// A loader error: the source name (file path, or the name given to the text), the 1-based line
/// and column, and the reason.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{source_name}:{line}:{column}: {kind}")]
pub struct MassError {
    /// The file path, or the name the caller gave the text.
    pub source_name: String,
    /// 1-based line of the offending element or attribute value (0 when there is no position,
    /// as for an unreadable file).
    pub line: u32,
    /// 1-based column.
    pub column: u32,
    /// The reason.
    pub kind: MassErrorKind,
}
