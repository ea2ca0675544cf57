"""PEP 562 lazy attributes for the sub-packages: public names load their module on first use.

>>> _LAZY = {"write_step": "checker_cad.fabrication.step"}        # doctest: +SKIP
>>> __getattr__, __dir__ = lazy_exports(__name__, _LAZY, __all__)  # doctest: +SKIP

A target ``"package.module:attr"`` names an attribute that differs from the public name.
"""

from __future__ import annotations

import importlib
from typing import Any, Callable, Iterable

__all__ = ["lazy_exports"]


def lazy_exports(
    package: str, table: dict[str, str], public: Iterable[str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """Module ``__getattr__`` and ``__dir__`` functions for ``package``.

    Parameters
    ----------
    package : str
        The package's ``__name__`` (for the error message).
    table : dict of str to str
        Public name -> ``"module"`` or ``"module:attribute"`` (absolute module names).
    public : iterable of str
        The package's ``__all__``.

    Returns
    -------
    getattr, dir : callables
        To assign to the package's ``__getattr__`` and ``__dir__``.
    """
    names = sorted(set(public))

    def __getattr__(name: str) -> Any:
        target = table.get(name)
        if target is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        module, _, attr = target.partition(":")
        return getattr(importlib.import_module(module), attr or name)

    def __dir__() -> list[str]:
        import sys

        return sorted(set(vars(sys.modules[package])) | set(names))

    return __getattr__, __dir__
