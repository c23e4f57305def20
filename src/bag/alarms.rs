//! A detector's alarms as an MCAP file of `diagnostic_msgs/msg/DiagnosticArray`
//! messages, stamped in the bag's own time, so that Foxglove (which opens
//! several files at once) or `ros2 bag play` shows them beside the data.
//! One message when an episode is raised (ERROR, with its diagnosis) and
//! one when it ends (OK).

use super::cdr::{self, DiagnosticStatus};
use crate::detection::Episode;
use std::collections::BTreeMap;

/// The topic the alarms are written on.
pub const ALARMS_TOPIC: &str = "/uio_fdi/alarms";

/// The ROS 2 message definition of DiagnosticArray, with its dependencies,
/// as rosbag2 stores it in an MCAP schema (`ros2msg`).
const DIAGNOSTIC_ARRAY_MSG: &str = "std_msgs/Header header
diagnostic_msgs/DiagnosticStatus[] status
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: diagnostic_msgs/DiagnosticStatus
byte OK=0
byte WARN=1
byte ERROR=2
byte STALE=3
byte level
string name
string message
string hardware_id
diagnostic_msgs/KeyValue[] values
================================================================================
MSG: diagnostic_msgs/KeyValue
string key
string value
";

/// One alarm message: its time (ns) and status.
fn events(
    episodes: &[(u64, &Episode)],
    start_ns: i64,
    dt: f64,
    name: &str,
    sensors: &[String],
) -> Vec<(i64, DiagnosticStatus)> {
    let at = |k: usize| start_ns + (k as f64 * dt * 1e9).round() as i64;
    let mut out = Vec::new();
    for &(run, ep) in episodes {
        let sensor = ep
            .sensor
            .map(|s| sensors.get(s).cloned().unwrap_or(format!("y{}", s + 1)));
        let message = match (ep.diagnosed, ep.model_change, &sensor) {
            (false, _, _) => "alarm, not diagnosed".to_string(),
            (true, true, _) => "alarm: a model change, not a sensor fault".to_string(),
            (true, false, Some(s)) => format!("sensor fault: {s}"),
            (true, false, None) => "alarm: no sensor fault fits".to_string(),
        };
        let mut values = vec![("run".to_string(), run.to_string())];
        values.extend(sensor.map(|s| ("sensor".to_string(), s)));
        values.extend(ep.size.map(|s| ("size".to_string(), s.to_string())));
        let channels: Vec<String> = ep.channels.iter().map(|c| format!("r{}", c + 1)).collect();
        values.push(("channels".into(), channels.join(" ")));
        let status = |level, message| DiagnosticStatus {
            level,
            name: format!("uio-fdi: {name}"),
            message,
            hardware_id: String::new(),
            values: values.clone(),
        };
        out.push((at(ep.start), status(2, message)));
        if let Some(end) = ep.end {
            out.push((at(end), status(0, "alarm ended".to_string())));
        }
    }
    out.sort_by_key(|(t, _)| *t);
    out
}

/// The MCAP file's bytes: the alarms of `episodes` (each with its run;
/// samples counted from `start_ns`, `dt` apart) of the detector `name`;
/// `sensors` names the measurements (`joint1 position`, …).
pub fn alarms_mcap(
    episodes: &[(u64, &Episode)],
    start_ns: i64,
    dt: f64,
    name: &str,
    sensors: &[String],
) -> Result<Vec<u8>, String> {
    let e = |e: mcap::McapError| format!("writing MCAP: {e}");
    let mut w = mcap::Writer::new(std::io::Cursor::new(Vec::new())).map_err(e)?;
    let schema = w
        .add_schema(
            "diagnostic_msgs/msg/DiagnosticArray",
            "ros2msg",
            DIAGNOSTIC_ARRAY_MSG.as_bytes(),
        )
        .map_err(e)?;
    let channel = w
        .add_channel(schema, ALARMS_TOPIC, "cdr", &BTreeMap::new())
        .map_err(e)?;
    for (i, (t, status)) in events(episodes, start_ns, dt, name, sensors)
        .iter()
        .enumerate()
    {
        let time = u64::try_from(*t).map_err(|_| format!("alarm at {t} ns: before 1970"))?;
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: i as u32,
            log_time: time,
            publish_time: time,
        };
        let data = cdr::diagnostic_array(*t, "", std::slice::from_ref(status));
        w.write_to_known_channel(&header, &data).map_err(e)?;
    }
    w.finish().map_err(e)?;
    Ok(w.into_inner().into_inner())
}

/// The alarms an MCAP file of [`alarms_mcap`] holds: time (ns) and status.
pub fn read_alarms_mcap(bytes: &[u8]) -> Result<Vec<(i64, DiagnosticStatus)>, String> {
    let stream = mcap::MessageStream::new(bytes).map_err(|e| e.to_string())?;
    let mut out = Vec::new();
    for m in stream {
        let m = m.map_err(|e| e.to_string())?;
        if m.channel.topic == ALARMS_TOPIC {
            let (t, mut status) =
                cdr::decode_diagnostic_array(&m.data).map_err(|e| e.to_string())?;
            out.extend(status.drain(..).map(|s| (t, s)));
        }
    }
    Ok(out)
}
