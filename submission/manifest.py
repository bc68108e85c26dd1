"""The manifest written next to a bundle (``manifest.json``).

It records what the upload form asks for (robots, estimated duration) and what
makes the bundle reproducible and checkable: the source experiment, the
scenario's and the bundle's sha256, the API generation and the embedded modules.
"""

from __future__ import annotations

import datetime as _dt
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

MANIFEST_NAME = "manifest.json"


@dataclass
class Manifest:
    """Facts about one bundle.

    Attributes
    ----------
    experiment:
        The source experiment script (as given on the command line).
    scenario, scenario_sha256:
        The embedded scenario file and the sha256 of its bytes (None without one).
    api:
        ``"v1"`` or ``"v2"``.
    robots:
        Number of robots (the upload form's field).
    estimated_duration_s:
        Seconds from the verification run's end-of-script report (iterations x
        0.033 s; v2 includes the initialization drive); None with ``--no-verify``.
    bundle, bundle_sha256:
        The bundle file's name and the sha256 of its bytes.
    rmpp_modules:
        The embedded ``rmpp`` modules, in bundle order.
    server_libraries:
        Third-party top-level modules the bundle imports (all in the server's list).
    data_files:
        Files the verification run wrote to its working directory (what the
        Robotarium returns as Data Files).
    verified:
        Whether the local verification run passed (None: not run).
    notes:
        Tolerated imports, warnings (e.g. beyond the 15-minute slot).
    created:
        UTC time of creation, ISO 8601.
    """

    experiment: str
    scenario: str | None
    scenario_sha256: str | None
    api: str
    robots: int | None
    estimated_duration_s: float | None
    bundle: str
    bundle_sha256: str
    rmpp_modules: list[str]
    server_libraries: list[str] = field(default_factory=list)
    data_files: list[str] = field(default_factory=list)
    verified: bool | None = None
    notes: list[str] = field(default_factory=list)
    created: str = field(
        default_factory=lambda: _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    )

    def write(self, directory: Path) -> Path:
        path = Path(directory) / MANIFEST_NAME
        path.write_text(json.dumps(asdict(self), indent=2) + "\n", encoding="utf-8")
        return path

    @classmethod
    def read(cls, path: Path) -> Manifest:
        return cls(**json.loads(Path(path).read_text(encoding="utf-8")))
