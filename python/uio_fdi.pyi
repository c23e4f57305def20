"""Type stubs of `uio_fdi`, the Python bindings of the uio-fdi toolkit."""

from os import PathLike
from typing import Any, Optional, Sequence, TypedDict, Union

import numpy as np
import numpy.typing as npt

__version__: str

StrPath = Union[str, PathLike[str]]
Array = npt.NDArray[np.float64]

class InputError(ValueError):
    """Bad input: a file, a field, a shape or a number (the CLI's exit code 2)."""

class ComputationError(RuntimeError):
    """A computation that failed on valid input (the CLI's exit code 1)."""

class Run(TypedDict):
    t: Array  # (n,) time (s)
    x: Array  # (n, states) true state
    y: Array  # (n, sensors) measurements
    u: Array  # (n, inputs) torques
    f: Array  # (n, faults) fault values
    d: Array  # (n, disturbances) disturbance values

class Episode(TypedDict):
    start: int  # first sample in alarm (0-based)
    end: Optional[int]  # first sample after it; None: still in alarm at the end
    channels: list[int]  # residual channels (0-based) that alarmed
    sensor: Optional[int]  # the diagnosed sensor (0-based)
    size: Optional[float]  # its estimated size
    model_change: bool  # diagnosed as a change of the robot, not a sensor fault
    diagnosed: bool

class Interval(TypedDict):
    start: int  # first sample in alarm (0-based)
    end: Optional[int]
    channel: int  # residual channel (0-based)
    sensor: Optional[int]  # the diagnosis of its episode (0-based)
    size: Optional[float]
    diagnosed: bool

class Step(TypedDict):
    alarm: list[bool]
    residuals: Array
    statistic: Array

class Detection(TypedDict):
    episodes: list[Episode]
    intervals: list[Interval]
    residuals: Array  # (n, channels)
    statistic: Array  # (n, channels)
    alarm: list[list[bool]]

class Scenario:
    """A scenario: the true robot, its noise, faults and disturbances."""
    @staticmethod
    def load(path: StrPath) -> Scenario: ...
    @property
    def dt(self) -> float: ...
    @property
    def duration(self) -> float: ...
    @property
    def noise_variance(self) -> list[float]: ...
    def simulate(self, run: int = 0) -> Run: ...

class Detector:
    """A calibrated detector; stays on the thread that made it."""
    @staticmethod
    def load(path: StrPath) -> Detector: ...
    def save(self, path: StrPath) -> None: ...
    @property
    def name(self) -> str: ...
    @property
    def dt(self) -> float: ...
    @property
    def threshold(self) -> list[float]: ...
    def reset(self) -> None: ...
    def step(self, y: Array, u: Array) -> Step: ...
    def run(self, Y: Array, U: Array, t0: float = 0.0) -> Detection: ...
    def to_dict(self) -> dict[str, Any]: ...

def calibrate(
    scenario: StrPath,
    observers: Sequence[StrPath] = ...,
    *,
    ekf: bool = False,
    momentum: bool = False,
    test: str = "glr",
    budget: float = 1.0,
    hours: Optional[float] = None,
    held_out_hours: Optional[float] = None,
    settle: Optional[float] = None,
    name: str = "detector",
    test_settings: Optional[dict[str, Any]] = None,
    isolation: Optional[dict[str, Any]] = None,
) -> Detector: ...
def calibrate_logs(
    spec: StrPath,
    logs: Sequence[Union[tuple[Array, Array], tuple[Array, Array, float]]],
    observers: Sequence[StrPath] = (),
    *,
    ekf: bool = False,
    noise_variance: Optional[Sequence[float]] = None,
    momentum: bool = False,
    test: str = "glr",
    budget: float = 1.0,
    block_seconds: Optional[float] = None,
    settle: Optional[float] = None,
    name: str = "detector",
    test_settings: Optional[dict[str, Any]] = None,
    isolation: Optional[dict[str, Any]] = None,
) -> Detector: ...
def evaluate(
    scenarios: Sequence[StrPath],
    observers: Sequence[StrPath] = ...,
    *,
    ekf: bool = False,
    momentum: bool = False,
    tests: Optional[Sequence[str]] = None,
    detectors: Sequence[StrPath] = ...,
    calibrate_on: Optional[StrPath] = None,
    settings: Optional[dict[str, Any]] = None,
    test_settings: Optional[dict[str, Any]] = None,
    isolation: Optional[dict[str, Any]] = None,
    yaml: bool = False,
) -> Any: ...
def design(
    spec: StrPath,
    output: StrPath,
    method: Optional[str] = None,
    *,
    settings: Optional[dict[str, Any]] = None,
    compensation: str = "none",
) -> dict[str, Any]: ...
def read_bag(
    path: StrPath,
    joints: Sequence[str],
    dt: float,
    *,
    topic: str = "/joint_states",
    command_topic: Optional[str] = None,
    stamps: str = "header",
    tolerance: float = 0.25,
) -> dict[str, Any]: ...
def export_c(detector: StrPath, output: StrPath, *, name: Optional[str] = None) -> dict[str, Any]: ...
def linearize(spec: StrPath) -> dict[str, Any]: ...
def check(observer: StrPath, spec: Optional[StrPath] = None) -> dict[str, Any]: ...
def analyze(spec: StrPath, *, false_alarm_rate: float = 1.0, within: float = 0.2) -> dict[str, Any]: ...
def observer_name(path: StrPath) -> str: ...
