"""The declared layouts of the controller's arrays and of the per-step meter."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import vistiff
from vistiff._layout import Layout
from vistiff.control._arrays import MATRICES, PARAMS, SCRATCH, STATE
from vistiff.tasks.metrics import METER

LAYOUTS = (STATE, PARAMS, MATRICES, SCRATCH, METER)
CONTROL = Path(vistiff.__file__).parent / "control"


@pytest.mark.parametrize("layout", LAYOUTS, ids=lambda lay: lay.name)
def test_fields_tile_the_array_without_gaps_or_overlap(layout: Layout) -> None:
    covered = np.zeros(layout.size, dtype=int)
    for name, size in layout.sizes.items():
        start, stop = getattr(layout.spans, name)
        assert stop - start == size and getattr(layout.at, name) == start
        covered[start:stop] += 1
    assert layout.size == sum(layout.sizes.values())
    np.testing.assert_array_equal(covered, 1)


@pytest.mark.parametrize("layout", (STATE, SCRATCH, METER), ids=lambda lay: lay.name)
def test_a_named_view_writes_only_its_own_entries(layout: Layout) -> None:
    array = np.zeros(layout.size)
    views = layout.views(array)
    for i, name in enumerate(layout.sizes):
        getattr(views, name)[:] = i + 1
    for i, name in enumerate(layout.sizes):
        np.testing.assert_array_equal(array[layout.span(name)], i + 1)


def test_matrix_views_are_layers() -> None:
    stack = np.zeros((MATRICES.size, 6, 6))
    views = MATRICES.views(stack)
    views.damping[:] = 3.0
    assert stack[MATRICES.at.damping].sum() == 108.0 and stack.sum() == 108.0


def test_every_declared_controller_field_is_used() -> None:
    source = "".join(p.read_text() for p in CONTROL.glob("*.py") if p.name != "_arrays.py")
    for layout in (STATE, PARAMS, MATRICES, SCRATCH):
        unused = [n for n in layout.sizes if f".{n}" not in source]
        assert not unused, f"{layout.name} declares fields nothing reads: {unused}"


def test_bad_declarations_are_refused() -> None:
    with pytest.raises(ValueError, match="unique"):
        Layout("x", (("a", 1, ""), ("a", 2, "")))
    with pytest.raises(ValueError, match="positive"):
        Layout("x", (("a", 0, ""),))
    with pytest.raises(ValueError, match="entries"):
        STATE.views(np.zeros(STATE.size + 1))


def test_describe_lists_every_field_with_its_unit() -> None:
    text = STATE.describe()
    assert len(text.splitlines()) == len(STATE.sizes) and "tank" in text and ", J" in text


def test_the_compiled_controller_is_recompiled_when_any_of_its_files_change() -> None:
    from numba.core.caching import FunctionCache

    from vistiff.control import _cache, impedance_tick

    names = {name for name, _, _ in _cache.dependency_stamp()}
    assert {"_stages.py", "_linalg.py", "_arrays.py", "_kernel.py", "_layout.py"} <= names
    # numba keeps its chosen locator private; this is the one place a test looks at it.
    stamp = FunctionCache(impedance_tick.py_func)._impl._locator.get_source_stamp()
    assert stamp[1] == _cache.dependency_stamp()
