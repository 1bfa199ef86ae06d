"""One way to write a command line: an options dataclass, and a parser built from it.

Every command of the package (``python -m gym_cnc.demo``, ``python -m baselines.compare``,
``train.py``, the tuners, the benchmarks) describes its options as a dataclass whose fields
carry a default and, in the line under each field, a docstring. :func:`build_parser` turns that
dataclass into an :class:`argparse.ArgumentParser`, one ``--flag`` per field:

========================  ===================================================================
field type                command line
========================  ===================================================================
``bool``                  ``--flag`` / ``--no-flag``
``int``, ``float``,       ``--flag VALUE``, converted; ``X | None`` is optional (default
``str``, ``X | None``     None)
``tuple[X, ...]``         ``--flag A B …``; names (``tuple[str, ...]``) may also be given
                          comma-separated (``--flag a,b c``), truth values
                          (``tuple[bool, ...]``) are written ``on`` / ``off``
``Literal[...]``          ``--flag VALUE``, one of the literals
========================  ===================================================================

An optional field (``X | None``) whose default is not None also gets ``--no-flag``, which sets
it to None (e.g. ``--no-doc``: write no Markdown block).

The field's docstring is its ``--help`` text, with the default appended. A field's
``metadata={"cli": {...}}`` passes extra keyword arguments to ``add_argument`` (``metavar``,
``choices``, ``flag`` to rename the option) — so the options, their types, defaults and help
live in one place. :func:`parse` builds the parser, parses, and constructs the dataclass;
a ``ValueError`` or ``TypeError`` from its ``__post_init__`` (the options' validation) ends the
program as argparse's own errors do: the usage, one line naming the problem, exit status 2.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import itertools
import textwrap
import types
import typing
from collections.abc import Sequence
from typing import Any, TypeVar

__all__ = ["build_parser", "field_docs", "parse"]

T = TypeVar("T")


def field_docs(cls: type) -> dict[str, str]:
    """The docstring under each field of a dataclass, read from its source, whitespace folded.

    Fields of base classes are included (a subclass's docstring wins). A class without source
    (e.g. in a frozen application) gives no texts rather than an error.
    """
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__[:-1]):
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        except (OSError, TypeError, SyntaxError):
            continue
        body = tree.body[0].body if tree.body and hasattr(tree.body[0], "body") else []
        for node, after in itertools.pairwise(body):
            if (
                isinstance(node, ast.AnnAssign)
                and isinstance(node.target, ast.Name)
                and isinstance(after, ast.Expr)
                and isinstance(after.value, ast.Constant)
                and isinstance(after.value.value, str)
            ):
                docs[node.target.id] = " ".join(after.value.value.split())
    return docs


def _optional(hint: Any) -> tuple[Any, bool]:
    """``(X, True)`` for ``X | None``, else ``(hint, False)``."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(hint)) == 2:
            return args[0], True
    return hint, False


def _split_names(value: str) -> list[str]:
    return [name for name in value.split(",") if name]


def _argument(name: str, hint: Any, default: Any, help_text: str) -> dict[str, Any]:
    """The ``add_argument`` keywords of one field."""
    inner, optional = _optional(hint)
    kwargs: dict[str, Any] = {"dest": name, "default": default}
    shown = default not in (None, (), "") and not isinstance(default, bool)
    kwargs["help"] = help_text + (f" (default: {_shown(default)})" if shown else "")
    if inner is bool and not optional:
        kwargs["action"] = argparse.BooleanOptionalAction
        return kwargs
    origin = typing.get_origin(inner)
    if origin is typing.Literal:
        kwargs["choices"] = list(typing.get_args(inner))
        kwargs["type"] = type(kwargs["choices"][0])
        return kwargs
    if origin is tuple:
        item = typing.get_args(inner)[0]
        kwargs["nargs"] = "+"
        if typing.get_origin(item) is typing.Literal:
            kwargs["choices"] = list(typing.get_args(item))
            kwargs["type"] = type(kwargs["choices"][0])
            kwargs["action"] = _TupleAction
            return kwargs
        if item is str:
            kwargs["action"] = _NamesAction
        elif item is bool:
            kwargs["type"] = _on_off
            kwargs["action"] = _TupleAction
            kwargs["metavar"] = "{on,off}"
            return kwargs
        else:
            kwargs["type"] = item
            kwargs["action"] = _TupleAction
        kwargs["metavar"] = name.upper()
        return kwargs
    if inner not in (int, float, str):
        raise TypeError(f"option {name!r}: no command-line form for type {hint!r}")
    kwargs["type"] = inner
    kwargs["metavar"] = name.upper()
    return kwargs


def _shown(default: Any) -> str:
    if isinstance(default, tuple):
        return " ".join(_shown(d) for d in default)
    if isinstance(default, bool):
        return "on" if default else "off"
    return str(default)


def _on_off(text: str) -> bool:
    """``on`` / ``off``: one item of a ``tuple[bool, ...]`` option."""
    if text not in ("on", "off"):
        raise argparse.ArgumentTypeError(f"expected on or off, got {text!r}")
    return text == "on"


class _TupleAction(argparse.Action):
    """Store ``nargs='+'`` values as a tuple."""

    def __call__(self, parser: Any, namespace: Any, values: Any, option: Any = None) -> None:
        setattr(namespace, self.dest, tuple(values))


class _NamesAction(argparse.Action):
    """Store names given space- or comma-separated as one tuple."""

    def __call__(self, parser: Any, namespace: Any, values: Any, option: Any = None) -> None:
        setattr(namespace, self.dest, tuple(n for v in values for n in _split_names(v)))


def build_parser(
    options: type,
    *,
    prog: str,
    description: str | None = None,
    epilog: str | None = None,
) -> argparse.ArgumentParser:
    """An argument parser with one ``--flag`` per field of the dataclass ``options``.

    Args:
        options: a dataclass; every field needs a default (a command's options all have one).
        prog: the command as a user types it, e.g. ``"python -m baselines.compare"``.
        description: the text above the options; None takes the first paragraph of the
            dataclass's module docstring.
        epilog: text below the options, printed as written (line breaks kept).

    Raises:
        TypeError: ``options`` is not a dataclass, or a field has no command-line form.
    """
    if not dataclasses.is_dataclass(options):
        raise TypeError(f"options must be a dataclass, got {options!r}")
    if description is None:
        module = inspect.getmodule(options)
        description = ((module.__doc__ if module else None) or "").split("\n\n")[0]
    parser = argparse.ArgumentParser(
        prog=prog,
        description=description,
        epilog=epilog,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    docs = field_docs(options)
    hints = typing.get_type_hints(options)
    for field in dataclasses.fields(options):
        if not field.init:
            continue
        if field.default is not dataclasses.MISSING:
            default = field.default
        elif field.default_factory is not dataclasses.MISSING:
            default = field.default_factory()
        else:
            raise TypeError(f"option {field.name!r} of {options.__name__} has no default")
        kwargs = _argument(field.name, hints[field.name], default, docs.get(field.name, ""))
        extra = dict(field.metadata.get("cli", {}))
        flag = extra.pop("flag", "--" + field.name.replace("_", "-"))
        if "choices" in extra:
            kwargs.pop("metavar", None)  # argparse shows the choices instead
        kwargs.update(extra)
        parser.add_argument(flag, **kwargs)
        if _optional(hints[field.name])[1] and default is not None:
            parser.add_argument(
                "--no-" + flag[2:],
                dest=field.name,
                action="store_const",
                const=None,
                help=f"none (instead of {flag} {_shown(default)})",
            )
    return parser


def parse(
    options: type[T],
    argv: Sequence[str] | None = None,
    *,
    prog: str,
    description: str | None = None,
    epilog: str | None = None,
) -> T:
    """Parse ``argv`` (None: ``sys.argv[1:]``) into an instance of the dataclass ``options``.

    See :func:`build_parser` for the arguments. An invalid value, whether argparse or the
    dataclass's validation finds it, ends the program with the usage and one line naming the
    problem (exit status 2).
    """
    parser = build_parser(options, prog=prog, description=description, epilog=epilog)
    namespace = parser.parse_args(argv)
    try:
        return options(**vars(namespace))
    except (ValueError, TypeError) as error:
        parser.error(str(error))
