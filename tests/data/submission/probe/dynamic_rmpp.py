"""Probe: a dynamic import of an rmpp module the static graph cannot see."""

import importlib

import rmpp.logic  # noqa: F401  (embedded: the static graph sees this one)

importlib.import_module("rmpp.supervisor")
