"""Outputs on shared storage are readable by the survey's group, as the umask says (issue 20, "what the
maintainers of a survey archive would demand").

The accident: every table was written to a ``tempfile.mkstemp`` file (mode 0600) and renamed into
place, so the catalogues, batch tables and simulated FITS files of a survey run on a group project
space could be read by their owner only, whatever the umask.
"""

from __future__ import annotations

import os
import stat

import numpy as np
import pandas as pd
import pytest

from phasemod.io.canonical import make_lightcurve
from phasemod.provenance import provenance
from phasemod.simulate.writers import write_kepler_fits
from phasemod.survey import catalogue
from phasemod.tables import current_umask, read_table, write_table


@pytest.fixture(params=[0o002, 0o022, 0o077], ids=["group-writable", "usual", "private"])
def umask(request):
    old = os.umask(request.param)
    try:
        yield request.param
    finally:
        os.umask(old)


def _mode(path):
    return stat.S_IMODE(os.stat(path).st_mode)


def test_the_umask_is_read_as_set(umask):
    assert current_umask() == umask


def test_tables_and_catalogues_get_the_permissions_of_any_new_file(tmp_path, umask):
    expected = 0o666 & ~umask
    (tmp_path / "plain").write_text("x")
    assert _mode(tmp_path / "plain") == expected  # what open() gives: the reference
    path = write_table(pd.DataFrame({"a": [1.0, 2.0]}), tmp_path / "batch" / "status.parquet")
    assert _mode(path) == expected, oct(_mode(path))
    assert len(read_table(path)) == 2
    status = pd.DataFrame({"target": ["t0"], "status": "failed", "stage": "ingest", "reason": "x", "seconds": 0.0})
    empty = pd.DataFrame({"target": pd.Series(dtype=str)})
    names = ["frequencies", "timedelays", "info", "detections", "limits", "completeness", "candidates", "injections"]
    tables = catalogue.gather({"status": [status], **{n: [empty] for n in names}})
    paths = {name: tmp_path / "catalogue" / f"{name}.parquet" for name in tables}
    catalogue.write_catalogues(tables, paths, provenance(stage="catalogue"), figure=tmp_path / "figures" / "s.png")
    assert {p.name: _mode(p) for p in paths.values()} == {p.name: expected for p in paths.values()}
    assert _mode(tmp_path / "figures" / "s.png") == expected


def test_simulated_fits_files_get_the_permissions_of_any_new_file(tmp_path, umask):
    t = 54833.0 + 260.0 + 0.0204 * np.arange(500)
    lc = make_lightcurve(t, np.cos(2 * np.pi * 15 * t), np.full(t.size, 0.1), np.full(t.size, 3))
    [path] = write_kepler_fits(lc, tmp_path / "fits", 7)
    assert _mode(path) == 0o666 & ~umask, oct(_mode(path))
