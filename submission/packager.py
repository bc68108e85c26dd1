"""Turn an experiment script and its scenario into one Robotarium upload file.

:func:`package` runs every check, assembles the bundle, verifies it in a clean
subprocess (unless told not to), and only then writes ``main.py`` and
``manifest.json`` into the output directory: a failing experiment leaves no
half-made bundle behind.
"""

from __future__ import annotations

import hashlib
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from rmpp.errors import BundleError, ScenarioError
from submission import checks
from submission.bundle import BundleText, assemble, hoist_future_imports, sha256_text
from submission.imports import (
    build_graph,
    check_libraries,
    default_root,
    parse_file,
    server_libraries,
)
from submission.manifest import Manifest
from submission.rewrite import Api, rewrite_experiment, rewrite_rps_compat
from submission.verify import DEFAULT_INIT_DRAWS, VerifyResult, records_verdict, verify_bundle

DEFAULT_BUNDLE_NAME = "main.py"


class BundleWarning(UserWarning):
    """Something the uploader should know (e.g. the run exceeds the 15-minute slot)."""


@dataclass
class PackageResult:
    """A built bundle.

    Attributes
    ----------
    text:
        The bundle file's content.
    manifest:
        Its manifest.
    bundle_path, manifest_path:
        Where they were written (None when ``out_dir`` was None).
    verification:
        The verification run's result (None with ``verify=False``).
    spans:
        ``[(first line, last line, original file)]`` inside the bundle.
    """

    text: str
    manifest: Manifest
    bundle_path: Path | None = None
    manifest_path: Path | None = None
    verification: VerifyResult | None = None
    spans: list[tuple[int, int, str]] = field(default_factory=list)


def _display(path: Path) -> str:
    try:
        return path.resolve().relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return path.as_posix()


def _load_scenario(path: Path, notes: list[str]) -> tuple[dict, int]:
    """The scenario as embeddable data, with the MILP backend forced to scipy."""
    from rmpp.scenario import load_scenario, scenario_from_dict, scenario_to_dict

    try:
        scenario = load_scenario(path)
    except ScenarioError as exc:
        raise BundleError(f"cannot embed the scenario: {exc}") from exc
    data = scenario_to_dict(scenario)
    planner = data.setdefault("planner", {})
    if planner.get("backend", "auto") != "scipy":
        if planner.get("backend") == "highs":
            notes.append(
                f"{path.name}: planner.backend 'highs' replaced by 'scipy' (the "
                "server has no highspy)"
            )
        planner["backend"] = "scipy"
    try:  # what the bundle will load must load
        scenario_from_dict(data, source=path.name)
    except ScenarioError as exc:  # pragma: no cover - a scenario_to_dict defect
        raise BundleError(
            f"{path}: the embedded form of the scenario does not load: {exc}"
        ) from exc
    return data, scenario.n_robots


def package(
    experiment: str | Path,
    *,
    scenario: str | Path | None = None,
    api: Api = "v2",
    out_dir: str | Path | None = None,
    bundle_name: str = DEFAULT_BUNDLE_NAME,
    verify: bool = True,
    require_verdict: bool | None = None,
    root: Path | None = None,
    timeout_s: float = 1800.0,
    init_draws: int = DEFAULT_INIT_DRAWS,
) -> PackageResult:
    """Build (and by default verify and write) the upload bundle of ``experiment``.

    Parameters
    ----------
    experiment:
        The experiment script (written as a Robotarium submission that imports
        ``rps_compat.*`` and ``rmpp.*``).
    scenario:
        The scenario file to embed; default ``scenario.toml`` next to the
        experiment when it exists.
    api:
        ``"v2"`` (the server's current generation) or ``"v1"``.
    out_dir:
        Where to write ``bundle_name`` and ``manifest.json``; None writes nothing.
    verify:
        Run the bundle locally (:func:`submission.verify.verify_bundle`) and
        refuse to write it unless the run is clean and the mission satisfied.
    require_verdict:
        Whether verification needs a satisfied mission verdict.  Default (None):
        when the script is a mission, i.e. it calls ``run_mission`` or prints
        ``rmpp mission verdict:`` itself; tracking runs (thesis 5.4/5.5) have no
        mission and need only a clean exit and a clean end-of-script report.
    root:
        Directory holding the ``rmpp`` package to embed from (default: this install).
    timeout_s:
        Wall-clock limit of the verification run, seconds.
    init_draws:
        v2: extra charger draws of the initialization drive the verification
        runs (:func:`submission.verify.verify_bundle`); a stall in any refuses.

    Raises
    ------
    BundleError
        When any check fails; the message names the file, line and what to change.
    """
    if api not in ("v1", "v2"):
        raise BundleError(f"api must be 'v1' or 'v2', got {api!r}")
    exp_path = Path(experiment)
    if not exp_path.is_file():
        raise BundleError(f"experiment script not found: {exp_path}")
    display = _display(exp_path)
    source = exp_path.read_text(encoding="utf-8")
    tree = parse_file(source, display)
    checks.check_python_310(tree, display)

    if scenario is None and (exp_path.parent / "scenario.toml").is_file():
        scenario = exp_path.parent / "scenario.toml"
    scen_path = Path(scenario) if scenario is not None else None
    scen_data = scen_sha = None
    scen_name: str | None = None  # the scenario file's name, when there is one
    n_robots: int | None = None
    notes: list[str] = []
    if scen_path is not None:
        scen_name = scen_path.name
        if not scen_path.is_file():
            raise BundleError(f"scenario file not found: {scen_path}")
        scen_sha = hashlib.sha256(scen_path.read_bytes()).hexdigest()
        scen_data, n_robots = _load_scenario(scen_path, notes)
        checks.check_robots(n_robots, _display(scen_path))
    embedded = {scen_name} if scen_name is not None else set()

    root = default_root() if root is None else Path(root)
    graph = build_graph(tree, root=root, script_name=display)
    notes += check_libraries(graph, script_name=display)
    checks.check_file_reads(tree, display, embedded)
    checks.check_backend(tree, display)
    checks.check_data_files(tree, display)

    module_sources: dict[str, str] = {}
    for name, mod in graph.modules.items():
        mtree = graph.trees[name]
        checks.check_python_310(mtree, mod.relpath)
        checks.check_file_reads(mtree, mod.relpath, embedded, module_level_only=True)
        module_sources[name] = rewrite_rps_compat(mod.source, mtree, api=api, display=mod.relpath)

    code = rewrite_experiment(source, tree, api=api, display=display)
    code, futures = hoist_future_imports(code, tree)
    register = scen_data is not None and "rmpp.scenario" in graph.modules
    if scen_data is not None and not register:
        notes.append(
            f"the experiment does not import rmpp.scenario; {scen_name} is "
            "used for the robot count only"
        )
    built: BundleText = assemble(
        experiment_display=display,
        experiment_code=code,
        futures=futures,
        modules=list(graph.modules.values()),
        module_sources=module_sources,
        api=api,
        scenario_name=scen_name if register else None,
        scenario_data=scen_data if register else None,
        scenario_sha=scen_sha,
        header_notes=notes,
        libraries=server_libraries(graph),
    )
    # The assembled file must itself be valid 3.10 (catches packager mistakes too).
    final_tree = parse_file(built.text, bundle_name)
    checks.check_python_310(final_tree, bundle_name)

    result: VerifyResult | None = None
    estimate: float | None = None
    if verify:
        if require_verdict is None:
            require_verdict = records_verdict(tree, source)
        result = verify_bundle(
            built.text,
            api=api,
            bundle_name=bundle_name,
            timeout_s=timeout_s,
            require_verdict=require_verdict,
            init_draws=init_draws,
        )
        if not result.ok:
            raise BundleError(
                f"verification run of {display} failed:\n  - " + "\n  - ".join(result.problems)
            )
        estimate = result.estimated_s
        for note in result.warnings:  # e.g. the actuator-limit warning: built anyway
            notes.append(note)
            warnings.warn(note, BundleWarning, stacklevel=2)
        warn = checks.duration_note(estimate)
        if warn:
            notes.append(warn)
            warnings.warn(warn, BundleWarning, stacklevel=2)

    manifest = Manifest(
        experiment=display,
        scenario=_display(scen_path) if scen_path else None,
        scenario_sha256=scen_sha,
        api=api,
        robots=n_robots,
        estimated_duration_s=estimate,
        bundle=bundle_name,
        bundle_sha256=sha256_text(built.text),
        rmpp_modules=list(graph.modules),
        server_libraries=server_libraries(graph),
        data_files=result.data_files if result else [],
        verified=result.ok if result else None,
        notes=notes,
    )
    out = PackageResult(built.text, manifest, verification=result, spans=built.spans)
    if out_dir is not None:
        out_path = Path(out_dir)
        out_path.mkdir(parents=True, exist_ok=True)
        out.bundle_path = out_path / bundle_name
        # newline="" keeps "\n": the sha256 in the manifest is of these exact bytes.
        with open(out.bundle_path, "w", encoding="utf-8", newline="") as fh:
            fh.write(built.text)
        out.manifest_path = manifest.write(out_path)
    return out
