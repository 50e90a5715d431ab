"""``safenav bench NAME``: benchmarks that print one JSON line each."""

from __future__ import annotations

import argparse
from collections.abc import Callable

from toolkit.bench import plan, ppo, render, slam

BENCHMARKS: dict[str, Callable[[argparse.Namespace], dict]] = {
    "render": render.run,
    "slam": slam.run,
    "plan": plan.run,
    "ppo-cartpole": ppo.run,
}


def add_bench_parsers(sub) -> None:
    render.add_parser(sub)
    slam.add_parser(sub)
    plan.add_parser(sub)
    ppo.add_parser(sub)
