"""The published numbers of McGrath, Howard & Baker (2015) that results are compared with: Table 1 and the GRF peaks quoted in the text.

Table 1 gives RMS errors from Winter's mean over single support: segment angles
(deg), joint moments (N*m) and GRF (% body weight). Keys use the project's
segment and joint names; ``None`` marks "N/A" in the paper.
"""
from __future__ import annotations

from types import MappingProxyType

TABLE1 = MappingProxyType({
    1: {"angles_deg": {"stance_leg": 0.27, "hat": 0.49},
        "moments_nm": {"stance_hip": 0.00},
        "grf_bw_pct": {"y": 31.94, "x": 10.33}},
    2: {"angles_deg": {"stance_shank": 6.67, "stance_thigh": 4.18, "hat": 0.31},
        "moments_nm": {"stance_knee": 48.11, "stance_hip": 34.8},
        "grf_bw_pct": {"y": 71.91, "x": 22.89}},
    3: {"angles_deg": {"stance_shank": 2.36, "stance_thigh": 0.93, "hat": 0.06},
        "moments_nm": {"stance_ankle": 23.63, "stance_knee": 26.52, "stance_hip": 24.24},
        "grf_bw_pct": {"y": 20.32, "x": 6.38}},
    4: {"angles_deg": {"stance_foot": 5.62, "stance_shank": 1.84, "stance_thigh": 1.64, "hat": 0.02},
        "moments_nm": {"stance_ankle": 21.41, "stance_knee": 23.50, "stance_hip": 24.84},
        "grf_bw_pct": {"y": 8.91, "x": 1.28}},
    5: {"angles_deg": {"stance_foot": 4.65, "stance_shank": 1.00, "stance_thigh": 2.14, "hat": 0.02,
                       "swing_foot": 0.40, "swing_shank": 0.93, "swing_thigh": 0.63},
        "moments_nm": {"stance_ankle": 10.06, "stance_knee": 5.63, "stance_hip": 31.16,
                       "swing_ankle": 1.07, "swing_knee": 8.07, "swing_hip": 15.63},
        "grf_bw_pct": {"y": 9.45, "x": 0.64}},
})
"""Table 1 of the paper: RMS errors against Winter's mean, per model."""

FIRST_VERTICAL_PEAK_BW_PCT = MappingProxyType({2: 88.0, 3: 94.0, 4: 94.0})
"""First vertical GRF peak quoted in the text (% BW); Winter's is 111 % BW."""
WINTER_FIRST_VERTICAL_PEAK_BW_PCT = 111.0
