"""Old import paths of the package, kept for one release with a `DeprecationWarning`.

The package was flat until 0.1.0 (``haptic_click.qlearn``, ``haptic_click.train``, ...);
it is grouped by layer now (see the architecture page of the docs). Every old module
path still imports, as an alias of its new home that warns once on import, and the
few names that left their module (``haptic_click.train.save_checkpoint``, ...) are
found in their new one. Nothing here is imported at module level: the targets load
only when an old path is used.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import types
import warnings

MODULES = {
    "haptic_click.checkpoint": "haptic_click.store.checkpoint",
    "haptic_click.closed_loop": "haptic_click.control.closed_loop",
    "haptic_click.datacheck": "haptic_click.data.check",
    "haptic_click.fileio": "haptic_click.store.fileio",
    "haptic_click.latent": "haptic_click.evaluate.latent",
    "haptic_click.normalise": "haptic_click.data.normalise",
    "haptic_click.npzfile": "haptic_click.data.npzfile",
    "haptic_click.policy": "haptic_click.control.policy",
    "haptic_click.qlearn": "haptic_click.learn.qlearn",
    "haptic_click.recordings": "haptic_click.data.recordings",
    "haptic_click.runs": "haptic_click.store.runs",
    "haptic_click.sim.collect": "haptic_click.sim.episodes",
    "haptic_click.sim.datasheet": "haptic_click.data.datasheet",
    "haptic_click.standard": "haptic_click.data.standard",
    "haptic_click.stats": "haptic_click.sim.stats",
    "haptic_click.train": "haptic_click.learn.train",
}
"""Old module path -> its new home."""

NAMES = {
    ("haptic_click.sim", "collect"): "haptic_click.data.collection",
    ("haptic_click.sim.collect", "collect"): "haptic_click.data.collection",
    ("haptic_click.standard", "calibrate_standard"): "haptic_click.evaluate.calibration",
    ("haptic_click.data.standard", "calibrate_standard"): "haptic_click.evaluate.calibration",
}
"""(old module, name) -> the module that holds the name now."""

CALLABLE = {"haptic_click.closed_loop": "closed_loop", "haptic_click.sim.collect": "collect"}
"""Old modules that share their name with a function of the parent (``hc.closed_loop``,
``hc.sim.collect``): importing the old module binds it over that function, so the alias
can be called like the function."""


def _stacklevel() -> int:
    """`warnings.warn`'s stack level of the first frame outside this file, the import machinery
    (which `warnings` skips without counting) and the module-level ``__getattr__`` that asked."""
    frame, level = sys._getframe(1), 1  # `_warn`
    while frame.f_back is not None:
        name = frame.f_code.co_filename
        if name != __file__ and not name.startswith("<frozen importlib") and frame.f_code.co_name != "__getattr__":
            break
        frame = frame.f_back
        if not frame.f_code.co_filename.startswith("<frozen importlib"):
            level += 1
    return level


def _warn(old: str, new: str) -> None:
    warnings.warn(
        f"{old} is deprecated and will be removed in the next release; use {new}",
        DeprecationWarning,
        stacklevel=_stacklevel(),
    )


def moved_attribute(module: str, name: str):
    """The value of a name that left `module` (with a warning), for a module-level ``__getattr__``.

    Raises:
        AttributeError: `name` never was in `module`.
    """
    where = NAMES.get((module, name))
    if where is None:
        raise AttributeError(f"module {module!r} has no attribute {name!r}")
    _warn(f"{module}.{name}", f"{where}.{name}")
    return getattr(importlib.import_module(where), name)


class _Alias(types.ModuleType):
    """An old module path: attributes come from the new module (or from `NAMES`)."""

    def __init__(self, old: str, target: types.ModuleType):
        super().__init__(old, target.__doc__)
        self.__dict__["_target"] = target

    def __getattr__(self, name: str):
        if (self.__name__, name) in NAMES:
            return moved_attribute(self.__name__, name)
        return getattr(self.__dict__["_target"], name)

    def __dir__(self) -> list[str]:
        return sorted(set(dir(self.__dict__["_target"])) | {n for m, n in NAMES if m == self.__name__})

    def __call__(self, *args, **kwargs):
        name = CALLABLE.get(self.__name__)
        if name is None:
            raise TypeError(f"'module' object {self.__name__!r} is not callable")
        return getattr(self, name)(*args, **kwargs)


class _AliasLoader(importlib.abc.Loader):
    def create_module(self, spec):
        return None  # the default module; exec_module puts the alias in its place

    def exec_module(self, module: types.ModuleType) -> None:
        old = module.__name__
        _warn(old, MODULES[old])
        sys.modules[old] = _Alias(old, importlib.import_module(MODULES[old]))


class _AliasFinder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path=None, target=None):
        if fullname not in MODULES:
            return None
        return importlib.machinery.ModuleSpec(fullname, _AliasLoader())


def install() -> None:
    """Make the old module paths importable (idempotent; called by ``haptic_click/__init__``)."""
    if not any(isinstance(f, _AliasFinder) for f in sys.meta_path):
        sys.meta_path.append(_AliasFinder())
