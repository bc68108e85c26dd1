"""Bad upload: imports pandas (absent from the server's libraries.txt)."""

import pandas as pd

import rps_compat.robotarium as robotarium

print(pd, robotarium)
