"""``python -m submission EXPERIMENT.py [--scenario FILE] [--api v2|v1] [-o DIR]``."""

import sys

from submission.cli import main

sys.exit(main())
