"""The open-loop placeholder controller: 0 N whatever it measures."""


class ZeroController:
    """Always 0 N: the open-loop baseline."""

    def reset(self) -> None:
        pass

    def act(self, measurement) -> float:
        return 0.0
