"""The Snakefiles are formatted (snakefmt) and lint-clean but for the one explained lint."""

import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent


def test_snakefiles_are_formatted():
    proc = subprocess.run(
        [str(BIN / "snakefmt"), "--check", "Snakefile", "rules"], cwd=REPO, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_lint_reports_only_the_documented_conda_lint():
    proc = subprocess.run([str(BIN / "snakemake"), "--lint"], cwd=REPO, capture_output=True, text=True, timeout=120)
    out = proc.stdout + proc.stderr
    # snakemake --lint exits 1 when it lists lints and also when it crashes: tell the two apart.
    assert proc.returncode in (0, 1), out
    assert "Traceback" not in out and "Error" not in out, out
    lints = set(re.findall(r"^\s+\* (.+?):?$", out, flags=re.M))
    linted_rules = set(re.findall(r"^Lints for rule (\w+)", out, flags=re.M))
    if proc.returncode == 1:
        # the one documented lint, reported for every job rule of the workflow (so lint read them all)
        rules = set(re.findall(r"^rule (\w+):", "".join(p.read_text() for p in [REPO / "Snakefile", *sorted((REPO / "rules").glob("*.smk"))]), flags=re.M))
        assert linted_rules == rules - {"all"}, (linted_rules, rules)  # `all` runs nothing
    # README "Workflow lint": one Python environment (this package) serves every rule.
    assert lints <= {"Specify a conda environment or container for each rule."}, lints
