//! Reading the TOML input files (scenarios, walk configurations): a size-bounded read, and
//! errors that name `[section].key` with the line, so that a user finds the mistake at once
//! ([`InputError`], which the layers reading the files carry in their own errors).

use std::io::Read;
use std::ops::Range;
use std::path::Path;

use crate::input::InputError;

/// Largest input file read \[bytes\]; a longer file is refused (and a device such as `/dev/zero`
/// or a FIFO before any read, [`crate::input::open_regular`]).
pub const MAX_INPUT_BYTES: u64 = 1 << 20;

/// Reads a UTF-8 text file (a regular file, [`crate::input::open_regular`]) of at most [`MAX_INPUT_BYTES`].
pub fn read(path: &Path) -> Result<String, InputError> {
    let io = |source| InputError::Io {
        path: path.to_owned(),
        source,
    };
    let file = crate::input::open_regular(path)?;
    let mut bytes = Vec::new();
    file.take(MAX_INPUT_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > MAX_INPUT_BYTES {
        return Err(InputError::InputFile {
            path: path.to_owned(),
            location: "file".into(),
            reason: format!("longer than the limit of {MAX_INPUT_BYTES} bytes"),
        });
    }
    String::from_utf8(bytes).map_err(|_| InputError::InputFile {
        path: path.to_owned(),
        location: "file".into(),
        reason: "not UTF-8 text".into(),
    })
}

/// The 1-based line of `key = ...` for the dotted key `section.key` (or `section.sub.key`) in
/// a flat TOML text (one `key = value` per line under `[section]` headers), if it is there.
pub fn line_of(text: &str, dotted: &str) -> Option<usize> {
    let mut header = String::new();
    for (i, line) in text.lines().enumerate() {
        let content = line.split('#').next().unwrap_or("").trim();
        if let Some(h) = content.strip_prefix('[').and_then(|h| h.strip_suffix(']')) {
            header = h.trim().to_owned();
        } else if let Some((k, _)) = content.split_once('=') {
            let k = k.trim().trim_matches('"');
            let full = if header.is_empty() {
                k.to_owned()
            } else {
                format!("{header}.{k}")
            };
            if full == dotted {
                return Some(i + 1);
            }
        }
    }
    None
}

/// Turns a TOML (syntax or type) error into `path: [section].key: reason`, finding the key from
/// the error's span in the source text.
pub fn syntax_error(path: &Path, text: &str, error: &toml::de::Error) -> InputError {
    let reason = one_line(error.message());
    let location = match error.span() {
        Some(span) => locate(text, span, &reason),
        None => "file".to_owned(),
    };
    InputError::InputFile {
        path: path.to_owned(),
        location,
        reason,
    }
}

/// A message of several lines (the TOML parser's `invalid table header` then its cause) as one:
/// the non-empty lines, trimmed, joined by `: `.
pub fn one_line(message: &str) -> String {
    message
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join(": ")
}

/// Longest section or key name an error quotes [characters]; a longer one (a 5000-deep table
/// header) is cut, with `...`.
const MAX_NAME_CHARS: usize = 60;

/// `name`, cut to [`MAX_NAME_CHARS`].
fn shown(name: &str) -> String {
    match name.char_indices().nth(MAX_NAME_CHARS) {
        Some((cut, _)) => format!("{}...", &name[..cut]),
        None => name.to_owned(),
    }
}

/// The `[section].key` at a byte span of the TOML text, with the line number.
///
/// The input formats are flat (one `key = value` per line under `[section]` headers), so the
/// key is the text before `=` on the span's line and the section is the last header above it.
/// A span on a header line (a missing field or an unknown section) names the section, with the
/// field taken from a "missing field `x`" message when there is one.
fn locate(text: &str, span: Range<usize>, reason: &str) -> String {
    let offset = span.start.min(text.len());
    let line_no = text[..offset].matches('\n').count();
    let mut section: Option<String> = None;
    let mut key: Option<String> = None;
    for (i, line) in text.lines().enumerate().take(line_no + 1) {
        let content = line.split('#').next().unwrap_or("").trim();
        if let Some(header) = content.strip_prefix('[').and_then(|h| h.strip_suffix(']')) {
            section = Some(header.trim().to_owned());
            key = None;
        } else if i == line_no {
            key = content
                .split_once('=')
                .map(|(k, _)| k.trim().trim_matches('"').to_owned());
        }
    }
    if key.is_none() {
        key = reason
            .strip_prefix("missing field `")
            .and_then(|r| r.split('`').next())
            .map(str::to_owned);
    }
    let (section, key) = (section.as_deref().map(shown), key.as_deref().map(shown));
    let place = match (section, key) {
        (Some(s), Some(k)) => format!("[{s}].{k}"),
        (Some(s), None) => format!("[{s}]"),
        (None, Some(k)) => k,
        (None, None) => "top level".to_owned(),
    };
    format!("{place} (line {})", line_no + 1)
}
