//! A small decoder of ROS 2's CDR (the XCDR1 plain encoding rosbag2 stores):
//! a 4-byte encapsulation header (byte 1 says little or big endian), then
//! the fields in order, each primitive aligned to its size counted from the
//! end of the header. Sequences are a `uint32` count, then the elements;
//! an empty sequence of doubles is not padded to 8 (as Fast-CDR and
//! rosbags write it). Only the two messages the bag reader needs are
//! decoded; every read is bounds-checked, and counts are checked against
//! the bytes left before anything is allocated.

use std::fmt;

/// What went wrong decoding a message: the field and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CdrError {
    /// The field (`header.stamp.sec`, `position`, …).
    pub field: &'static str,
    /// Why.
    pub message: String,
}

impl fmt::Display for CdrError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.field, self.message)
    }
}

/// `sensor_msgs/msg/JointState`.
#[derive(Debug, Clone, PartialEq)]
pub struct JointState {
    /// `header.stamp` (ns since the epoch).
    pub stamp_ns: i64,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions (empty or one per name).
    pub position: Vec<f64>,
    /// Rates.
    pub velocity: Vec<f64>,
    /// Efforts (torques).
    pub effort: Vec<f64>,
}

/// A cursor over one message's payload.
struct Reader<'a> {
    data: &'a [u8],
    pos: usize,
    little: bool,
}

type Res<T> = Result<T, CdrError>;

fn err(field: &'static str, message: impl Into<String>) -> CdrError {
    CdrError {
        field,
        message: message.into(),
    }
}

impl<'a> Reader<'a> {
    /// The payload after its encapsulation header.
    fn new(bytes: &'a [u8]) -> Res<Self> {
        let [_, kind, _, _, ..] = *bytes else {
            return Err(err(
                "encapsulation",
                format!("{} bytes: shorter than the 4-byte CDR header", bytes.len()),
            ));
        };
        // 0x00 0x00: CDR big endian, 0x00 0x01: little endian (XCDR1).
        let little = match (bytes[0], kind) {
            (0, 1) => true,
            (0, 0) => false,
            (a, b) => {
                return Err(err(
                    "encapsulation",
                    format!("{a:#04x} {b:#04x} is not plain CDR (00 00 or 00 01)"),
                ));
            }
        };
        Ok(Reader {
            data: &bytes[4..],
            pos: 0,
            little,
        })
    }

    fn take(&mut self, field: &'static str, n: usize, align: usize) -> Res<&'a [u8]> {
        let start = self.pos.next_multiple_of(align);
        match start.checked_add(n) {
            Some(end) if end <= self.data.len() => {
                self.pos = end;
                Ok(&self.data[start..end])
            }
            _ => Err(err(
                field,
                format!(
                    "the message ends at byte {} of {n} needed at {start}",
                    self.data.len()
                ),
            )),
        }
    }

    fn u32(&mut self, field: &'static str) -> Res<u32> {
        let b: [u8; 4] = self.take(field, 4, 4)?.try_into().expect("4 bytes");
        Ok(if self.little {
            u32::from_le_bytes(b)
        } else {
            u32::from_be_bytes(b)
        })
    }

    fn f64(&mut self, field: &'static str) -> Res<f64> {
        let b: [u8; 8] = self.take(field, 8, 8)?.try_into().expect("8 bytes");
        Ok(if self.little {
            f64::from_le_bytes(b)
        } else {
            f64::from_be_bytes(b)
        })
    }

    /// A count of elements of `size` bytes each, checked against the bytes
    /// left, so that a corrupt count cannot ask for gigabytes.
    fn count(&mut self, field: &'static str, size: usize) -> Res<usize> {
        let n = self.u32(field)? as usize;
        let left = self.data.len() - self.pos;
        if n.saturating_mul(size) > left {
            return Err(err(
                field,
                format!("claims {n} elements but {left} bytes are left"),
            ));
        }
        Ok(n)
    }

    /// A string: its length with the terminating NUL, then the bytes.
    fn string(&mut self, field: &'static str) -> Res<String> {
        let n = self.count(field, 1)?;
        let bytes = self.take(field, n, 1)?;
        let text = match bytes.split_last() {
            Some((0, text)) => text,
            _ => return Err(err(field, "a string without its terminating NUL")),
        };
        String::from_utf8(text.to_vec()).map_err(|_| err(field, "a string that is not UTF-8"))
    }

    fn strings(&mut self, field: &'static str) -> Res<Vec<String>> {
        // Each string takes at least its 4-byte length and its NUL.
        let n = self.count(field, 5)?;
        (0..n).map(|_| self.string(field)).collect()
    }

    fn doubles(&mut self, field: &'static str) -> Res<Vec<f64>> {
        let n = self.count(field, 8)?;
        (0..n).map(|_| self.f64(field)).collect()
    }

    fn stamp(&mut self) -> Res<i64> {
        let sec = self.u32("header.stamp.sec")? as i32;
        let nanosec = self.u32("header.stamp.nanosec")?;
        if nanosec >= 1_000_000_000 {
            return Err(err(
                "header.stamp.nanosec",
                format!("{nanosec} is not below 10^9"),
            ));
        }
        Ok(i64::from(sec) * 1_000_000_000 + i64::from(nanosec))
    }
}

/// Decode a `sensor_msgs/msg/JointState`.
pub fn joint_state(bytes: &[u8]) -> Result<JointState, CdrError> {
    let mut r = Reader::new(bytes)?;
    let stamp_ns = r.stamp()?;
    r.string("header.frame_id")?;
    Ok(JointState {
        stamp_ns,
        name: r.strings("name")?,
        position: r.doubles("position")?,
        velocity: r.doubles("velocity")?,
        effort: r.doubles("effort")?,
    })
}

/// Decode a `std_msgs/msg/Float64MultiArray`'s `data` (its layout is read
/// past, not used).
pub fn float64_multi_array(bytes: &[u8]) -> Result<Vec<f64>, CdrError> {
    let mut r = Reader::new(bytes)?;
    // layout.dim: MultiArrayDimension[] {string label, uint32 size, uint32 stride}
    let dims = r.count("layout.dim", 13)?;
    for _ in 0..dims {
        r.string("layout.dim.label")?;
        r.u32("layout.dim.size")?;
        r.u32("layout.dim.stride")?;
    }
    r.u32("layout.data_offset")?;
    r.doubles("data")
}

/// A `diagnostic_msgs/msg/DiagnosticStatus`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DiagnosticStatus {
    /// 0 OK, 1 WARN, 2 ERROR, 3 STALE.
    pub level: u8,
    /// What it is about.
    pub name: String,
    /// What happened.
    pub message: String,
    /// Where.
    pub hardware_id: String,
    /// Key-value pairs.
    pub values: Vec<(String, String)>,
}

/// A little-endian CDR writer, aligned as [`Reader`] reads.
struct Writer(Vec<u8>);

impl Writer {
    fn align(&mut self, a: usize) {
        // Alignment counts from the end of the 4-byte header.
        while !(self.0.len() - 4).is_multiple_of(a) {
            self.0.push(0);
        }
    }

    fn u32(&mut self, v: u32) {
        self.align(4);
        self.0.extend(v.to_le_bytes());
    }

    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.0.extend(s.as_bytes());
        self.0.push(0);
    }
}

/// Encode a `diagnostic_msgs/msg/DiagnosticArray` stamped at `stamp_ns`
/// (little endian, as ROS 2 writes it).
pub fn diagnostic_array(stamp_ns: i64, frame_id: &str, status: &[DiagnosticStatus]) -> Vec<u8> {
    let mut w = Writer(vec![0, 1, 0, 0]);
    let (sec, nanosec) = (
        stamp_ns.div_euclid(1_000_000_000),
        stamp_ns.rem_euclid(1_000_000_000),
    );
    w.u32(sec as i32 as u32);
    w.u32(nanosec as u32);
    w.string(frame_id);
    w.u32(status.len() as u32);
    for s in status {
        w.0.push(s.level);
        w.string(&s.name);
        w.string(&s.message);
        w.string(&s.hardware_id);
        w.u32(s.values.len() as u32);
        for (k, v) in &s.values {
            w.string(k);
            w.string(v);
        }
    }
    w.0
}

/// Encode a JointState (for the tests of the readers above it).
#[cfg(test)]
pub(crate) fn encode_joint_state(m: &JointState, frame_id: &str) -> Vec<u8> {
    let mut w = Writer(vec![0, 1, 0, 0]);
    w.u32(m.stamp_ns.div_euclid(1_000_000_000) as i32 as u32);
    w.u32(m.stamp_ns.rem_euclid(1_000_000_000) as u32);
    w.string(frame_id);
    w.u32(m.name.len() as u32);
    m.name.iter().for_each(|n| w.string(n));
    for v in [&m.position, &m.velocity, &m.effort] {
        w.u32(v.len() as u32);
        if !v.is_empty() {
            w.align(8);
        }
        v.iter().for_each(|x| w.0.extend(x.to_le_bytes()));
    }
    w.0
}

/// Decode a `diagnostic_msgs/msg/DiagnosticArray`: its stamp and statuses.
pub fn decode_diagnostic_array(bytes: &[u8]) -> Result<(i64, Vec<DiagnosticStatus>), CdrError> {
    let mut r = Reader::new(bytes)?;
    let stamp = r.stamp()?;
    r.string("header.frame_id")?;
    // Each status takes at least a byte and three empty strings.
    let n = r.count("status", 16)?;
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let level = r.take("status.level", 1, 1)?[0];
        let name = r.string("status.name")?;
        let message = r.string("status.message")?;
        let hardware_id = r.string("status.hardware_id")?;
        let m = r.count("status.values", 10)?;
        let values = (0..m)
            .map(|_| {
                Ok((
                    r.string("status.values.key")?,
                    r.string("status.values.value")?,
                ))
            })
            .collect::<Res<_>>()?;
        out.push(DiagnosticStatus {
            level,
            name,
            message,
            hardware_id,
            values,
        });
    }
    Ok((stamp, out))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A JointState written by hand, little endian, with the padding
    /// Fast-CDR writes.
    fn joint_state_bytes(velocity: &[f64]) -> Vec<u8> {
        let mut b = vec![0, 1, 0, 0];
        let mut body: Vec<u8> = Vec::new();
        let pad = |body: &mut Vec<u8>, a: usize| {
            while !body.len().is_multiple_of(a) {
                body.push(0);
            }
        };
        body.extend(7i32.to_le_bytes());
        body.extend(5u32.to_le_bytes());
        body.extend(4u32.to_le_bytes());
        body.extend(b"arm\0");
        body.extend(2u32.to_le_bytes());
        for s in ["j1", "j22"] {
            pad(&mut body, 4);
            body.extend((s.len() as u32 + 1).to_le_bytes());
            body.extend(s.as_bytes());
            body.push(0);
        }
        for v in [&[1.5, -2.0][..], velocity, &[]] {
            pad(&mut body, 4);
            body.extend((v.len() as u32).to_le_bytes());
            if !v.is_empty() {
                pad(&mut body, 8);
            }
            for x in v {
                body.extend(x.to_le_bytes());
            }
        }
        b.extend(body);
        b
    }

    #[test]
    fn the_test_encoder_writes_what_the_hand_written_bytes_hold() {
        for velocity in [&[0.25, 4.0][..], &[]] {
            let m = joint_state(&joint_state_bytes(velocity)).unwrap();
            assert_eq!(encode_joint_state(&m, "arm"), joint_state_bytes(velocity));
        }
    }

    #[test]
    fn decodes_a_joint_state_with_and_without_padding() {
        for velocity in [&[0.25, 4.0][..], &[]] {
            let m = joint_state(&joint_state_bytes(velocity)).unwrap();
            assert_eq!(m.stamp_ns, 7_000_000_005);
            assert_eq!(m.name, ["j1", "j22"]);
            assert_eq!(m.position, [1.5, -2.0]);
            assert_eq!(m.velocity, velocity);
            assert!(m.effort.is_empty());
        }
    }

    #[test]
    fn a_diagnostic_array_decodes_as_it_was_encoded() {
        let status = vec![
            DiagnosticStatus {
                level: 2,
                name: "uio-fdi: paper".into(),
                message: "sensor fault".into(),
                hardware_id: String::new(),
                values: vec![
                    ("sensor".into(), "y1".into()),
                    ("size".into(), "0.2".into()),
                ],
            },
            DiagnosticStatus {
                level: 0,
                name: "x".into(),
                message: String::new(),
                hardware_id: "arm".into(),
                values: vec![],
            },
        ];
        let bytes = diagnostic_array(-1_500_000_000, "base", &status);
        assert_eq!(
            decode_diagnostic_array(&bytes).unwrap(),
            (-1_500_000_000, status)
        );
    }

    #[test]
    fn a_truncated_or_corrupt_message_names_its_field() {
        let full = joint_state_bytes(&[0.25, 4.0]);
        for cut in 0..full.len() {
            let e = joint_state(&full[..cut]).unwrap_err();
            assert!(!e.message.is_empty(), "{cut}: {e}");
        }
        let mut huge = full.clone();
        // The name count: a corrupt 2^32 - 1 is refused before allocating.
        huge[4 + 16..4 + 20].copy_from_slice(&u32::MAX.to_le_bytes());
        let e = joint_state(&huge).unwrap_err();
        assert_eq!(e.field, "name", "{e}");
        assert!(e.message.contains("4294967295 elements"), "{e}");
        let mut xcdr2 = full;
        xcdr2[1] = 7;
        assert_eq!(joint_state(&xcdr2).unwrap_err().field, "encapsulation");
    }
}
