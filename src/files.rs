//! Reading input files with errors that name the path, bounded YAML parsing,
//! and atomic writes (one file, or several that land together).

use crate::fields::FieldError;
use crate::limits::{MAX_INPUT_BYTES, MAX_YAML_FLOW_DEPTH, MAX_YAML_NODES};
use serde::de::{DeserializeOwned, DeserializeSeed, MapAccess, SeqAccess, Visitor};
use std::cell::Cell;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

/// A file that could not be read or written, or whose content is invalid.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    /// A file could not be read.
    #[error("cannot read `{}`: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A file could not be written.
    #[error("cannot write `{}`: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A file is not valid YAML for its schema (message carries line and column).
    #[error("`{}`: {source}", path.display())]
    Yaml {
        /// The file.
        path: PathBuf,
        /// The parser's error, with its location.
        source: serde_yaml::Error,
    },
    /// A file parsed but its content is invalid.
    #[error("`{}`: {source}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        source: FieldError,
    },
}

impl FileError {
    /// An invalid-content error for `path`.
    pub fn invalid(path: &Path, source: FieldError) -> Self {
        FileError::Invalid {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Result alias with [`FileError`].
pub type Result<T, E = FileError> = std::result::Result<T, E>;

/// Read a whole input file as UTF-8, naming the path on failure. Files
/// larger than [`MAX_INPUT_BYTES`] are refused before they are read.
pub fn read_to_string(path: &Path) -> Result<String> {
    let refusal = format!(
        "larger than {} MiB: input files are refused beyond that size",
        MAX_INPUT_BYTES >> 20
    );
    let bytes = read_bounded(path, MAX_INPUT_BYTES, &refusal)?;
    String::from_utf8(bytes).map_err(|_| FileError::Read {
        path: path.to_path_buf(),
        source: std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            "stream did not contain valid UTF-8",
        ),
    })
}

/// Read a whole file of at most `limit` bytes, naming the path on failure;
/// a larger one is refused with `refusal` (the reader's own words).
pub fn read_bounded(path: &Path, limit: u64, refusal: &str) -> Result<Vec<u8>> {
    let err = |source| FileError::Read {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::open(path).map_err(err)?;
    let meta = file.metadata().map_err(err)?;
    if meta.is_dir() {
        return Err(err(std::io::Error::other("is a directory, not a file")));
    }
    // Read one byte past the limit, so that a file that grows while it is
    // read (or a device that reports no length) is caught as well.
    let mut bytes = Vec::new();
    file.take(limit + 1).read_to_end(&mut bytes).map_err(err)?;
    if bytes.len() as u64 > limit {
        return Err(err(std::io::Error::other(refusal.to_string())));
    }
    Ok(bytes)
}

/// Parse YAML text into `T`; errors carry the file's path, line and column.
///
/// Two checks run first, so that a hostile file is refused in milliseconds:
/// the nesting depth of flow collections (the parser is quadratic in it) and
/// the number of nodes the document expands to with its aliases resolved
/// (a few kilobytes of nested aliases can otherwise expand to gigabytes).
pub fn parse_yaml<T: DeserializeOwned>(text: &str, path: &Path) -> Result<T> {
    let invalid = |message: String| FileError::Invalid {
        path: path.to_path_buf(),
        source: FieldError::new("YAML", message),
    };
    let (depth, line) = flow_depth(text);
    if depth > MAX_YAML_FLOW_DEPTH {
        return Err(invalid(format!(
            "YAML collections nested {depth} deep (line {line}); at most {MAX_YAML_FLOW_DEPTH} levels are accepted"
        )));
    }
    let count = Cell::new(0);
    let budget = NodeBudget {
        count: &count,
        limit: MAX_YAML_NODES,
    };
    if let Err(source) = budget.deserialize(serde_yaml::Deserializer::from_str(text)) {
        if count.get() > MAX_YAML_NODES {
            return Err(invalid(format!(
                "expands to more than {MAX_YAML_NODES} YAML nodes (aliases resolved); refused"
            )));
        }
        return Err(FileError::Yaml {
            path: path.to_path_buf(),
            source,
        });
    }
    serde_yaml::from_str(text).map_err(|source| FileError::Yaml {
        path: path.to_path_buf(),
        source,
    })
}

/// The deepest nesting of `[`/`{` outside quoted strings and comments, and
/// the line where it is reached. A plain scalar with brackets (`a[1]`)
/// counts too: that only makes the bound stricter for absurd inputs.
fn flow_depth(text: &str) -> (usize, usize) {
    let (mut depth, mut max, mut max_line, mut line) = (0usize, 0usize, 1usize, 1usize);
    let mut quote: Option<char> = None;
    let mut comment = false;
    let mut prev = '\n';
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        if c == '\n' {
            line += 1;
            comment = false;
        }
        if comment {
            prev = c;
            continue;
        }
        match quote {
            Some('"') => {
                if c == '\\' {
                    chars.next();
                } else if c == '"' {
                    quote = None;
                }
            }
            Some(_) => {
                if c == '\'' {
                    if chars.peek() == Some(&'\'') {
                        chars.next();
                    } else {
                        quote = None;
                    }
                }
            }
            None => {
                let token_start = prev.is_whitespace() || matches!(prev, '[' | '{' | ',' | ':');
                match c {
                    '#' if prev.is_whitespace() => comment = true,
                    '"' | '\'' if token_start => quote = Some(c),
                    '[' | '{' => {
                        depth += 1;
                        if depth > max {
                            max = depth;
                            max_line = line;
                        }
                    }
                    ']' | '}' => depth = depth.saturating_sub(1),
                    _ => {}
                }
            }
        }
        prev = c;
    }
    (max, max_line)
}

/// A visitor that walks a whole YAML document, counting nodes, and stops
/// once `limit` is passed.
#[derive(Clone, Copy)]
struct NodeBudget<'a> {
    count: &'a Cell<usize>,
    limit: usize,
}

impl NodeBudget<'_> {
    fn bump<E: serde::de::Error>(self) -> std::result::Result<(), E> {
        self.count.set(self.count.get() + 1);
        if self.count.get() > self.limit {
            Err(E::custom("too many YAML nodes"))
        } else {
            Ok(())
        }
    }
}

impl<'de> DeserializeSeed<'de> for NodeBudget<'_> {
    type Value = ();
    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> std::result::Result<(), D::Error> {
        d.deserialize_any(self)
    }
}

macro_rules! count_scalar {
    ($($name:ident: $t:ty),*) => {$(
        fn $name<E: serde::de::Error>(self, _: $t) -> std::result::Result<(), E> {
            self.bump()
        }
    )*};
}

impl<'de> Visitor<'de> for NodeBudget<'_> {
    type Value = ();
    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("any YAML value")
    }
    count_scalar!(visit_bool: bool, visit_i64: i64, visit_u64: u64, visit_i128: i128,
        visit_u128: u128, visit_f64: f64, visit_str: &str, visit_bytes: &[u8]);
    fn visit_unit<E: serde::de::Error>(self) -> std::result::Result<(), E> {
        self.bump()
    }
    fn visit_none<E: serde::de::Error>(self) -> std::result::Result<(), E> {
        self.bump()
    }
    fn visit_some<D: serde::Deserializer<'de>>(self, d: D) -> std::result::Result<(), D::Error> {
        self.bump()?;
        self.deserialize(d)
    }
    fn visit_newtype_struct<D: serde::Deserializer<'de>>(
        self,
        d: D,
    ) -> std::result::Result<(), D::Error> {
        self.bump()?;
        self.deserialize(d)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> std::result::Result<(), A::Error> {
        self.bump()?;
        while seq.next_element_seed(self)?.is_some() {}
        Ok(())
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> std::result::Result<(), A::Error> {
        self.bump()?;
        while map.next_key_seed(self)?.is_some() {
            map.next_value_seed(self)?;
        }
        Ok(())
    }
    fn visit_enum<A: serde::de::EnumAccess<'de>>(
        self,
        data: A,
    ) -> std::result::Result<(), A::Error> {
        use serde::de::VariantAccess;
        self.bump()?;
        let ((), v) = data.variant_seed(self)?;
        v.newtype_variant_seed(self)
    }
}

/// Where a write to `path` must land: the final target of any chain of
/// symbolic links (so that a link stays a link and its target is
/// replaced), and whether that target is a special file (a character
/// device, FIFO or socket), which is written in place rather than replaced.
fn resolve_target(path: &Path) -> std::io::Result<(PathBuf, bool)> {
    let mut p = path.to_path_buf();
    for _ in 0..40 {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let link = std::fs::read_link(&p)?;
                p = if link.is_absolute() {
                    link
                } else {
                    p.parent().unwrap_or(Path::new(".")).join(link)
                };
            }
            Ok(m) if m.is_dir() => {
                return Err(std::io::Error::other("is a directory, not a file"));
            }
            Ok(m) => return Ok((p, !m.is_file())),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok((p, false)),
            Err(e) => return Err(e),
        }
    }
    Err(std::io::Error::other("too many levels of symbolic links"))
}

/// A finished temporary file waiting to be renamed over its target, or a
/// special file already written in place.
enum Staged {
    Temp {
        tmp: tempfile::NamedTempFile,
        target: PathBuf,
    },
    Done,
}

fn stage(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> std::io::Result<Staged> {
    let (target, special) = resolve_target(path)?;
    if special {
        // /dev/null, a terminal, a pipe: nothing to replace atomically.
        let mut f = std::fs::OpenOptions::new().write(true).open(&target)?;
        let mut buf = std::io::BufWriter::new(&mut f);
        write(&mut buf)?;
        buf.flush()?;
        return Ok(Staged::Done);
    }
    let dir = match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir)?;
    let mut tmp = tempfile::Builder::new()
        .prefix(".uio-fdi-")
        .suffix(".tmp")
        .tempfile_in(&dir)?;
    {
        let mut buf = std::io::BufWriter::new(tmp.as_file_mut());
        write(&mut buf)?;
        buf.flush()?;
    }
    tmp.as_file().sync_all()?;
    // Temporary files are created private (0600); a written output is an
    // ordinary file, readable like any other the user creates, or keeps
    // the mode of the file it replaces.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&target)
            .map(|m| m.permissions().mode() & 0o7777)
            .unwrap_or(0o644);
        tmp.as_file()
            .set_permissions(std::fs::Permissions::from_mode(mode))?;
    }
    Ok(Staged::Temp { tmp, target })
}

impl Staged {
    fn commit(self) -> std::io::Result<()> {
        match self {
            Staged::Temp { tmp, target } => tmp.persist(&target).map(|_| ()).map_err(|e| e.error),
            Staged::Done => Ok(()),
        }
    }
}

/// Refuse, before any long work, an output that cannot be written: a
/// folder where a file goes (`want_dir` false), a file where a folder goes
/// (`want_dir` true), or a path under an existing file. Whether the
/// permissions allow the write is left to the write itself.
pub fn check_output(path: &Path, want_dir: bool) -> Result<()> {
    let refuse = |message: &str| FileError::Write {
        path: path.to_path_buf(),
        source: std::io::Error::other(message.to_string()),
    };
    if let Ok(meta) = std::fs::metadata(path) {
        if want_dir && !meta.is_dir() {
            return Err(refuse("it exists and is not a folder"));
        }
        if !want_dir && meta.is_dir() {
            return Err(refuse("it is a folder, not a file"));
        }
    }
    let mut parent = path.parent();
    while let Some(p) = parent.filter(|p| !p.as_os_str().is_empty()) {
        if let Ok(meta) = std::fs::metadata(p) {
            if !meta.is_dir() {
                return Err(refuse(&format!(
                    "`{}` is a file, not a folder",
                    p.display()
                )));
            }
            break;
        }
        parent = p.parent();
    }
    Ok(())
}

/// Write a file atomically: the content goes to a temporary file in the
/// target's directory, which is renamed over the target only once it is
/// complete, so an interrupted run never leaves a half-written file.
/// A symbolic link is followed (its target is replaced, the link kept);
/// a special file such as `/dev/null` is written in place.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    let err = |source| FileError::Write {
        path: path.to_path_buf(),
        source,
    };
    stage(path, write).and_then(Staged::commit).map_err(err)
}

/// Several output files that land together: each is written to a temporary
/// file next to its target as it is added, and only [`OutputSet::commit`]
/// renames them over their targets. If anything fails before that (a later
/// computation, a full disk), dropping the set deletes the temporary files
/// and every previous output is left as it was.
#[derive(Default)]
pub struct OutputSet {
    staged: Vec<(PathBuf, Staged)>,
}

impl OutputSet {
    /// An empty set.
    pub fn new() -> Self {
        Self::default()
    }

    /// Stage one file.
    pub fn add(
        &mut self,
        path: &Path,
        write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
    ) -> Result<()> {
        let staged = stage(path, write).map_err(|source| FileError::Write {
            path: path.to_path_buf(),
            source,
        })?;
        self.staged.push((path.to_path_buf(), staged));
        Ok(())
    }

    /// Stage one file's bytes.
    pub fn add_bytes(&mut self, path: &Path, bytes: &[u8]) -> Result<()> {
        self.add(path, |w| w.write_all(bytes))
    }

    /// Number of staged files.
    pub fn len(&self) -> usize {
        self.staged.len()
    }

    /// Whether nothing is staged.
    pub fn is_empty(&self) -> bool {
        self.staged.is_empty()
    }

    /// Rename every staged file over its target, in the order added.
    pub fn commit(self) -> Result<()> {
        for (path, s) in self.staged {
            s.commit()
                .map_err(|source| FileError::Write { path, source })?;
        }
        Ok(())
    }
}

/// `target` relative to the directory `base`, for recording one file's
/// path inside another. Both are made absolute against the current
/// directory and normalised lexically (`.` and `..` resolved), so neither
/// needs to exist yet: a staged output's folder may be created only when
/// the output lands. Falls back to the absolute path when they share no
/// prefix.
pub fn relative_path(target: &Path, base: &Path) -> std::path::PathBuf {
    let cwd = std::env::current_dir().unwrap_or_default();
    let abs = |p: &Path| {
        let mut out = PathBuf::new();
        for c in cwd.join(p).components() {
            match c {
                std::path::Component::CurDir => {}
                std::path::Component::ParentDir => {
                    out.pop();
                }
                other => out.push(other),
            }
        }
        out
    };
    let (t, b) = (abs(target), abs(base));
    let tc: Vec<_> = t.components().collect();
    let bc: Vec<_> = b.components().collect();
    let common = tc.iter().zip(&bc).take_while(|(x, y)| x == y).count();
    if common <= 1 {
        return t;
    }
    let mut out = std::path::PathBuf::new();
    for _ in common..bc.len() {
        out.push("..");
    }
    for c in &tc[common..] {
        out.push(c);
    }
    out
}

/// Serialise `value` as YAML with every sequence of scalars in flow style, so
/// that a matrix reads as one `[a, b, c]` line per row.
pub fn to_yaml<T: serde::Serialize>(value: &T) -> std::result::Result<String, serde_yaml::Error> {
    let v = serde_yaml::to_value(value)?;
    let mut lines = Vec::new();
    emit(&v, 0, &mut lines)?;
    let mut out = lines.join("\n");
    out.push('\n');
    Ok(out)
}

fn is_flow(v: &serde_yaml::Value) -> bool {
    match v {
        serde_yaml::Value::Sequence(s) => s.iter().all(is_scalar),
        serde_yaml::Value::Mapping(m) => m.is_empty(),
        _ => true,
    }
}

fn is_scalar(v: &serde_yaml::Value) -> bool {
    !matches!(
        v,
        serde_yaml::Value::Sequence(_)
            | serde_yaml::Value::Mapping(_)
            | serde_yaml::Value::Tagged(_)
    )
}

/// A YAML double-quoted scalar.
fn double_quoted(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            c if c.is_control() => out.push_str(&format!("\\u{:04x}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn inline(v: &serde_yaml::Value) -> std::result::Result<String, serde_yaml::Error> {
    match v {
        // Inside a flow sequence a plain scalar must not contain flow
        // indicators: "(f1, f3) isolable" would read as two items.
        serde_yaml::Value::String(s) if s.contains([',', '[', ']', '{', '}']) => {
            Ok(double_quoted(s))
        }
        serde_yaml::Value::Sequence(s) => {
            let items = s
                .iter()
                .map(inline)
                .collect::<std::result::Result<Vec<_>, _>>()?;
            Ok(format!("[{}]", items.join(", ")))
        }
        serde_yaml::Value::Mapping(m) if m.is_empty() => Ok("{}".into()),
        _ => Ok(serde_yaml::to_string(v)?.trim_end().to_string()),
    }
}

fn emit(
    v: &serde_yaml::Value,
    indent: usize,
    lines: &mut Vec<String>,
) -> std::result::Result<(), serde_yaml::Error> {
    let pad = " ".repeat(indent);
    match v {
        serde_yaml::Value::Mapping(m) if !m.is_empty() => {
            for (k, val) in m {
                let key = inline(k)?;
                if is_flow(val) {
                    lines.push(format!("{pad}{key}: {}", inline(val)?));
                } else {
                    lines.push(format!("{pad}{key}:"));
                    emit(val, indent + 2, lines)?;
                }
            }
        }
        serde_yaml::Value::Sequence(s) if !is_flow(v) => {
            for item in s {
                if is_flow(item) {
                    lines.push(format!("{pad}- {}", inline(item)?));
                } else {
                    let mut sub = Vec::new();
                    emit(item, indent + 2, &mut sub)?;
                    if let Some(first) = sub.first_mut() {
                        *first = format!("{pad}- {}", &first[indent + 2..]);
                    }
                    lines.extend(sub);
                }
            }
        }
        _ => lines.push(format!("{pad}{}", inline(v)?)),
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::{Deserialize, Serialize};

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct Doc {
        name: String,
        notes: Vec<String>,
        m: Vec<Vec<f64>>,
        items: Vec<Item>,
        empty: Vec<f64>,
    }
    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct Item {
        a: u32,
        b: Vec<f64>,
        nested: Vec<Vec<f64>>,
    }

    #[test]
    fn flow_depth_ignores_quotes_and_comments() {
        assert_eq!(flow_depth("a: [[1, 2], [3]]\n").0, 2);
        assert_eq!(flow_depth("a: '[[[' # [[[[\nb: \"[\\\"[\"\n").0, 0);
        assert_eq!(flow_depth("a: 'it''s [' \nb: [{x: [1]}]\n"), (3, 2));
    }

    #[test]
    fn outputs_that_cannot_be_written_are_refused_before_any_work() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("plain.txt");
        std::fs::write(&file, "x").unwrap();
        let msg = |r: Result<()>| r.unwrap_err().to_string();
        assert!(msg(check_output(&file, true)).contains("not a folder"));
        assert!(msg(check_output(dir.path(), false)).contains("is a folder"));
        let under = file.join("sub/out.yaml");
        assert!(msg(check_output(&under, false)).contains("is a file, not a folder"));
        check_output(&dir.path().join("new/deeper"), true).unwrap();
        check_output(&file, false).unwrap();
        check_output(dir.path(), true).unwrap();
    }

    #[test]
    fn an_output_set_lands_whole_or_not_at_all() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.txt");
        let b = dir.path().join("sub/b.txt");
        std::fs::write(&a, "old").unwrap();
        {
            let mut set = OutputSet::new();
            set.add_bytes(&a, b"new").unwrap();
            set.add_bytes(&b, b"new").unwrap();
            assert_eq!(set.len(), 2);
            // Dropped without commit, as after a later failure.
        }
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "old");
        assert!(!b.exists());
        let leftovers: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .filter(|n| n.to_string_lossy().ends_with(".tmp"))
            .collect();
        assert!(leftovers.is_empty(), "{leftovers:?}");
        let mut set = OutputSet::new();
        set.add_bytes(&a, b"new").unwrap();
        set.add(&b, |w| w.write_all(b"b")).unwrap();
        set.commit().unwrap();
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "new");
        assert_eq!(std::fs::read_to_string(&b).unwrap(), "b");
        // A failing writer stages nothing.
        let mut set = OutputSet::new();
        assert!(set.add(&a, |_| Err(std::io::Error::other("boom"))).is_err());
        assert!(set.is_empty());
        assert_eq!(std::fs::read_to_string(&a).unwrap(), "new");
    }

    #[cfg(unix)]
    #[test]
    fn writes_follow_links_and_keep_modes() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("t.txt");
        std::fs::write(&target, "old").unwrap();
        std::fs::set_permissions(&target, std::fs::Permissions::from_mode(0o600)).unwrap();
        let link = dir.path().join("l.txt");
        std::os::unix::fs::symlink("t.txt", &link).unwrap();
        write_atomic(&link, |w| w.write_all(b"new")).unwrap();
        assert!(
            std::fs::symlink_metadata(&link)
                .unwrap()
                .file_type()
                .is_symlink()
        );
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "new");
        let mode = std::fs::metadata(&target).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600);
        // A directory is not a file to replace.
        assert!(write_atomic(dir.path(), |w| w.write_all(b"x")).is_err());
        // A special file is written in place.
        write_atomic(Path::new("/dev/null"), |w| w.write_all(b"x")).unwrap();
    }

    #[test]
    fn relative_paths_need_no_existing_folders() {
        let r = relative_path(
            Path::new("designs/spec.yaml"),
            Path::new("out/new/observers"),
        );
        assert_eq!(r, Path::new("../../../designs/spec.yaml"));
        let r = relative_path(Path::new("a/./b/../c.yaml"), Path::new("a"));
        assert_eq!(r, Path::new("c.yaml"));
    }

    #[test]
    fn to_yaml_round_trips_and_uses_flow_rows() {
        let doc = Doc {
            name: "x: y # not a comment".into(),
            notes: vec![
                "(f1, f3) a \"pair\" [x] {y}\n\\ \u{1}".into(),
                "plain".into(),
            ],
            m: vec![vec![1.0, -0.25], vec![1e-12, 3.0]],
            items: vec![Item {
                a: 1,
                b: vec![0.5],
                nested: vec![vec![2.0]],
            }],
            empty: vec![],
        };
        let text = to_yaml(&doc).unwrap();
        assert!(text.contains("- [1.0, -0.25]"), "{text}");
        let back: Doc = serde_yaml::from_str(&text).unwrap();
        assert_eq!(back, doc);
    }
}
