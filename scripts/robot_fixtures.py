"""Ship two real arms' URDFs and their dynamics as computed by Pinocchio.

Writes designs/robots/ur5.urdf and designs/robots/panda.urdf (copies of
example-robot-data 6.0.0's files, with a comment naming source and licence)
and tests/fixtures/robots/dynamics.yaml: M(q), RNEA(q, v, a) and ABA(q, v, tau)
at seeded random states, by Pinocchio 4.1 on the same URDFs (the Panda as a
reduced model: hand fixed, fingers locked). `cargo test` reads the fixture; it
never runs this script.

    python3 -m venv /tmp/fx && /tmp/fx/bin/pip install example-robot-data==6.0.0 pin==4.1.0
    /tmp/fx/bin/python scripts/robot_fixtures.py
"""

import os
import pathlib

import sysconfig

import numpy as np
import pinocchio as pin

ROOT = pathlib.Path(__file__).resolve().parent.parent
# example-robot-data is a cmeel package: data only, under cmeel.prefix.
SHARE = (
    pathlib.Path(sysconfig.get_paths()["purelib"])
    / "cmeel.prefix/share/example-robot-data/robots"
)

GRAVITY = [0.0, 0.0, -9.81]
ROBOTS = [
    {
        "name": "ur5",
        "source": "ur_description/urdf/ur5_robot.urdf",
        "upstream": "https://github.com/ros-industrial/universal_robot (ur_description), BSD licence",
        "tip": None,
        "lock": {},
    },
    {
        "name": "panda",
        "source": "panda_description/urdf/panda.urdf",
        "upstream": "https://github.com/frankaemika/franka_ros (franka_description), Apache-2.0 licence",
        "tip": "panda_hand",
        "lock": {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02},
    },
]


def ship(robot):
    text = (SHARE / robot["source"]).read_text()
    note = (
        f"<!-- Shipped with uio-fdi: a copy of example-robot-data 6.0.0 (PyPI), "
        f"robots/{robot['source']}, from {robot['upstream']}. "
        f"Unchanged but for this comment; see designs/robots/README.md. -->\n"
    )
    head, sep, rest = text.partition("?>\n")
    shipped = head + sep + note + rest if sep else note + text
    (ROOT / "designs/robots" / f"{robot['name']}.urdf").write_text(shipped)
    return SHARE / robot["source"]


def model_of(robot, path):
    model = pin.buildModelFromUrdf(str(path))
    model.gravity.linear = np.array(GRAVITY)
    if not robot["lock"]:
        return model
    q_ref = pin.neutral(model)
    ids = []
    for name, value in robot["lock"].items():
        jid = model.getJointId(name)
        ids.append(jid)
        q_ref[model.joints[jid].idx_q] = value
    return pin.buildReducedModel(model, ids, q_ref)


def row(v):
    return "[" + ", ".join(repr(float(x)) for x in v) + "]"


def cases(model, rng, count):
    data = model.createData()
    out = []
    lo = np.where(np.isfinite(model.lowerPositionLimit), model.lowerPositionLimit, -np.pi)
    hi = np.where(np.isfinite(model.upperPositionLimit), model.upperPositionLimit, np.pi)
    for _ in range(count):
        q = rng.uniform(np.maximum(lo, -np.pi), np.minimum(hi, np.pi))
        v = rng.normal(0.0, 1.0, model.nv)
        a = rng.normal(0.0, 1.0, model.nv)
        tau = rng.normal(0.0, 5.0, model.nv)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        rnea = pin.rnea(model, data, q, v, a)
        aba = pin.aba(model, data, q, v, tau)
        out.append((q, v, a, tau, M, rnea.copy(), aba.copy()))
    return out


def main():
    rng = np.random.default_rng(20261224)
    lines = [
        "# Written by scripts/robot_fixtures.py with Pinocchio "
        + pin.__version__
        + " on example-robot-data 6.0.0's URDFs; do not edit.",
        f"gravity: {row(GRAVITY)}",
        "robots:",
    ]
    for robot in ROBOTS:
        path = ship(robot)
        model = model_of(robot, path)
        names = [model.names[i] for i in range(1, model.njoints)]
        lines += [
            f"  - name: {robot['name']}",
            f"    urdf: designs/robots/{robot['name']}.urdf",
            f"    tip: {robot['tip'] or 'null'}",
            "    lock: {" + ", ".join(f"{k}: {v!r}" for k, v in robot["lock"].items()) + "}",
            "    joints: [" + ", ".join(names) + "]",
            "    cases:",
        ]
        for q, v, a, tau, M, rnea, aba in cases(model, rng, 5):
            lines += [
                f"      - q: {row(q)}",
                f"        v: {row(v)}",
                f"        a: {row(a)}",
                f"        tau: {row(tau)}",
                "        M: [" + ", ".join(row(r) for r in M) + "]",
                f"        rnea: {row(rnea)}",
                f"        aba: {row(aba)}",
            ]
    out = ROOT / "tests/fixtures/robots/dynamics.yaml"
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out.relative_to(ROOT)} and {len(ROBOTS)} URDFs")


if __name__ == "__main__":
    os.chdir(ROOT)
    main()
