"""What the study tools share (``saturation_study``, ``tilt_study``, ``compare``): the seed
argument, the grid of runs (each variant with currents off and with the paper's currents per
seed) and writing the tables out."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from pathlib import Path
from typing import TypeVar

R = TypeVar("R")


def parse_seeds(text: str) -> list[int]:
    """``A-B`` (inclusive) or ``a,b,c``."""
    if "-" in text:
        a, b = text.split("-", 1)
        return list(range(int(a), int(b) + 1))
    return [int(x) for x in text.split(",")]


def run_grid(pool: Executor, run: Callable[[str, int, int], R], variants: Sequence[str],
             seeds: Sequence[int]) -> tuple[dict[str, R], dict[str, list[R]]]:
    """``run(variant, currents, seed)`` on ``pool`` for every variant with currents off
    (CUR_MODEL 0, seed 0) and with the paper's (CUR_MODEL 2) for every seed: (the currents-off
    result, the per-seed results in the order of ``seeds``) by variant."""
    jobs = [(v, 0, 0) for v in variants] + [(v, 2, s) for v in variants for s in seeds]
    results = list(pool.map(run, *zip(*jobs, strict=True)))
    off = {v: r for (v, c, _), r in zip(jobs, results, strict=True) if c == 0}
    paper: dict[str, list[R]] = {v: [] for v in variants}
    for (v, c, _), r in zip(jobs, results, strict=True):
        if c == 2:
            paper[v].append(r)
    return off, paper


def emit(text: str, markdown: str | None) -> None:
    """Print the tables, and write them to the file ``markdown`` if given."""
    print(text)
    if markdown:
        Path(markdown).parent.mkdir(parents=True, exist_ok=True)
        Path(markdown).write_text(text + "\n")
