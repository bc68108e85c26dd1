"""Bad upload: imports highspy, which the Robotarium server does not have."""

import highspy

import rps_compat.robotarium as robotarium

print(highspy, robotarium)
