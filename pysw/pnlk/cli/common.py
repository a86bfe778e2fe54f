"""Options and helpers shared by several subcommands."""

from __future__ import annotations

import argparse

import numpy as np

from ..errors import InputError


def add_backend_options(p: argparse.ArgumentParser, default: str = "float") -> None:
    from .. import backends

    p.add_argument("--backend", default=default,
                   help=f"feature extractor: {', '.join(backends.available())} (default {default})")
    p.add_argument("--weights", metavar="FILE", default=None,
                   help="weights .npz (default: the packaged trained model)")
    p.add_argument("--bits", "-W", type=int, default=32, metavar="W",
                   help="fixed-point word width for integer backends, 16..32 (default 32)")
    p.add_argument("--frac", "-F", type=int, default=None, metavar="F",
                   help="fraction bits (default W/2 - 1, the paper's convention)")


def backend_config(args: argparse.Namespace) -> dict:
    from .. import backends

    cls = backends.backend_class(args.backend)
    if cls.integer:
        return {"bits": args.bits, "frac": args.frac}
    if args.bits != 32 or args.frac is not None:
        raise InputError(f"--bits/--frac apply to integer backends, not {args.backend!r}")
    return {}


def load_cloud_arg(path: str) -> np.ndarray:
    """Read a cloud file given on the command line, in any format of :func:`pnlk.data.read_cloud`."""
    from ..data import read_cloud

    return read_cloud(path)
