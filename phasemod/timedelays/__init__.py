"""Time delays: segment phases, adaptive segment length, beat removal and the one-star hound."""

from phasemod.timedelays.timedelay import *  # noqa: F401,F403 - split into modules below
