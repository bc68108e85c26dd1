"""How often the server's v2 initialization drive reaches each experiment's start.

On the Robotarium the constructor drives the robots from randomly drawn charger
slots to the script's initial conditions, with no iteration cap; a start the
drive cannot finish hangs the experiment before it begins.  This bench runs
``rps_compat``'s *faithful* drive (``RPS_COMPAT_FAITHFUL_INIT=1``: no local
fix-ups; a stall the server would loop on raises) for many charger draws per
experiment, with the experiments' real start procedure: the staged start
(:mod:`rmpp.staged_start`, the class the experiment scripts construct) by
default, the plain ``Robotarium`` with ``--plain`` (the start before issue 11).
It prints the success count, the deadlock escapes per draw (the drive's random
waypoints: each one risks parking a robot for good), the waves (``initialize``
calls) and the longest successful drive in steps.

Draw ``k`` is ``rps_compat.seed(k)`` (charger slots, pre-drawn and deadlock
waypoints), so a failing draw ``k`` is reproduced by ``RPS_COMPAT_SEED=k``.  Each
worker process re-seeds before every draw (the drive keeps no state between
constructions), two processes share the draws.

    MPLBACKEND=Agg .venv/bin/python bench/bench_init_drive.py [--draws 500] [--only NAME]
        [--plain] [--candidates]

``--candidates`` also measures the alternative starts tried for large_mission
(staging layouts spread over the arena, docs/submission.md), with the same draws.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import sys
import time
from multiprocessing import Pool
from pathlib import Path

os.environ["RPS_COMPAT_FAITHFUL_INIT"] = "1"
os.environ["RPS_COMPAT_REAL_TIME"] = "0"
os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

_escapes = [0]


class _CountingGenerator:
    """The drive's generator, counting its deadlock-waypoint draws (3 uniforms each)."""

    def __init__(self, generator):
        self._g = generator

    def uniform(self, *args, **kwargs):
        if not kwargs and len(args) == 2:  # waypoint coordinates: scalar bounds
            _escapes[0] += 1
        return self._g.uniform(*args, **kwargs)

    def __getattr__(self, name):
        return getattr(self._g, name)


class _CountingApi:
    def __init__(self, module):
        self._m = module

    def rng(self):
        return _CountingGenerator(self._m.rng())

    def __getattr__(self, name):
        return getattr(self._m, name)


def _draw(job: tuple[np.ndarray, int, bool]) -> tuple[bool, int, int, str, int]:
    """(reached, drive steps, deadlock escapes, failure line, waves) of one charger draw."""
    import rps_compat
    import rps_compat.api as api
    import rps_compat.robotarium as robotarium
    from rmpp.staged_start import staged_start_class

    if not isinstance(robotarium.api, _CountingApi):
        robotarium.api = _CountingApi(api)
    rps_compat.set_generation("v2")
    ic, seed, plain = job
    cls = robotarium.Robotarium if plain else staged_start_class(robotarium.Robotarium)
    rps_compat.seed(seed)
    _escapes[0] = 0
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            r = cls(
                number_of_robots=ic.shape[1],
                show_figure=False,
                sim_in_real_time=False,
                initial_conditions=ic,
            )
    except RuntimeError as exc:
        # each escape draws x, y (scalar bounds) and a heading (-pi, pi): 3 uniforms
        return False, -1, _escapes[0] // 3, str(exc).splitlines()[0][:100], -1
    info = getattr(r, "staged_start", None)
    waves = 1 if info is None or not info.staged else info.plan.n_waves
    return True, int(r._iteration), _escapes[0] // 3, "", waves


def experiment_starts() -> dict[str, np.ndarray]:
    """Each experiment's requested initial conditions (what its script passes)."""
    from rmpp.robotarium_setup import initial_conditions
    from rmpp.scenario import load_scenario

    out = {}
    for scen in sorted((ROOT / "experiments").glob("*/scenario.toml")):
        out[scen.parent.name] = initial_conditions(load_scenario(scen))
    return out


def candidate_starts() -> dict[str, np.ndarray]:
    """Staging layouts tried for large_mission's 10 robots (spread over the arena)."""

    def rows(xs, ys, heading):
        xy = np.array([(x, y) for y in ys for x in xs], dtype=float).T
        return np.vstack((xy, np.full(xy.shape[1], heading)))

    t = np.linspace(0, 2 * np.pi, 11)[:-1]
    ellipse = np.vstack((1.2 * np.cos(t), 0.55 * np.sin(t), t + np.pi / 2))
    return {
        "staging 2x5, 0.65 x 1.2 m apart": rows(np.linspace(-1.3, 1.3, 5), [-0.6, 0.6], 0.0),
        "staging ellipse 2.4 x 1.1 m": ellipse,
    }


def measure(ic: np.ndarray, seeds: range, pool: Pool, plain: bool = False) -> dict:
    t0 = time.perf_counter()
    res = pool.map(_draw, [(ic, s, plain) for s in seeds], chunksize=4)
    steps = [r[1] for r in res if r[0]]
    waves = [r[4] for r in res if r[0]]
    return {
        "max_waves": max(waves) if waves else None,
        "mean_waves": float(np.mean(waves)) if waves else None,
        "reached": sum(r[0] for r in res),
        "draws": len(res),
        "escapes": sum(r[2] for r in res),
        "draws_with_escape": sum(r[2] > 0 for r in res),
        "max_steps": max(steps) if steps else None,
        "failed_seeds": [s for s, r in zip(seeds, res) if not r[0]],
        "wall_s": time.perf_counter() - t0,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--draws", type=int, default=500, help="charger draws per start (default 500)")
    p.add_argument("--first-seed", type=int, default=0, help="seed of the first draw (default 0)")
    p.add_argument("--only", action="append", default=None, help="experiment name (repeatable)")
    p.add_argument("--candidates", action="store_true", help="also the staging layouts tried")
    p.add_argument(
        "--plain", action="store_true", help="the plain Robotarium start (before issue 11)"
    )
    p.add_argument("--processes", type=int, default=2)
    args = p.parse_args(argv)
    seeds = range(args.first_seed, args.first_seed + args.draws)
    starts = experiment_starts()
    if args.only:
        unknown = sorted(set(args.only) - set(starts))
        if unknown:
            p.error(f"no experiment {unknown[0]!r}; have {', '.join(starts)}")
        starts = {k: v for k, v in starts.items() if k in args.only}
    if args.candidates:
        starts.update(candidate_starts())
    start = "plain Robotarium" if args.plain else "staged start (rmpp.staged_start)"
    print(
        f"faithful v2 initialization drive, {start}, charger draws rps_compat.seed("
        f"{seeds.start}..{seeds.stop - 1}), {args.processes} processes"
    )
    print(
        f"{'start':<34}{'robots':>7}{'reached':>14}{'escapes/draw':>14}{'waves':>11}"
        f"{'max steps':>11}{'wall s':>8}  failing seeds"
    )
    with Pool(args.processes) as pool:
        for name, ic in starts.items():
            m = measure(ic, seeds, pool, plain=args.plain)
            failed = m["failed_seeds"]
            shown = ", ".join(map(str, failed[:8])) + (" ..." if len(failed) > 8 else "")
            waves = "-" if m["max_waves"] is None else f"{m['mean_waves']:.1f}/{m['max_waves']}"
            print(
                f"{name:<34}{ic.shape[1]:>7}{m['reached']:>8}/{m['draws']:<5}"
                f"{m['escapes'] / m['draws']:>14.2f}{waves:>11}{m['max_steps'] or '-':>11}"
                f"{m['wall_s']:>8.0f}  {shown or '-'}",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
