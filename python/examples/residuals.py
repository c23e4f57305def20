"""Residuals of the shipped paper detector on a simulated run, with its
thresholds and alarms, drawn with matplotlib (run as a script or paste the
cells into a notebook).

    pip install ./python matplotlib
    python python/examples/residuals.py   # writes residuals.png
"""

# %% Simulate run 0 of the paper's scenario and run the shipped detector on it.
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import uio_fdi

root = pathlib.Path(__file__).resolve().parents[2]
scenario = uio_fdi.Scenario.load(root / "designs/scenarios/paper.yaml")
run = scenario.simulate(0)
detector = uio_fdi.Detector.load(root / "designs/detectors/paper.detector.yaml")
out = detector.run(run["y"], run["u"])

# %% The test statistic of each channel against its threshold, alarms shaded.
t = run["t"]
channels = out["statistic"].shape[1]
fig, axes = plt.subplots(channels, 1, sharex=True, figsize=(9, 1.6 * channels))
for c, ax in enumerate(axes):
    ax.plot(t, out["statistic"][:, c], lw=0.7)
    ax.axhline(detector.threshold[c], color="k", ls="--", lw=0.7)
    alarm = np.array([a[c] for a in out["alarm"]])
    ax.fill_between(t, 0, 1, where=alarm, color="r", alpha=0.2, transform=ax.get_xaxis_transform())
    ax.set_ylabel(f"r{c + 1}")
axes[-1].set_xlabel("t (s)")
for e in out["episodes"]:
    sensor = "-" if e["sensor"] is None else e["sensor"] + 1
    print(f"alarm at {t[e['start']]:.2f} s: sensor {sensor}, size {e['size']}")
fig.tight_layout()
fig.savefig("residuals.png", dpi=100)
