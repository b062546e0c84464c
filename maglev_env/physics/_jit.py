"""numba for the compiled physics steps, when installed (the ``fast`` extra), and the on-disk
cache of their compiled code.

The kernels are spread over several modules (the argument layout, the stages of the scalar and
the structure-of-arrays step, the entry points) and call across them. numba's cache stamps a
compiled function with its own file only, so a change of a stage's file would leave its
callers' cached code, which holds the stage compiled in, in use. :data:`KERNEL_SOURCES` lists
every file compiled code depends on (functions and the constants frozen into them), and a
cached function of those files is stamped with all of them: a change of any one recompiles
them all.
"""

from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path
from typing import Any

try:  # pragma: no cover - depends on the installation
    if os.environ.get("MAGLEV_ENV_NO_NUMBA"):
        raise ImportError("disabled by MAGLEV_ENV_NO_NUMBA")
    import numba
    from numba import njit, prange

    AVAILABLE = True
except ImportError:  # pragma: no cover
    AVAILABLE = False
    numba = None  # type: ignore[assignment]
    prange = range  # type: ignore[misc]

    def njit(*args: Any, **kwargs: Any) -> Any:  # type: ignore[no-redef]
        def wrap(f: Any) -> Any:
            return f

        return wrap


_HERE = Path(__file__).resolve().parent
# The files of the compiled code and of what it freezes in at compile time (layouts, the
# reward columns, coupled.NONZERO_GROUPS, checked where it is read).
KERNEL_SOURCES = tuple(
    (_HERE / name).resolve()
    for name in (
        "_jit.py",
        "_layout.py",
        "_stages.py",
        "_stages_soa.py",
        "_kernel.py",
        "coupled.py",
        "../rewards.py",
    )
)


@functools.cache
def sources_stamp() -> bytes:
    """One digest of every file of :data:`KERNEL_SOURCES` (read once per process)."""
    digest = hashlib.sha256()
    for path in KERNEL_SOURCES:
        digest.update(path.read_bytes() if path.exists() else b"missing " + path.name.encode())
    return digest.digest()


def _install_locators() -> bool:  # pragma: no cover - depends on the installation
    """Put the kernel files' locators first in numba's list (numba's own order: a
    NUMBA_CACHE_DIR, then the package's __pycache__); False where this numba has no such list
    (its files then each stamp their own code, numba's default)."""
    from numba.core import caching

    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    bases = [
        getattr(caching, name, None) or getattr(caching, "_" + name, None)
        for name in ("UserProvidedCacheLocator", "InTreeCacheLocator")
    ]
    locators = getattr(impl, "_locator_classes", None)
    if not isinstance(locators, list) or None in bases:
        return False

    class _KernelSourcesStamp:
        """A cache locator for the files of KERNEL_SOURCES whose stamp is all of them."""

        def get_source_stamp(self) -> bytes:
            return sources_stamp()

        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> Any:
            if Path(py_file).resolve() not in KERNEL_SOURCES:
                return None
            return super().from_function(py_func, py_file)  # type: ignore[misc]

    for base in reversed(bases):
        if not any(getattr(c, "kernel_sources", False) for c in locators if base in c.__mro__):
            cls = type(
                "Kernel" + base.__name__.lstrip("_"),
                (_KernelSourcesStamp, base),
                {"__module__": __name__},
            )
            cls.kernel_sources = True  # type: ignore[attr-defined]
            locators.insert(0, cls)
    return True


LOCATORS_INSTALLED = AVAILABLE and _install_locators()
