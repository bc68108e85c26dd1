"""Bad upload: ``except*`` is Python 3.11 syntax; the server runs 3.10."""

import rps_compat.robotarium as robotarium

try:
    r = robotarium.Robotarium(number_of_robots=1)
except* ValueError:
    pass
