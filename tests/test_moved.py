"""The old import paths of the flat package keep working for one release, each with a DeprecationWarning."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from haptic_click import _moved

CHECK = r"""
import importlib, json, sys, warnings
import haptic_click as hc
from haptic_click import _moved

out = {}
if sys.argv[1] == "names":
  for (old, name), where in sorted(_moved.NAMES.items()):
      with warnings.catch_warnings(record=True) as caught:
          warnings.simplefilter("always")
          value = getattr(importlib.import_module(old), name)
      out[f"{old}:{name}"] = {"warned": [str(w.message) for w in caught if w.category is DeprecationWarning],
                              "same": value is getattr(importlib.import_module(where), name)}
else:
  for old, new in sorted(_moved.MODULES.items()):
      with warnings.catch_warnings(record=True) as caught:
          warnings.simplefilter("always")
          exec(f"import {old}")  # as a user writes it
      alias = sys.modules[old]
      target = importlib.import_module(new)
      public = [n for n in dir(target) if not n.startswith("__")]
      out[old] = {"warned": [str(w.message) for w in caught if w.category is DeprecationWarning],
                  "where": [w.filename for w in caught if w.category is DeprecationWarning],
                  "same": all(getattr(alias, n) is getattr(target, n) for n in public)}
out["closed_loop_callable"] = callable(hc.closed_loop)  # the alias module of haptic_click.closed_loop by now
out["sim_collect_callable"] = callable(hc.sim.collect)
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def report():
    got = {}
    for mode in ("names", "modules"):  # apart: importing an old module binds it over a function of its name
        run = subprocess.run([sys.executable, "-c", CHECK, mode], capture_output=True, text=True, timeout=300)
        assert run.returncode == 0, run.stderr
        got.update(json.loads(run.stdout.strip().splitlines()[-1]))
    return got


@pytest.mark.parametrize("old", sorted(_moved.MODULES))
def test_an_old_module_path_imports_its_new_home_with_a_warning(report, old):
    got = report[old]
    assert got["same"], f"{old} does not hand out the objects of {_moved.MODULES[old]}"
    assert any(old in m and _moved.MODULES[old] in m for m in got["warned"]), got["warned"]
    assert all(w == "<string>" for w in got["where"]), f"the warning names the importer: {got['where']}"


@pytest.mark.parametrize("old", [f"{m}:{n}" for m, n in sorted(_moved.NAMES)])
def test_a_name_that_left_its_module_is_found_with_a_warning(report, old):
    got = report[old]
    assert got["same"] and got["warned"], got


def test_old_modules_that_shadow_a_function_stay_callable(report):
    assert report["closed_loop_callable"] and report["sim_collect_callable"]


def test_an_unknown_name_is_still_an_attribute_error():
    import haptic_click.sim as sim

    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        sim.nope  # noqa: B018
