"""Taichi's Python front-end without its repeated work: two memos, installed by ``backend.init``.

Every process builds each kernel's front-end IR from the Python source before the offline cache
can look its compiled code up, and Taichi 1.7 does two things there that repeat themselves:

- for every statement and expression node it transforms it formats an error-message position,
  the source line with a caret hint wrapped by ``textwrap`` (``ASTTransformerContext.get_pos_info``),
  though the message is only read when a compilation fails; a ``ti.func`` is transformed once per
  call site (inlined), so the same positions are formatted again at each;
- at every call site it looks the function's source up again (``inspect.getsourcelines``, which
  tokenises the module's lines to find the function's block).

:func:`install` wraps both in memos keyed on everything their results depend on (the node's
position and class, the source lines it spans, the function's code object), so they return the
same strings and lines as before, computed once, for every kernel of the process (a user's own
too). Error messages are unchanged (tests/test_frontend.py). Where these Taichi internals are
missing, nothing is installed. The saving is about a third of the front-end's time, ~0.25 s a
process (``benchmarks/startup.py``).
"""

from __future__ import annotations

from typing import Any

#: Cap on the memo of positions (entries): cleared when reached, so a process that builds many
#: kernels keeps it bounded (a few MB at most).
MAX_POSITIONS = 200_000

#: the statements whose position message ends where their body starts (as Taichi's)
_COMPOUND = ("For", "While", "FunctionDef", "If")

_installed: dict[str, Any] = {}  # what install replaced: name -> (owner, original)
_positions: dict[tuple, str] = {}
_sources: dict[tuple, Any] = {}


def install() -> bool:
    """Install both memos (once per process); False where Taichi lacks the internals they wrap."""
    if _installed:
        return True
    try:
        from taichi.lang import kernel_impl
        from taichi.lang.ast import ast_transformer_utils
    except ImportError:
        return False
    context = getattr(ast_transformer_utils, "ASTTransformerContext", None)
    pos_info = getattr(context, "get_pos_info", None)
    lines = getattr(kernel_impl, "getsourcelines", None)
    source_file = getattr(kernel_impl, "getsourcefile", None)
    if pos_info is None or lines is None or source_file is None:
        return False

    def get_pos_info(self: Any, node: Any) -> str:
        kind = node.__class__.__name__
        # a compound statement's message spans its header: up to its body's first line
        head = node.body[0].lineno if kind in _COMPOUND and node.body else None
        key = (self.file, self.lineno_offset, self.func.func.__name__, self.indent, kind,
               node.lineno, node.end_lineno, node.col_offset, node.end_col_offset, head,
               tuple(self.src[node.lineno - 1:node.end_lineno]))
        msg = _positions.get(key)
        if msg is None:
            if len(_positions) >= MAX_POSITIONS:
                _positions.clear()
            msg = _positions[key] = pos_info(self, node)
        return msg

    def memo(original: Any, tag: str) -> Any:
        def looked_up(func: Any) -> Any:
            key = (tag, func.__code__)  # a redefined function has a new code object
            out = _sources.get(key)
            if out is None:
                out = _sources[key] = original(func)
            return out
        return looked_up

    _installed["get_pos_info"] = (context, pos_info)
    _installed["getsourcelines"] = (kernel_impl, lines)
    _installed["getsourcefile"] = (kernel_impl, source_file)
    context.get_pos_info = get_pos_info
    kernel_impl.getsourcelines = memo(lines, "lines")
    kernel_impl.getsourcefile = memo(source_file, "file")
    return True


def uninstall() -> None:
    """Put Taichi's own functions back and forget the memos (the benchmarks' and tests' A/B)."""
    for name, (owner, original) in _installed.items():
        setattr(owner, name, original)
    _installed.clear()
    _positions.clear()
    _sources.clear()


def installed() -> bool:
    return bool(_installed)
