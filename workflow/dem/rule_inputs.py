"""Inputs of a rule that cannot be read: one message naming the file and the rule that writes it.

A rule's inputs are outputs of earlier rules.  When one is truncated or corrupt (a disk that
filled, a copy cut short, a file edited by hand), the reader raises :class:`RuleInputError`
with the file, what is wrong with it, and the rule to rerun; :func:`dem.provenance.logging_to`,
which wraps every rule script, prints that one line instead of a traceback and ends the job
with exit status 1, so Snakemake reports the failed job with that line beside it.

The writing rule is found in the workflow's own rule files (``workflow/rules/*.smk``): the
first rule or ``use rule`` whose output pattern matches the path, wildcards matching one path
component.  A path no pattern matches is reported with Snakemake's generic advice.
"""
from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path

RULES_DIR = Path(__file__).resolve().parents[1] / "rules"

class RuleInputError(RuntimeError):
    """An input file of a rule cannot be read; the message names the file and its writer."""


_FIELD = re.compile(r"\{\{[^{}]+\}\}|\{[^{}]+\}")


def _expand(text: str, variables: dict, depth: int = 0) -> str:
    """An output f-string as a regex: a path variable (RESULTS, HOMOG, ...) by its own pattern,
    a {{wildcard}} or any other field by one path component."""
    out, pos = "", 0
    for m in _FIELD.finditer(text):
        out += re.escape(text[pos:m.start()])
        name = m.group(0).strip("{}")
        if m.group(0).startswith("{{") or name not in variables or depth > 5:
            out += r"[^/]+"
        else:
            out += _expand(variables[name], variables, depth + 1)
        pos = m.end()
    return out + re.escape(text[pos:])


@lru_cache(maxsize=1)
def output_patterns() -> tuple[tuple[str, re.Pattern], ...]:
    """(rule name, compiled output pattern) for every output of every rule in workflow/rules."""
    sources = [smk.read_text() for smk in sorted(RULES_DIR.glob("*.smk"))]
    variables = {}
    for text in sources:
        variables.update(re.findall(r'^\s*([A-Z_]+)\s*=\s*f"([^"]+)"', text, re.M))
    found = []
    for text in sources:
        rule, in_output = None, False
        for line in text.splitlines():
            head = re.match(r"\s*(?:local)?rule (\w+)\s*:", line) or re.match(r"\s*use rule \w+ as (\w+)", line)
            if head:
                rule, in_output = head.group(1), False
                continue
            section = re.match(r"\s*(\w+)\s*:\s*$", line)
            if section:
                in_output = section.group(1) == "output"
                continue
            if rule and in_output:
                for pattern in re.findall(r'f"([^"]+)"', line):
                    found.append((rule, re.compile(r"(?:^|/)" + _expand(pattern, variables) + "$")))
    return tuple(found)


def writer_of(path) -> str | None:
    """Name of the rule whose output pattern matches ``path``, or None."""
    text = str(path)
    for rule, pattern in output_patterns():
        if pattern.search(text):
            return rule
    return None


def rule_input_error(path, problem: str) -> RuleInputError:
    """The error for an unreadable rule input ``path``: what is wrong, and what to rerun."""
    rule = writer_of(path)
    advice = (f"it is written by rule '{rule}': rerun it with `snakemake --cores 1 --force {path}`, then the workflow"
              if rule else f"rerun the rule that writes it: `snakemake --cores 1 --force {path}`")
    return RuleInputError(f"{path}: {problem}; {advice}")
