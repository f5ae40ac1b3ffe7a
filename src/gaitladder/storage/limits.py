"""The plausible range of every numeric input (options and file values), stated once and used by the readers and the CLI.

A value outside its range is refused with one line naming the quantity, its
unit, the range and an example, before anything is computed: an unbounded
``--nodes`` once asked for 7 TiB, ``--fps 1000000`` drew 360,001 frames, and a
gait-table angle of 1e9 deg kept ``fit`` busy for minutes. The ranges are wide
enough for any human gait (slow to fast walking, children to heavy adults) and
narrow enough that everything stays computable in seconds to minutes.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

from gaitladder.errors import InputError


@dataclass(frozen=True)
class Range:
    """A closed plausible range of one quantity.

    Attributes
    ----------
    label : str
        What the quantity is, e.g. ``"body mass"``.
    unit : str
        Its unit, e.g. ``"kg"`` (empty when dimensionless).
    low, high : float
        The bounds, inclusive, in ``unit``.
    example : str
        A good value as the user would give it, e.g. ``"--mass 80"``.
    integer : bool
        Whether the quantity is a whole number.
    """

    label: str
    unit: str
    low: float
    high: float
    example: str
    integer: bool = False

    def text(self) -> str:
        """The range as words, e.g. ``"10 to 300 kg"``."""
        unit = f" {self.unit}" if self.unit else ""
        return f"{self.low:g} to {self.high:g}{unit}"

    def contains(self, value) -> bool:
        """Whether ``value`` is a finite number in the range (a whole number if ``integer``)."""
        if isinstance(value, bool):
            return False
        try:
            v = float(value)
        except (TypeError, ValueError):
            return False
        if not math.isfinite(v) or not self.low <= v <= self.high:
            return False
        return not self.integer or v == int(v)

    def check(self, value, *, where: str = ""):
        """``value`` if in range, else :class:`InputError` ``"<where><label> must be ...; e.g. <example>"``."""
        if not self.contains(value):
            kind = "a whole number" if self.integer else "a number"
            raise InputError(f"{where}{self.label} must be {kind} in the plausible range {self.text()}, got "
                             f"{_shown(value)}; "
                             f"e.g. {self.example}")
        return value


def _shown(value) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    return repr(value) if isinstance(value, str) else str(value)


BODY_MASS_KG = Range("body mass", "kg", 10.0, 300.0, "--mass 80")
"""The plausible human range (also :mod:`gaitladder.model.anthropometry`'s)."""
BODY_HEIGHT_M = Range("body height", "m", 0.5, 2.5, "--height 1.8")
DURATION_S = Range("duration", "s", 0.01, 3.0, "--duration 0.36")
"""Simulated time; single support lasts 0.3-0.6 s."""
MOMENT_NODES = Range("node count", "", 4, 201, "--nodes 21", integer=True)
"""Moment nodes per joint (the paper uses 21); the fit's problem grows with the square of it."""
STARTS = Range("starts", "", 1, 1000, "--starts 16", integer=True)
SEED = Range("seed", "", 0, 2**32 - 1, "--seed 0", integer=True)
MAX_ITER = Range("iteration limit", "", 1, 100000, "--max-iter 3000", integer=True)
"""IPOPT iterations of each local solve."""
MOMENT_WEIGHT = Range("moment weight", "", 0.0, 1e6, "--moment-weight 1")
DIGITS = Range("--digits", "", 1, 17, "--digits 6", integer=True)
FRAME_RATE_FPS = Range("frame rate", "frames per second of simulated time", 1.0, 1000.0, "--fps 100")
SLOWDOWN = Range("slowdown", "", 0.1, 100.0, "--slowdown 4")
DEFAULT_FPS = 100.0
"""Default frames per second of simulated time (0.36 s of single support: 37 frames); here, not in
:mod:`gaitladder.products.animation`, so the command line's parser does not import matplotlib (~0.5 s)."""
DEFAULT_SLOWDOWN = 4.0
"""Default playback this many times slower than real time: 100 / 4 = 25 frames/s of playback."""
PLAYBACK_FPS = Range("playback rate", "frames per second", 1.0, 100.0, "--fps 100 --slowdown 4 (25 frames/s)")
"""fps / slowdown: GIF frame delays are whole hundredths of a second, so 100 frames/s at most."""
ANIMATION_FRAMES = Range("frame count", "frames", 1, 3000, "--fps 100 for 0.36 s (37 frames)", integer=True)
"""Frames of one animation (duration x fps): bounds the drawing time and the file size."""
CUTOFF_HZ = Range("filter cut-off", "Hz", 0.5, 50.0, "--cutoff 6")
STRIDE_INDEX = Range("stride", "", 1, 10000, "--stride 1", integer=True)
STRIDE_TIME_S = Range("stride time", "s", 0.3, 3.0, "--stride-time 1.1")
WALKING_SPEED_MPS = Range("walking speed", "m/s", 0.2, 3.0, "--speed 0.86")
"""Mean horizontal speed of the centre of mass asked of a prediction (slow walking to fast running)."""

SEGMENT_ANGLE_DEG = Range("segment angle", "deg", -360.0, 360.0, "12.5 (absolute angle, deg)")
"""An absolute segment angle of a state (initial_state.json): within one turn either way."""
SEGMENT_RATE_DPS = Range("segment angular velocity", "deg/s", -3000.0, 3000.0, "-150 (deg/s)")
"""Fast walking peaks below 1000 deg/s (the swing shank)."""
JOINT_MOMENT_NM = Range("joint moment", "N*m", -2000.0, 2000.0, "120 (N*m)")
"""Joint moments of walking stay below ~300 N*m; 2000 N*m leaves room for any fitted or hand-made schedule."""
GAIT_ANGLE_DEG = Range("joint angle", "deg", -180.0, 180.0, "35 (deg)")
"""A joint angle in a gait table (Winter's convention)."""
GAIT_ANGLE_SD_DEG = Range("joint angle SD", "deg", 0.0, 90.0, "5 (deg)")
GRF_N_PER_KG = Range("ground reaction force", "N/kg", -50.0, 50.0, "9.8 (N/kg)")
"""About five body weights either way."""
GROUND_POSITION_M = Range("position on the ground", "m", -10.0, 10.0, "0.12 (m)")
"""A horizontal position in a gait table (e.g. a centre of pressure), m."""
MOMENT_NM_PER_KG = Range("joint moment", "N*m/kg", -20.0, 20.0, "0.9 (N*m/kg)")

__all__ = ["Range", "BODY_MASS_KG", "BODY_HEIGHT_M", "DURATION_S", "MOMENT_NODES", "STARTS", "SEED", "MAX_ITER", "MOMENT_WEIGHT",
           "DIGITS", "FRAME_RATE_FPS", "SLOWDOWN", "PLAYBACK_FPS", "ANIMATION_FRAMES", "CUTOFF_HZ", "STRIDE_INDEX", "STRIDE_TIME_S",
           "SEGMENT_ANGLE_DEG", "SEGMENT_RATE_DPS", "JOINT_MOMENT_NM", "GAIT_ANGLE_DEG", "GAIT_ANGLE_SD_DEG",
           "GRF_N_PER_KG", "GROUND_POSITION_M", "MOMENT_NM_PER_KG"]
