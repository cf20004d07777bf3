"""The documentation site (docs/): it builds without a warning, and its pages keep up with the code.

The build is what ``bash scripts/docs.sh`` runs (``sphinx-build -W --keep-going``), with Sphinx's
``dummy`` builder: every page is read and resolved (toctrees, cross-references, images, every
``automodule`` and so every docstring), and no HTML is written. The other tests are fast checks of what
a build cannot see: every module is in the API reference, the gallery's GIFs are small and each comes
from ``scripts/gallery.sh``, and the README stays an overview whose links resolve.
"""

from __future__ import annotations

import os
import pkgutil
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
README = ROOT / "README.md"
GALLERY_BYTES = 300 * 1024


@pytest.mark.slow
def test_the_docs_build_without_a_warning(tmp_path):
    import myst_parser  # noqa: F401  (the dev extra brings it: a missing one is a failure, not a skip)

    # In a process of its own: autodoc_preserve_defaults rewrites the __defaults__ of every function it
    # documents (to their source text), which would change the defaults of later tests in this worker.
    out, doctrees = str(tmp_path / "out"), str(tmp_path / "doctrees")
    cmd = [sys.executable, "-m", "sphinx", "-b", "dummy", "-E", "-q", "--keep-going", "-d", doctrees]
    cmd += [str(DOCS), out]
    proc = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stderr.strip() == "", "the docs build warned:\n" + proc.stderr


def _documented_modules() -> set[str]:
    text = "\n".join(p.read_text(encoding="utf-8") for p in (DOCS / "api").glob("*.md"))
    return set(re.findall(r"^\.\. automodule:: (\S+)$", text, flags=re.M))


def _public_modules(package: str) -> set[str]:
    root = ROOT.joinpath(*package.split("."))
    names = {package}
    for info in pkgutil.walk_packages([str(root)], prefix=f"{package}."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            names.add(info.name)
    return names


def test_every_public_module_is_in_the_api_reference():
    documented = _documented_modules()
    # The checkout's agents/ is an alias of stressbot_gym.agents, which is documented under its own name.
    missing = _public_modules("stressbot_gym") - documented
    assert not missing, f"add these modules to docs/api/: {sorted(missing)}"


@pytest.mark.parametrize(
    "script",
    [
        "api_pages.py",  # the module sections of docs/api/, from the package tree
        "options_tables.py",  # each <!-- options-table MODULE.CLASS --> block, from the class's fields
    ],
)
def test_the_generated_docs_are_current(script):
    proc = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / script), "--check"], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_every_benchmark_command_in_the_docs_names_a_script():
    scripts = {p.stem for p in (ROOT / "benchmarks").glob("*.py")}
    pages = [README, *DOCS.glob("*.md")]
    for page in pages:
        text = page.read_text(encoding="utf-8")
        named = set(re.findall(r"python -m benchmarks\.(\w+)", text)) - {"NAME"}
        assert named <= scripts, f"{page.name} runs {sorted(named - scripts)}, not in benchmarks/"
        assert not re.search(r"python benchmarks/\w+\.py", text), f"{page.name}: run python -m benchmarks.X"


def test_the_gallery_gifs_are_small_and_each_comes_from_gallery_sh():
    page = (DOCS / "gallery.md").read_text(encoding="utf-8")
    script = (ROOT / "scripts" / "gallery.sh").read_text(encoding="utf-8")
    shown = re.findall(r"\]\(_static/gallery/([\w-]+)\.gif\)", page)
    made = re.findall(r"^render (\S+) ", script, flags=re.M)
    assert shown and sorted(shown) == sorted(made)
    for name in made:
        gif = DOCS / "_static" / "gallery" / f"{name}.gif"
        assert gif.stat().st_size < GALLERY_BYTES, f"{gif.name}: {gif.stat().st_size} bytes"
        # the page shows the command that made it: the same env, seed and policies as the script's line
        env, seed, *policies = re.search(rf"^render {name} (.+)$", script, flags=re.M).group(1).split()
        command = f"--env {env} --seed {seed} --episodes 1 --policies {' '.join(policies)}"
        assert command in page.replace("\\\n   ", ""), f"docs/gallery.md lacks the command of {name}"


def test_the_readme_is_an_overview_whose_links_resolve():
    text = README.read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 200
    for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text):
        if "://" not in target:
            assert (ROOT / target).exists(), f"README links to a missing {target}"
