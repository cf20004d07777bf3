"""Refill the options tables of the docs from the options dataclasses' fields.

A page holds a table as a block ``<!-- options-table MODULE.CLASS -->`` ... ``<!-- end options-table -->``;
:func:`stressbot_gym.fields.render_options_docs` writes the table of that class's fields between the two
markers.  ``--check`` changes nothing and exits 1 if a page is out of date (tests/test_docs.py runs it).

    python scripts/options_tables.py            # refill docs/*.md
    python scripts/options_tables.py --check    # exit 1 and name the stale pages
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from stressbot_gym.fields import render_options_docs

DOCS = Path(__file__).resolve().parent.parent / "docs"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="change nothing; exit 1 if a page is stale")
    args = parser.parse_args(argv)
    stale = []
    for page in sorted(DOCS.glob("*.md")):
        text = page.read_text(encoding="utf-8")
        new = render_options_docs(text)
        if new != text:
            stale.append(page.name)
            if not args.check:
                page.write_text(new, encoding="utf-8")
    if stale:
        verb = "out of date" if args.check else "refilled"
        print(f"options tables {verb}: {', '.join(stale)} (python scripts/options_tables.py)")
    return 1 if args.check and stale else 0


if __name__ == "__main__":
    sys.exit(main())
