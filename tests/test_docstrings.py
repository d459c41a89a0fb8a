"""Every public module, class and function of the package is documented."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import pipeline


def _public_objects():
    for info in pkgutil.walk_packages(pipeline.__path__, prefix="pipeline."):
        module = importlib.import_module(info.name)
        yield info.name, module
        for name, obj in vars(module).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != info.name:
                continue
            if inspect.isclass(obj) or inspect.isfunction(obj):
                yield f"{info.name}.{name}", obj
                if inspect.isclass(obj):
                    for attr, member in vars(obj).items():
                        if not attr.startswith("_") and inspect.isfunction(member):
                            yield f"{info.name}.{name}.{attr}", member


def test_public_api_has_docstrings():
    missing = [name for name, obj in _public_objects() if not inspect.getdoc(obj)]
    assert missing == []
