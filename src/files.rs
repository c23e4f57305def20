//! Reading input files with errors that name the path, and atomic writes.

use crate::error::{Error, Result};
use serde::de::DeserializeOwned;
use std::io::Write;
use std::path::Path;

/// Read a whole file as UTF-8, naming the path on failure.
pub fn read_to_string(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|source| Error::Read {
        path: path.to_path_buf(),
        source,
    })
}

/// Parse YAML text into `T`; errors carry the file's path, line and column.
pub fn parse_yaml<T: DeserializeOwned>(text: &str, path: &Path) -> Result<T> {
    serde_yaml::from_str(text).map_err(|source| Error::Yaml {
        path: path.to_path_buf(),
        source,
    })
}

/// Write a file atomically: the content goes to a temporary file in the same
/// directory, which is renamed over `path` only once it is complete, so an
/// interrupted run never leaves a half-written file.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> Result<()> {
    let err = |source| Error::Write {
        path: path.to_path_buf(),
        source,
    };
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    std::fs::create_dir_all(dir).map_err(err)?;
    let mut tmp = tempfile::Builder::new()
        .prefix(".uio-fdi-")
        .suffix(".tmp")
        .tempfile_in(dir)
        .map_err(err)?;
    {
        let mut buf = std::io::BufWriter::new(tmp.as_file_mut());
        write(&mut buf).map_err(err)?;
        buf.flush().map_err(err)?;
    }
    tmp.as_file().sync_all().map_err(err)?;
    // Temporary files are created private (0600); a written output is an
    // ordinary file, readable like any other the user creates.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        tmp.as_file()
            .set_permissions(std::fs::Permissions::from_mode(0o644))
            .map_err(err)?;
    }
    tmp.persist(path).map_err(|e| err(e.error))?;
    Ok(())
}

/// `target` relative to the directory `base` (both made absolute first), for
/// recording one file's path inside another; falls back to the absolute path.
pub fn relative_path(target: &Path, base: &Path) -> std::path::PathBuf {
    let abs = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    let (t, b) = (abs(target), abs(base));
    let tc: Vec<_> = t.components().collect();
    let bc: Vec<_> = b.components().collect();
    let common = tc.iter().zip(&bc).take_while(|(x, y)| x == y).count();
    if common == 0 {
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

fn inline(v: &serde_yaml::Value) -> std::result::Result<String, serde_yaml::Error> {
    match v {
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
    fn to_yaml_round_trips_and_uses_flow_rows() {
        let doc = Doc {
            name: "x: y # not a comment".into(),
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
