"""The on-disk home of generated kernel modules: each is imported from a file named by the digest of
its source, so that numba's ``cache=True`` works for it, every process reuses its machine code, and a
change of any template or step generator gives a new module (a new cache key)."""
from __future__ import annotations

import hashlib
import importlib.util
import os
import sys
import tempfile
from pathlib import Path
from types import ModuleType


def cache_dir() -> Path:
    """Folder of the generated kernel modules: $GEAR_SIM_CACHE, else ~/.cache/gear_sim/kernels."""
    env = os.environ.get("GEAR_SIM_CACHE")
    base = Path(env) if env else Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "gear_sim" / "kernels"
    try:
        base.mkdir(parents=True, exist_ok=True)
        if os.access(base, os.W_OK):
            return base
    except OSError:
        pass
    fallback = Path(tempfile.gettempdir()) / f"gear_sim_kernels_{os.getuid()}"
    fallback.mkdir(parents=True, exist_ok=True)
    return fallback


_loaded: dict[str, ModuleType] = {}


def load_generated(prefix: str, source: str) -> ModuleType:
    """Import generated Python ``source`` as a module named ``{prefix}_{digest}`` kept in :func:`cache_dir`
    (so that numba's ``cache=True`` works for it and every process reuses its machine code)."""
    digest = hashlib.sha1(source.encode()).hexdigest()[:12]
    modname = f"{prefix}_{digest}"
    if modname in _loaded:
        return _loaded[modname]
    path = cache_dir() / f"{modname}.py"
    if not path.exists() or path.read_text() != source:
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(source)
        os.replace(tmp, path)
    mspec = importlib.util.spec_from_file_location(modname, path)
    module = importlib.util.module_from_spec(mspec)
    sys.modules[modname] = module
    mspec.loader.exec_module(module)
    _loaded[modname] = module
    return module

