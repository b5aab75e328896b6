//! Error positions: key paths → byte spans → line:col.

use std::ops::Range;

use toml_edit::{Item, Table, TableLike, Value};

use super::ModelError;

/// One step of a key path: a table key or an array index.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Seg<'a> {
    Key(&'a str),
    Index(usize),
}

impl<'a> From<&'a str> for Seg<'a> {
    fn from(k: &'a str) -> Self {
        Seg::Key(k)
    }
}

impl<'a> From<&'a String> for Seg<'a> {
    fn from(k: &'a String) -> Self {
        Seg::Key(k.as_str())
    }
}

impl From<usize> for Seg<'_> {
    fn from(i: usize) -> Self {
        Seg::Index(i)
    }
}

/// Builds a key path: `kp!["link", 3, "mass"]`.
macro_rules! kp {
    ($($seg:expr),* $(,)?) => {
        [$($crate::parse::locate::Seg::from($seg)),*]
    };
}
pub(crate) use kp;

/// Extends a key path by one segment.
pub(crate) fn join<'a>(base: &[Seg<'a>], seg: impl Into<Seg<'a>>) -> Vec<Seg<'a>> {
    let mut p = base.to_vec();
    p.push(seg.into());
    p
}

/// The source text, its name and a span-preserving parse of it.
pub(crate) struct Ctx<'a> {
    src: &'a str,
    file: &'a str,
    doc: Option<toml_edit::Document<&'a str>>,
}

/// A node of the span-preserving document.
#[derive(Clone, Copy)]
enum Node<'d> {
    Item(&'d Item),
    Table(&'d Table),
    Value(&'d Value),
}

impl<'d> Node<'d> {
    fn span(self) -> Option<Range<usize>> {
        match self {
            Node::Item(i) => i.span(),
            Node::Table(t) => t.span(),
            Node::Value(v) => v.span(),
        }
    }

    fn table_like(self) -> Option<&'d dyn TableLike> {
        match self {
            Node::Item(i) => i.as_table_like(),
            Node::Table(t) => Some(t as &dyn TableLike),
            Node::Value(v) => v.as_inline_table().map(|t| t as &dyn TableLike),
        }
    }

    fn index(self, i: usize) -> Option<Node<'d>> {
        match self {
            Node::Item(Item::ArrayOfTables(a)) => a.get(i).map(Node::Table),
            Node::Item(Item::Value(Value::Array(a))) | Node::Value(Value::Array(a)) => {
                a.get(i).map(Node::Value)
            }
            _ => None,
        }
    }
}

impl<'a> Ctx<'a> {
    pub(crate) fn new(src: &'a str, file: &'a str) -> Self {
        Ctx {
            src,
            file,
            doc: toml_edit::Document::parse(src).ok(),
        }
    }

    /// Byte span of the deepest existing element of `path` (the key itself
    /// when the last segment is a key that exists).
    fn locate(&self, path: &[Seg<'_>]) -> Option<Range<usize>> {
        let doc = self.doc.as_ref()?;
        let mut node = Node::Item(doc.as_item());
        let mut best = None;
        for seg in path {
            match *seg {
                Seg::Key(k) => {
                    let Some((key, child)) = node.table_like().and_then(|t| t.get_key_value(k))
                    else {
                        break;
                    };
                    let child = Node::Item(child);
                    if let Some(s) = key.span().or_else(|| child.span()) {
                        best = Some(s);
                    }
                    node = child;
                }
                Seg::Index(i) => {
                    let Some(child) = node.index(i) else { break };
                    if let Some(s) = child.span() {
                        best = Some(s);
                    }
                    node = child;
                }
            }
        }
        best
    }

    /// 1-based (line, column) of a byte offset; column counts characters.
    pub(crate) fn line_col(&self, offset: usize) -> (usize, usize) {
        let mut line = 1;
        let mut col = 1;
        for (i, c) in self.src.char_indices() {
            if i >= offset {
                break;
            }
            if c == '\n' {
                line += 1;
                col = 1;
            } else {
                col += 1;
            }
        }
        (line, col)
    }

    /// 1-based (line, column) of the key path `path`.
    pub(crate) fn position(&self, path: &[Seg<'_>]) -> (usize, usize) {
        self.locate(path).map_or((1, 1), |s| self.line_col(s.start))
    }

    fn at_span(&self, span: Option<Range<usize>>, message: String, help: String) -> ModelError {
        let (line, col) = span.map_or((1, 1), |s| self.line_col(s.start));
        ModelError {
            file: self.file.to_string(),
            line,
            col,
            message,
            help,
        }
    }

    /// An error located at the key path `path`.
    pub(crate) fn err(
        &self,
        path: &[Seg<'_>],
        message: impl Into<String>,
        help: impl Into<String>,
    ) -> ModelError {
        self.at_span(self.locate(path), message.into(), help.into())
    }

    /// Converts a deserialization error, keeping its position.
    pub(crate) fn toml_error(&self, e: &toml::de::Error) -> ModelError {
        let message = e.message().trim().to_string();
        let help = toml_help(&message);
        self.at_span(e.span(), message, help)
    }
}

/// A fix-it hint for a `toml`/serde error message.
fn toml_help(message: &str) -> String {
    let m = message.to_ascii_lowercase();
    let h = if m.contains("unknown field") {
        "remove or rename this key; the accepted keys of this table are listed in the message \
         (see docs/model-format.md)"
    } else if m.contains("missing field") {
        "add the missing key to this table (see docs/model-format.md for its meaning and units)"
    } else if m.contains("unknown variant") {
        "use one of the listed values (a quoted string)"
    } else if m.contains("invalid length") {
        "give exactly the number of elements expected, e.g. `com = [0.1, 0.0, 0.2]`"
    } else if m.contains("invalid type") {
        "check the value type: numbers are bare (`1.5`), names are quoted strings (`\"boom\"`), \
         vectors are arrays (`[0.0, 0.0, 1.0]`), groups are tables (`{ ixx = 1.0, ... }`)"
    } else if m.contains("duplicate") {
        "each key may appear only once per table; remove one of the definitions"
    } else {
        "fix the TOML syntax at this position (see https://toml.io/en/v1.0.0)"
    };
    h.to_string()
}
