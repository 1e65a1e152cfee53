"""Fixation depth z = h + l0 sin(theta) [m] (paper Sec. 2), from the true state."""
from __future__ import annotations

import math


def fixation_depth(cart_position_m: float, pole_angle_rad: float, fixation_m: float) -> float:
    return float(cart_position_m + fixation_m * math.sin(pole_angle_rad))
