#!/usr/bin/env python3
"""Write the ROS 2 bag fixtures of tests/bags.rs with an independent
rosbag2 writer, the `rosbags` package (0.11.9 wrote the committed files).

    python3 -m venv /tmp/rb && /tmp/rb/bin/pip install rosbags==0.11.9
    cargo build --release
    /tmp/rb/bin/python scripts/bag_fixtures.py

`--check-alarms FILE.mcap` decodes the alarms `detect --bag --alarms-mcap`
wrote, with `mcap` and `mcap-ros2-support` from PyPI (see check_alarms).

The samples come from `uio-fdi simulate` on the two scenarios in
tests/fixtures/bags/ (the paper arm, 20 s at 100 Hz); the script keeps
their t, y1..y4, u1, u2 as CSV (what `--csv` reads) and records the same
samples as `sensor_msgs/msg/JointState` messages, as a robot would:
joints named `joint1` and `joint2`, listed in shuffled order beside an
extra joint, stamps jittered by up to 0.18 periods (the bag reader's
tolerance is 0.25), received 0.2 to 0.8 ms after their stamps. Then the
broken bags, each with one fault the reader must name. Fixed seed: the
same files every time.
"""

import csv
import math
import random
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.typesys import Stores, get_typestore

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "tests" / "fixtures" / "bags"
BIN = ROOT / "target" / "release" / "uio-fdi"
TS = get_typestore(Stores.ROS2_HUMBLE)
JointState = TS.types["sensor_msgs/msg/JointState"]
Header = TS.types["std_msgs/msg/Header"]
Time = TS.types["builtin_interfaces/msg/Time"]
F64Array = TS.types["std_msgs/msg/Float64MultiArray"]
Layout = TS.types["std_msgs/msg/MultiArrayLayout"]
Dim = TS.types["std_msgs/msg/MultiArrayDimension"]
START_NS = 1_766_000_000_000_000_000  # a December 2025 epoch time
DT_NS = 10_000_000


def simulate(name):
    """The scenario's samples: rows of (t, y1..y4, u1, u2) as strings."""
    csv_path = Path("/tmp") / f"bag-fixture-{name}.csv"
    scenario = OUT / f"{name}.scenario.yaml"
    subprocess.run([BIN, "simulate", scenario, "--csv", csv_path], check=True)
    with open(csv_path) as f:
        rows = list(csv.DictReader(f))
    keys = ["t", "y1", "y2", "y3", "y4", "u1", "u2"]
    return [[r[k] for k in keys] for r in rows]


def write_csv(path, rows):
    with open(path, "w", newline="") as f:
        f.write("t,y1,y2,y3,y4,u1,u2\n")
        for r in rows:
            f.write(",".join(r) + "\n")


def joint_state(stamp_ns, names, pos, vel, eff):
    sec, nsec = divmod(stamp_ns, 1_000_000_000)
    return JointState(
        header=Header(stamp=Time(sec=sec, nanosec=nsec), frame_id="base"),
        name=list(names),
        position=np.array(pos, dtype=np.float64),
        velocity=np.array(vel, dtype=np.float64),
        effort=np.array(eff, dtype=np.float64),
    )


def messages(rows, rng, first_k=0, effort=True):
    """(log time, stamp, JointState) per row; row i is grid point first_k + i."""
    out = []
    for i, r in enumerate(rows):
        k = first_k + i
        stamp = START_NS + k * DT_NS + rng.randint(-1_800_000, 1_800_000)
        y = [float(x) for x in r[1:5]]
        u = [float(x) for x in r[5:7]] if effort else []
        # joint2 first, an extra joint between: the reader matches by name.
        names = ["joint2", "gripper", "joint1"]
        pos = [y[1], 0.01 * k, y[0]]
        vel = [y[3], 0.0, y[2]]
        eff = [u[1], 0.5, u[0]] if effort else []
        log = stamp + rng.randint(200_000, 800_000)
        out.append((log, stamp, joint_state(stamp, names, pos, vel, eff)))
    return out


def record(path, plugin, topics, compression=False):
    """A rosbag2 folder with `topics`: {name: (type, [(log, msg)])}."""
    if path.exists():
        shutil.rmtree(path)
    w = Writer(path, version=9, storage_plugin=plugin)
    if compression:
        w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    with w:
        conns = {t: w.add_connection(t, kind, typestore=TS) for t, (kind, _) in topics.items()}
        stream = [(log, t, msg) for t, (kind, msgs) in topics.items() for log, msg in msgs]
        # Stored in receive order, as the recorder does.
        for log, t, msg in sorted(stream, key=lambda m: m[0]):
            kind = topics[t][0]
            w.write(conns[t], log, TS.serialize_cdr(msg, kind))


def states(msgs):
    return {"/joint_states": ("sensor_msgs/msg/JointState", [(log, m) for log, _, m in msgs])}


def plain_mcap(folder, file):
    """The .mcap inside a rosbag2 folder, as a plain file."""
    inner = next(folder.glob("*.mcap"))
    shutil.move(inner, file)
    shutil.rmtree(folder)


def main():
    rng = random.Random(20261224)
    free = simulate("free")
    faulty = simulate("faulty")
    write_csv(OUT / "free.csv", free)
    # The faulty run loses the samples of 5.00-5.04 s: two segments.
    gap = range(500, 505)
    write_csv(OUT / "faulty-1.csv", faulty[: gap.start])
    write_csv(OUT / "faulty-2.csv", faulty[gap.stop :])

    free_msgs = messages(free, rng)
    record(OUT / "free-mcap", StoragePlugin.MCAP, states(free_msgs))
    record(OUT / "free-sqlite", StoragePlugin.SQLITE3, states(free_msgs))
    faulty_msgs = [m for i, m in enumerate(messages(faulty, rng)) if i not in gap]
    record(OUT / "faulty-mcap", StoragePlugin.MCAP, states(faulty_msgs), compression=True)
    record(OUT / "faulty-sqlite", StoragePlugin.SQLITE3, states(faulty_msgs))

    # Torques on a command topic (Float64MultiArray in joint order) at
    # 200 Hz, each stamped 0.1 ms before the state it goes with and held
    # for the next 5 ms; the joint states carry no effort.
    head = faulty[:500]
    write_csv(OUT / "commands.csv", head)
    cmd = []
    for k, r in enumerate(head):
        for half in (0, 1):
            t = START_NS + k * DT_NS - 100_000 + half * DT_NS // 2
            data = [float(r[5]), float(r[6])]
            layout = Layout(dim=[Dim(label="joints", size=2, stride=2)], data_offset=0)
            cmd.append((t, F64Array(layout=layout, data=np.array(data, dtype=np.float64))))
    topics = states(messages(head, rng, effort=False))
    topics["/effort_commands"] = ("std_msgs/msg/Float64MultiArray", cmd)
    record(OUT / "commands-mcap", StoragePlugin.MCAP, topics)

    broken(free[:100], rng)


def broken(rows, rng):
    """Bags that each break one rule; tests/bags.rs names what it expects."""
    base = lambda: messages(rows, rng)
    cases = {}
    m = base()  # message 40 is 0.4 periods off its grid point
    log, _, msg = m[40]
    off = START_NS + 40 * DT_NS + 4_000_000
    m[40] = (log, off, joint_state(off, msg.name, msg.position, msg.velocity, msg.effort))
    cases["jitter"] = m
    m = base()  # message 30 stamped before message 29
    log, _, msg = m[30]
    s29 = m[29][1] - 1_000_000
    m[30] = (log, s29, joint_state(s29, msg.name, msg.position, msg.velocity, msg.effort))
    cases["backwards"] = m
    m = base()  # message 20 without joint1
    log, stamp, msg = m[20]
    m[20] = (log, stamp, joint_state(stamp, msg.name[:2], msg.position[:2], msg.velocity[:2], msg.effort[:2]))
    cases["missing-joint"] = m
    m = base()  # message 25: joint2's velocity is NaN
    log, stamp, msg = m[25]
    vel = list(msg.velocity)
    vel[0] = math.nan
    m[25] = (log, stamp, joint_state(stamp, msg.name, msg.position, vel, msg.effort))
    cases["nan"] = m
    m = base()  # message 60: one velocity short
    log, stamp, msg = m[60]
    m[60] = (log, stamp, joint_state(stamp, msg.name, msg.position, msg.velocity[:2], msg.effort))
    cases["short-velocity"] = m
    for name, msgs in cases.items():
        plugin = StoragePlugin.SQLITE3 if name in ("backwards", "nan") else StoragePlugin.MCAP
        record(OUT / f"broken-{name}", plugin, states(msgs))
    plain_mcap(OUT / "broken-jitter", OUT / "broken-jitter.mcap")
    # The wrong type on the joint-state topic.
    layout = Layout(dim=[], data_offset=0)
    wrong = [(START_NS + k * DT_NS, F64Array(layout=layout, data=np.zeros(2))) for k in range(20)]
    record(OUT / "broken-type", StoragePlugin.MCAP, {"/joint_states": ("std_msgs/msg/Float64MultiArray", wrong)})
    # An MCAP file cut in the middle of a record.
    record(OUT / "broken-cut", StoragePlugin.MCAP, states(base()))
    inner = next((OUT / "broken-cut").glob("*.mcap"))
    data = inner.read_bytes()
    (OUT / "broken-cut.mcap").write_bytes(data[: len(data) // 2])
    shutil.rmtree(OUT / "broken-cut")


def check_alarms(path):
    """Decode an alarms MCAP of `detect --bag --alarms-mcap` with another
    independent implementation (pip install mcap mcap-ros2-support, which
    parses the file's own ros2msg schema) and print its messages."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, msg in reader.iter_decoded_messages():
            for s in msg.status:
                values = {kv.key: kv.value for kv in s.values}
                print(channel.topic, schema.name, message.log_time, s.level, s.message, values)


if __name__ == "__main__":
    if sys.argv[1:2] == ["--check-alarms"]:
        sys.exit(check_alarms(sys.argv[2]))
    sys.exit(main())
