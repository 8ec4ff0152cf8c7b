"""The memos of Taichi's front-end (taichi_fish.base.frontend) change nothing but its speed: every
position message and source lookup is the one Taichi computes, and a compile error reads the same."""

import inspect

import numpy as np
import pytest
import taichi as ti

from taichi_fish.base import frontend

F1 = ti.types.ndarray(dtype=ti.f64, ndim=1)


@ti.func
def _twice(x: ti.f64) -> ti.f64:
    return 2.0 * x


@ti.func
def _broken(x: ti.f64) -> ti.f64:
    return x + not_defined_anywhere  # noqa: F821 (the compile error under test)


@ti.kernel
def _uses_twice(a: F1, n: ti.i32):
    for i in range(n):
        a[i] = _twice(a[i]) + _twice(_twice(1.0))
        a[i] = a[i] - 1.0  # two lines alike but for their numbers: two positions
        a[i] = a[i] - 1.0  # two lines alike but for their numbers: two positions
        if a[i] > 10.0:
            a[i] = _twice(a[i])
        a[i] = a[i] if a[i] > 0.0 else -a[i]  # an IfExp: a node with a "body" that is no list


@ti.kernel
def _fails(a: F1):
    a[0] = _broken(a[0])


def _compile_error() -> str:
    with pytest.raises(ti.TaichiCompilationError) as err:
        _fails(np.zeros(1))
    return str(err.value)


def test_installed_by_init():
    assert frontend.installed()


def test_positions_are_taichis_own():
    """During a kernel's transform every memoised position equals the one Taichi formats."""
    from taichi.lang.ast import ast_transformer_utils as u

    original = frontend._installed["get_pos_info"][1]
    memo = u.ASTTransformerContext.get_pos_info
    seen = []

    def checked(self, node):
        got, want = memo(self, node), original(self, node)
        seen.append((got == want, id(got)))
        return got

    u.ASTTransformerContext.get_pos_info = checked
    try:
        a = np.arange(4.0)
        _uses_twice(a, 4)  # transformed now (the offline cache is read after the front-end)
    finally:
        u.ASTTransformerContext.get_pos_info = memo
    assert len(seen) > 20 and all(equal for equal, _ in seen)
    # the inlined call sites of _twice share its positions: the memo handed the same string out
    ids = [i for _, i in seen]
    assert len(set(ids)) < len(ids)
    np.testing.assert_array_equal(a, [2.0, 4.0, 6.0, 8.0])


def test_source_lookups_are_inspects():
    from taichi.lang import kernel_impl

    f = _twice.func.func
    assert kernel_impl.getsourcelines(f) == inspect.getsourcelines(f)
    assert kernel_impl.getsourcelines(f) is kernel_impl.getsourcelines(f)  # memoised
    assert kernel_impl.getsourcefile(f) == inspect.getsourcefile(f)


def test_compile_error_reads_the_same():
    """The message of a failing compile, with Taichi's functions and with the memos (both the
    call that fills them and one that reads them)."""
    frontend.uninstall()
    try:
        plain = _compile_error()
    finally:
        assert frontend.install()
    first, again = _compile_error(), _compile_error()
    assert "not_defined_anywhere" in plain and "^" in plain
    assert first == plain and again == plain


def test_uninstall_restores_taichi():
    from taichi.lang import kernel_impl
    from taichi.lang.ast import ast_transformer_utils as u

    memo = u.ASTTransformerContext.get_pos_info
    frontend.uninstall()
    try:
        assert not frontend.installed()
        assert u.ASTTransformerContext.get_pos_info is not memo
        assert kernel_impl.getsourcelines.__module__ != frontend.__name__
    finally:
        assert frontend.install()
    assert u.ASTTransformerContext.get_pos_info is not memo  # a new memo, the same behaviour
