"""Griffe extension for the API reference: the compiled module's docstrings.

``sloshy._core`` is compiled from Rust. Griffe reads it from its hand-written stub
(``_core.pyi``: signatures and types, few docstrings); this extension gives each of the stub's
objects that has no docstring the compiled object's own (the Rust doc comments, as ``help()``
shows them), and gives ``SphWorld`` an ``__init__`` with the stub's ``__new__`` parameters,
where the reference looks for a class's signature. It imports the compiled module, so sloshy
must be built or installed; mkdocs.yml turns griffe's own inspection off, so that a build
renders the same from a source tree with the compiled module in it as from an installed one.
"""

from __future__ import annotations

import importlib
import inspect
import re
from typing import Any

import griffe

#: A section header with a note, "Parameters (units: ...):", which the Google-style parser
#: does not take for a section; it becomes the note, as a sentence, then "Parameters:".
_NOTED_SECTION = re.compile(r"^(Parameters|Attributes|Returns|Raises) \((.+)\):$", re.M)


def _has_own_docstring(value: Any) -> bool:
    """Whether `value` documents itself (a str attribute's __doc__ is str's)."""
    return (
        inspect.isclass(value)
        or inspect.isroutine(value)
        or inspect.isdatadescriptor(value)
        or inspect.ismethoddescriptor(value)
    )


class RuntimeDocstrings(griffe.Extension):
    """Fills the stub of a compiled module with the compiled objects' docstrings."""

    def __init__(self, module: str = "sloshy._core") -> None:
        self.module = module

    def on_package(self, *, pkg: griffe.Module, loader: griffe.GriffeLoader, **kwargs: Any) -> None:
        package, _, rest = self.module.partition(".")
        if pkg.name != package:
            return
        self.loader = loader
        try:
            compiled = importlib.import_module(self.module)
        except ImportError as e:
            raise ImportError(
                f"{self.module}: the API reference takes its docstrings from the compiled "
                f"module; build or install sloshy first ({e})"
            ) from e
        self._fill(pkg[rest] if rest else pkg, compiled)

    def _set_docstring(self, obj: griffe.Object, value: Any) -> None:
        """The stub's docstring, else the compiled object's, parsed as the loader parses."""
        text = obj.docstring.value if obj.docstring else inspect.getdoc(value)
        if not text:
            return
        text = _NOTED_SECTION.sub(lambda m: f"{m[2][0].upper()}{m[2][1:]}.\n\n{m[1]}:", text)
        obj.docstring = griffe.Docstring(
            text,
            parent=obj,
            parser=self.loader.docstring_parser,
            parser_options=self.loader.docstring_options,
        )

    def _fill(self, obj: griffe.Object, value: Any) -> None:
        self._set_docstring(obj, value)
        if isinstance(obj, griffe.Class):
            _init_from_new(obj)
        for name, member in obj.members.items():
            if member.is_alias or name.startswith("__"):
                continue
            try:  # getattr_static: a property's descriptor, not the value it computes
                attribute = inspect.getattr_static(value, name)
            except AttributeError:
                continue
            if isinstance(attribute, staticmethod | classmethod):
                attribute = attribute.__func__
            if _has_own_docstring(attribute):
                self._fill(member, attribute)


def _init_from_new(cls: griffe.Class) -> None:
    """An ``__init__`` with the parameters of the stub's ``__new__``, if it has only that."""
    new = cls.members.get("__new__")
    if "__init__" in cls.members or not isinstance(new, griffe.Function):
        return
    params = list(new.parameters)
    params[0] = griffe.Parameter("self", kind=params[0].kind)
    cls.set_member(
        "__init__",
        griffe.Function(
            "__init__",
            lineno=new.lineno,
            endlineno=new.endlineno,
            parameters=griffe.Parameters(*params),
            returns="None",
        ),
    )
