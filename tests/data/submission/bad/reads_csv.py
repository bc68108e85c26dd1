"""Bad upload: reads data.csv at run time, a file the bundle does not carry."""

import numpy as np

import rps_compat.robotarium as robotarium

with open("data.csv") as fh:
    targets = np.array([line.split(",") for line in fh], dtype=float)
r = robotarium.Robotarium(number_of_robots=len(targets))
