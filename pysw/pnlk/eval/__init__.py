"""The paper's evaluation: accuracy against theta (Fig. 7), against the word width (Fig. 11) and
time against N (Figs. 9, 10). ``pnlk eval accuracy``, ``pnlk eval quant`` and
``pnlk bench time`` drive it; docs/results.md shows what they produced. numpy only, except the
plots (matplotlib) and kd-tree ICP (scipy).
"""

from __future__ import annotations

from .pairs import DEFAULT_ANGLES, EvalPair, EvalSample, load_samples, make_pairs, parse_angles
from .runner import (COLUMNS, Method, Runner, compare_transforms, parse_method, parse_methods,
                     run_all, summarize, write_csv)

__all__ = [
    "COLUMNS",
    "DEFAULT_ANGLES",
    "EvalPair",
    "EvalSample",
    "Method",
    "Runner",
    "compare_transforms",
    "load_samples",
    "make_pairs",
    "parse_angles",
    "parse_method",
    "parse_methods",
    "run_all",
    "summarize",
    "write_csv",
]
