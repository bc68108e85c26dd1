"""Probe: an error raised inside an embedded rmpp module.

The traceback in the log must name the bundle line and map it back to the
original file and line.
"""

from rmpp.arena import Arena


def make_arena():
    return Arena(0, 3)  # width 0 is invalid: Arena raises ValueError


make_arena()
