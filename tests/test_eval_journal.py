"""The journal of a long `pnlk eval accuracy` run: an interrupted run resumes where it stopped
and gives the rows of an uninterrupted one; a journal of other settings is refused."""

from __future__ import annotations

import numpy as np
import pytest

from pnlk import InputError, random_weights
from pnlk.data.synthetic import synthetic_shape
from pnlk.eval import EvalSample, Runner, make_pairs, parse_methods, run_all
from pnlk.eval.runner import Journal

SETTINGS = {"num_points": 64, "max_iter": 4}


def _pairs():
    samples = [EvalSample(i, f"shape{i}", "synthetic", "synthetic",
                          synthetic_shape("union", 64, seed=i)) for i in range(2)]
    return make_pairs(samples, [10, 40], seed=0)


def _strip(rows):
    return [{k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in r.items()
             if not k.startswith("time") and k != "_wall_s"} for r in rows]


def test_an_interrupted_run_resumes(tmp_path):
    pairs = _pairs()
    with Runner(parse_methods("fixed16,icp"), random_weights((3, 8, 16, 32), seed=1),
                max_iter=4) as runner:
        runner.open(log=lambda s: None)
        whole = run_all(pairs, runner, "unseen", log=lambda s: None)
        path = tmp_path / "j.jsonl"
        run_all(pairs[:3], runner, "unseen", log=lambda s: None,
                journal=Journal(path, settings=SETTINGS))          # stopped after 3 pairs
        ran = []
        resumed = run_all(pairs, runner, "unseen", log=ran.append,
                          journal=Journal(path, resume=True, settings=SETTINGS))
    assert _strip(resumed) == _strip(whole)
    assert len(ran) == 4 and "elapsed 0m00s" in ran[2]   # the first three came from the journal
    with pytest.raises(InputError, match="max_iter 4 there, 5 here"):
        Journal(path, resume=True, settings={**SETTINGS, "max_iter": 5})
    Journal(path, settings=SETTINGS)                         # without --resume: starts over
    assert len(Journal(path, resume=True, settings=SETTINGS)) == 0
