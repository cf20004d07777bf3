"""Write docs/api/: one page per sub-package of stressbot_gym, one section per public module.

Each page keeps its hand-written head (the title and any text before the first ``## `` section); the
module sections below it are generated from the package tree, so a new or moved module is in the API
reference as soon as this runs.  ``--check`` changes nothing and exits 1 if a page is out of date
(tests/test_docs.py runs it).

    python scripts/api_pages.py            # rewrite docs/api/*.md
    python scripts/api_pages.py --check    # exit 1 and name the stale pages
"""

from __future__ import annotations

import argparse
import ast
import pkgutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "stressbot_gym"
API = ROOT / "docs" / "api"


def _public(name: str) -> bool:
    return not any(part.startswith("_") for part in name.split("."))


def _summary(init: Path) -> str:
    doc = ast.get_docstring(ast.parse(init.read_text(encoding="utf-8"))) or ""
    first = doc.strip().splitlines()[0] if doc.strip() else ""
    return first.rstrip(".").split(":")[0].strip().lower() or "package"


def _section(module: str) -> str:
    return f"## `{module}`\n\n```{{eval-rst}}\n.. automodule:: {module}\n```\n"


def pages() -> dict[Path, str]:
    """Every API page's text: ``stressbot_gym.md`` (top-level modules) and one page per sub-package."""
    top = sorted(
        f"stressbot_gym.{m.name}"
        for m in pkgutil.iter_modules([str(PKG)])
        if not m.ispkg and _public(m.name) and m.name != "__main__"
    )
    subs = sorted(m.name for m in pkgutil.iter_modules([str(PKG)]) if m.ispkg and _public(m.name))
    plan: dict[Path, tuple[str, list[str], str]] = {
        API / "stressbot_gym.md": ("stressbot_gym", top, "the package and its top-level modules")
    }
    for sub in subs:
        folder = PKG / sub
        if not (folder / "__init__.py").exists():
            continue  # data folders (models, hyperparams)
        modules = sorted(
            f"stressbot_gym.{sub}.{m.name}"
            for m in pkgutil.walk_packages([str(folder)], prefix="")
            if _public(m.name) and m.name != "__main__"
        )
        plan[API / f"{sub}.md"] = (f"stressbot_gym.{sub}", modules, _summary(folder / "__init__.py"))
    out: dict[Path, str] = {}
    for path, (package, modules, summary) in plan.items():
        old = path.read_text(encoding="utf-8") if path.exists() else ""
        head = old.split("\n## ", 1)[0].rstrip("\n") if old else ""
        if not head:
            head = f"# `{package}`: {summary}\n\n```{{eval-rst}}\n.. automodule:: {package}\n```"
        out[path] = head + "\n\n" + "\n".join(_section(m) for m in modules)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="change nothing; exit 1 if a page is stale")
    args = parser.parse_args(argv)
    stale = []
    wanted = pages()
    for path, text in wanted.items():
        if not path.exists() or path.read_text(encoding="utf-8") != text:
            stale.append(path.name)
            if not args.check:
                path.write_text(text, encoding="utf-8")
    extra = sorted(p.name for p in API.glob("*.md") if p.name != "index.md" and p not in wanted)
    if args.check and (stale or extra):
        print(f"docs/api is out of date ({', '.join(stale + extra)}): run python scripts/api_pages.py")
        return 1
    for name in extra:
        (API / name).unlink()
    if not args.check and (stale or extra):
        print(f"wrote {', '.join(stale) or 'nothing'}; removed {', '.join(extra) or 'nothing'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
