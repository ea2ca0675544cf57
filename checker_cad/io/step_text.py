"""Make a STEP file written by OCCT byte-reproducible (pure text, no CAD import).

OCCT's STEP writer puts the writing time into the header's ``FILE_NAME``, numbers the
``NEXT_ASSEMBLY_USAGE_OCCURRENCE`` ids with a counter that runs on over a process's files, and
writes the colour section (from the first
``MECHANICAL_DESIGN_GEOMETRIC_PRESENTATION_REPRESENTATION`` on) in a hash-map order that
changes from run to run. :func:`canonical_step` fixes all three: the time stamp becomes
:func:`~checker_cad.io.reproducible.iso_timestamp`, the occurrence ids count 1, 2, ... in file
order, and the colour section is renumbered in a canonical order (its presentation records
sorted by their content, each followed by the records it refers to, depth first). The
geometry before the colour section is left byte for byte.
"""

from __future__ import annotations

import re
from typing import Callable

__all__ = ["canonical_step"]

_RECORD = re.compile(r"#(\d+) = (.*?);\n(?=#\d+ = |ENDSEC;)", re.DOTALL)
_REF = re.compile(r"#(\d+)")
_ROOT = "MECHANICAL_DESIGN_GEOMETRIC_PRESENTATION_REPRESENTATION"
_NAUO = re.compile(r"NEXT_ASSEMBLY_USAGE_OCCURRENCE\('\d+'")
_FILE_NAME = re.compile(r"(FILE_NAME\('(?:[^']|'')*',)'[^']*'")


def _renumber_occurrences(text: str) -> str:
    counter = iter(range(1, 1 << 62))
    return _NAUO.sub(lambda m: f"NEXT_ASSEMBLY_USAGE_OCCURRENCE('{next(counter)}'", text)


def canonical_step(text: str, timestamp: str) -> str:
    """The canonical form of an OCCT STEP file's text (see the module docstring).

    Parameters
    ----------
    text : str
        The whole file (``ISO-10303-21;`` ... ``END-ISO-10303-21;``).
    timestamp : str
        The header's time stamp, ``YYYY-MM-DDTHH:MM:SS``.
    """
    text = _FILE_NAME.sub(lambda m: f"{m.group(1)}'{timestamp}'", text, count=1)
    text = _renumber_occurrences(text)
    start = text.find(f" = {_ROOT}(")
    if start < 0:
        return text
    start = text.rfind("\n", 0, start) + 1  # the line of the first presentation record
    end = text.find("ENDSEC;", start)
    section = text[start:end] + "ENDSEC;"  # the lookahead of the last record
    # OCCT wraps long records, so where a line breaks depends on the ids: join the lines
    records = {int(m.group(1)): re.sub(r"\n\s*", "", m.group(2))
               for m in _RECORD.finditer(section)}
    if not records:
        return text
    return text[:start] + _canonical_section(records) + text[end:]


def _canonical_section(records: dict[int, str]) -> str:
    """Renumber and reorder the colour section's records (``{id: body}``)."""
    deep: dict[int, str] = {}

    def key(i: int) -> str:  # the record's content with its in-section references expanded
        if i not in deep:
            deep[i] = ""  # guards a (malformed) cycle
            deep[i] = _REF.sub(lambda m: "{" + key(int(m.group(1))) + "}"
                               if int(m.group(1)) in records else m.group(0), records[i])
        return deep[i]

    def sorted_refs(body: str) -> str:  # the root's list of styled items, in content order
        def fix(m: re.Match[str]) -> str:
            refs = _REF.findall(m.group(0))
            if len(refs) < 2 or not all(int(r) in records for r in refs):
                return m.group(0)
            return "(" + ",".join("#" + r for r in sorted(refs, key=lambda r: key(int(r)))) + ")"
        return re.sub(r"\((?:\s*#\d+\s*,?)+\)", fix, body)

    roots = [i for i, body in records.items() if body.startswith(_ROOT)]
    for i in roots:
        records[i] = sorted_refs(records[i])
        deep.pop(i, None)
    order: list[int] = []
    seen: set[int] = set()

    def visit(i: int) -> None:
        stack = [i]
        while stack:
            j = stack.pop()
            if j in seen:
                continue
            seen.add(j)
            order.append(j)
            kids = [int(r) for r in _REF.findall(records[j]) if int(r) in records]
            stack.extend(reversed(kids))

    for i in sorted(roots, key=key) + sorted(records, key=key):
        visit(i)
    first = min(records)
    new = {old: first + k for k, old in enumerate(order)}
    sub: Callable[[re.Match[str]], str] = (
        lambda m: f"#{new[int(m.group(1))]}" if int(m.group(1)) in new else m.group(0))
    return "".join(f"#{new[i]} = {_REF.sub(sub, records[i])};\n" for i in order)
