"""Bad upload: typing.Self exists only from Python 3.11."""

from typing import Self

import rps_compat.robotarium as robotarium

print(Self, robotarium)
