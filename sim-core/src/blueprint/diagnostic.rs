//! Positioned messages about a blueprint file: errors that stop it from loading and warnings
//! that do not.

use std::fmt;

/// How bad a [`Diagnostic`] is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Severity {
    /// The file cannot be used.
    Error,
    /// The file loads, but something in it is probably not what its author meant (an unknown
    /// attribute or element, a value that is ignored...).
    Warning,
}

impl fmt::Display for Severity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Severity::Error => "error",
            Severity::Warning => "warning",
        })
    }
}

/// One error or warning, with the file and the 1-based line and column it points at.
///
/// Displays as `FILE:LINE:COL: error: MESSAGE` (or `warning:`), the form compilers use, so
/// editors and terminals can jump to it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Diagnostic {
    pub severity: Severity,
    /// The path of the file, as the loader read it.
    pub file: String,
    /// 1-based line.
    pub line: u32,
    /// 1-based column, in characters.
    pub column: u32,
    pub message: String,
}

impl Diagnostic {
    /// An error at `file:line:column`.
    pub fn error(file: &str, line: u32, column: u32, message: impl Into<String>) -> Self {
        Self {
            severity: Severity::Error,
            file: file.to_string(),
            line,
            column,
            message: message.into(),
        }
    }

    /// A warning at `file:line:column`.
    pub fn warning(file: &str, line: u32, column: u32, message: impl Into<String>) -> Self {
        Self {
            severity: Severity::Warning,
            ..Self::error(file, line, column, message)
        }
    }

    /// Whether this is an error (and not a warning).
    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}:{}: {}: {}",
            self.file, self.line, self.column, self.severity, self.message
        )
    }
}

impl std::error::Error for Diagnostic {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_display_like_a_compiler_message() {
        let d = Diagnostic::error("Cars/p917.xml", 12, 7, "`mass` must be > 0");
        assert_eq!(
            d.to_string(),
            "Cars/p917.xml:12:7: error: `mass` must be > 0"
        );
        assert!(d.is_error());
    }

    #[test]
    fn warnings_display_with_the_word_warning() {
        let d = Diagnostic::warning("a.xml", 1, 2, "unknown attribute `foo`");
        assert_eq!(d.to_string(), "a.xml:1:2: warning: unknown attribute `foo`");
        assert!(!d.is_error());
    }
}
