//! `<include file="…"/>` (MuJoCo XML reference, "include"): the included file is a complete MJCF
//! document whose root `<mujoco>`'s children replace the `<include>` element. Paths are relative
//! to the including file's directory; includes nest; a file that includes itself, directly or
//! through others, is an error.
//!
//! The expansion is textual: [`expand_file`] returns one MJCF text and a [`SourceMap`] that
//! carries every byte of it back to its file, so an error anywhere names the file and line the
//! offending text came from.

use std::path::{Path, PathBuf};

use roxmltree::{Document, Node};

use super::error::{MjcfError, MjcfErrorKind};

/// The deepest include nesting accepted (a cycle is caught before; this bounds long chains).
const MAX_INCLUDE_DEPTH: usize = 64;

/// One file of an expanded model: its name (as given, for messages) and its text.
#[derive(Debug)]
struct File {
    name: String,
    text: String,
}

/// Where each byte of an expanded text comes from.
#[derive(Debug, Default)]
pub(super) struct SourceMap {
    files: Vec<File>,
    /// (start in the expanded text, file index, start in that file), ascending in the first.
    segments: Vec<(usize, usize, usize)>,
}

impl SourceMap {
    /// The file name, 1-based line and column (in characters) of byte `pos` of the expanded
    /// text.
    pub fn locate(&self, pos: usize) -> (&str, u32, u32) {
        let k = self.segments.partition_point(|s| s.0 <= pos).saturating_sub(1);
        let (start, file, offset) = self.segments[k];
        let f = &self.files[file];
        let at = (offset + pos - start).min(f.text.len());
        let before = &f.text[..at];
        let line = before.matches('\n').count() + 1;
        let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
        (&f.name, line as u32, column as u32)
    }
}

/// Parses `text` of file `name`, with errors naming it.
pub(super) fn parse<'t>(text: &'t str, name: &str) -> Result<Document<'t>, MjcfError> {
    let options = roxmltree::ParsingOptions {
        allow_dtd: false,
        ..Default::default()
    };
    Document::parse_with_options(text, options).map_err(|e| {
        let p = e.pos();
        MjcfError {
            source_name: name.to_string(),
            line: p.row,
            column: p.col,
            kind: MjcfErrorKind::Xml(e.to_string()),
        }
    })
}

fn error(name: &str, text: &str, pos: usize, kind: MjcfErrorKind) -> MjcfError {
    let map = SourceMap {
        files: vec![File { name: name.into(), text: text.into() }],
        segments: vec![(0, 0, 0)],
    };
    let (_, line, column) = map.locate(pos);
    MjcfError { source_name: name.into(), line, column, kind }
}

/// Reads the model file at `path` and expands its includes (module docs).
pub(super) fn expand_file(path: &Path) -> Result<(String, SourceMap), MjcfError> {
    let mut map = SourceMap::default();
    let mut out = String::new();
    let mut stack = Vec::new();
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| MjcfError {
        source_name: name.clone(),
        line: 0,
        column: 0,
        kind: MjcfErrorKind::Io(e.to_string()),
    })?;
    expand(path, name, text, false, &mut stack, &mut map, &mut out)?;
    Ok((out, map))
}

/// Appends file `path`'s text (all of it for the main file, the content of its root element
/// when `included`) to `out`, expanding its includes, and records the segments.
fn expand(
    path: &Path,
    name: String,
    text: String,
    included: bool,
    stack: &mut Vec<PathBuf>,
    map: &mut SourceMap,
    out: &mut String,
) -> Result<(), MjcfError> {
    let doc = parse(&text, &name)?;
    let root = doc.root_element();
    let (mut from, end) = match included {
        false => (0, text.len()),
        true => {
            if !root.has_tag_name("mujoco") {
                return Err(error(&name, &text, root.range().start, MjcfErrorKind::NotMujoco(root.tag_name().name().into())));
            }
            match (root.first_child(), root.last_child()) {
                (Some(a), Some(b)) => (a.range().start, b.range().end),
                _ => (0, 0),
            }
        }
    };
    let includes: Vec<(usize, usize, String, usize)> = root
        .descendants()
        .filter(|n| n.has_tag_name("include"))
        .map(|n: Node| {
            let file = n.attribute("file").map(str::to_string);
            (n.range().start, n.range().end, file.unwrap_or_default(), n.attribute_node("file").map_or(n.range().start, |a| a.range_value().start))
        })
        .collect();
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let canonical = path.canonicalize().unwrap_or_else(|_| path.to_path_buf());
    stack.push(canonical);
    let file_index = map.files.len();
    map.files.push(File { name: name.clone(), text: text.clone() });
    for (start, stop, file, at) in includes {
        if file.is_empty() {
            return Err(error(&name, &text, start, MjcfErrorKind::MissingAttribute { element: "include".into(), attribute: "file".into() }));
        }
        map.segments.push((out.len(), file_index, from));
        out.push_str(&text[from..start]);
        let child = dir.join(&file);
        let child_name = child.display().to_string();
        let child_canonical = child.canonicalize().unwrap_or_else(|_| child.clone());
        if stack.contains(&child_canonical) {
            return Err(error(&name, &text, at, MjcfErrorKind::Invalid(format!("<include file=\"{file}\"> includes itself (an include cycle)"))));
        }
        if stack.len() >= MAX_INCLUDE_DEPTH {
            return Err(error(&name, &text, at, MjcfErrorKind::Unsupported(format!("includes nested more than {MAX_INCLUDE_DEPTH} deep"))));
        }
        let child_text = std::fs::read_to_string(&child).map_err(|e| {
            error(&name, &text, at, MjcfErrorKind::Io(format!("included file {child_name}: {e}")))
        })?;
        expand(&child, child_name, child_text, true, stack, map, out)?;
        from = stop;
    }
    map.segments.push((out.len(), file_index, from));
    out.push_str(&text[from..end]);
    stack.pop();
    Ok(())
}
