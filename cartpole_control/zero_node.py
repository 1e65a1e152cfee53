"""Placeholder controller node: answers every fixation measurement with 0 N."""
import sys

from .controller_node import run
from .zero import ZeroController


def main(args=None) -> int:
    return run("zero_controller", lambda node: ZeroController(), "fixation", args)


if __name__ == "__main__":
    sys.exit(main())
