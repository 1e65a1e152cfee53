#!/usr/bin/env python3
"""Draw the package imports by layer: docs/architecture.md (a Mermaid graph, generated).

Reads every import of cartpole_sim, cartpole_perception and cartpole_control with ast
(cartpole_sim/layering.py, the rule stated once) and draws one box per subpackage, the layers
bottom to top, one arrow per importing pair with its count of import lines. An arrow that runs up
a layer is drawn red and listed; test/test_layers.py keeps there from being any.

  python scripts/import_graph.py              # writes docs/architecture.md
  python scripts/import_graph.py --out -      # prints it
"""
from __future__ import annotations

import argparse
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "architecture.md"),
                    help="where the page goes ('-': stdout; default docs/architecture.md)")
    return ap


def main(argv=None) -> int:
    a = build_parser().parse_args(argv)
    from cartpole_sim.layering import architecture_page

    page = architecture_page()
    if a.out == "-":
        print(page)
    else:
        with open(a.out, "w") as fh:
            fh.write(page)
        print(a.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
