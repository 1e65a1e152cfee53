"""Whether a TCP port is free to serve on: the live view's port, checked before a graph starts
(scripts/run_graph.py --live) and by the live view node itself, so a taken port fails in one
clear line instead of a node dying after start-up.
"""
from __future__ import annotations

import socket

DEFAULT_HOST = "127.0.0.1"  # the live view serves on localhost only


class PortInUse(ValueError):
    """The live view's port is taken (the node exits with code 2 and this message)."""


def check_port_free(port: int, host: str = DEFAULT_HOST) -> None:
    """Raise PortInUse if a server could not listen on host:port now (port 0 always passes).

    Binds with SO_REUSEADDR, as the SDK's listener does, so a port held only by closed
    connections (TIME_WAIT) passes and one with a live listener fails."""
    if not 0 <= int(port) <= 65535:
        raise ValueError(f"live view port must be in [0, 65535], got {port}")
    if port == 0:
        return
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, int(port)))
        except OSError as e:
            raise PortInUse(port_in_use_message(port, host, e)) from None


def port_in_use_message(port: int, host: str, error) -> str:
    return (f"cannot serve the live view on ws://{host}:{port}: port {port} is in use ({error}); "
            f"another live view or Foxglove bridge may hold it: stop it or choose another port "
            f"(run_graph.py --live-port N, or -p port:=N)")
