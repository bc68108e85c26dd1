"""The Robotarium upload packager: one self-contained file per experiment.

``python -m submission experiments/<name>/experiment.py`` (or ``rmpp bundle``)
writes ``main.py`` and ``manifest.json``; see ``docs/submission.md``.
"""

from submission.packager import PackageResult, package

__all__ = ["PackageResult", "package"]
