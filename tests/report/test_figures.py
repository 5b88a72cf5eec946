"""Figures are drawn through matplotlib's object API: no module in src uses pyplot's global
state (figure registry, current axes, GUI backends)."""

from __future__ import annotations

import ast
from pathlib import Path

import proact

SRC = Path(proact.__file__).resolve().parent


def _pyplot_uses(path: Path) -> list[int]:
    """Lines that import pyplot (or pylab) or select a backend globally."""
    lines = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            if any(a.name in ("matplotlib.pyplot", "pylab") for a in node.names):
                lines.append(node.lineno)
        elif isinstance(node, ast.ImportFrom):
            if node.module in ("matplotlib.pyplot", "pylab") or (
                node.module == "matplotlib" and any(a.name == "pyplot" for a in node.names)
            ):
                lines.append(node.lineno)
        elif (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute)
            and node.func.attr == "use"
            and isinstance(node.func.value, ast.Name)
            and node.func.value.id == "matplotlib"
        ):
            lines.append(node.lineno)
    return lines


def test_no_module_in_src_uses_pyplot() -> None:
    """Every module in src draws on `matplotlib.figure.Figure`; none imports pyplot."""
    found = {
        str(p.relative_to(SRC)): lines
        for p in sorted(SRC.rglob("*.py"))
        if (lines := _pyplot_uses(p))
    }
    assert found == {}, found


def test_the_check_sees_pyplot(tmp_path: Path) -> None:
    """The scan is not blind: each way of reaching pyplot is found."""
    for code in (
        "import matplotlib.pyplot as plt\n",
        "from matplotlib import pyplot\n",
        "def f():\n    import matplotlib\n    matplotlib.use('Agg')\n",
    ):
        f = tmp_path / "m.py"
        f.write_text(code)
        assert _pyplot_uses(f), code
    f.write_text("from matplotlib.figure import Figure\n")
    assert _pyplot_uses(f) == []
