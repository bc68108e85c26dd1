"""Local verification run: the bundle alone, as the server would run it.

The bundle runs in a fresh interpreter (``python -S``: no ``.pth`` files, so the
editable install of ``rmpp`` is invisible) from a temporary working directory.
``sys.path`` holds the bundle's directory, a shim directory, the standard library
and site-packages; in the shim, ``rps`` resolves to ``rps_compat`` through a
meta-path alias (the same module objects, so ``rps.utilities.misc is
rps_compat.utilities.misc``).  Imports made *by bundle code* of anything the
server lacks (``highspy``, ``osqp``, ``cvxpy``, ``pandas``, ...) raise
``ModuleNotFoundError``, which proves no such import is reachable; the
simulator's own imports (``rps_compat`` uses ``osqp`` locally) are not affected.
Real-time pacing is switched off (it changes wall time, not results).  The v2
initialization drive runs in ``rps_compat``'s faithful mode
(``RPS_COMPAT_FAITHFUL_INIT=1``): none of the local drive's fix-ups, and a start
the server's drive would never finish fails the run ("initialization drive
stalled") instead of passing thanks to a fix-up.

The run passes when the process exits 0, the end-of-script report says there
were no errors (v2: "No errors or warnings" / "No hard errors"; v1: "No errors
in your simulation!"), and the mission verdict says satisfied.
"""

from __future__ import annotations

import ast
import json
import os
import re
import subprocess
import sys
import sysconfig
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from rmpp.errors import BundleError
from submission.libraries import SERVER_IMPORTS, STDLIB_310

#: Lines the mission prints (see docs/submission.md, "Mission verdict").
VERDICT_RE = re.compile(r"^rmpp mission verdict:\s*(satisfied|not satisfied)\b", re.I | re.M)

_V2_TIME_RE = re.compile(r"Your simulation took approximately ([0-9.]+) real seconds")
_V1_TIME_RE = re.compile(r"Your simulation will take approximately ([0-9.]+) real seconds")
_V2_OK = ("No errors or warnings in your simulation!", "No hard errors detected")
_V1_OK = "No errors in your simulation!"

_BOOT = r'''
import importlib.abc, importlib.util, json, os, runpy, sys
cfg = json.loads(os.environ.pop("RMPP_VERIFY_CONFIG"))
sys.path[:] = cfg["path"]
BUNDLE = cfg["bundle"]
ALLOWED = set(cfg["allowed"])


class HideRmpp(importlib.abc.MetaPathFinder):
    """A non-editable install would put rmpp in site-packages: hide it too."""
    def find_spec(self, name, path=None, target=None):
        if name == "rmpp" or name.startswith("rmpp."):
            raise ModuleNotFoundError(f"No module named {name!r} (verification run)", name=name)
        return None

sys.meta_path.insert(0, HideRmpp())
try:
    importlib.util.find_spec("rmpp")
    raise SystemExit("verification set-up error: rmpp is importable")
except ModuleNotFoundError:
    pass

def _importer_frame():
    f = sys._getframe(2)
    while f is not None and (f.f_code.co_filename.startswith("<frozen")
                             or "importlib" in f.f_code.co_filename):
        f = f.f_back
    return f

class ServerOnly(importlib.abc.MetaPathFinder):
    """Bundle code may import only what the server has."""
    def find_spec(self, name, path=None, target=None):
        top = name.partition(".")[0]
        if top in ALLOWED or top in sys.builtin_module_names:
            return None
        f = _importer_frame()
        if f is not None and f.f_code.co_filename == BUNDLE and top != "rps_compat":
            raise ModuleNotFoundError(
                f"No module named {top!r} (the Robotarium server does not have it)", name=top)
        return None

class RpsAlias(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """rps.X is rps_compat.X: the same module object."""
    def find_spec(self, name, path=None, target=None):
        if name != "rps" and not name.startswith("rps."):
            return None
        real = importlib.import_module("rps_compat" + name[3:])
        spec = importlib.util.spec_from_loader(name, self,
                                               is_package=hasattr(real, "__path__"))
        spec._real, spec._real_spec = real, real.__spec__
        return spec
    def create_module(self, spec):
        return spec._real
    def exec_module(self, module):
        # importlib set module.__spec__ to the alias spec; give the module its own back.
        module.__spec__ = module.__spec__._real_spec

sys.meta_path[1:1] = [ServerOnly(), RpsAlias()]
os.environ["RPS_COMPAT_REAL_TIME"] = "0"  # rps_compat's public switch: no 0.033 s pacing
sys.argv = [BUNDLE]
runpy.run_path(BUNDLE, run_name="__main__")
'''


@dataclass
class VerifyResult:
    """What the verification run showed.

    Attributes
    ----------
    ok:
        Exit 0, a clean end-of-script report and a satisfied mission.
    returncode:
        The process's exit status.
    report_ok:
        The end-of-script report said there were no errors.
    satisfied:
        The mission verdict (None if none was printed or saved).
    estimated_s:
        The report's duration (iterations x 0.033 s, v2 including the
        initialization drive), seconds; None if no report was printed.
    problems:
        Why ``ok`` is False, in words.
    stdout, stderr:
        The run's output (what the Robotarium's log.txt would hold).
    data_files:
        Files the run left in its working directory.
    """

    ok: bool
    returncode: int
    report_ok: bool
    satisfied: bool | None
    estimated_s: float | None
    problems: list[str] = field(default_factory=list)
    stdout: str = ""
    stderr: str = ""
    data_files: list[str] = field(default_factory=list)


def parse_report(stdout: str, api: str) -> tuple[bool, float | None, list[str]]:
    """(report clean, estimated seconds, problems) from the end-of-script report."""
    problems: list[str] = []
    if api == "v2":
        m = _V2_TIME_RE.search(stdout)
        clean = any(s in stdout for s in _V2_OK) and "Errors detected" not in stdout
        if "WARNING:" in stdout and "timesteps had velocity" in stdout:
            problems.append("the v2 report warns about actuator limits")
            clean = False
    else:
        m = _V1_TIME_RE.search(stdout)
        clean = _V1_OK in stdout and "Simulation had" not in stdout
    if m is None:
        problems.append(
            f"no {api} end-of-script report in the output "
            f"({'debug()' if api == 'v2' else 'call_at_scripts_end()'} not called?)"
        )
        return False, None, problems
    if not clean:
        lines = [
            ln.strip()
            for ln in stdout.splitlines()
            if "Simulation had" in ln or "Errors detected" in ln
        ]
        problems.append("the end-of-script report has errors: " + "; ".join(lines))
    return clean, float(m.group(1)), problems


#: Calls after which a script records a mission verdict: ``run_mission`` (its
#: ``NAME_summary.json``) and ``start_experiment`` (every experiment script built on
#: :mod:`rmpp.experiment`, missions and the tracking runs of thesis 5.4 / 5.5 alike,
#: saves a summary with ``satisfied`` and prints the verdict line).
VERDICT_CALLS = frozenset({"run_mission", "start_experiment"})


def records_verdict(tree: ast.Module, source: str) -> bool:
    """Whether a script records a mission verdict, so its verification must find one.

    True when it calls one of :data:`VERDICT_CALLS` or prints the
    ``rmpp mission verdict:`` line itself.
    """
    calls = {
        n.func.attr if isinstance(n.func, ast.Attribute) else getattr(n.func, "id", "")
        for n in ast.walk(tree)
        if isinstance(n, ast.Call)
    }
    return bool(calls & VERDICT_CALLS) or "rmpp mission verdict:" in source


_INIT_FAILURES = ("initialization drive stalled", "could not reach initial conditions")


def initialization_failure(stderr: str) -> str | None:
    """A plain-words problem when the v2 initialization drive failed, else None."""
    lines = [ln.strip() for ln in stderr.splitlines() if any(k in ln for k in _INIT_FAILURES)]
    if not lines:
        return None
    return (
        "the v2 initialization drive would not bring the robots to their start poses on "
        "the Robotarium (faithful drive, RPS_COMPAT_FAITHFUL_INIT=1): the server would hang "
        "or reject the experiment. Space the start cells further apart. " + lines[-1]
    )


def _json_verdicts(data: object) -> list[bool]:
    """Top-level ``satisfied`` / ``mission_satisfied``, or those of a ``goals`` list."""
    if not isinstance(data, dict):
        return []
    for key in ("satisfied", "mission_satisfied"):
        if isinstance(data.get(key), bool):
            return [data[key]]
    goals = data.get("goals")
    if isinstance(goals, list):
        return [v for g in goals for v in _json_verdicts(g)]
    return []


def unsatisfied_reasons(workdir: Path) -> list[str]:
    """``"<file>: <reason>"`` of every JSON summary that records an unsatisfied mission."""
    out = []
    for path in sorted(workdir.glob("*.json")):
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if False in _json_verdicts(data):
            reason = data.get("reason") if isinstance(data, dict) else None
            out.append(f"{path.name}: {reason or 'not satisfied'}")
    return out


def parse_verdict(stdout: str, workdir: Path | None = None) -> bool | None:
    """The mission verdict: True only if every recorded verdict says satisfied.

    Verdicts are the ``rmpp mission verdict: satisfied|not satisfied`` lines of
    the output and, in the run's working directory, every JSON file with a
    top-level boolean ``"satisfied"`` (or ``"mission_satisfied"``, or a
    ``"goals"`` list of such records): the summaries the mission runner saves.
    None when there is no verdict at all.
    """
    verdicts = [hit.lower() == "satisfied" for hit in VERDICT_RE.findall(stdout)]
    if workdir is not None:
        for path in sorted(workdir.glob("*.json")):
            try:
                verdicts += _json_verdicts(json.loads(path.read_text(encoding="utf-8")))
            except (OSError, ValueError):
                continue
    return all(verdicts) if verdicts else None


def _sys_path(shim: Path, workdir: Path) -> list[str]:
    site_dirs = {sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]}
    std = [
        p
        for p in sys.path
        if p
        and not p.endswith("site-packages")
        and Path(p).resolve() != Path.cwd().resolve()
        and "site-packages" not in p
    ]
    std = [p for p in std if Path(p).exists() and not (Path(p) / "rmpp").exists()]
    return [str(workdir), str(shim), *std, *sorted(site_dirs)]


def verify_bundle(
    bundle_text: str,
    *,
    api: str,
    bundle_name: str = "main.py",
    timeout_s: float = 1800.0,
    require_verdict: bool = True,
    rps_compat_dir: Path | None = None,
    python: str | None = None,
) -> VerifyResult:
    """Run the bundle in a clean subprocess and judge the result.

    Parameters
    ----------
    bundle_text:
        The bundle file's content.
    api:
        ``"v1"`` or ``"v2"``: the generation ``rps_compat`` imitates
        (``RPS_COMPAT_API``) and whose report is parsed.
    timeout_s:
        Wall-clock limit, seconds.
    require_verdict:
        Fail unless the run records a satisfied mission verdict (a run that
        records an unsatisfied one fails regardless).
    rps_compat_dir:
        The ``rps_compat`` package to stand in for ``rps`` (default: this install's).
    """
    import rps_compat

    rps_dir = Path(rps_compat_dir or Path(rps_compat.__file__).parent).resolve()
    with tempfile.TemporaryDirectory(prefix="rmpp-verify-") as tmp:
        tmp_path = Path(tmp)
        workdir, shim = tmp_path / "work", tmp_path / "shim"
        workdir.mkdir()
        shim.mkdir()
        (shim / "rps_compat").symlink_to(rps_dir, target_is_directory=True)
        bundle = workdir / bundle_name
        bundle.write_text(bundle_text, encoding="utf-8")
        boot = shim / "_rmpp_verify_boot.py"
        boot.write_text(_BOOT, encoding="utf-8")
        # This interpreter's stdlib too: version-guarded branches (tomllib on 3.11+) run
        # locally; the static checks already hold the bundle to 3.10's.
        allowed = sorted(STDLIB_310 | set(sys.stdlib_module_names) | set(SERVER_IMPORTS) | {"rps"})
        env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "RMPP_"))}
        env.update(
            MPLBACKEND="Agg",
            RPS_COMPAT_API=api,
            # the server's drive, without the local fix-ups (a stall fails the run)
            RPS_COMPAT_FAITHFUL_INIT="1",
            PYTHONHASHSEED="0",
            RMPP_VERIFY_CONFIG=json.dumps(
                {"path": _sys_path(shim, workdir), "bundle": str(bundle), "allowed": allowed}
            ),
        )
        try:
            proc = subprocess.run(
                [python or sys.executable, "-S", "-B", str(boot)],
                cwd=workdir,
                env=env,
                capture_output=True,
                text=True,
                timeout=timeout_s,
            )
        except subprocess.TimeoutExpired as exc:
            raise BundleError(
                f"verification run did not finish within {timeout_s:.0f} s "
                "(the script must terminate)"
            ) from exc
        files = sorted(p.name for p in workdir.iterdir() if p.name != bundle_name)
        report_ok, seconds, problems = parse_report(proc.stdout, api)
        satisfied = parse_verdict(proc.stdout, workdir)
        reasons = unsatisfied_reasons(workdir) if satisfied is False else []
    if proc.returncode != 0:
        tail = "\n".join(proc.stderr.strip().splitlines()[-25:])
        problems.insert(0, f"the bundle exited with status {proc.returncode}:\n{tail}")
        init = initialization_failure(proc.stderr)
        if init is not None:
            problems.insert(0, init)
    if satisfied is None and require_verdict:
        problems.append(
            "the run printed no 'rmpp mission verdict:' line and saved no JSON "
            "summary with 'satisfied'"
        )
    elif satisfied is False:
        lines = [ln for ln in proc.stdout.splitlines() if "satisf" in ln.lower()]
        problems.append("the mission was not satisfied: " + " | ".join(lines[-5:] + reasons))
    verdict_ok = satisfied is True or (satisfied is None and not require_verdict)
    ok = proc.returncode == 0 and report_ok and verdict_ok
    return VerifyResult(
        ok,
        proc.returncode,
        report_ok,
        satisfied,
        seconds,
        problems,
        proc.stdout,
        proc.stderr,
        files,
    )
