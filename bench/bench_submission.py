"""Figures of the Robotarium packager: build time, bundle size, verification time.

Prints, per experiment: static packaging time (checks + assembly, no run), the
bundle's lines / KiB / embedded modules, and the wall time of the verification
run (the whole mission without real-time pacing, in a clean interpreter); then
the start-up cost of importing the embedded modules from a bundle versus a
normal import of the same modules.

    MPLBACKEND=Agg .venv/bin/python bench/bench_submission.py [--no-verify]
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

from submission.packager import package
from submission.verify import verify_bundle

ROOT = Path(__file__).resolve().parents[1]


def _median_import_time(script: Path, runs: int = 3) -> float:
    times = []
    for _ in range(runs):
        out = subprocess.run(
            [sys.executable, str(script)],
            capture_output=True,
            text=True,
            check=True,
            cwd=script.parent,
        ).stdout
        times.append(float(out.strip().splitlines()[-1]))
    return sorted(times)[len(times) // 2]


def main() -> None:
    verify = "--no-verify" not in sys.argv
    print(
        f"{'experiment':<16}{'build s':>9}{'lines':>8}{'KiB':>7}{'modules':>9}"
        f"{'verify s':>10}{'est. s':>8}  result"
    )
    for exp in sorted((ROOT / "experiments").glob("*/experiment.py")):
        name = exp.parent.name
        t0 = time.perf_counter()
        try:
            res = package(exp, verify=False)
        except Exception as exc:  # a refused bundle is a figure too
            print(f"{name:<16} refused: {str(exc).splitlines()[0]}")
            continue
        build = time.perf_counter() - t0
        verify_s = est = float("nan")
        verdict = "not run"
        if verify:
            t0 = time.perf_counter()
            run = verify_bundle(
                res.text, api="v2", require_verdict="run_mission" in exp.read_text()
            )
            verify_s = time.perf_counter() - t0
            est = run.estimated_s if run.estimated_s is not None else float("nan")
            verdict = "ok" if run.ok else "FAILED: " + run.problems[0].splitlines()[0][:60]
        print(
            f"{name:<16}{build:>9.2f}{len(res.text.splitlines()):>8}"
            f"{len(res.text.encode()) / 1024:>7.0f}{len(res.manifest.rmpp_modules):>9}"
            f"{verify_s:>10.2f}{est:>8.1f}  {verdict}"
        )

    probe = (
        "import time\nt0 = time.perf_counter()\nimport rmpp.robotarium_mission  # noqa\n"
        "print(time.perf_counter() - t0)\n"
    )
    with tempfile.TemporaryDirectory() as tmp:
        plain = Path(tmp) / "plain.py"
        plain.write_text(probe)
        bundled = Path(tmp) / "main.py"
        bundled.write_text(package(plain, verify=False).text)
        t_plain = _median_import_time(plain)
        t_bundle = _median_import_time(bundled)
    print(
        f"import of rmpp.robotarium_mission and its graph: normal {t_plain * 1000:.0f} ms "
        f"(cached bytecode), from the bundle {t_bundle * 1000:.0f} ms (compiled at start)"
    )


if __name__ == "__main__":
    main()
