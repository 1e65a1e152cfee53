"""The topic pages quote figures from the reports, not typed ones (issue 37): every decimal
number in docs/*.md is found in reports/ (or the paper's tables), or is one of the few listed in
ELSEWHERE with where it comes from, or is computed here (the Theorem 1 table of docs/scripts.md).
A figure typed into a page that no report holds, or a report regenerated without a figure a
page still quotes, fails here.

The check is by text: a figure is found when the same digits stand in some report, so it
catches drift and typed numbers, not a coincidence of digits.
"""
import glob
import os
import re

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FIGURE = re.compile(r"(?<![\w.])(\d+\.\d{1,4})(?![\w.])")  # 0.53, 447.4, 49.996; not 1,769 or 2026

# Figures measured once by hand, each shown on its page with the command that made it, or
# constants of the setup; a new figure a page quotes belongs in a report instead.
ELSEWHERE = {
    "docs/hinf.md": {"0.53": "the zeroed-first-force measurement, in its <details> with the command",
                     "3.72": "Tab. 2 with the paper's weights (paper_eps.py, in its <details>)"},
    "docs/live_view.md": {"0.846": "scripts/live_bench.py, the four commands above the table",
                          "22.00": "an example line of the events channel"},
    "docs/perception.md": {"9.21": "the ROI ablation at 10 epochs (ablation's earlier table, CHANGELOG)"},
    "docs/performance.md": {"49.996": "the single realtime run_graph.py row of the table",
                            "50.00": "the same run, rounded"},
    "docs/rod.md": {"0.0208": "5/240 s: the paper's step (a constant of its code)",
                    "0.0406": "the actuator measurement in its <details>",
                    "0.2032": "the actuator measurement in its <details>"},
    "docs/simulator.md": {"3.2848": "test/test_fidelity.py's fit (asserted there)",
                          "3.9736": "test/test_fidelity.py's fit (asserted there)",
                          "3.9739": "the rod's analytic unstable rate (model.py)",
                          "3.2850": "the point mass's analytic unstable rate (model.py; it once matched a "
                                    "bench.json figure by chance)"},
}
GENERATED = {"docs/architecture.md"}  # written from the code by scripts/import_graph.py


def report_text():
    parts = [open(os.path.join(ROOT, "cartpole_sim", "paper_results.json")).read()]
    for path in glob.glob(os.path.join(ROOT, "reports", "**", "*"), recursive=True):
        if path.endswith((".md", ".json", ".csv")):
            with open(path) as f:
                parts.append(f.read())
    return "\n".join(parts)


def pages():
    return sorted(os.path.relpath(p, ROOT) for p in glob.glob(os.path.join(ROOT, "docs", "*.md"))
                  if os.path.relpath(p, ROOT) not in GENERATED)


def theorem1_rows():
    """docs/scripts.md's table: the bound per l0, Euler and ZOH, as cartpole_control computes it."""
    from cartpole_control.synthesis.limits import limits_table

    rows = limits_table([1.0, 0.9, 0.8, 0.7, 0.6, 0.5])
    return {d: " | ".join(f"{r['bound']:.3f}" for r in rows if r["discretization"] == d) for d in ("euler", "zoh")}


def test_the_theorem1_table_of_the_scripts_page_is_the_computed_one():
    with open(os.path.join(ROOT, "docs", "scripts.md")) as f:
        text = f.read()
    for name, row in theorem1_rows().items():
        assert f"| bound, {'Euler' if name == 'euler' else 'ZOH'} | {row} |" in text, (name, row)


@pytest.mark.parametrize("page", pages())
def test_every_figure_a_page_quotes_is_in_the_reports(page):
    reports = report_text()
    with open(os.path.join(ROOT, page)) as f:
        text = f.read()
    if page == "docs/scripts.md":  # its Theorem 1 table is checked against the code above
        text = "\n".join(line for line in text.splitlines() if "| bound, " not in line)
    missing = sorted({n for n in FIGURE.findall(text) if n not in reports} - set(ELSEWHERE.get(page, {})))
    assert not missing, f"{page} quotes figures no report holds: {missing}"
    stale = sorted(n for n in ELSEWHERE.get(page, {}) if n not in text)
    assert not stale, f"ELSEWHERE lists figures {page} no longer quotes: {stale}"
