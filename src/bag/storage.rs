//! Where a bag's messages are stored: a rosbag2 folder (`metadata.yaml`
//! naming its `mcap` or `sqlite3` files), a plain `.mcap` file or a `.db3`
//! file. The only module that reads MCAP or SQLite. Messages are handed
//! out in storage order (MCAP: as written; SQLite: by receive time), so
//! that the aligner sees time going back when it does.

use crate::fields::FieldError;
use crate::files::{self, FileError};
use crate::limits::MAX_BAG_FILE_BYTES;
use std::path::{Path, PathBuf};

/// One message of a wanted topic, as stored.
pub struct Raw<'a> {
    /// Its topic.
    pub topic: &'a str,
    /// Its ROS 2 type (`sensor_msgs/msg/JointState`).
    pub kind: &'a str,
    /// Receive (log) time, ns since the epoch.
    pub log_time_ns: i64,
    /// The CDR payload.
    pub data: &'a [u8],
}

/// A file of the bag, and how it stores messages.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Storage {
    Mcap(PathBuf),
    Sqlite(PathBuf),
}

/// The files of the bag at `path` (a rosbag2 folder, `.mcap` or `.db3`).
fn files_of(path: &Path) -> Result<Vec<Storage>, FileError> {
    if path.is_dir() {
        return folder(path);
    }
    match path.extension().and_then(|e| e.to_str()) {
        Some("mcap") => Ok(vec![Storage::Mcap(path.to_path_buf())]),
        Some("db3") => Ok(vec![Storage::Sqlite(path.to_path_buf())]),
        _ if !path.exists() => Err(FileError::Read {
            path: path.to_path_buf(),
            source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file or folder"),
        }),
        _ => Err(FileError::invalid(
            path,
            FieldError::new(
                "bag",
                "is neither a rosbag2 folder (with metadata.yaml), an .mcap nor a .db3 file",
            ),
        )),
    }
}

/// A rosbag2 folder's files, from its `metadata.yaml`.
fn folder(dir: &Path) -> Result<Vec<Storage>, FileError> {
    let meta = dir.join("metadata.yaml");
    if !meta.is_file() {
        return Err(FileError::invalid(
            dir,
            FieldError::new(
                "metadata.yaml",
                "is missing: a rosbag2 folder has one (else give the .mcap or .db3 file itself)",
            ),
        ));
    }
    let text = files::read_to_string(&meta)?;
    let v: serde_yaml::Value = files::parse_yaml(&text, &meta)?;
    let bad =
        |field: &str, message: String| FileError::invalid(&meta, FieldError::new(field, message));
    let info = v
        .get("rosbag2_bagfile_information")
        .ok_or_else(|| bad("rosbag2_bagfile_information", "is missing".into()))?;
    let field = |key: &str| info.get(key).and_then(|s| s.as_str()).unwrap_or("");
    let compression = field("compression_format");
    if !compression.is_empty() {
        return Err(bad(
            "rosbag2_bagfile_information.compression_format",
            format!(
                "`{compression}`: compressed rosbag2 files are not read; `ros2 bag convert` writes an uncompressed copy (MCAP's own chunk compression is read)"
            ),
        ));
    }
    let storage = field("storage_identifier");
    let paths = info
        .get("relative_file_paths")
        .and_then(|p| p.as_sequence())
        .ok_or_else(|| {
            bad(
                "rosbag2_bagfile_information.relative_file_paths",
                "is missing or not a list".into(),
            )
        })?;
    let mut out = Vec::new();
    for p in paths {
        let Some(name) = p.as_str() else {
            return Err(bad(
                "rosbag2_bagfile_information.relative_file_paths",
                format!("holds {p:?}, not a file name"),
            ));
        };
        let file = dir.join(name);
        out.push(match storage {
            "mcap" => Storage::Mcap(file),
            "sqlite3" => Storage::Sqlite(file),
            other => {
                return Err(bad(
                    "rosbag2_bagfile_information.storage_identifier",
                    format!("`{other}`: only mcap and sqlite3 are read"),
                ));
            }
        });
    }
    Ok(out)
}

/// Call `each` with every message of `topics` in the bag at `path`, in
/// storage order. Its errors are reported against the file being read.
pub fn for_each_message(
    path: &Path,
    topics: &[&str],
    each: &mut dyn FnMut(Raw) -> Result<(), FieldError>,
) -> Result<(), FileError> {
    for storage in files_of(path)? {
        match &storage {
            Storage::Mcap(file) => mcap_messages(file, topics, each)?,
            Storage::Sqlite(file) => sqlite_messages(file, topics, each)?,
        }
    }
    Ok(())
}

fn read_bytes(path: &Path) -> Result<Vec<u8>, FileError> {
    let refusal = format!(
        "larger than {} GiB: bag files are refused beyond that size (rosbag2 can split a recording into several files)",
        MAX_BAG_FILE_BYTES >> 30
    );
    files::read_bounded(path, MAX_BAG_FILE_BYTES, &refusal)
}

fn mcap_messages(
    path: &Path,
    topics: &[&str],
    each: &mut dyn FnMut(Raw) -> Result<(), FieldError>,
) -> Result<(), FileError> {
    let bytes = read_bytes(path)?;
    let invalid = |e: FieldError| FileError::invalid(path, e);
    let stream = mcap::MessageStream::new(&bytes)
        .map_err(|e| invalid(FieldError::new("MCAP", e.to_string())))?;
    // Where a broken file breaks: after which message, of which topic, when.
    let mut last: Option<(String, u64)> = None;
    for (i, m) in stream.enumerate() {
        let m = m.map_err(|e| {
            let field = match &last {
                Some((topic, t)) => format!("MCAP, after message {i} ({topic} at log time {t} ns)"),
                None => "MCAP, before its first message".to_string(),
            };
            invalid(FieldError::new(field, e.to_string()))
        })?;
        last = Some((m.channel.topic.clone(), m.log_time));
        let topic = m.channel.topic.as_str();
        if !topics.contains(&topic) {
            continue;
        }
        let encoding = &m.channel.message_encoding;
        if encoding != "cdr" {
            return Err(invalid(FieldError::new(
                topic,
                format!("its messages are encoded as `{encoding}`, not ROS 2's cdr"),
            )));
        }
        let kind = m.channel.schema.as_ref().map_or("", |s| s.name.as_str());
        each(Raw {
            topic,
            kind,
            log_time_ns: log_time(topic, m.log_time).map_err(invalid)?,
            data: &m.data,
        })
        .map_err(invalid)?;
    }
    Ok(())
}

fn log_time(topic: &str, t: u64) -> Result<i64, FieldError> {
    i64::try_from(t).map_err(|_| FieldError::new(topic, format!("log time {t} ns overflows")))
}

fn sqlite_messages(
    path: &Path,
    topics: &[&str],
    each: &mut dyn FnMut(Raw) -> Result<(), FieldError>,
) -> Result<(), FileError> {
    if !path.is_file() {
        return Err(FileError::Read {
            path: path.to_path_buf(),
            source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
        });
    }
    let invalid = |e: FieldError| FileError::invalid(path, e);
    let sql = |e: rusqlite::Error| invalid(FieldError::new("SQLite", e.to_string()));
    let size = std::fs::metadata(path).map(|m| m.len()).unwrap_or(0);
    if size > MAX_BAG_FILE_BYTES {
        return Err(invalid(FieldError::new(
            "SQLite",
            format!("larger than {} GiB: refused", MAX_BAG_FILE_BYTES >> 30),
        )));
    }
    let flags =
        rusqlite::OpenFlags::SQLITE_OPEN_READ_ONLY | rusqlite::OpenFlags::SQLITE_OPEN_NO_MUTEX;
    let db = rusqlite::Connection::open_with_flags(path, flags).map_err(sql)?;
    let mut wanted: Vec<(i64, String, String, String)> = Vec::new();
    {
        let mut q = db
            .prepare("SELECT id, name, type, serialization_format FROM topics")
            .map_err(sql)?;
        let rows = q
            .query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)))
            .map_err(sql)?;
        for row in rows {
            let row: (i64, String, String, String) = row.map_err(sql)?;
            if topics.contains(&row.1.as_str()) {
                wanted.push(row);
            }
        }
    }
    if let Some((_, topic, _, format)) = wanted.iter().find(|w| w.3 != "cdr") {
        return Err(invalid(FieldError::new(
            topic.clone(),
            format!("its messages are encoded as `{format}`, not ROS 2's cdr"),
        )));
    }
    let mut q = db
        .prepare("SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp, id")
        .map_err(sql)?;
    let mut rows = q.query([]).map_err(sql)?;
    while let Some(row) = rows.next().map_err(sql)? {
        let id: i64 = row.get(0).map_err(sql)?;
        let Some((_, topic, kind, _)) = wanted.iter().find(|w| w.0 == id) else {
            continue;
        };
        let t: i64 = row.get(1).map_err(sql)?;
        let data = row.get_ref(2).map_err(sql)?.as_blob().map_err(|e| {
            invalid(FieldError::new(
                topic.clone(),
                format!("a message's data: {e}"),
            ))
        })?;
        each(Raw {
            topic,
            kind,
            log_time_ns: t,
            data,
        })
        .map_err(invalid)?;
    }
    Ok(())
}
