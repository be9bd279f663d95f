"""A numba ufunc compiled at its first call instead of at import.

``numba.vectorize`` with signatures compiles (or loads from its cache) at once, and the first
compilation in a process loads numba's whole CPU target (its linear-algebra part imports
scipy.linalg): about 0.75 s at every import of the module defining it, also in processes that
never call it (a controller node, a command line tool's ``--help``).  :class:`LazyUfunc` defers
that to the first call; the ufunc it builds is the same.
"""
from __future__ import annotations

import threading
from typing import Any, Callable, Optional, Sequence


class LazyUfunc:
    """``numba.vectorize(signatures, cache=True)(func)``, built at the first call or attribute access.

    Parameters
    ----------
    signatures : sequence of str
        numba signatures, e.g. ``["float64(float64)"]``.
    func : callable
        The scalar function (pure Python, numba-compilable).
    """

    def __init__(self, signatures: Sequence[str], func: Callable[..., float]) -> None:
        self._signatures = list(signatures)
        self._func = func
        self._ufunc: Optional[Any] = None
        self._lock = threading.Lock()
        self.__doc__ = func.__doc__
        self.__name__ = func.__name__

    @property
    def ufunc(self) -> Any:
        """The compiled numpy ufunc (a numba ``DUFunc``)."""
        if self._ufunc is None:
            with self._lock:
                if self._ufunc is None:
                    import numba as nb
                    self._ufunc = nb.vectorize(self._signatures, cache=True)(self._func)
        return self._ufunc

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return self.ufunc(*args, **kwargs)

    def __getattr__(self, name: str) -> Any:  # reduce, accumulate, nin, types, ...
        if name.startswith("_"):
            raise AttributeError(name)
        return getattr(self.ufunc, name)

    def __repr__(self) -> str:
        state = "compiled" if self._ufunc is not None else "not compiled yet"
        return f"LazyUfunc({self._func.__name__}, {self._signatures}, {state})"
