"""The package layering: no module imports from a layer above its own.

Read from the source (ast), so a forbidden import fails here even if it sits inside a function.
"""

import ast
from pathlib import Path

import pytest

import taichi_fish

PKG = Path(taichi_fish.__file__).parent
KERNELS = PKG.parent / "kernels"

# What each subpackage may import from the package ("model.inputs": that one module only).
ALLOWED = {
    "base": set(),
    "vortex_sums": {"base", "kernels"},
    "model": {"base", "vortex_sums", "kernels"},
    "steering": {"base", "model.inputs", "model.shape"},
    "flow": {"base", "model", "steering", "kernels"},
    "running": {"base", "vortex_sums", "model", "steering", "flow", "kernels", "__init__"},
}


def _targets(path: Path, layer: str) -> set[str]:
    """Package-internal imports of one module, as 'layer' or 'layer.module'."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.ImportFrom) or node.level == 0:
            continue
        parts = (node.module or "").split(".") if node.module else []
        if node.level == 1:  # same subpackage
            continue
        if not parts:  # from .. import x
            out |= {("__init__" if a.name == "__version__" else a.name) for a in node.names}
        else:
            out.add(".".join(parts[:2]))
    return out


@pytest.mark.parametrize("layer", sorted(ALLOWED))
def test_no_import_from_a_higher_layer(layer: str) -> None:
    allowed = ALLOWED[layer]
    for path in sorted((PKG / layer).glob("*.py")):
        for target in _targets(path, layer):
            top = target.split(".")[0]
            assert top in allowed or target in allowed, f"{path.name} in {layer} imports {target}"


def test_every_module_sits_in_a_layer() -> None:
    flat = sorted(p.name for p in PKG.glob("*.py") if p.name != "__init__.py")
    assert flat == [], f"modules outside the layers: {flat}"
    assert {p.name for p in PKG.iterdir() if (p / "__init__.py").exists()} == set(ALLOWED)


def test_kernels_import_no_host_module() -> None:
    for path in KERNELS.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                assert node.level <= 1 and not (node.module or "").startswith("taichi_fish"), path.name


def test_public_module_paths_of_the_flat_layout() -> None:
    from taichi_fish.fields import CallableField
    from taichi_fish.gaits import CallableGait, SinusoidalGait
    from taichi_fish.summation import cauchy_sum

    assert CallableGait.__module__ == "taichi_fish.steering.gaits"
    assert SinusoidalGait and CallableField and callable(cauchy_sum)
    assert taichi_fish.run and taichi_fish.build and taichi_fish.Simulation and taichi_fish.Result
