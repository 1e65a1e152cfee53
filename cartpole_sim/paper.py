"""The paper's result tables, transcribed into paper_results.json beside this module (package
data; from ../shared/paper/, see paper_results.md)."""
from __future__ import annotations

import json
import os

PAPER = os.path.join(os.path.dirname(os.path.abspath(__file__)), "paper_results.json")


def paper_tab1(path: str = PAPER) -> dict:
    """(fixation, sensor, controller) -> (mean reward, success rate) of the paper's Tab. 1."""
    with open(path) as f:
        rows = json.load(f)["tab1_mean_reward_success"]["rows"]
    return {(float(f), s, c): (r, sr) for f, s, c, r, sr in rows}
