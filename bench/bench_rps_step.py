"""Milliseconds per Robotarium.step() (no barriers) and the simulated/wall-clock speed-up.

Prints, for v1 at 5/20/50 robots and v2 at 5/20 robots (v2 has 22 charger slots,
so no 50; ``skip_initialization=True`` so only the stepping is timed), the mean
wall time of one get_poses + set_velocities + step cycle with
``sim_in_real_time=False``, and the speed-up 0.033 s / (time per step).

Run: ``MPLBACKEND=Agg python bench/bench_rps_step.py``.
"""

from __future__ import annotations

import time

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import rps_compat  # noqa: E402
import rps_compat.robotarium as robotarium  # noqa: E402

STEPS = 2000


def grid_poses(n: int) -> np.ndarray:
    cols = int(np.ceil(np.sqrt(n * 1.6)))
    xs, ys = np.meshgrid(np.linspace(-1.4, 1.4, cols), np.linspace(-0.8, 0.8, cols))
    p = np.vstack((xs.ravel()[:n], ys.ravel()[:n], np.zeros(n)))
    return p


def make(gen: str, n: int, **kw):
    if gen == "v1":
        return robotarium.Robotarium(n, kw.get("show_figure", False), False, grid_poses(n))
    return robotarium.Robotarium(
        number_of_robots=n,
        sim_in_real_time=False,
        initial_conditions=grid_poses(n),
        skip_initialization=True,
        **kw,
    )


def time_steps(r, n: int, steps: int = STEPS) -> float:
    g = np.random.default_rng(0)
    cmds = np.vstack((g.uniform(-0.1, 0.1, (1, n)), g.uniform(-1, 1, (1, n))))
    ids = np.arange(n)
    r.get_poses()
    r.set_velocities(ids, cmds)
    r.step()
    t0 = time.perf_counter()
    for k in range(steps):
        r.get_poses()
        # alternate the sign so robots stay inside the arena
        r.set_velocities(ids, cmds if (k // 100) % 2 == 0 else -cmds)
        r.step()
    return (time.perf_counter() - t0) / steps


def main() -> None:
    rps_compat.seed(0)
    print(f"rps_compat step() benchmark, {STEPS} steps each, no barriers, sim_in_real_time=False")
    print(f"{'config':<38} {'ms/step':>8} {'speed-up':>10}")
    cases = [("v1", n, {}) for n in (5, 20, 50)]
    cases += [("v2", n, {}) for n in (5, 20)]
    cases += [("v2", n, {"use_distance_sensors": True}) for n in (5, 20)]
    cases += [("v1", 20, {"show_figure": True}), ("v2", 20, {"show_figure": True})]
    for gen, n, kw in cases:
        r = make(gen, n, **kw)
        dt = time_steps(r, n)
        label = f"{gen} N={n}" + "".join(f" {k}={v}" for k, v in kw.items())
        print(f"{label:<38} {dt * 1e3:8.3f} {0.033 / dt:9.0f}x")
        plt.close("all")


if __name__ == "__main__":
    main()
