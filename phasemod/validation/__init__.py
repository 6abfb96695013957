"""Validation: scoring catalogues against simulated truth (hare and hounds), and the report."""

from phasemod.validation.report import *  # noqa: F401,F403
from phasemod.validation.scoring import *  # noqa: F401,F403
