"""The controller's disk cache falls back to no cache when numba's private locator list
changes (``vistiff.control._cache``)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from numba.core import caching

import vistiff
from vistiff.control import _cache

# Steps the controller on the empty scene and prints the torques it wrote (7,), Nm.
_TORQUES = """
import json, vistiff
task = vistiff.make("empty", seed=0)
task.step(20)
print(json.dumps(task.data.ctrl.tolist()))
"""

# The same, after numba's locator list has turned into a tuple: numba still caches its
# own functions from it, vistiff.control no longer knows its shape.
_TORQUES_WITHOUT_LIST = """
from numba.core import caching
caching.CacheImpl._locator_classes = tuple(caching.CacheImpl._locator_classes)
from vistiff.control import _cache
assert _cache.CACHE is False
""" + _TORQUES


def test_the_locators_are_installed_once() -> None:
    classes = caching.CacheImpl._locator_classes
    before = list(classes)
    assert _cache.CACHE is True
    assert _cache.install() is True
    assert classes == before
    assert sum(k.__name__.startswith("Control") for k in classes) == len(classes) // 2


def test_a_missing_locator_list_turns_the_cache_off(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delattr(caching.CacheImpl, "_locator_classes")
    with pytest.warns(RuntimeWarning, match="without a disk cache"):
        assert _cache.install() is False


@pytest.mark.parametrize("shape", [tuple, lambda ks: [object() for _ in ks],
                                   lambda ks: [int for _ in ks]],
                         ids=["tuple", "not-classes", "not-locators"])
def test_a_changed_locator_list_turns_the_cache_off_and_stays_as_it_was(
        monkeypatch: pytest.MonkeyPatch, shape) -> None:
    changed = shape(caching.CacheImpl._locator_classes)
    snapshot = list(changed)
    monkeypatch.setattr(caching.CacheImpl, "_locator_classes", changed)
    with pytest.warns(RuntimeWarning, match="without a disk cache"):
        assert _cache.install() is False
    assert list(caching.CacheImpl._locator_classes) == snapshot


@pytest.mark.slow  # compiles the whole controller without its cache (about a minute)
def test_without_the_cache_the_controller_computes_the_same_torques() -> None:
    task = vistiff.make("empty", seed=0)
    task.step(20)
    run = subprocess.run([sys.executable, "-c", _TORQUES_WITHOUT_LIST], capture_output=True,
                         text=True, timeout=600, check=True)
    assert "without a disk cache" in run.stderr
    assert np.array_equal(json.loads(run.stdout), task.data.ctrl)
