"""Placeholder controller node: answers every fixation measurement with 0 N."""
import sys

from cartpole_control.nodes.controller_node import run
from cartpole_control.synthesis.zero import ZeroController


def main(args=None) -> int:
    return run("zero_controller", lambda node: ZeroController(), "fixation", args)


if __name__ == "__main__":
    sys.exit(main())
