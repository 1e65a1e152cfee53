"""The project's one result store, and the digests that key what it holds.

Long work (a sweep's cells through the graph, the control report's hours of designs) appends
each result to a JSON-lines file as it is made (``ResultStore``), so an interrupted run
resumes. A result is reused only when it was made by the same code from the same input: keys
and provenance carry ``source_digest`` (the code of the source files that made it, over each
file's syntax tree without docstrings and comments, so a reworded docstring invalidates
nothing and any change to what runs does) and ``file_digest`` / ``combine`` (its inputs:
bags, CNN weights, shipped controllers). Stores live under runs/ (gitignored), never beside
the committed reports.
"""
from __future__ import annotations

import ast
import hashlib
import json
import os
from collections.abc import Iterable

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DIGEST_CHARS = 12


def _without_docstrings(tree: ast.AST) -> ast.AST:
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(getattr(body[0], "value", None), ast.Constant) \
                    and isinstance(body[0].value.value, str):
                node.body = body[1:] or [ast.Pass()]
    return tree


def source_files(paths: Iterable[str], root: str = REPO_ROOT) -> list[str]:
    """The .py files named by `paths` (relative to `root`; a directory stands for its .py
    files), sorted; FileNotFoundError for a path that does not exist."""
    out = set()
    for p in paths:
        full = os.path.join(root, p)
        if os.path.isdir(full):
            out.update(os.path.join(p, f) for f in os.listdir(full) if f.endswith(".py"))
        elif os.path.isfile(full):
            out.add(p)
        else:
            raise FileNotFoundError(f"source {p} of a cache key does not exist under {root}")
    return sorted(out)


_CODE: dict[tuple[str, int, int], bytes] = {}  # (path, mtime [ns], size [B]) -> its code


def _code(path: str) -> bytes:
    """One file's syntax tree without docstrings, dumped (parsed once per version of the file)."""
    st = os.stat(path)
    key = (path, st.st_mtime_ns, st.st_size)
    if key not in _CODE:
        with open(path, encoding="utf-8") as f:
            tree = _without_docstrings(ast.parse(f.read(), path))
        _CODE[key] = ast.dump(tree).encode()
    return _CODE[key]


def source_digest(paths: Iterable[str], root: str = REPO_ROOT) -> str:
    """Digest of the code in the .py files under `paths`: their syntax trees without
    docstrings (comments and formatting do not count, any change to the code does)."""
    h = hashlib.sha256()
    for rel in source_files(paths, root):
        h.update(rel.replace(os.sep, "/").encode() + b"\0" + _code(os.path.join(root, rel)) + b"\0")
    return h.hexdigest()[:DIGEST_CHARS]


def file_digest(path: str) -> str:
    """Digest of a file's bytes (a shipped controller, a CNN's weights)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()[:DIGEST_CHARS]


def combine(*digests: str) -> str:
    """One digest of several (e.g. the bags' and a CNN's)."""
    return hashlib.sha256("|".join(digests).encode()).hexdigest()[:DIGEST_CHARS]


def cache_key(what: str, code: str, data: str) -> str:
    """'<what>|code:<code>|data:<data>'."""
    return f"{what}|code:{code}|data:{data}"


class ResultStore:
    """Rows (dicts with a "key") in a JSON-lines file, appended and flushed to disk as each is
    made, so a killed run loses no finished row; the last row of a key wins and a line torn by
    a kill is skipped. Nothing is written until put(). The one store of the project: the
    sweep's finished cells (cartpole_sim/experiments/sweep.py) and the control report's designs
    (cartpole_control/studies/control_report.py)."""

    def __init__(self, path: str) -> None:
        self.path = path
        self.rows: dict[str, dict] = self.load()

    def load(self) -> dict[str, dict]:
        """Read the file again: key -> its last row."""
        rows: dict[str, dict] = {}
        if os.path.exists(self.path):
            with open(self.path) as f:
                for line in f:
                    try:
                        row = json.loads(line)
                    except ValueError:
                        continue  # a line torn by a kill: that row is made again
                    if isinstance(row, dict) and "key" in row:
                        rows[row["key"]] = row
        self.rows = rows
        return dict(rows)

    def get(self, key: str) -> dict | None:
        return self.rows.get(key)

    def put(self, row: dict) -> dict:
        self.rows[row["key"]] = row
        os.makedirs(os.path.dirname(os.path.abspath(self.path)), exist_ok=True)
        with open(self.path, "a") as f:
            f.write(json.dumps(row) + "\n")
            f.flush()
            os.fsync(f.fileno())
        return row

    def __len__(self) -> int:
        return len(self.rows)


def display_path(path: str) -> str:
    """`path` relative to the repository when inside it (what committed reports and metadata
    record: no machine's absolute paths), else as given."""
    full = os.path.abspath(path)
    return os.path.relpath(full, REPO_ROOT) if full.startswith(REPO_ROOT + os.sep) else path
