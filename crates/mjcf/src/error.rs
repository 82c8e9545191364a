//! Errors of the MJCF compiler: every one names the file and line, and where
//! it applies the element and the attribute.

/// What kind of problem an [`MjcfError::Model`] reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorKind {
    /// An element MJCF does not define (or not in this place).
    UnknownElement,
    /// An attribute the element does not have.
    UnknownAttribute,
    /// A value that does not parse: wrong arity, not a finite number, not a
    /// keyword of the attribute's enumeration.
    BadValue,
    /// A valid MJCF feature that horde does not support yet.
    Unsupported,
    /// A reference to a joint or default class that does not exist, or a
    /// missing required attribute.
    MissingReference,
    /// A well-formed value that MuJoCo's compiler rejects (negative mass,
    /// zero axis, bad range, repeated name, ...).
    Invalid,
}

/// An error loading an MJCF file.
#[derive(Debug, thiserror::Error)]
pub enum MjcfError {
    /// The file could not be read.
    #[error("{file}: cannot read the file: {source}")]
    Io {
        /// The path as given.
        file: String,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The text is not well-formed XML (or uses a DTD, which is refused so
    /// that entity-expansion bombs cannot run).
    #[error("{file}:{line}:{column}: malformed XML: {message}")]
    Xml {
        /// File name used in messages.
        file: String,
        /// 1-based line.
        line: u32,
        /// 1-based column.
        column: u32,
        /// The parser's message.
        message: String,
    },
    /// The XML is well-formed but is not a model horde can compile.
    #[error("{file}:{line}: <{element}>{}: {message}", attr_part(.attribute))]
    Model {
        /// What went wrong.
        kind: ErrorKind,
        /// File name used in messages.
        file: String,
        /// 1-based line of the element (or attribute) at fault.
        line: u32,
        /// The element's tag.
        element: String,
        /// The attribute at fault, if any.
        attribute: Option<String>,
        /// What is wrong, in words.
        message: String,
    },
}

fn attr_part(attribute: &Option<String>) -> String {
    match attribute {
        Some(a) => format!(" attribute '{a}'"),
        None => String::new(),
    }
}

impl MjcfError {
    /// The error kind, for [`MjcfError::Model`] errors.
    pub fn kind(&self) -> Option<ErrorKind> {
        match self {
            MjcfError::Model { kind, .. } => Some(*kind),
            _ => None,
        }
    }

    /// The 1-based line the error points at (none for I/O errors).
    pub fn line(&self) -> Option<u32> {
        match self {
            MjcfError::Io { .. } => None,
            MjcfError::Xml { line, .. } | MjcfError::Model { line, .. } => Some(*line),
        }
    }

    /// The element at fault, for [`MjcfError::Model`] errors.
    pub fn element(&self) -> Option<&str> {
        match self {
            MjcfError::Model { element, .. } => Some(element),
            _ => None,
        }
    }

    /// The attribute at fault, if any.
    pub fn attribute(&self) -> Option<&str> {
        match self {
            MjcfError::Model { attribute, .. } => attribute.as_deref(),
            _ => None,
        }
    }
}

/// 1-based line and column of byte `offset` in `text`.
pub(crate) fn line_col(text: &str, offset: usize) -> (u32, u32) {
    let offset = offset.min(text.len());
    let before = &text.as_bytes()[..offset];
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let line_start = before
        .iter()
        .rposition(|&b| b == b'\n')
        .map_or(0, |p| p + 1);
    let column = text[line_start..offset].chars().count() + 1;
    (line as u32, column as u32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_names_file_line_element_attribute() {
        let e = MjcfError::Model {
            kind: ErrorKind::BadValue,
            file: "cartpole.xml".into(),
            line: 12,
            element: "joint".into(),
            attribute: Some("damping".into()),
            message: "expected 1 number, got \"a b\"".into(),
        };
        assert_eq!(
            e.to_string(),
            "cartpole.xml:12: <joint> attribute 'damping': expected 1 number, got \"a b\""
        );
        assert_eq!(e.kind(), Some(ErrorKind::BadValue));
        assert_eq!(e.attribute(), Some("damping"));
    }

    #[test]
    fn line_col_counts_from_one() {
        let t = "ab\ncd\né";
        assert_eq!(line_col(t, 0), (1, 1));
        assert_eq!(line_col(t, 4), (2, 2));
        assert_eq!(line_col(t, 6), (3, 1));
        assert_eq!(line_col(t, 100), (3, 2));
    }
}
