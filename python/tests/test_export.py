"""The C export from Python: the same files as `uio-fdi export`, and the
refusals named."""

import shutil
import subprocess

import pytest

import uio_fdi
from conftest import DESIGNS

DETECTOR = DESIGNS / "detectors" / "torque-paper.detector.yaml"


def test_export_c_writes_what_the_command_writes(cli, tmp_path):
    got = uio_fdi.export_c(DETECTOR, tmp_path / "py")
    assert got["name"] == "torque_paper"
    cli("export", DETECTOR, "-o", tmp_path / "cli")
    for suffix in (".h", ".c"):
        ours = (tmp_path / "py" / f"torque_paper{suffix}").read_bytes()
        theirs = (tmp_path / "cli" / f"torque_paper{suffix}").read_bytes()
        assert ours == theirs
    cc = shutil.which("cc")
    if cc is not None:
        subprocess.run(
            [cc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-c", got["source"],
             "-o", str(tmp_path / "d.o")],
            check=True,
        )


def test_export_c_names_what_it_cannot_export(tmp_path):
    # The paper's EKF made to report the state error, which only a
    # simulation knows.
    text = (DESIGNS / "detectors" / "paper.detector.yaml").read_text()
    truth = tmp_path / "truth.detector.yaml"
    truth.write_text(text.replace("residual: innovation", "residual: state_error"))
    with pytest.raises(uio_fdi.InputError, match=r"generators\[1\].*true state"):
        uio_fdi.export_c(truth, tmp_path / "out")
    with pytest.raises(uio_fdi.InputError, match="not a C identifier"):
        uio_fdi.export_c(DETECTOR, tmp_path, name="9lives")
