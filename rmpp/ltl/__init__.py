"""LTL missions: parser, Buchi translation, stage search, trace checker, stage loop."""

from rmpp.ltl.ast import LTL
from rmpp.ltl.automaton import BuchiAutomaton
from rmpp.ltl.parser import parse_ltl
from rmpp.ltl.translate import translate

__all__ = ["LTL", "BuchiAutomaton", "parse_ltl", "translate"]
