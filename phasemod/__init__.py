"""phasemod: binaries from the phase modulation of pulsating stars.

A survey pipeline after Murphy, Shibahashi & Bedding (2016, MNRAS 461, 4215).
The science lives in this package; the Snakemake workflow around it only
moves files between its stages.
"""

__version__ = "0.1.0"

__all__ = ["__version__", "analyse", "StarAnalysis"]


def __getattr__(name):
    # `import phasemod` stays light (every workflow job imports it); the one-star API
    # (phasemod.analysis) loads the whole pipeline on first use only.
    if name in ("analyse", "StarAnalysis"):
        from phasemod import analysis

        return getattr(analysis, name)
    raise AttributeError(f"module 'phasemod' has no attribute {name!r}")
