"""Command line of the packager: ``python -m submission`` and ``rmpp bundle``."""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path

from rmpp.errors import BundleError
from submission.packager import DEFAULT_BUNDLE_NAME, package
from submission.verify import DEFAULT_INIT_DRAWS


def resolve_experiment(path: Path) -> Path:
    """The experiment script ``path`` names: itself, or a folder's ``experiment.py``.

    Raises
    ------
    BundleError
        One line: the path does not exist, the folder has no ``experiment.py``, or
        the file is not a Python script.
    """
    if path.is_dir():
        script = path / "experiment.py"
        if not script.is_file():
            raise BundleError(f"{path}/ has no experiment.py (give the experiment script)")
        return script
    if not path.exists():
        raise BundleError(f"experiment script not found: {path}")
    if path.suffix != ".py":
        raise BundleError(
            f"{path} is not a Python script: give the experiment's experiment.py "
            "(or its folder); the scenario goes in --scenario"
        )
    return path


def build_parser(prog: str = "python -m submission") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=prog,
        description="Turn an experiment script and its scenario into one file for the "
        "Robotarium upload form, verify it locally, and write it with a manifest.",
    )
    p.add_argument(
        "experiment",
        help="the experiment script (experiments/<name>/experiment.py) or its folder",
    )
    p.add_argument(
        "--scenario", help="scenario file to embed (default: scenario.toml next to the experiment)"
    )
    p.add_argument(
        "--api",
        choices=("v2", "v1"),
        default="v2",
        help="Robotarium API generation to target (default v2, the server's)",
    )
    p.add_argument(
        "-o",
        "--out-dir",
        default=None,
        help="output directory (default: out/bundle/<experiment folder name>)",
    )
    p.add_argument(
        "--name",
        default=DEFAULT_BUNDLE_NAME,
        help=f"bundle file name (default {DEFAULT_BUNDLE_NAME})",
    )
    p.add_argument(
        "--no-verify",
        action="store_true",
        help="skip the local verification run (no duration estimate then)",
    )
    p.add_argument(
        "--no-mission-check",
        action="store_true",
        help="do not require a mission verdict (scripts that are not missions; "
        "default: required when the script calls run_mission)",
    )
    p.add_argument(
        "--init-draws",
        type=int,
        default=DEFAULT_INIT_DRAWS,
        help="v2: charger draws of the initialization drive to verify besides the run "
        f"(default {DEFAULT_INIT_DRAWS}; a stall in any refuses the bundle)",
    )
    p.add_argument(
        "--timeout",
        type=float,
        default=1800.0,
        help="verification run time limit, seconds (default 1800)",
    )
    return p


def main(argv: Sequence[str] | None = None, prog: str = "python -m submission") -> int:
    """Run the packager; return the exit status (0 ok, 2 the bundle was refused)."""

    args = build_parser(prog).parse_args(argv)
    try:
        exp = resolve_experiment(Path(args.experiment))
    except BundleError as exc:
        print(f"bundle refused: {exc}", file=sys.stderr)
        return 2
    out_dir = (
        Path(args.out_dir) if args.out_dir else Path("out") / "bundle" / exp.resolve().parent.name
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            res = package(
                exp,
                scenario=args.scenario,
                api=args.api,
                out_dir=out_dir,
                bundle_name=args.name,
                verify=not args.no_verify,
                require_verdict=False if args.no_mission_check else None,
                timeout_s=args.timeout,
                init_draws=args.init_draws,
            )
        except BundleError as exc:
            print(f"bundle refused: {exc}", file=sys.stderr)
            return 2
    for w in caught:
        print(f"warning: {w.message}", file=sys.stderr)
    m = res.manifest
    print(
        f"wrote {res.bundle_path} ({len(res.text.splitlines())} lines, sha256 "
        f"{m.bundle_sha256[:12]}) and {res.manifest_path}"
    )
    print(f"  API {m.api}; robots {m.robots}; embedded modules: {', '.join(m.rmpp_modules)}")
    run = res.verification
    if run is not None and run.actuator is not None:
        steps, total = run.actuator
        print(f"  {steps} of {total} steps exceeded the actuator limits (a warning, not an error)")
    if run is not None and run.init_draws:
        reached = sum(d.reached is True for d in run.init_draws)
        print(
            f"  initialization drive: reached in {reached} of {len(run.init_draws)} more "
            "charger draws (faithful)"
        )
    if m.estimated_duration_s is not None:
        print(
            f"  estimated duration for the upload form: {m.estimated_duration_s:.0f} s "
            f"({m.estimated_duration_s / 60:.1f} min)"
        )
    else:
        print("  not verified: no duration estimate")
    for note in m.notes:
        print(f"  note: {note}")
    return 0
