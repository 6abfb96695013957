"""No config value or path reaches a shell unquoted, in any rule (issue 20, item 2).

The attack: ``validation.figures`` set to ``x$(touch pwned)`` ran the command, and a results folder
with a space broke the rule. ``tests/e2e/test_workflow.py`` runs that attack on the one rule with a
``shell:``; this test reads every rule file, so a new ``shell:`` rule with an unquoted ``{...}`` fails
here before it is ever run.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
RULE_FILES = sorted((ROOT / "rules").glob("*.smk")) + [ROOT / "Snakefile"]
PLACEHOLDER = re.compile(r"(?<!\{)\{([^{}]+)\}(?!\})")


def shell_commands(text: str) -> list[str]:
    """The command strings of every ``shell:`` directive of a Snakemake file (adjacent literals joined)."""
    commands = []
    lines = text.splitlines()
    for k, line in enumerate(lines):
        if line.strip() != "shell:" and not line.strip().startswith("shell:"):
            continue
        indent = len(line) - len(line.lstrip())
        body = [line.strip()[len("shell:"):]]
        for nxt in lines[k + 1:]:
            if nxt.strip() and len(nxt) - len(nxt.lstrip()) <= indent:
                break
            body.append(nxt)
        code = "\n".join(b for b in body if not b.strip().startswith("#"))
        commands.append(ast.literal_eval("(" + code.strip() + ")"))
    return commands


def unquoted(command: str) -> list[str]:
    """Placeholders of a shell command without Snakemake's ``:q`` quoting."""
    return [p for p in PLACEHOLDER.findall(command) if not p.endswith(":q")]


def test_the_checker_finds_an_unquoted_value():
    rule = 'rule x:\n    shell:\n        # note\n        "cmd {input:q} --figures {params.figures}"\n        " > {log:q}"\n'
    assert shell_commands(rule) == ["cmd {input:q} --figures {params.figures} > {log:q}"]
    assert unquoted(shell_commands(rule)[0]) == ["params.figures"]
    assert unquoted("awk '{{print $1}}' {input:q}") == []  # escaped braces are the shell's own


@pytest.mark.parametrize("path", RULE_FILES, ids=lambda p: p.name)
def test_every_shell_value_is_quoted(path):
    for command in shell_commands(path.read_text()):
        assert not unquoted(command), f"{path.name}: unquoted {unquoted(command)} in {command!r}"


def test_the_rules_have_the_one_shell_rule_we_know_of():
    # if this count changes, the new shell: rules are checked above; this only proves the reader sees them
    found = {p.name: len(shell_commands(p.read_text())) for p in RULE_FILES}
    assert found.get("validation.smk", 0) >= 1
