//! Scene composition: `include` other RON files and override their fields.
//!
//! A scene (or any file it includes) may start with an `include` field naming other scene
//! fragments, resolved relative to the including file:
//!
//! ```ron
//! Scene(
//!     include: ["cells/sdh_sim.ron"],
//!     name: "lettuce_sim",
//!     controller: (hold_s: 3.0),   // only this field of the included controller changes
//! )
//! ```
//!
//! Fragments are merged in order, then the file's own fields on top. Merging is by field:
//! two structs (`(a: 1, b: 2)`, `Name(a: 1)`) merge field by field, recursively; two values of
//! the same newtype variant (`Sim((…))`, `Some((…))`) merge their contents; anything else
//! (numbers, strings, lists, a different variant) is replaced whole.
//!
//! The merged text is handed to the RON parser as one document, with a map from every byte
//! back to the file and position it came from: a type error in an included file is reported
//! at its line in that file, and so is a value error found after parsing ([`Composed::locate`]).
//! Paths written in a fragment resolve against that fragment's folder
//! ([`Composed::origin_of`]).

mod ron_tree;

use crate::error::SceneIssue;
use ron_tree::*;
use std::path::{Path, PathBuf};

/// Most nested includes followed before giving up (a cycle is reported before this).
const MAX_DEPTH: usize = 16;

/// A byte range of the composed text and where it came from.
#[derive(Debug, Clone, Copy)]
struct Segment {
    start: usize,
    end: usize,
    file: usize,
    source_start: usize,
}

/// A field of the composed scene: its dotted path and where its key was written (the last
/// definition, the one that wins).
#[derive(Debug, Clone)]
struct FieldOrigin {
    path: String,
    file: usize,
    offset: usize,
    /// Offset of the key in the composed text.
    composed: usize,
}

/// A composed scene document.
#[derive(Debug, Clone, Default)]
pub struct Composed {
    /// The merged RON text.
    pub text: String,
    files: Vec<(PathBuf, String)>,
    segments: Vec<Segment>,
    fields: Vec<FieldOrigin>,
}

/// Reads a scene file; a FIFO, a device or a folder is refused before it is opened (reading
/// a FIFO would block for ever), and so is a file too large to be a scene.
fn read_regular(path: &Path) -> std::io::Result<String> {
    let m = std::fs::metadata(path)?;
    if !m.is_file() {
        return Err(std::io::Error::other("not a regular file"));
    }
    if m.len() > 16 << 20 {
        return Err(std::io::Error::other(format!("{} bytes; a scene is at most 16 MiB", m.len())));
    }
    std::fs::read_to_string(path)
}

impl Composed {
    /// Reads `path` and everything it includes.
    pub fn load(path: &Path) -> Result<Self, Vec<SceneIssue>> {
        let text = read_regular(path).map_err(|e| vec![issue(path, 1, 1, format!("cannot read scene: {e}"))])?;
        Self::from_str_at(&text, path)
    }

    /// Composes scene text that lives at `path`.
    pub fn from_str_at(text: &str, path: &Path) -> Result<Self, Vec<SceneIssue>> {
        let mut c = Composed::default();
        let mut stack = Vec::new();
        let root = c.fragment(text.to_owned(), path, &mut stack, None)?;
        let mut prefix = String::new();
        // Inner attributes (`#![enable(…)]`) of the top file stay at the top.
        let attrs = leading_attributes(&c.files[0].1);
        if attrs.end > attrs.start {
            c.push_source(&mut prefix, Span { file: 0, start: attrs.start, end: attrs.end });
            prefix.push('\n');
        }
        let mut out = prefix;
        c.emit(&root, "", 0, &mut out);
        c.text = out;
        Ok(c)
    }

    /// The file, line and column (1-based) of byte `offset` of the composed text.
    pub fn position(&self, offset: usize) -> (PathBuf, usize, usize) {
        let seg = self.segments.iter().rev().find(|s| s.start <= offset).copied().unwrap_or(Segment { start: 0, end: 0, file: 0, source_start: 0 });
        let within = offset.saturating_sub(seg.start).min(seg.end.saturating_sub(seg.start));
        let (file, text) = &self.files[seg.file];
        let (line, col) = line_col(text, seg.source_start + within);
        (file.clone(), line, col)
    }

    /// The byte offset in the composed text of a line and column (RON columns count
    /// characters); past the end, the text's length.
    fn offset_of_line_col(&self, line: usize, col: usize) -> usize {
        let mut offset = 0;
        for (i, l) in self.text.split_inclusive('\n').enumerate() {
            if i + 1 == line {
                return offset + l.char_indices().nth(col.saturating_sub(1)).map_or(l.len(), |(b, _)| b);
            }
            offset += l.len();
        }
        self.text.len()
    }

    /// The position of a composed-text line and column (what the RON parser reports).
    pub fn position_of_line_col(&self, line: usize, col: usize) -> (PathBuf, usize, usize) {
        self.position(self.offset_of_line_col(line, col).min(self.text.len().saturating_sub(1)))
    }

    /// The composed text from `(line, col)` on.
    pub fn text_at_line_col(&self, line: usize, col: usize) -> &str {
        let offset = self.offset_of_line_col(line, col);
        self.text.get(offset.min(self.text.len())..).unwrap_or("")
    }

    /// The dotted path of the field whose value holds the composed-text line and column (what
    /// a RON error reports), if any, descending into a list of structs written as the field's
    /// value: `food.types[1].friction` rather than `food.types` for an error inside the second
    /// feed entry.
    pub fn field_path_at_line_col(&self, line: usize, col: usize) -> Option<String> {
        self.field_path_at_offset(self.offset_of_line_col(line, col))
    }

    /// [`Composed::field_path_at_line_col`] at a byte offset of the composed text.
    pub fn field_path_at_offset(&self, offset: usize) -> Option<String> {
        let f = self.fields.iter().filter(|f| f.composed <= offset).max_by_key(|f| f.composed)?;
        let tail = self.text.get(f.composed..offset.min(self.text.len()))?;
        Some(match list_entry_field(tail) {
            Some((index, Some(field))) => format!("{}[{index}].{field}", f.path),
            Some((index, None)) => format!("{}[{index}]", f.path),
            None => f.path.clone(),
        })
    }

    /// Where a dotted field path (`learner.actions.max_n`) was written: the deepest defined
    /// prefix of the path, or the top of the scene file. List indices (`food.types[2].mass`)
    /// locate the list.
    pub fn locate(&self, path: &str) -> (PathBuf, usize, usize) {
        let mut probe = String::with_capacity(path.len());
        let mut depth = 0;
        for c in path.chars() {
            match c {
                '[' => depth += 1,
                ']' => depth -= 1,
                _ if depth == 0 => probe.push(c),
                _ => {}
            }
        }
        loop {
            if let Some(f) = self.fields.iter().rev().find(|f| f.path == probe) {
                let (file, text) = &self.files[f.file];
                let (line, col) = line_col(text, f.offset);
                return (file.clone(), line, col);
            }
            match probe.rfind('.') {
                Some(i) => probe.truncate(i),
                None => return (self.files[0].0.clone(), 1, 1),
            }
        }
    }

    /// The byte offset in the composed text of `value`, the text of top-level field `field`'s
    /// value (the first match after the field's key; 0 when it is not there).
    pub fn value_offset(&self, field: &str, value: &str) -> usize {
        let key = self.fields.iter().rev().find(|f| f.path == field).map_or(0, |f| f.composed);
        self.text.get(key..).and_then(|t| t.find(value)).map_or(key, |i| key + i)
    }

    /// The file that defined a field (for paths written in it); the scene file if unknown.
    pub fn origin_of(&self, path: &str) -> &Path {
        self.fields.iter().rev().find(|f| f.path == path).map_or(&self.files[0].0, |f| &self.files[f.file].0)
    }

    /// Every file read, the scene first.
    pub fn files(&self) -> impl Iterator<Item = &Path> {
        self.files.iter().map(|(p, _)| p.as_path())
    }

    fn fragment(&mut self, text: String, path: &Path, stack: &mut Vec<PathBuf>, from: Option<(&Path, usize, usize)>) -> Result<Node, Vec<SceneIssue>> {
        let canonical = path.canonicalize().unwrap_or_else(|_| path.to_owned());
        if stack.contains(&canonical) {
            let (f, l, c) = from.map_or((path.to_owned(), 1, 1), |(f, l, c)| (f.to_owned(), l, c));
            return Err(vec![issue(&f, l, c, format!("include: {} includes itself (through {})", path.display(), chain(stack)))]);
        }
        if stack.len() >= MAX_DEPTH {
            let (f, l, c) = from.map_or((path.to_owned(), 1, 1), |(f, l, c)| (f.to_owned(), l, c));
            return Err(vec![issue(&f, l, c, format!("include: more than {MAX_DEPTH} nested includes"))]);
        }
        let file = self.files.len();
        self.files.push((path.to_owned(), text));
        let parsed = {
            let text = &self.files[file].1;
            let start = leading_attributes(text).end;
            Parser { text, file }.document(start)
        };
        let root = parsed.map_err(|(offset, message)| {
            let (line, col) = line_col(&self.files[file].1, offset);
            vec![issue(path, line, col, message)]
        })?;
        let Node::Struct { name, mut fields } = root else {
            let (line, col) = line_col(&self.files[file].1, 0);
            return Err(vec![issue(path, line, col, "a scene is a struct: `Scene(name: …, …)`".into())]);
        };
        let Some(at) = fields.iter().position(|(k, _)| self.slice(*k) == "include") else {
            return Ok(Node::Struct { name, fields });
        };
        let (key, value) = fields.remove(at);
        let (kl, kc) = line_col(&self.files[file].1, key.start);
        let list_text = self.slice(value_span(&value)).to_owned();
        let includes: Vec<String> = match ron::from_str::<Vec<String>>(&list_text).or_else(|_| ron::from_str::<String>(&list_text).map(|s| vec![s])) {
            Ok(v) => v,
            Err(_) => {
                return Err(vec![issue(path, kl, kc, "include: expected a file name or a list of file names, e.g. include: [\"cells/sdh_sim.ron\"]".into())]);
            }
        };
        stack.push(canonical);
        let mut merged: Option<Node> = None;
        for inc in includes {
            let target = super::resolve(path, Path::new(&inc));
            let text = read_regular(&target)
                .map_err(|e| vec![issue(path, kl, kc, format!("include: cannot read {} ({e}); paths are relative to the including file", target.display()))])?;
            let node = self.fragment(text, &target, stack, Some((path, kl, kc)))?;
            merged = Some(match merged {
                Some(base) => self.merge(base, node),
                None => node,
            });
        }
        stack.pop();
        let own = Node::Struct { name, fields };
        Ok(match merged {
            Some(base) => self.merge(base, own),
            None => own,
        })
    }

    fn slice(&self, s: Span) -> &str {
        &self.files[s.file].1[s.start..s.end]
    }

    fn merge(&self, base: Node, over: Node) -> Node {
        match (base, over) {
            (Node::Struct { name: bn, fields: mut bf }, Node::Struct { name: on, fields: of })
                if bn.zip(on).is_none_or(|(b, o)| self.slice(b) == self.slice(o)) =>
            {
                for (key, value) in of {
                    match bf.iter().position(|(k, _)| self.slice(*k) == self.slice(key)) {
                        Some(i) => {
                            let old = std::mem::replace(&mut bf[i].1, Node::Leaf(key));
                            bf[i] = (key, self.merge(old, value));
                        }
                        None => bf.push((key, value)),
                    }
                }
                Node::Struct { name: on.or(bn), fields: bf }
            }
            (Node::Wrapped { name: bn, inner: bi }, Node::Wrapped { name: on, inner: oi }) if self.slice(bn) == self.slice(on) => {
                Node::Wrapped { name: on, inner: Box::new(self.merge(*bi, *oi)) }
            }
            (_, over) => over,
        }
    }

    fn push_source(&mut self, out: &mut String, s: Span) {
        self.segments.push(Segment { start: out.len(), end: out.len() + (s.end - s.start), file: s.file, source_start: s.start });
        let text = &self.files[s.file].1[s.start..s.end];
        out.push_str(text);
    }

    fn emit(&mut self, node: &Node, path: &str, depth: usize, out: &mut String) {
        match node {
            Node::Leaf(s) => self.push_source(out, *s),
            Node::Wrapped { name, inner } => {
                self.push_source(out, *name);
                out.push('(');
                self.emit(inner, path, depth, out);
                out.push(')');
            }
            Node::Struct { name, fields } => {
                if let Some(n) = name {
                    self.push_source(out, *n);
                }
                out.push_str("(\n");
                for (key, value) in fields {
                    let field = if path.is_empty() { self.slice(*key).to_owned() } else { format!("{path}.{}", self.slice(*key)) };
                    out.push_str(&"    ".repeat(depth + 1));
                    self.fields.push(FieldOrigin { path: field.clone(), file: key.file, offset: key.start, composed: out.len() });
                    self.push_source(out, *key);
                    out.push_str(": ");
                    self.emit(value, &field, depth + 1, out);
                    out.push_str(",\n");
                }
                out.push_str(&"    ".repeat(depth));
                out.push(')');
            }
        }
    }
}

fn chain(stack: &[PathBuf]) -> String {
    stack.iter().map(|p| p.display().to_string()).collect::<Vec<_>>().join(" → ")
}

fn issue(file: &Path, line: usize, col: usize, message: String) -> SceneIssue {
    SceneIssue { file: file.to_owned(), line, col, message }
}

/// 1-based line and column (in characters) of a byte offset.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[line_start..].chars().count() + 1)
}

/// The `#![…]` inner attributes (and comments around them) at the top of a file.
fn leading_attributes(text: &str) -> std::ops::Range<usize> {
    let p = Parser { text, file: 0 };
    let mut at = p.skip(0);
    let mut end = 0;
    while text[at..].starts_with("#![") {
        match p.balanced(at + 2) {
            Ok(e) => {
                end = e;
                at = p.skip(e);
            }
            Err(_) => break,
        }
    }
    0..end
}

#[cfg(test)]
mod tests {
    use super::*;

    fn compose(files: &[(&str, &str)]) -> Result<Composed, Vec<SceneIssue>> {
        let dir = std::env::temp_dir().join(format!("liftcell-compose-{}-{}", std::process::id(), files[0].0.replace('/', "_")));
        for (name, text) in files {
            let p = dir.join(name);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(&p, text).unwrap();
        }
        Composed::load(&dir.join(files[0].0))
    }

    #[derive(serde::Deserialize, Debug, PartialEq)]
    struct Doc {
        name: String,
        inner: Inner,
        backend: Backend,
        list: Vec<u32>,
    }
    #[derive(serde::Deserialize, Debug, PartialEq)]
    struct Inner {
        a: f64,
        b: Option<f64>,
    }
    #[derive(serde::Deserialize, Debug, PartialEq)]
    enum Backend {
        Sim(Inner),
        Real(Inner),
    }

    #[test]
    fn included_fields_merge_by_field_and_lists_are_replaced() {
        let c = compose(&[
            ("top.ron", "Doc(include: [\"cells/base.ron\"], name: \"top\", inner: (b: Some(2.0)), backend: Sim((a: 9.0)), list: [3])"),
            ("cells/base.ron", "// base\nDoc(\n  name: \"base\",\n  inner: (a: 1.0, b: None),\n  backend: Sim((a: 1.0, b: Some(5.0))),\n  list: [1, 2],\n)"),
        ])
        .unwrap();
        let doc: Doc = ron::from_str(&c.text).unwrap();
        assert_eq!(doc.name, "top");
        assert_eq!(doc.inner, Inner { a: 1.0, b: Some(2.0) });
        assert_eq!(doc.backend, Backend::Sim(Inner { a: 9.0, b: Some(5.0) }));
        assert_eq!(doc.list, vec![3]);
        // Fields remember where they were written.
        let (file, line, _) = c.locate("inner.a");
        assert!(file.ends_with("cells/base.ron") && line == 4, "{file:?}:{line}");
        assert!(c.locate("inner.b").0.ends_with("top.ron"));
        assert!(c.origin_of("list").ends_with("top.ron"));
    }

    #[test]
    fn another_variant_replaces_the_whole_value() {
        let c = compose(&[
            ("v.ron", "Doc(include: \"b.ron\", backend: Real((a: 2.0, b: None)))"),
            ("b.ron", "Doc(name: \"n\", inner: (a: 1.0, b: None), backend: Sim((a: 1.0, b: Some(5.0))), list: [])"),
        ])
        .unwrap();
        let doc: Doc = ron::from_str(&c.text).unwrap();
        assert_eq!(doc.backend, Backend::Real(Inner { a: 2.0, b: None }));
    }

    #[test]
    fn parser_errors_in_an_included_file_point_into_it() {
        let c = compose(&[
            ("t.ron", "Doc(include: [\"b.ron\"], name: \"n\")"),
            ("b.ron", "Doc(\n  inner: (a: \"one\", b: None),\n  backend: Sim((a: 1.0, b: None)),\n  list: [],\n)"),
        ])
        .unwrap();
        let err = ron::from_str::<Doc>(&c.text).unwrap_err();
        let (file, line, _) = c.position_of_line_col(err.span.start.line, err.span.start.col);
        assert!(file.ends_with("b.ron") && line == 2, "{file:?}:{line} ({err})");
    }

    #[test]
    fn cycles_and_missing_files_are_reported_at_the_include() {
        let err = compose(&[("a.ron", "Doc(\n include: [\"b.ron\"])"), ("b.ron", "Doc(include: [\"a.ron\"])")]).unwrap_err();
        assert!(err[0].message.contains("includes itself"), "{}", err[0].message);
        let err = compose(&[("m.ron", "Doc(\n  include: [\"nope.ron\"], name: \"x\")")]).unwrap_err();
        assert_eq!((err[0].line, err[0].col), (2, 3));
        assert!(err[0].message.contains("cannot read"), "{}", err[0].message);
    }

    #[test]
    fn unbalanced_text_is_an_error_not_a_panic() {
        for text in ["Doc(a: (1, 2", "Doc(a: \"x)", "Doc(a: [1, 2)", "Doc(a: 1) trailing", "", "Doc(a 1)", "Doc(a: 1, a: 2)", "Doc(a: r#\"x)"] {
            let r = Composed::from_str_at(text, Path::new("x.ron"));
            assert!(r.is_err(), "{text:?} must be refused");
        }
    }
}
