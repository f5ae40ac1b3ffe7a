"""Choosing which complete stride of a marker recording becomes the gait table (``markers --stride N``)."""
from __future__ import annotations

from dataclasses import replace

from scipy.interpolate import CubicSpline

from gaitladder.errors import InputError
from gaitladder.frozen import FrozenMap


def select_stride(result, n: int, *, source: str):
    """``result`` with its stride moved to the ``n``-th complete one (1 = as computed).

    Parameters
    ----------
    result : gaitladder.reference.markers.MarkerGaitResult
        Its stride is the first complete one (heel strike to heel strike).
    n : int
        Which complete stride, counting from 1.
    source : str
        The recording's name, for the message.

    Returns
    -------
    MarkerGaitResult
        The joint angles (deg) of stride ``n`` resampled at the same percent-of-stride points.

    Raises
    ------
    InputError
        When the recording has fewer than ``n`` complete strides.
    """
    strikes = result.heel_strikes
    count = len(strikes) - 1
    if n > count:
        frames = ", ".join(f"{e.frame:.1f}" for e in strikes)
        raise InputError(f"{source}: --stride {n} asked for, but only {count} complete stride(s) found (heel "
                         f"strikes at frames {frames}); choose --stride 1" + (f" to {count}" if count > 1 else ""))
    if n == 1:
        return result
    s0, s1 = strikes[n - 1], strikes[n]
    t_out = s0.time_s + result.percent_stride / 100.0 * (s1.time_s - s0.time_s)
    # The foot's neutral (flat) line angle stays the one measured in stride 1: a property of the marker
    # placement on the shoe, the same in every stride.
    angles = {c: CubicSpline(result.time_s, result.joint_angles_deg[c])(t_out) for c in result.stride_angles_deg}
    return replace(result, stride=(s0, s1), stride_angles_deg=FrozenMap(angles))


__all__ = ["select_stride"]
