"""Shared fixtures: the real Kepler data shipped in data/examples (see its README for provenance)."""

from pathlib import Path

import numpy as np

EXAMPLES = Path(__file__).resolve().parents[1] / "data" / "examples"


def example_file(name: str) -> Path:
    """Path of a file in data/examples (shipped with the repository: a missing one is an error, not a skip)."""
    path = EXAMPLES / name
    if not path.exists():
        raise FileNotFoundError(f"example data missing from the repository: {path}")
    return path


def load_magnitude_lightcurve(name: str):
    """Time (BJD - 2400000) and flux [mmag] of a two-column magnitude file (plain or compressed).

    Deliberately minimal and independent of phasemod.io, so the stage tests
    below do not depend on the reader's own conversions.
    """
    data = np.loadtxt(example_file(name))
    return data[:, 0], -1e3 * (data[:, 1] - np.median(data[:, 1]))


def published_modes(name: str) -> np.ndarray:
    """Rows of (frequency, error, amplitude, error, phase, error) from a metadata CSV."""
    text = [line for line in example_file(name).read_text().splitlines()[1:] if line.strip()]
    values = np.array([float(v) for v in ",".join(text).split(",") if v.strip()])
    return values.reshape(-1, 6)
