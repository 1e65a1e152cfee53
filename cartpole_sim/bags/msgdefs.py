"""Message definitions and type hashes of installed ROS 2 interfaces, as rosbag2 stores them.

The ``.msg`` text and the ``.json`` type description (with its RIHS01 hash) of every
interface lie in ``<prefix>/share/<package>/msg/``; the prefixes searched are
$AMENT_PREFIX_PATH and, for a venv with the PyPI wheels, ``sys.prefix``.

A schema in the ``ros2msg`` encoding is the type's ``.msg`` text followed, for every type it
depends on (recursively, each once, in sorted order), by a line of 80 ``=``, a line
``MSG: pkg/Type`` and that type's ``.msg`` text, as rosbag2_storage_mcap writes it.
"""
from __future__ import annotations

import functools
import json
import os
import re
import sys

PRIMITIVES = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
}
DELIMITER = "=" * 80


def _prefixes() -> list[str]:
    paths = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return paths + [sys.prefix]


def _interface_file(type_name: str, ext: str) -> str:
    pkg, kind, name = split_type(type_name)
    for prefix in _prefixes():
        path = os.path.join(prefix, "share", pkg, kind, f"{name}.{ext}")
        if os.path.exists(path):
            return path
    raise FileNotFoundError(f"no {name}.{ext} for {type_name} under share/{pkg}/{kind}/ in {_prefixes()}")


def split_type(type_name: str) -> tuple[str, str, str]:
    """'sensor_msgs/msg/Image' or 'sensor_msgs/Image' -> ('sensor_msgs', 'msg', 'Image')."""
    parts = type_name.split("/")
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    raise ValueError(f"not a ROS interface name: {type_name!r}")


@functools.lru_cache(maxsize=None)
def msg_text(type_name: str) -> str:
    with open(_interface_file(type_name, "msg")) as f:
        return f.read()


def dependencies(type_name: str) -> list[str]:
    """The non-primitive field types of a message, as written in its fields ('pkg/Type')."""
    pkg = split_type(type_name)[0]
    deps = set()
    for line in msg_text(type_name).splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        field_type, rest = (line.split(None, 1) + [""])[:2]
        if "=" in rest:  # a constant, TYPE NAME=VALUE (a default value has no '=')
            continue
        base = re.sub(r"\[.*\]$", "", field_type)
        base = re.sub(r"<=\d+$", "", base)
        if base in PRIMITIVES:
            continue
        deps.add(base if "/" in base else f"{pkg}/{base}")
    return sorted(deps)


@functools.lru_cache(maxsize=None)
def ros2msg_schema(type_name: str) -> str:
    """The full ``ros2msg`` definition of a type, dependencies included."""
    parts = [msg_text(type_name)]
    seen = {"/".join(split_type(type_name)[::2])}

    def add(t: str) -> None:
        for dep in dependencies(t):
            key = "/".join(split_type(dep)[::2])
            if key in seen:
                continue
            seen.add(key)
            parts.append(f"\n{DELIMITER}\nMSG: {key}\n{msg_text(dep)}")
            add(dep)

    add(type_name)
    return "".join(parts)


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """The RIHS01 type description hash, from the interface's .json type description."""
    pkg, kind, name = split_type(type_name)
    with open(_interface_file(type_name, "json")) as f:
        hashes = json.load(f)["type_hashes"]
    full = f"{pkg}/{kind}/{name}"
    for h in hashes:
        if h["type_name"] == full:
            return h["hash_string"]
    raise KeyError(f"no type hash for {full}")
