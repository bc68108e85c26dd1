"""What a bundle may import on the Robotarium server (Python 3.10).

The server's third-party libraries are the v2 ``libraries.txt`` (March 2026),
copied here as data (an install has no other copy of it).  Distribution names are
mapped to the top-level import names they provide (``opencv-python`` -> ``cv2``,
``PyYAML`` -> ``yaml``, ...).

The standard library is the one of Python 3.10, not of the interpreter that runs
the packager: :data:`STDLIB_310` is ``sys.stdlib_module_names`` minus the
modules added after 3.10 plus those removed after it.
"""

from __future__ import annotations

import sys
from typing import Literal

#: ``distribution==version`` pins of the server's ``libraries.txt`` (v2, March 2026).
SERVER_REQUIREMENTS: tuple[str, ...] = (
    "certifi==2026.1.4",
    "charset-normalizer==3.4.4",
    "cloudpickle==3.1.2",
    "cmake==4.2.1",
    "contourpy==1.3.2",
    "cuda-bindings==12.9.4",
    "cuda-pathfinder==1.3.3",
    "cvxopt==1.3.2",
    "cycler==0.12.1",
    "exceptiongroup==1.3.1",
    "filelock==3.20.3",
    "fonttools==4.61.1",
    "fsspec==2026.1.0",
    "graphviz==0.21",
    "gtsam-develop==4.3a1.dev202602010443",
    "gym==0.26.2",
    "gym-notices==0.1.0",
    "idna==3.11",
    "importlib_metadata==8.7.1",
    "iniconfig==2.3.0",
    "Jinja2==3.1.6",
    "joblib==1.5.3",
    "kiwisolver==1.4.9",
    "lit==18.1.8",
    "MarkupSafe==3.0.3",
    "matplotlib==3.10.8",
    "mpmath==1.3.0",
    "networkx==3.4.2",
    "numpy==2.2.6",
    "nvidia-cublas-cu11==11.11.3.6",
    "nvidia-cublas-cu12==12.8.4.1",
    "nvidia-cuda-cupti-cu11==11.8.87",
    "nvidia-cuda-cupti-cu12==12.8.90",
    "nvidia-cuda-nvrtc-cu11==11.8.89",
    "nvidia-cuda-nvrtc-cu12==12.8.93",
    "nvidia-cuda-runtime-cu11==11.8.89",
    "nvidia-cuda-runtime-cu12==12.8.90",
    "nvidia-cudnn-cu11==9.10.2.21",
    "nvidia-cudnn-cu12==9.10.2.21",
    "nvidia-cufft-cu11==10.9.0.58",
    "nvidia-cufft-cu12==11.3.3.83",
    "nvidia-cufile-cu12==1.13.1.3",
    "nvidia-curand-cu11==10.3.0.86",
    "nvidia-curand-cu12==10.3.9.90",
    "nvidia-cusolver-cu11==11.4.1.48",
    "nvidia-cusolver-cu12==11.7.3.90",
    "nvidia-cusparse-cu11==11.7.5.86",
    "nvidia-cusparse-cu12==12.5.8.93",
    "nvidia-cusparselt-cu12==0.7.1",
    "nvidia-nccl-cu11==2.21.5",
    "nvidia-nccl-cu12==2.27.5",
    "nvidia-nvjitlink-cu12==12.8.93",
    "nvidia-nvshmem-cu12==3.4.5",
    "nvidia-nvtx-cu11==11.8.86",
    "nvidia-nvtx-cu12==12.8.90",
    "opencv-python==4.13.0.90",
    "packaging==26.0",
    "pendulum==3.1.0",
    "pillow==12.1.0",
    "pluggy==1.6.0",
    "Pygments==2.19.2",
    "pyocclient==0.6",
    "pyparsing==3.3.2",
    "pytest==9.0.2",
    "python-dateutil==2.9.0.post0",
    "pytzdata==2020.1",
    "PyYAML==6.0.3",
    "requests==2.32.5",
    "scikit-learn==1.7.2",
    "scipy==1.15.3",
    "shapely==2.1.2",
    "six==1.17.0",
    "sympy==1.14.0",
    "threadpoolctl==3.6.0",
    "tomli==2.4.0",
    "torch==2.10.0",
    "torchaudio==2.10.0",
    "torchvision==0.25.0",
    "triton==3.6.0",
    "typing_extensions==4.15.0",
    "tzdata==2025.3",
    "urllib3==2.6.3",
    "zipp==3.23.0",
)

#: Distributions whose top-level import name is not the normalised distribution name.
_IMPORT_NAMES: dict[str, tuple[str, ...]] = {
    "charset-normalizer": ("charset_normalizer",),
    "cuda-bindings": ("cuda",),
    "cuda-pathfinder": ("cuda",),
    "fonttools": ("fontTools",),
    "gtsam-develop": ("gtsam", "gtsam_unstable"),
    "gym-notices": ("gym_notices",),
    "jinja2": ("jinja2",),
    "markupsafe": ("markupsafe",),
    "opencv-python": ("cv2",),
    "pillow": ("PIL",),
    "pygments": ("pygments",),
    "pyocclient": ("owncloud",),
    "pytest": ("pytest", "_pytest", "py"),
    "python-dateutil": ("dateutil",),
    "pyyaml": ("yaml", "_yaml"),
    "scikit-learn": ("sklearn",),
    "typing-extensions": ("typing_extensions",),
}


def _normalise(dist: str) -> str:
    return dist.strip().lower().replace("_", "-")


def import_names(distribution: str) -> tuple[str, ...]:
    """Top-level import names provided by ``distribution`` (a PyPI name)."""
    key = _normalise(distribution)
    if key in _IMPORT_NAMES:
        return _IMPORT_NAMES[key]
    if key.startswith("nvidia-"):
        return ("nvidia",)
    return (key.replace("-", "_"),)


#: ``{distribution: version}`` of the server's libraries.
SERVER_DISTRIBUTIONS: dict[str, str] = dict(req.split("==", 1) for req in SERVER_REQUIREMENTS)

#: Top-level import name -> distribution it comes from.
SERVER_IMPORTS: dict[str, str] = {
    name: dist for dist in SERVER_DISTRIBUTIONS for name in import_names(dist)
}

#: Top-level modules of the server's ``rps`` package (supplied by the server).
RPS_PACKAGE = "rps"

# Python 3.10's standard library, built from the running interpreter's list.
_ADDED_AFTER_310 = frozenset({"tomllib", "annotationlib", "compression", "_pyrepl", "_colorize"})
_REMOVED_AFTER_310 = frozenset(
    {
        "asynchat",
        "asyncore",
        "distutils",
        "imp",
        "smtpd",  # removed in 3.12
        "aifc",
        "audioop",
        "cgi",
        "cgitb",
        "chunk",
        "crypt",
        "imghdr",
        "lib2to3",
        "mailcap",
        "msilib",
        "nis",
        "nntplib",
        "ossaudiodev",
        "pipes",
        "sndhdr",
        "spwd",
        "sunau",
        "telnetlib",
        "uu",
        "xdrlib",  # removed in 3.13
    }
)
STDLIB_310: frozenset[str] = frozenset(
    (set(sys.stdlib_module_names) - _ADDED_AFTER_310) | _REMOVED_AFTER_310
)

#: Names added to stdlib modules after 3.10 that ``from module import name`` would miss.
NEWER_STDLIB_NAMES: dict[str, frozenset[str]] = {
    "typing": frozenset(
        {
            "Self",
            "LiteralString",
            "Never",
            "assert_never",
            "assert_type",
            "reveal_type",
            "NotRequired",
            "Required",
            "TypeVarTuple",
            "Unpack",
            "dataclass_transform",
            "clear_overloads",
            "get_overloads",
            "override",
            "TypeAliasType",
            "ReadOnly",
            "TypeIs",
            "get_protocol_members",
            "is_protocol",
            "NoDefault",
        }
    ),
    "enum": frozenset(
        {
            "StrEnum",
            "ReprEnum",
            "EnumCheck",
            "FlagBoundary",
            "verify",
            "member",
            "nonmember",
            "global_enum",
            "property",
            "EnumType",
        }
    ),
    "datetime": frozenset({"UTC"}),
    "asyncio": frozenset({"TaskGroup", "Runner", "timeout", "Timeout", "timeout_at"}),
    "contextlib": frozenset({"chdir"}),
    "hashlib": frozenset({"file_digest"}),
    "operator": frozenset({"call"}),
    "math": frozenset({"cbrt", "exp2", "sumprod", "fma"}),
    "itertools": frozenset({"batched"}),
}

#: MILP/QP solvers the project can use locally but the server does not have.
SOLVER_PACKAGES: frozenset[str] = frozenset({"highspy", "osqp", "cvxpy"})

Origin = Literal["stdlib", "server", "rps", "rmpp", "rps_compat", "missing"]


def module_origin(top: str) -> Origin:
    """Where the top-level module ``top`` comes from on the server.

    ``"rmpp"`` and ``"rps_compat"`` are the project's own packages (embedded or
    rewritten by the packager); ``"missing"`` means the server cannot import it.
    """
    if top == "rmpp":
        return "rmpp"
    if top == "rps_compat":
        return "rps_compat"
    if top == RPS_PACKAGE:
        return "rps"
    if top in STDLIB_310:
        return "stdlib"
    if top in SERVER_IMPORTS:
        return "server"
    return "missing"
