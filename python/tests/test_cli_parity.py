"""The Python package and the `uio-fdi` command give the same alarms and the
same statistics, to the bit, on the same detector and log."""

import csv

import numpy as np
import pytest

import uio_fdi
from conftest import DESIGNS

PAPER = DESIGNS / "scenarios" / "paper.yaml"
DETECTOR = DESIGNS / "detectors" / "paper-robust.detector.yaml"
ROBUST = DESIGNS / "scenarios" / "robust" / "paper-robust.yaml"


def test_detect_gives_the_same_episodes(cli, tmp_path):
    log = tmp_path / "run.csv"
    cli("simulate", ROBUST, "--run", 3, "--csv", log)
    alarms = tmp_path / "alarms.csv"
    cli("detect", DETECTOR, "--csv", log, "-o", alarms)
    with open(alarms) as f:
        rows = list(csv.DictReader(f))
    # The same log, read back from the CSV the command read.
    with open(log) as f:
        data = list(csv.DictReader(f))
    y = np.array([[float(r[f"y{i}"]) for i in range(1, 5)] for r in data])
    u = np.array([[float(r[f"u{i}"]) for i in range(1, 3)] for r in data])
    t0 = float(data[0]["t"])
    det = uio_fdi.Detector.load(DETECTOR)
    episodes = det.run(y, u, t0)["episodes"]
    assert len(rows) == len(episodes) > 0
    for row, ep in zip(rows, episodes):
        assert float(row["start"]) == t0 + ep["start"] * det.dt
        assert row["sensor"] == ("" if ep["sensor"] is None else str(ep["sensor"] + 1))
        assert (row["size"] == "") == (ep["size"] is None)
        if ep["size"] is not None:
            assert float(row["size"]) == ep["size"]


def test_simulate_gives_the_same_samples(cli, tmp_path):
    log = tmp_path / "run.csv"
    cli("simulate", PAPER, "--csv", log)
    with open(log) as f:
        data = list(csv.DictReader(f))
    run = uio_fdi.Scenario.load(PAPER).simulate(0)
    y = np.array([[float(r[f"y{i}"]) for i in range(1, 5)] for r in data])
    assert np.array_equal(y, run["y"])


def test_evaluate_gives_the_same_yaml(cli):
    args = ["--scenario", PAPER, "--detector", DESIGNS / "detectors" / "paper.detector.yaml"]
    text = cli("evaluate", *args, "--runs", 4, "--format", "yaml", "--quiet")
    ours = uio_fdi.evaluate(
        [PAPER], detectors=[DESIGNS / "detectors" / "paper.detector.yaml"], settings={"runs": 4}, yaml=True
    )
    assert ours == text


def test_evaluate_calibrates_the_same_detectors(cli):
    # Generators under two tests, calibrated here and there: the same YAML.
    hybrid = DESIGNS / "observers" / "hybrid.observer.yaml"
    text = cli(
        "evaluate", "--scenario", PAPER, "--observer", hybrid, "--ekf", "--test", "glr,cusum",
        "--runs", 3, "--false-alarm-rate", 60, "--calibration-hours", 0.1,
        "--stats-runs", 3, "--signature-runs", 1, "--format", "yaml", "--quiet",
    )
    ours = uio_fdi.evaluate(
        [PAPER], [hybrid], ekf=True, tests=["glr", "cusum"], yaml=True,
        settings={"runs": 3, "calibration": {"false_alarm_rates": [60.0], "hours": 0.1,
                                             "stats_runs": 3, "signature_runs": 1}},
    )
    assert ours == text
    assert ours.count("detector: ") == 4


def test_linearize_check_and_analyze_give_the_command_s_numbers(cli):
    spec = DESIGNS / "manipulator-2dof.yaml"
    lin = uio_fdi.linearize(spec)
    text = cli("linearize", spec)
    for name in ("A", "B", "C", "Ac", "Bc"):
        for row in lin[name]:
            assert "  - [" + ", ".join(repr(x) for x in row) + "]" in text, (name, row)
    assert lin["dt"] == 0.01 and lin["discretization"] == "euler"
    observer = DESIGNS / "observers" / "hybrid.observer.yaml"
    report = uio_fdi.check(observer)
    text = cli("check", observer, "--format", "yaml")
    assert f"spectral_radius: {report['spectral_radius']!r}" in text
    assert report["stable"] and report["spectral_radius"] < 1.0
    a = uio_fdi.analyze(spec)
    assert a["detectable"] == [False, False, True, True]
    text = cli("analyze", spec, "--format", "yaml")
    assert "ratio: [" + ", ".join(repr(x) for x in a["prediction"]["ratio"]) + "]" in text


def _log(path):
    with open(path) as f:
        data = list(csv.DictReader(f))
    y = np.array([[float(r[f"y{i}"]) for i in range(1, 5)] for r in data])
    u = np.array([[float(r[f"u{i}"]) for i in range(1, 3)] for r in data])
    return y, u, float(data[0]["t"])


def test_calibrating_on_logs_gives_the_command_s_detector(cli, tmp_path):
    spec = DESIGNS / "manipulator-2dof.yaml"
    observer = DESIGNS / "observers" / "hybrid.observer.yaml"
    free = DESIGNS / "scenarios" / "fault-free.yaml"
    logs = []
    for run in (0, 1):
        cli("simulate", free, "--run", run, "--csv", tmp_path / f"log{run}.csv")
        logs.append(tmp_path / f"log{run}.csv")
    out = tmp_path / "logs.detector.yaml"
    cli("calibrate", "--csv", *logs, "--spec", spec, "--observer", observer,
        "--block-seconds", 10, "-o", out, "--quiet")
    det = uio_fdi.calibrate_logs(spec, [_log(p) for p in logs], [observer],
                                 block_seconds=10, name="logs")
    assert det.threshold == uio_fdi.Detector.load(out).threshold
    mine, theirs = det.to_dict(), uio_fdi.Detector.load(out).to_dict()
    # The same detector; only the logs' names differ (arrays have none).
    assert mine["provenance"].pop("source").startswith("2 recorded log(s)")
    theirs["provenance"].pop("source")
    assert mine == theirs
    with pytest.raises(uio_fdi.InputError, match=r"logs\[0\]"):
        uio_fdi.calibrate_logs(spec, [(np.zeros((10, 3)), np.zeros((10, 2)))], [observer])
