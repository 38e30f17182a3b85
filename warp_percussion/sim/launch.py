"""Kernel launch arguments by name, so that no list of Model fields is kept by hand.

A kernel's parameters are grouped by comments (``# Model:``, ``# State in/out:``, ``# out:``, ...):
names in a ``Model`` group are :class:`~warp_percussion.sim.types.Model` fields, inputs end in
``_in``, outputs in ``_out`` and arrays read and written in ``_io`` (checked for every kernel by
``tests/sim/test_launch.py``). :func:`kernel_arguments` lists a kernel's arguments in its own order:
each is the named value given, or the Model field of that name.
"""

from __future__ import annotations

import dataclasses
import inspect
import re

import warp as wp

from .types import Model

__all__ = ["MODEL_FIELDS", "kernel_arguments", "kernel_parameter_groups", "kernel_parameters"]

MODEL_FIELDS = tuple(f.name for f in dataclasses.fields(Model) if f.name not in ("topology", "variant_count"))
"""The Model fields a kernel can take as arguments (its per-variant parameters and gravity)."""


def kernel_parameters(kernel: wp.Kernel) -> list[str]:
    """The parameter names of ``kernel``, in order."""
    return [arg.label for arg in kernel.adj.args]


def kernel_parameter_groups(kernel: wp.Kernel) -> dict[str, list[str]]:
    """``{group comment: parameter names}`` read from the kernel's source (``# Model:`` → ``"Model"``)."""
    lines = inspect.getsource(kernel.func).splitlines()
    first = next(i for i, line in enumerate(lines) if line.lstrip().startswith("def "))
    last = next(i for i, line in enumerate(lines) if i > first and re.match(r"\s*\)\s*(->.*)?:\s*$", line))
    groups: dict[str, list[str]] = {}
    group = ""
    for line in lines[first + 1 : last]:
        comment = re.match(r"\s*#\s*(.+?):\s*$", line)
        if comment:
            group = comment.group(1)
            continue
        param = re.match(r"\s*(\w+)\s*:", line)
        if param:
            groups.setdefault(group, []).append(param.group(1))
    return groups


def kernel_arguments(kernel: wp.Kernel, values: dict, *, model: Model | None = None) -> list:
    """The arguments of ``kernel`` in its parameter order: each parameter is ``values[name]`` or, when
    not given there, the ``model`` field of the same name. A parameter with neither, or a value no
    parameter takes, is an error (a renamed parameter cannot silently take the wrong array)."""
    names = kernel_parameters(kernel)
    unused = set(values) - set(names)
    if unused:
        raise KeyError(f"kernel {kernel.key} has no parameters {sorted(unused)}")
    arguments = []
    for name in names:
        if name in values:
            arguments.append(values[name])
        elif model is not None and name in MODEL_FIELDS:
            arguments.append(getattr(model, name))
        else:
            raise KeyError(f"no value for parameter {name!r} of kernel {kernel.key}")
    return arguments
