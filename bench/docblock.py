"""Write a generated block into a Markdown doc between `<!-- BEGIN name -->` / `<!-- END name -->`.

The bench scripts use it with --write-docs, so the numbers in docs/ are exactly what a rerun
of the script prints.
"""

from __future__ import annotations

from pathlib import Path
import re


def replace_block(doc: Path, name: str, text: str) -> None:
    """Replace (or append) the block ``name`` of ``doc`` with ``text``."""
    begin, end = f'<!-- BEGIN {name} -->', f'<!-- END {name} -->'
    body = f'{begin}\n{text.strip()}\n{end}'
    old = doc.read_text() if doc.exists() else ''
    pattern = re.compile(re.escape(begin) + '.*?' + re.escape(end), re.S)
    new = pattern.sub(lambda _m: body, old) if pattern.search(old) else (
        old.rstrip() + '\n\n' + body + '\n')
    doc.write_text(new)
