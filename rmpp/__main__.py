"""``python -m rmpp``: the command line (:mod:`rmpp.cli`)."""

import sys

from rmpp.cli import console

sys.exit(console())
