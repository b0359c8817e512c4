"""``trailer-env compile``: numba compiles the env's and the physics' kernels into its on-disk
cache now (:mod:`trailer_env.envs.warmup`), so that later processes load them.
"""

from __future__ import annotations

import argparse
from typing import Any


def add_compile_parser(subparsers: Any) -> argparse.ArgumentParser:
    """``compile [--env ID ...]``."""
    import trailer_env

    p = subparsers.add_parser(
        "compile",
        help="compile the numba kernels now, into numba's cache (else the first reset does)",
        description=(
            "Run a few random-action episodes of every env id (single env; vector env serial "
            "and threaded) and the physics' compiled solves, so that numba compiles its kernels "
            "into its on-disk cache now: later processes load them (trailer_env.envs.warmup)."
        ),
    )
    p.add_argument(
        "--env",
        dest="env_ids",
        action="append",
        choices=trailer_env.ENV_IDS,
        metavar="ID",
        help=f"only this id (repeatable; default: all of {', '.join(trailer_env.ENV_IDS)}); "
        "the parts other packages register (the controllers') run either way",
    )
    p.set_defaults(handler=run_compile)
    return p


def run_compile(args: argparse.Namespace) -> int:
    """Handler of ``compile``: one line per part, then the total."""
    from trailer_env.envs import warmup
    from trailer_env.physics._jitable import HAVE_NUMBA

    if not HAVE_NUMBA:
        print("numba is not installed: the env runs its numpy path, nothing to compile")
        return 0
    print(f"numba's cache: {warmup.cache_location()}", flush=True)

    def show(part: warmup.Part) -> None:
        print(f"  {part.label:62s} {part.seconds:7.1f} s  {part.compiled:3d} compiled", flush=True)

    parts = None if args.env_ids is None else [*warmup.env_parts(args.env_ids), *warmup.EXTRA_PARTS]
    done = warmup.compile_kernels(parts, progress=show)
    total = sum(p.seconds for p in done)
    n = sum(p.compiled for p in done)
    print(f"done in {total:.1f} s: {n} functions compiled, the rest loaded from the cache")
    return 0
