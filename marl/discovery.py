"""Finding what each folder of a package declares: the one walk the env and player registries share."""

from __future__ import annotations

import importlib
import pkgutil
from collections.abc import Iterator
from types import ModuleType


def submodules(package: ModuleType, name: str) -> Iterator[ModuleType]:
    """``package.<sub>.<name>`` for every subpackage that has such a module, in subpackage-name order.

    A subpackage without the module is skipped; any other import error is raised, so a broken
    declaration is never mistaken for a missing one."""
    for info in sorted(pkgutil.iter_modules(package.__path__), key=lambda info: info.name):
        if not info.ispkg:
            continue
        target = f"{package.__name__}.{info.name}.{name}"
        try:
            yield importlib.import_module(target)
        except ModuleNotFoundError as error:
            if error.name != target:
                raise
