"""The Python API: arrays in and out, the same detector step by step and in
one batch, errors as exceptions that name what is wrong."""

import numpy as np
import pytest

import uio_fdi
from conftest import DESIGNS

PAPER = DESIGNS / "scenarios" / "paper.yaml"
PAPER_DETECTOR = DESIGNS / "detectors" / "paper.detector.yaml"


@pytest.fixture(scope="module")
def run0():
    return uio_fdi.Scenario.load(PAPER).simulate(0)


def test_simulate_gives_one_row_per_sample(run0):
    sc = uio_fdi.Scenario.load(PAPER)
    n = int(round(sc.duration / sc.dt)) + 1
    assert run0["t"].shape == (n,)
    assert run0["y"].shape == (n, 4) and run0["u"].shape == (n, 2)
    assert run0["f"].shape == (n, 4) and run0["d"].shape == (n, 2)
    # The paper's f1 is a 0.2 rad step on the q1 encoder from 15 s.
    assert run0["f"][int(20 / sc.dt), 0] == pytest.approx(0.2)
    assert run0["f"][int(10 / sc.dt), 0] == 0.0
    # Another run draws other noise; the same run the same noise.
    assert not np.array_equal(sc.simulate(1)["y"], run0["y"])
    assert np.array_equal(sc.simulate(0)["y"], run0["y"])


def test_the_shipped_detector_finds_f1_on_the_q1_encoder(run0):
    det = uio_fdi.Detector.load(PAPER_DETECTOR)
    out = det.run(run0["y"], run0["u"])
    first = out["episodes"][0]
    onset = 15.0
    assert onset <= first["start"] * det.dt <= onset + 1.0
    assert first["sensor"] == 0  # 0-based: the q1 encoder
    assert out["residuals"].shape == (len(run0["t"]), len(det.threshold))


def test_step_by_step_is_the_batch_to_the_bit(run0):
    batch = uio_fdi.Detector.load(PAPER_DETECTOR).run(run0["y"], run0["u"])
    det = uio_fdi.Detector.load(PAPER_DETECTOR)
    for k in range(2000):
        s = det.step(run0["y"][k], run0["u"][k])
        assert np.array_equal(s["residuals"], batch["residuals"][k])
        assert s["alarm"] == batch["alarm"][k]
    det.reset()
    again = det.run(run0["y"], run0["u"])
    assert np.array_equal(again["statistic"], batch["statistic"])


def test_bad_input_raises_input_error(run0, tmp_path):
    det = uio_fdi.Detector.load(PAPER_DETECTOR)
    with pytest.raises(uio_fdi.InputError, match="4 measurements and 2 inputs"):
        det.run(run0["y"][:, :3], run0["u"])
    with pytest.raises(uio_fdi.InputError, match="as many"):
        det.run(run0["y"][:10], run0["u"][:9])
    y = run0["y"][:10].copy()
    y[3, 1] = np.nan
    with pytest.raises(uio_fdi.InputError, match=r"y\[3, 1\]"):
        det.run(y, run0["u"][:10])
    with pytest.raises(uio_fdi.InputError, match="4 measurements"):
        det.step(np.zeros(3), np.zeros(2))
    bad = tmp_path / "bad.yaml"
    bad.write_text("spec: nowhere.yaml\nduration: 10\n")
    with pytest.raises(uio_fdi.InputError, match="bad.yaml"):
        uio_fdi.Scenario.load(bad)
    with pytest.raises(uio_fdi.InputError, match="unknown test"):
        uio_fdi.calibrate(PAPER, ekf=True, test="wavy")
    with pytest.raises(uio_fdi.InputError, match="needs residuals"):
        uio_fdi.calibrate(PAPER)


def test_calibrate_save_load_and_evaluate(tmp_path, run0):
    det = uio_fdi.calibrate(
        PAPER,
        [DESIGNS / "observers" / "hybrid.observer.yaml"],
        test="glr",
        budget=60.0,
        hours=0.2,
        held_out_hours=0.2,
        name="hybrid-glr",
    )
    assert det.name == "hybrid-glr"
    path = tmp_path / "hybrid.detector.yaml"
    det.save(path)
    loaded = uio_fdi.Detector.load(path)
    a = det.run(run0["y"], run0["u"])
    b = loaded.run(run0["y"], run0["u"])
    assert a["episodes"] == b["episodes"]
    assert np.array_equal(a["statistic"], b["statistic"])
    res = uio_fdi.evaluate([PAPER], detectors=[path], settings={"runs": 3})
    row = res["results"][0]
    assert row["detector"] == "hybrid-glr" and row["runs"] == 3
    assert len(row["faults"]) == 4
    assert all(0.0 <= f["detection_rate"] <= 1.0 for f in row["faults"])


def test_design_writes_an_observer_the_detector_can_use(tmp_path):
    out = tmp_path / "qp.observer.yaml"
    d = uio_fdi.design(DESIGNS / "manipulator-2dof.yaml", out, method="qp")
    assert d["method"] == "qp" and 0.0 <= d["spectral_radius"] < 1.0
    assert out.exists() and uio_fdi.observer_name(out) == "qp"
    det = uio_fdi.calibrate(PAPER, [out], budget=60.0, hours=0.1, test="cusum")
    assert len(det.threshold) > 0
    with pytest.raises(uio_fdi.InputError, match="method: unknown variant `magic`"):
        uio_fdi.design(DESIGNS / "manipulator-2dof.yaml", out, method="magic")


def test_calibrate_takes_test_and_isolation_settings_as_dicts():
    kw = dict(ekf=True, test="glr", budget=60.0, hours=0.1)
    det = uio_fdi.calibrate(
        PAPER,
        test_settings={"glr": {"reference": "level", "max_length": 100}},
        isolation={"max_onset_lag": 40},
        **kw,
    )
    d = det.to_dict()
    text = repr(d)
    assert "'reference': 'level'" in text and "'max_length': 100" in text
    assert "'max_onset_lag': 40" in text
    with pytest.raises(uio_fdi.InputError, match="test_settings.*wavy"):
        uio_fdi.calibrate(PAPER, test_settings={"glr": {"wavy": 1}}, **kw)
    with pytest.raises(uio_fdi.InputError, match="isolation"):
        uio_fdi.calibrate(PAPER, isolation={"window": "wide"}, **kw)


def test_design_takes_the_spec_s_settings_as_a_dict(tmp_path):
    out = tmp_path / "ga.observer.yaml"
    d = uio_fdi.design(
        DESIGNS / "manipulator-2dof.yaml", out, "hybrid",
        settings={"ga": {"population": 8, "generations": 2}, "seed": 3},
    )
    assert d["method"] == "hybrid" and d["spectral_radius"] < 1.0
    assert uio_fdi.check(out)["stable"]
    with pytest.raises(uio_fdi.InputError, match="ga.population"):
        uio_fdi.design(DESIGNS / "manipulator-2dof.yaml", out, settings={"ga": {"population": 0}})
    with pytest.raises(uio_fdi.InputError, match="compensation"):
        uio_fdi.design(DESIGNS / "manipulator-2dof.yaml", out, "qp", compensation="some")


def test_a_detector_that_needs_the_true_state_refuses_measurements(run0, tmp_path):
    text = PAPER_DETECTOR.read_text()
    assert "residual: innovation" in text
    truth = tmp_path / "truth.detector.yaml"
    truth.write_text(text.replace("residual: innovation", "residual: state_error"))
    det = uio_fdi.Detector.load(truth)
    with pytest.raises(uio_fdi.InputError, match="needs the true state"):
        det.step(run0["y"][0], run0["u"][0])
    with pytest.raises(uio_fdi.InputError, match="needs the true state"):
        det.run(run0["y"], run0["u"])


BAGS = DESIGNS.parent / "tests" / "fixtures" / "bags"


def test_a_bag_reads_as_the_csv_it_recorded_and_runs_as_detect_bag(cli):
    bag = uio_fdi.read_bag(BAGS / "faulty-mcap", ["joint1", "joint2"], 0.01)
    assert bag["gaps"] == [{"after": 4.99, "missing": 5}]
    pieces = [np.loadtxt(BAGS / f"faulty-{i}.csv", delimiter=",", skiprows=1) for i in (1, 2)]
    for (Y, U, t0), csv in zip(bag["segments"], pieces):
        assert np.array_equal(Y, csv[:, 1:5]) and np.array_equal(U, csv[:, 5:7])
        assert t0 == pytest.approx(csv[0, 0], abs=1e-9)
    # One run per segment, as `detect --bag` restarts the detector.
    rows = []
    for run, (Y, U, t0) in enumerate(bag["segments"]):
        det = uio_fdi.Detector.load(PAPER_DETECTOR)
        for e in det.run(Y, U, t0)["episodes"]:
            rows.append((run, round(t0 + e["start"] * det.dt, 9), e["sensor"]))
    out = cli("detect", PAPER_DETECTOR, "--bag", BAGS / "faulty-mcap", "--joints", "joint1,joint2")
    expected = [(int(r[0]), float(r[1]), int(r[3]) - 1) for r in (l.split(",") for l in out.splitlines()[1:])]
    assert rows == expected and rows, out
    with pytest.raises(uio_fdi.InputError, match="no joint `joint3`"):
        uio_fdi.read_bag(BAGS / "free-sqlite", ["joint1", "joint3"], 0.01)
    with pytest.raises(uio_fdi.InputError, match="stamps"):
        uio_fdi.read_bag(BAGS / "free-sqlite", ["joint1", "joint2"], 0.01, stamps="wall")
