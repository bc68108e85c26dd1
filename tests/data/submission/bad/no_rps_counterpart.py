"""Bad upload: rps_compat.api is part of the simulator, not of the server's rps."""

import rps_compat.robotarium as robotarium
from rps_compat.api import set_generation

set_generation("v1")
r = robotarium.Robotarium(1, False, False)
