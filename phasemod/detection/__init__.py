"""Detection: the time-delay search, classification, limits, completeness and injections (Sect 3.1)."""

from phasemod.detection.detect import *  # noqa: F401,F403
