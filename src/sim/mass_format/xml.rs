//! Reading MASS XML: the document with its source name (for positions in errors), required
//! attributes, numbers and `<Transformation>` elements.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use roxmltree::{Document, Node};

use super::error::{MassError, MassErrorKind};

/// The largest accepted max|RᵀR − I| of a `linear` matrix. MASS files write rotations to four
/// decimals (error ≈ 1e-4), and `human.xml` has one sloppy entry per femur (−0.21 where an
/// orthonormal matrix has ≈ −0.002; error 0.208). Up to 0.25 we take the nearest rotation; a
/// larger error means the matrix is not meant as a rotation.
const MAX_ORTHONORMALITY_ERROR: f64 = 0.25;

/// A parsed document and the name its errors carry.
pub(super) struct Source<'input> {
    pub name: String,
    pub doc: Document<'input>,
}

impl<'input> Source<'input> {
    /// Parses `text` (no DTD), checking that the root element is `<root>`.
    pub fn parse(text: &'input str, name: &str, root: &'static str) -> Result<Self, MassError> {
        let options = roxmltree::ParsingOptions { allow_dtd: false, ..Default::default() };
        let doc = Document::parse_with_options(text, options).map_err(|e| MassError {
            source_name: name.to_string(),
            line: e.pos().row,
            column: e.pos().col,
            kind: MassErrorKind::Xml(e.to_string()),
        })?;
        let source = Source { name: name.to_string(), doc };
        let element = source.doc.root_element();
        if !element.has_tag_name(root) {
            let found = element.tag_name().name().to_string();
            return Err(source.error_at(element, MassErrorKind::WrongRoot { found, expected: root }));
        }
        Ok(source)
    }

    /// An error at byte offset `pos`.
    pub fn error_pos(&self, pos: usize, kind: MassErrorKind) -> MassError {
        let p = self.doc.text_pos_at(pos);
        MassError { source_name: self.name.clone(), line: p.row, column: p.col, kind }
    }

    /// An error at the start of `node`.
    pub fn error_at(&self, node: Node, kind: MassErrorKind) -> MassError {
        self.error_pos(node.range().start, kind)
    }

    /// The value and byte offset of a required attribute.
    pub fn attribute<'a>(
        &self,
        node: Node<'a, 'input>,
        name: &'static str,
    ) -> Result<(&'a str, usize), MassError> {
        node.attribute_node(name).map(|a| (a.value(), a.range_value().start)).ok_or_else(|| {
            let element = node.tag_name().name().to_string();
            self.error_at(node, MassErrorKind::MissingAttribute { element, attribute: name })
        })
    }

    /// The one required child element `<child>`.
    pub fn child<'a>(
        &self,
        node: Node<'a, 'input>,
        child: &'static str,
    ) -> Result<Node<'a, 'input>, MassError> {
        node.children().find(|n| n.has_tag_name(child)).ok_or_else(|| {
            let element = node.tag_name().name().to_string();
            self.error_at(node, MassErrorKind::MissingElement { element, child })
        })
    }

    /// Exactly N whitespace-separated finite numbers in attribute `name`.
    pub fn numbers<const N: usize>(
        &self,
        node: Node,
        name: &'static str,
    ) -> Result<[f64; N], MassError> {
        let (value, pos) = self.attribute(node, name)?;
        let bad = |expected: String| {
            self.error_pos(
                pos,
                MassErrorKind::BadNumber { attribute: name, value: value.to_string(), expected },
            )
        };
        let mut out = [0.0; N];
        let mut count = 0;
        for word in value.split_ascii_whitespace() {
            match word.parse::<f64>() {
                Ok(x) if x.is_finite() => {
                    if count < N {
                        out[count] = x;
                    }
                    count += 1;
                }
                _ => return Err(bad(format!("\"{word}\" is not a finite number"))),
            }
        }
        if count != N {
            return Err(bad(format!("expected {N} numbers, found {count}")));
        }
        Ok(out)
    }

    /// One finite number in attribute `name`.
    pub fn number(&self, node: Node, name: &'static str) -> Result<f64, MassError> {
        Ok(self.numbers::<1>(node, name)?[0])
    }

    /// One number that must be > 0.
    pub fn positive(&self, node: Node, name: &'static str) -> Result<f64, MassError> {
        let x = self.number(node, name)?;
        self.check_positive(node, name, &[x])?;
        Ok(x)
    }

    /// Errors unless every value of attribute `name` is > 0.
    pub fn check_positive(&self, node: Node, name: &'static str, xs: &[f64]) -> Result<(), MassError> {
        if xs.iter().all(|&x| x > 0.0) {
            return Ok(());
        }
        let (value, pos) = self.attribute(node, name)?;
        let reason = "must be positive";
        Err(self.error_pos(
            pos,
            MassErrorKind::OutOfRange { attribute: name, value: value.to_string(), reason },
        ))
    }

    /// The `<Transformation linear="r11 r12 … r33" translation="x y z"/>` child of `node`: a
    /// frame in skeleton space, the 3×3 `linear` read row by row. A matrix with
    /// max|RᵀR − I| ≤ [`MAX_ORTHONORMALITY_ERROR`] and det > 0 becomes its nearest rotation
    /// (polar decomposition); anything else is an error.
    pub fn transformation(&self, node: Node) -> Result<Isometry3<f64>, MassError> {
        let t = self.child(node, "Transformation")?;
        let linear = Matrix3::from_row_slice(&self.numbers::<9>(t, "linear")?);
        let translation = Vector3::from(self.numbers::<3>(t, "translation")?);
        let error = (linear.transpose() * linear - Matrix3::identity()).abs().max();
        let reason = if linear.determinant() <= 0.0 {
            Some("the determinant is not positive (a reflection or singular)".to_string())
        } else if error > MAX_ORTHONORMALITY_ERROR {
            Some(format!(
                "not a rotation: max|RᵀR − I| = {error:.3} > {MAX_ORTHONORMALITY_ERROR}"
            ))
        } else {
            None
        };
        if let Some(reason) = reason {
            let (value, pos) = self.attribute(t, "linear")?;
            return Err(self.error_pos(pos, MassErrorKind::NotARotation { value: value.into(), reason }));
        }
        let rotation = Rotation3::from_matrix_eps(&linear, 1e-12, 0, Rotation3::identity());
        Ok(Isometry3::from_parts(
            Translation3::from(translation),
            UnitQuaternion::from_rotation_matrix(&rotation),
        ))
    }
}
