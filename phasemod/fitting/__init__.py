"""Orbit fitting: likelihood, sampler, starting orbits, the fitting engine and PB2 (Sect 2.2.2, 2.3, 4)."""

from phasemod.fitting.fit import *  # noqa: F401,F403
