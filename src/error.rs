//! The library's one error type.
//!
//! Every fallible function in windcap returns [`Result`]. An [`Error`] has one of a few broad
//! kinds and always carries context: the file, frame or option it is about, and, where there is
//! one, what the user can do about it. The binary maps the kind to an exit code
//! ([`Error::exit_code`]), so scripts can tell bad input from a missing tool.
//!
//! The library names its options by their fields (`plant_height`), never by a command line's
//! flags: [`Error::option`] and [`option_ref`] mark the name, [`Error::render`] shows each
//! mark as the caller names that option (the command line as `--plant-height`), and `Display`
//! shows the field.

use std::fmt;
use std::path::Path;

/// A windcap result.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// What went wrong, broadly.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// The input is malformed, inconsistent or out of range (exit code 3).
    Invalid,
    /// The input is well formed but asks for something windcap does not do (exit code 3).
    NotSupported,
    /// An external program windcap needs is missing or failed (exit code 4).
    Tool,
    /// Reading or writing a file failed (exit code 5).
    Io,
}

/// A windcap error: a kind, a message with its context, and an optional underlying cause.
#[derive(Debug)]
pub struct Error {
    kind: ErrorKind,
    message: String,
    source: Option<Box<dyn std::error::Error + Send + Sync + 'static>>,
}

impl Error {
    /// Bad input: `context` names the file, frame or option; `message` says what is wrong.
    pub fn invalid(context: impl fmt::Display, message: impl fmt::Display) -> Self {
        Self::new(ErrorKind::Invalid, format!("{context}: {message}"))
    }

    /// A bad value of the library option `field` (a field of an options struct).
    pub fn option(field: &str, message: impl fmt::Display) -> Self {
        Self::new(ErrorKind::Invalid, format!("{}: {message}", option_ref(field)))
    }

    /// A request windcap cannot serve.
    pub fn not_supported(context: impl fmt::Display, message: impl fmt::Display) -> Self {
        Self::new(ErrorKind::NotSupported, format!("{context}: {message}"))
    }

    /// An external tool is missing or failed; `message` should say how to install or fix it.
    pub fn tool(tool: &str, message: impl fmt::Display) -> Self {
        Self::new(ErrorKind::Tool, format!("{tool}: {message}"))
    }

    /// An I/O failure on `path`. A file that is not there is bad input (exit code 3), not a
    /// failing disk: the user named it.
    pub fn io(path: &Path, action: &str, source: std::io::Error) -> Self {
        let kind = match source.kind() {
            std::io::ErrorKind::NotFound => ErrorKind::Invalid,
            _ => ErrorKind::Io,
        };
        Self { kind, message: format!("{}: cannot {action}: {source}", path.display()), source: Some(Box::new(source)) }
    }

    /// The same error with `context` (a stage, a clip) before its message.
    pub fn context(self, context: impl fmt::Display) -> Self {
        Self { message: format!("{context}: {}", self.message), ..self }
    }

    fn new(kind: ErrorKind, message: String) -> Self {
        Self { kind, message, source: None }
    }

    /// The message with every option it names shown as `name` gives it (a flag, say).
    pub fn render(&self, name: impl Fn(&str) -> String) -> String {
        render_options(&self.message, name)
    }

    /// The broad kind of this error.
    pub fn kind(&self) -> ErrorKind {
        self.kind
    }

    /// The process exit code for this error: 3 bad input, 4 external tool, 5 I/O.
    pub fn exit_code(&self) -> i32 {
        match self.kind {
            ErrorKind::Invalid | ErrorKind::NotSupported => 3,
            ErrorKind::Tool => 4,
            ErrorKind::Io => 5,
        }
    }
}

/// The library option `field` named inside an error message, for [`Error::render`] to show as
/// its caller names it.
pub fn option_ref(field: &str) -> String {
    format!("{OPTION_START}{field}{OPTION_END}")
}

const OPTION_START: char = '\u{1}';
const OPTION_END: char = '\u{2}';

/// `text` (an error's message, a warning) with every option [`option_ref`] marked in it shown
/// as `name` gives it.
pub fn render_options(text: &str, name: impl Fn(&str) -> String) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(start) = rest.find(OPTION_START) {
        out.push_str(&rest[..start]);
        let after = &rest[start + OPTION_START.len_utf8()..];
        let end = after.find(OPTION_END).unwrap_or(after.len());
        out.push_str(&name(&after[..end]));
        rest = after.get(end + OPTION_END.len_utf8()..).unwrap_or("");
    }
    out.push_str(rest);
    out
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.render(|field| field.to_string()))
    }
}

impl std::error::Error for Error {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.source.as_deref().map(|e| e as &(dyn std::error::Error + 'static))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_show_as_their_fields_or_as_the_caller_names_them() {
        let e = Error::option("plant_height", format!("0 is not a height; see {}", option_ref("base_px")));
        assert_eq!(e.to_string(), "plant_height: 0 is not a height; see base_px");
        let flag = |f: &str| format!("--{}", f.replace('_', "-"));
        assert_eq!(e.render(flag), "--plant-height: 0 is not a height; see --base-px");
        assert_eq!(e.exit_code(), 3);
    }

    #[test]
    fn a_missing_file_is_bad_input_and_other_io_failures_are_io() {
        let missing = std::io::Error::from(std::io::ErrorKind::NotFound);
        assert_eq!(Error::io(Path::new("a.glb"), "read", missing).exit_code(), 3);
        let denied = std::io::Error::from(std::io::ErrorKind::PermissionDenied);
        assert_eq!(Error::io(Path::new("a.glb"), "read", denied).exit_code(), 5);
    }
}
