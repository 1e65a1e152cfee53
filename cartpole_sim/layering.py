"""The project's import rule, stated once, and the imports it is checked against.

Layers, bottom to top (a module may import its own layer and the layers below it, never one
above, not even inside a function):

  1. ``sim``: cartpole_sim without its experiments/ subpackage: the plant and camera, the sim
     node, the graph runtime, bags, the live view;
  2. ``perception``: cartpole_perception (the CNN, its node, its training);
  3. ``control``: cartpole_control (identification, synthesis, SAC, the controller nodes and
     the studies of them);
  4. ``experiments``: cartpole_sim/experiments (sweeps, the bench, the perception report),
     which may import all three;
  5. ``scripts``: scripts/, which no package imports.

Inside cartpole_sim and cartpole_control the same rule holds between their rooms (subpackages),
bottom to top (``ROOMS``; "" is the package's own top-level modules):

  - cartpole_sim: ``plant`` (model, physics, URDF, camera, episode rules, the Simulation and
    its Gymnasium env) < "" (cells, the paper's tables, the result store, this module) <
    ``runtime`` (wire protocol, handshakes, stepping, watchdog, process start-up, domains, the
    graph launcher) < ``bags`` < ``nodes`` (the sim node) < ``live`` (the live view: a node of
    the graph, optional, beside the recorder);
  - cartpole_control: ``sysid`` (data, excitation, ARXHK, N4SID) < ``evaluation`` (episodes
    in-process, the stabilized-angle bisection) < ``synthesis`` (H-infinity, LQR, the weights,
    Theorem 1's bound, shipping) < ``sac`` (policy, networks, env, training) < ``nodes`` (the
    controller nodes) < ``studies`` (the control report, the studies and their cache).

``module_imports`` reads a file's imports with ``ast`` (every ``import`` and ``from ... import``
anywhere in it, relative ones resolved); ``violations`` lists the imports that run up a layer or a room.
test/test_layers.py holds the package to it; scripts/import_graph.py draws it
(docs/architecture.md). Standard library only.
"""
from __future__ import annotations

import ast
import os
from collections.abc import Iterator

from cartpole_sim.result_store import REPO_ROOT

LAYERS = ("sim", "perception", "control", "experiments", "scripts")
PACKAGES = ("cartpole_sim", "cartpole_perception", "cartpole_control")


ROOMS = {"cartpole_sim": ("plant", "", "runtime", "bags", "nodes", "live"),
         "cartpole_control": ("sysid", "evaluation", "synthesis", "sac", "nodes", "studies")}


def room_of(module: str) -> str | None:
    """'cartpole_sim.runtime' of cartpole_sim.runtime.graph, 'cartpole_sim' of a top-level
    module of a package with rooms (cartpole_sim.cells) and of the package itself; None outside
    ROOMS (cartpole_perception, cartpole_sim.experiments, not the project's)."""
    parts = module.split(".")
    rooms = ROOMS.get(parts[0])
    if rooms is None:
        return None
    if len(parts) > 1 and parts[1] in rooms:
        return f"{parts[0]}.{parts[1]}"
    if len(parts) > 1 and parts[1] == "experiments":
        return None
    return parts[0]


def _room_rank(room: str) -> int:
    package, _, name = room.partition(".")
    return ROOMS[package].index(name)


def layer_of(module: str) -> str | None:
    """The layer of a dotted module name (None: not the project's)."""
    parts = module.split(".")
    if parts[0] == "cartpole_sim":
        return "experiments" if len(parts) > 1 and parts[1] == "experiments" else "sim"
    if parts[0] == "cartpole_perception":
        return "perception"
    if parts[0] == "cartpole_control":
        return "control"
    if parts[0] == "scripts":
        return "scripts"
    return None


def module_name(path: str, root: str = REPO_ROOT) -> str:
    """'cartpole_sim.runtime.graph' of cartpole_sim/runtime/graph.py ('cartpole_sim.bags' of its __init__.py)."""
    rel = os.path.relpath(os.path.abspath(path), root)[:-3].split(os.sep)
    return ".".join(rel[:-1] if rel[-1] == "__init__" else rel)


def module_imports(path: str, root: str = REPO_ROOT) -> Iterator[tuple[int, str]]:
    """(line, dotted module) of every import in the file, relative imports resolved."""
    name = module_name(path, root)
    package = name if path.endswith("__init__.py") else name.rpartition(".")[0]
    with open(path) as fh:
        tree = ast.parse(fh.read(), path)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            yield node.lineno, target
            if os.path.isdir(os.path.join(root, *target.split("."))):  # `from pkg import module`
                for alias in node.names:
                    yield node.lineno, f"{target}.{alias.name}"


def project_files(root: str = REPO_ROOT) -> list[str]:
    """Every .py file of the three packages."""
    out = []
    for pkg in PACKAGES:
        for folder, dirs, files in os.walk(os.path.join(root, pkg)):
            dirs[:] = [d for d in dirs if d != "__pycache__"]
            out += [os.path.join(folder, f) for f in files if f.endswith(".py")]
    return sorted(out)


def violations(files: list[str] | None = None, root: str = REPO_ROOT) -> list[str]:
    """'path:line: <module> (layer) imports <target> (layer)' for every import up a layer."""
    out = []
    for path in files if files is not None else project_files(root):
        here = layer_of(module_name(path, root))
        for line, target in module_imports(path, root):
            there = layer_of(target)
            if here and there and LAYERS.index(there) > LAYERS.index(here):
                out.append(f"{os.path.relpath(path, root)}:{line}: {here} imports {target} ({there})")
            room, target_room = room_of(module_name(path, root)), room_of(target)
            if (room and target_room and room.split(".")[0] == target_room.split(".")[0]
                    and _room_rank(target_room) > _room_rank(room)):
                out.append(f"{os.path.relpath(path, root)}:{line}: {room} imports {target} ({target_room})")
    return sorted(set(out))


def layer_edges(root: str = REPO_ROOT) -> dict[tuple[str, str], int]:
    """{(subpackage, subpackage it imports): number of import lines} between the project's
    subpackages (cartpole_sim.experiments, cartpole_control.sysid, ...), for the drawing."""
    def unit(module: str) -> str:
        parts = module.split(".")
        if len(parts) > 1 and parts[1] == "experiments":
            return "cartpole_sim.experiments"
        return room_of(module) or parts[0]
    edges: dict[tuple[str, str], int] = {}
    for path in project_files(root):
        src = unit(module_name(path, root))
        for _, target in module_imports(path, root):
            if layer_of(target) is None:
                continue
            dst = unit(target)
            if dst != src and dst.split(".")[0] in PACKAGES:
                edges[(src, dst)] = edges.get((src, dst), 0) + 1
    return edges


def architecture_page(root: str = REPO_ROOT) -> str:
    """docs/architecture.md: the rule, and the subpackage imports as a Mermaid graph."""
    edges = layer_edges(root)
    units = sorted({u for e in edges for u in e} | {"cartpole_sim", "cartpole_sim.experiments"},
                   key=lambda u: (LAYERS.index(layer_of(u)), _room_rank(room_of(u)) if room_of(u) else 0, u))
    node = {u: u.replace(".", "_") for u in units}
    lines = ["# Architecture", "",
             "Generated by `python scripts/import_graph.py` from the code (`cartpole_sim/layering.py`); do not "
             "edit by hand.", "",
             "The layers, bottom to top: " + ", ".join(f"**{x}**" for x in LAYERS) + ". A module imports its own "
             "layer and those below it, never one above, not even inside a function; `test/test_layers.py` "
             "checks every import. **sim** is cartpole_sim without `experiments/` (the plant, camera, sim "
             "node, graph runtime, bags, live view); **perception** cartpole_perception; **control** "
             "cartpole_control; **experiments** `cartpole_sim/experiments/` (sweeps, bench, the perception, "
             "plants and paper-protocol reports), which may import all three; **scripts** import everything "
             "and nothing imports them.", "",
             "Inside cartpole_sim and cartpole_control the same rule holds between rooms (subpackages), "
             "bottom to top: " + "; ".join(f"{pkg}: " + " < ".join(f"`{r or '(top-level modules)'}`" for r in rooms)
                                           for pkg, rooms in ROOMS.items()) + ".", "",
             "Each arrow is 'imports', with the number of import lines; the boxes stand in their layer "
             "(bottom row first).", "", "```mermaid", "flowchart BT"]
    for layer in LAYERS[:-1]:
        members = [u for u in units if layer_of(u) == layer]
        lines.append(f"  subgraph {layer}")
        lines += [f"    {node[u]}[\"{u}\"]" for u in members]
        lines.append("  end")
    up = []
    for (src, dst), n in sorted(edges.items()):
        lines.append(f"  {node[src]} -->|{n}| {node[dst]}")
        rs, rd_ = room_of(src), room_of(dst)
        if LAYERS.index(layer_of(dst)) > LAYERS.index(layer_of(src)) or (
                rs and rd_ and rs.split(".")[0] == rd_.split(".")[0] and _room_rank(rd_) > _room_rank(rs)):
            up.append(f"{src} -> {dst}")
    for i, (src, dst) in enumerate(sorted(edges)):
        if f"{src} -> {dst}" in up:
            lines.append(f"  linkStyle {i} stroke:red")
    lines += ["```", "", "Arrows running up a layer or a room: " + (", ".join(up) if up else "none") + "."]
    return "\n".join(lines) + "\n"
