"""docs/architecture.md's diagram names every package of workshop_sim at its layer.

The layers themselves are :data:`LAYERS` of ``tests/test_layers.py``; this test keeps the
page that explains them to users in step: the same packages, each on the line of its layer,
and every coordination policy's subpackage named under ``policies/``.
"""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

ROOT = Path(__file__).parents[1]
PACKAGE = ROOT / "workshop_sim"
DOC = ROOT / "docs" / "architecture.md"

_spec = importlib.util.spec_from_file_location(
    "layers_under_test", Path(__file__).with_name("test_layers.py")
)
_layers = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_layers)
LAYERS: dict[str, int] = _layers.LAYERS

#: A top-level package (``sim/``) or module (``__main__.py``) on a diagram line, not a path in one.
_TOP = re.compile(r"(?<![\w/.])([a-z_]+/|__main__\.py)(?![\w/])")
_POLICY = re.compile(r"(?<![\w/.])policies/([a-z_]+)/")


def _diagram() -> list[tuple[int, str]]:
    """The (layer, text) lines of the first ``text`` block under the "## Layers" heading."""
    section = DOC.read_text().split("\n## Layers\n", 1)[1]
    block = section.split("```text\n", 1)[1].split("```", 1)[0]
    lines, layer = [], None
    for line in block.splitlines():
        head = re.match(r"\s*(\d+)\s", line)
        if head:
            layer = int(head.group(1))
        if layer is not None and line.strip(" |"):
            lines.append((layer, line))
    return lines


def _named() -> dict[str, int]:
    named: dict[str, int] = {}
    for layer, line in _diagram():
        for token in _TOP.findall(line):
            name = token.removesuffix("/").removesuffix(".py")
            assert named.setdefault(name, layer) == layer, f"{name} named on two layers"
    return named


def test_the_diagram_names_every_layered_package_at_its_layer():
    assert _named() == LAYERS


def test_every_package_on_disk_is_in_the_diagram():
    on_disk = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").exists()}
    on_disk |= {p.stem for p in PACKAGE.glob("*.py") if p.stem != "__init__"}
    assert on_disk == set(_named())


def test_the_diagram_names_every_policy_subpackage():
    policies = PACKAGE / "policies"
    on_disk = {p.name for p in policies.iterdir() if (p / "__init__.py").exists()}
    named = {m for _layer, line in _diagram() for m in _POLICY.findall(line)}
    assert named == on_disk
    assert all(layer == LAYERS["policies"] for layer, line in _diagram() if _POLICY.search(line))
