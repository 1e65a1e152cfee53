"""The identification excitation of Sec. 3.2: u ~ U[-10, 10] N i.i.d., whatever is measured."""
from __future__ import annotations

import numpy as np


class ExcitationController:
    def __init__(self, seed: int = 0, amplitude_n: float = 10.0) -> None:
        if not amplitude_n > 0:
            raise ValueError(f"amplitude must be positive, got {amplitude_n!r}")
        self.rng = np.random.default_rng(seed)
        self.amplitude = float(amplitude_n)

    def reset(self) -> None:
        pass  # one stream over all episodes: a seed gives one reproducible dataset

    def act(self, measurement) -> float:
        return float(self.rng.uniform(-self.amplitude, self.amplitude))
