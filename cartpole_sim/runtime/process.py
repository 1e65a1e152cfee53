"""How every node process starts and stops: bad parameters exit 2, SIGTERM exits cleanly."""
from __future__ import annotations

import os
import signal
import sys
from typing import Callable

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions


def make_executor():
    """rclpy's EventsExecutor (experimental in Jazzy) unless CARTPOLE_EXECUTOR=single.

    Measured here: a node with a 50 Hz timer costs 2.7% of a core under the EventsExecutor
    and 7.3% under the SingleThreadedExecutor, which rebuilds its wait set on every wake-up.
    """
    if os.environ.get("CARTPOLE_EXECUTOR", "events") == "single":
        return SingleThreadedExecutor()
    return EventsExecutor()


class _StopFlag:
    """Set by SIGINT/SIGTERM. A flag, not an exception: an exception raised inside a callback
    would lose the message being handled (a recorder would drop it)."""

    def __init__(self) -> None:
        self.signal: int | None = None

    def __call__(self, signum, frame) -> None:
        self.signal = signum


def run_node(name: str, make_node: Callable[[], Node], args=None,
             until: Callable[[Node], bool] | None = None, executor=None) -> int:
    """Create a node and spin it until SIGINT (Ctrl-C), SIGTERM or ``until(node)`` holds.

    Returns the process exit code: 2 if make_node raised ValueError, FileNotFoundError or a
    ParameterException (bad parameters, missing model), else node.exit_code if it has one,
    else 0. The node's ``drain(executor)`` and ``on_exit()``, if it has them, run before it is
    destroyed. ``executor``: an executor class to use instead of make_executor()'s choice.
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = _StopFlag()
    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    try:
        node = make_node()
    except (ValueError, FileNotFoundError, ParameterException) as e:
        print(f"{name}: {e}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    # One executor for the node's life: rclpy.spin_once(node) would add and remove the node
    # from the global executor on every call.
    executor = executor() if executor is not None else make_executor()
    executor.add_node(node)
    try:
        while rclpy.ok() and stop.signal is None and not (until is not None and until(node)):
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if hasattr(node, "drain"):  # take what is still queued before exiting
            try:
                node.drain(executor)
            except (KeyboardInterrupt, ExternalShutdownException):
                pass
        if hasattr(node, "on_exit"):
            node.on_exit()
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()
    return int(getattr(node, "exit_code", 0))
