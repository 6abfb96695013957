"""Each target's rows of a long table, found through one index (:class:`TargetRows`).

Its own light module: every survey stage looks rows up with it, and the
catalogue module it came from imports astropy, matplotlib and the detection
package, which a stage job must not pay for at start-up.
"""

from __future__ import annotations

import pandas as pd

__all__ = ["TargetRows"]


class TargetRows:
    """Each target's rows of a long table (one ``target`` column), found through one index.

    Filtering the whole table once per target costs targets x rows (hours at
    10^5 targets); this groups the table once (O(rows)), and each lookup then
    costs only that target's rows.  A target without rows gets an empty frame
    with the table's columns (or ``{}`` from :meth:`first`), as a filter would.

    Parameters
    ----------
    frame : pandas.DataFrame
        A long table; may be empty or, if empty, lack the ``target`` column.
    """

    def __init__(self, frame: pd.DataFrame):
        self.frame = frame
        has = len(frame) and "target" in frame
        self._positions = frame.groupby("target", sort=False).indices if has else {}

    def __call__(self, target) -> pd.DataFrame:
        """The rows of ``target``, in table order, with the table's index."""
        positions = self._positions.get(target)
        return self.frame.iloc[positions] if positions is not None else self.frame.iloc[:0]

    def first(self, target) -> dict:
        """The first row of ``target`` as a dict, ``{}`` if it has none (as :func:`phasemod.tables.target_row`)."""
        positions = self._positions.get(target)
        return self.frame.iloc[positions[0]].to_dict() if positions is not None else {}
