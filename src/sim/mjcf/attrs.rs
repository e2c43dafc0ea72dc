//! Attribute lookup with MJCF's `<default>` classes, and typed parsing of attribute values.
//!
//! An attribute of an element is resolved as MuJoCo does: the element's own value, else the
//! value in its class (the `class` attribute, else the nearest enclosing body's `childclass`,
//! else `main`), else in that class's ancestors, else the built-in default (the caller's).

use std::collections::HashMap;

use roxmltree::{Document, Node};

use super::error::{MjcfError, MjcfErrorKind};
use super::include::SourceMap;

/// The actuator elements: MuJoCo keeps one actuator default per class that all of them set.
pub(super) const ACTUATOR_TAGS: &[&str] = &[
    "general",
    "motor",
    "position",
    "velocity",
    "intvelocity",
    "damper",
    "cylinder",
    "muscle",
    "adhesion",
];

/// Where a message points: the source name and the document (for line and column).
#[derive(Clone, Copy)]
pub(super) struct Source<'a, 'input> {
    pub name: &'a str,
    pub doc: &'a Document<'input>,
    /// For a text expanded from `<include>`s: where each byte came from.
    pub map: Option<&'a SourceMap>,
}

impl<'a, 'input> Source<'a, 'input> {
    /// An error at byte offset `pos` of the text (of the file it came from, with includes).
    pub fn error_at(&self, pos: usize, kind: MjcfErrorKind) -> MjcfError {
        if let Some(map) = self.map {
            let (name, line, column) = map.locate(pos);
            return MjcfError { source_name: name.to_string(), line, column, kind };
        }
        let p = self.doc.text_pos_at(pos);
        MjcfError {
            source_name: self.name.to_string(),
            line: p.row,
            column: p.col,
            kind,
        }
    }

    /// An error at the start of `node`.
    pub fn error_node(&self, node: Node, kind: MjcfErrorKind) -> MjcfError {
        self.error_at(node.range().start, kind)
    }
}

/// One `<default>` class: its parent class and its element.
struct DefaultClass<'a, 'input> {
    parent: Option<&'a str>,
    node: Node<'a, 'input>,
}

/// All `<default>` classes of a model, by name. The top-level `<default>` is `main`.
pub(super) struct Defaults<'a, 'input> {
    classes: HashMap<&'a str, DefaultClass<'a, 'input>>,
}

/// The deepest `<default>` nesting accepted; deeper is refused rather than risk the stack.
const MAX_CLASS_DEPTH: usize = 256;

/// The name MuJoCo gives the top-level default class.
pub(super) const MAIN_CLASS: &str = "main";

impl<'a, 'input> Defaults<'a, 'input> {
    /// Collects the classes of every top-level `<default>` element (nested ones inherit from
    /// their parent). Errors: a nested default without `class`, a class defined twice.
    pub fn collect(src: &Source<'a, 'input>, root: Node<'a, 'input>) -> Result<Self, MjcfError> {
        let mut defaults = Defaults {
            classes: HashMap::new(),
        };
        for node in root.children().filter(|n| n.has_tag_name("default")) {
            defaults.add(src, node, None, 0)?;
        }
        Ok(defaults)
    }

    fn add(
        &mut self,
        src: &Source<'a, 'input>,
        node: Node<'a, 'input>,
        parent: Option<&'a str>,
        depth: usize,
    ) -> Result<(), MjcfError> {
        if depth >= MAX_CLASS_DEPTH {
            return Err(src.error_node(
                node,
                MjcfErrorKind::Unsupported(format!(
                    "default classes nested more than {MAX_CLASS_DEPTH} deep"
                )),
            ));
        }
        let name = match (node.attribute("class"), parent) {
            (Some(c), _) => c,
            (None, None) => MAIN_CLASS,
            (None, Some(_)) => {
                return Err(src.error_node(
                    node,
                    MjcfErrorKind::MissingAttribute {
                        element: "default".into(),
                        attribute: "class".into(),
                    },
                ))
            }
        };
        if self.classes.contains_key(name) {
            return Err(src.error_node(
                node,
                MjcfErrorKind::Invalid(format!("default class \"{name}\" is defined twice")),
            ));
        }
        self.classes.insert(name, DefaultClass { parent, node });
        for child in node.children().filter(|n| n.has_tag_name("default")) {
            self.add(src, child, Some(name), depth + 1)?;
        }
        Ok(())
    }

    /// Checks that `class` names a class, pointing at `at` otherwise.
    pub fn check_class(&self, src: &Source, class: &str, at: usize) -> Result<(), MjcfError> {
        if self.classes.contains_key(class) || class == MAIN_CLASS {
            Ok(())
        } else {
            Err(src.error_at(at, MjcfErrorKind::UnknownClass(class.to_string())))
        }
    }

    /// The value of `attribute` for an element of one of `tags` in `class` or its ancestors,
    /// with the byte offset of the value.
    fn lookup(&self, class: &str, tags: &[&str], attribute: &str) -> Option<(&'a str, usize)> {
        let mut current = Some(class);
        // A chain longer than the number of classes would be a cycle; classes are a tree, but
        // bound the walk anyway.
        let mut steps = 0;
        while let (Some(name), true) = (current, steps <= self.classes.len()) {
            let class = self.classes.get(name)?;
            let found = class
                .node
                .children()
                .filter(|n| n.is_element() && tags.contains(&n.tag_name().name()))
                .filter_map(|n| n.attribute_node(attribute))
                .next_back();
            if let Some(a) = found {
                return Some((a.value(), a.range_value().start));
            }
            current = class.parent;
            steps += 1;
        }
        None
    }
}

/// An element with its resolved default class: the place attributes are read from.
#[derive(Clone, Copy)]
pub(super) struct Element<'a, 'input> {
    pub node: Node<'a, 'input>,
    /// The element kinds whose defaults apply (the tag itself; every actuator tag for actuators).
    tags: &'a [&'a str],
    class: &'a str,
}

/// A raw attribute value and the byte offset where it starts.
#[derive(Clone, Copy)]
pub(super) struct Raw<'a> {
    pub name: &'a str,
    pub value: &'a str,
    pub pos: usize,
}

/// The attribute-reading context: source (for errors) and the default classes.
pub(super) struct Reader<'a, 'input> {
    pub src: Source<'a, 'input>,
    pub defaults: Defaults<'a, 'input>,
}

impl<'a, 'input> Reader<'a, 'input> {
    /// `node` in its class: its own `class` attribute, else `inherited` (the enclosing
    /// `childclass`), else `main`. `tags` are the element kinds whose defaults apply.
    pub fn element(
        &self,
        node: Node<'a, 'input>,
        tags: &'a [&'a str],
        inherited: &'a str,
    ) -> Result<Element<'a, 'input>, MjcfError> {
        let class = match node.attribute_node("class") {
            Some(a) => {
                self.defaults
                    .check_class(&self.src, a.value(), a.range_value().start)?;
                a.value()
            }
            None => inherited,
        };
        Ok(Element { node, tags, class })
    }

    /// The attribute on the element itself or in its default classes.
    pub fn raw(&self, el: &Element<'a, 'input>, name: &'a str) -> Option<Raw<'a>> {
        if let Some(a) = el.node.attribute_node(name) {
            return Some(Raw {
                name,
                value: a.value(),
                pos: a.range_value().start,
            });
        }
        self.defaults
            .lookup(el.class, el.tags, name)
            .map(|(value, pos)| Raw { name, value, pos })
    }

    /// The attribute on the element itself only (no defaults), as for `name` and `class`.
    pub fn own(&self, el: &Element<'a, 'input>, name: &'a str) -> Option<Raw<'a>> {
        el.node.attribute_node(name).map(|a| Raw {
            name,
            value: a.value(),
            pos: a.range_value().start,
        })
    }

    /// An error pointing at an attribute value.
    pub fn error(&self, raw: &Raw, kind: MjcfErrorKind) -> MjcfError {
        self.src.error_at(raw.pos, kind)
    }

    /// Error for a missing required attribute of `el`.
    pub fn missing(&self, el: &Element, attribute: &str) -> MjcfError {
        self.src.error_node(
            el.node,
            MjcfErrorKind::MissingAttribute {
                element: el.node.tag_name().name().to_string(),
                attribute: attribute.to_string(),
            },
        )
    }

    /// Between `min` and `max` finite numbers, whitespace-separated.
    pub fn numbers(&self, raw: &Raw, min: usize, max: usize) -> Result<Vec<f64>, MjcfError> {
        let bad = |expected: String| {
            self.error(
                raw,
                MjcfErrorKind::BadNumber {
                    attribute: raw.name.into(),
                    value: raw.value.into(),
                    expected,
                },
            )
        };
        let count = if min == max {
            format!("{min}")
        } else {
            format!("{min} to {max}")
        };
        let mut out = Vec::new();
        for word in raw.value.split_ascii_whitespace() {
            match word.parse::<f64>() {
                Ok(x) if x.is_finite() => out.push(x),
                _ => return Err(bad(format!("\"{word}\" is not a finite number"))),
            }
        }
        if out.len() < min || out.len() > max {
            return Err(bad(format!(
                "expected {count} numbers, found {}",
                out.len()
            )));
        }
        Ok(out)
    }

    /// An interval [lower, upper] from `min` or 2 numbers (one number: lower = upper), with
    /// lower ≤ upper.
    pub fn interval(&self, raw: &Raw, min: usize) -> Result<(f64, f64), MjcfError> {
        let v = self.numbers(raw, min, 2)?;
        let (lower, upper) = (v[0], *v.last().expect("at least one number"));
        if lower > upper {
            return Err(self.error(
                raw,
                MjcfErrorKind::BadNumber {
                    attribute: raw.name.into(),
                    value: raw.value.into(),
                    expected: "lower must not exceed upper".into(),
                },
            ));
        }
        Ok((lower, upper))
    }

    /// Exactly N numbers, if the attribute is present.
    pub fn array<const N: usize>(
        &self,
        el: &Element<'a, 'input>,
        name: &'a str,
    ) -> Result<Option<[f64; N]>, MjcfError> {
        match self.raw(el, name) {
            None => Ok(None),
            Some(raw) => {
                let v = self.numbers(&raw, N, N)?;
                let mut a = [0.0; N];
                a.copy_from_slice(&v);
                Ok(Some(a))
            }
        }
    }

    /// One number, or `default` when absent.
    pub fn number(
        &self,
        el: &Element<'a, 'input>,
        name: &'a str,
        default: f64,
    ) -> Result<f64, MjcfError> {
        Ok(self.array::<1>(el, name)?.map_or(default, |a| a[0]))
    }

    /// One non-negative number, or `default` when absent.
    pub fn nonnegative(
        &self,
        el: &Element<'a, 'input>,
        name: &'a str,
        default: f64,
    ) -> Result<f64, MjcfError> {
        let x = self.number(el, name, default)?;
        match self.raw(el, name) {
            Some(raw) if x < 0.0 => Err(self.error(
                &raw,
                MjcfErrorKind::BadNumber {
                    attribute: name.into(),
                    value: raw.value.into(),
                    expected: "must not be negative".into(),
                },
            )),
            _ => Ok(x),
        }
    }

    /// One of `choices` (returned as its index), or `default` (an index) when absent.
    pub fn keyword(
        &self,
        el: &Element<'a, 'input>,
        name: &'a str,
        choices: &[&str],
        default: usize,
    ) -> Result<usize, MjcfError> {
        match self.raw(el, name) {
            None => Ok(default),
            Some(raw) => choices.iter().position(|c| *c == raw.value).ok_or_else(|| {
                self.error(
                    &raw,
                    MjcfErrorKind::BadKeyword {
                        attribute: name.into(),
                        value: raw.value.into(),
                        expected: format!("one of {}", choices.join(", ")),
                    },
                )
            }),
        }
    }

    /// An error if `name` is set to anything but zeros: for attributes that change the physics
    /// in ways the model does not represent (e.g. a joint's `frictionloss`).
    pub fn reject_nonzero(&self, el: &Element<'a, 'input>, name: &'a str) -> Result<(), MjcfError> {
        match self.raw(el, name) {
            Some(raw) if self.numbers(&raw, 1, 6)?.iter().any(|&x| x != 0.0) => Err(self.error(
                &raw,
                MjcfErrorKind::Unsupported(format!("{name}=\"{}\" (not modelled)", raw.value)),
            )),
            _ => Ok(()),
        }
    }

    /// `true`/`false`, or `default` when absent.
    pub fn boolean(
        &self,
        el: &Element<'a, 'input>,
        name: &'a str,
        default: bool,
    ) -> Result<bool, MjcfError> {
        Ok(self.keyword(el, name, &["false", "true"], default as usize)? == 1)
    }
}
