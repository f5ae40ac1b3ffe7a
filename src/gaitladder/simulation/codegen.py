"""CasADi functions generated as C, compiled once per machine into the cache directory, and loaded back.

The C source is hashed, so a library is compiled once per machine and reused
by later processes; a missing or failing compiler falls back to CasADi's
virtual machine (same numbers, ~3x slower) with one RuntimeWarning.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import warnings as pywarnings

import casadi as ca

NATIVE_ENV = "GAITLADDER_NATIVE"
"""Set to ``0`` to evaluate the equations in CasADi's virtual machine instead of compiled C (same results, ~3x slower)."""
COMPILE_FLAGS = ("-O2", "-fPIC", "-shared")
_STATE = {"failed": None, "compiles": 0}


def native(functions):
    """The CasADi ``functions`` compiled to one shared library and loaded, or the functions themselves when that fails."""
    if os.environ.get(NATIVE_ENV, "1") == "0" or _STATE["failed"]:
        return list(functions)
    try:
        # Placeholder names are replaced by ones carrying the source hash, so that
        # different equations never share a C symbol in one process.
        gen = ca.CodeGenerator("gaitladder_eq.c")
        for fn in functions:
            gen.add(fn)
        source = gen.dump()
        digest = hashlib.sha256((source + repr(COMPILE_FLAGS) + ca.__version__).encode()).hexdigest()[:20]
        names = [fn.name() for fn in functions]
        renamed = source
        for name in names:
            renamed = renamed.replace(name, f"{name.lower()}_{digest}")
        library = library_path(digest)
        if not os.path.exists(library):
            compile_library(renamed, library, os.environ.get("CC", "cc"))
        return [ca.external(f"{name.lower()}_{digest}", library, {"enable_fd": True}) for name in names]
    except (OSError, RuntimeError, subprocess.SubprocessError) as exc:
        _STATE["failed"] = str(exc)
        pywarnings.warn(f"gaitladder: equations not compiled to C ({exc}); simulations run in CasADi's "
                        f"virtual machine, ~3x slower", RuntimeWarning, stacklevel=3)
        return list(functions)


def compiler_available() -> bool:
    """Whether the C compiler (``$CC``, default ``cc``) is on PATH and compilation is not switched off."""
    return os.environ.get(NATIVE_ENV, "1") != "0" and shutil.which(os.environ.get("CC", "cc")) is not None


def cache_dir() -> str:
    """The writable directory holding compiled libraries (gaitladder's cache, else a fresh temporary one)."""
    from gaitladder.dynamics.lagrange import cache_dir as base_dir
    base = base_dir()
    if base is not None:
        try:
            base.mkdir(parents=True, exist_ok=True)
            if os.access(base, os.W_OK):
                return str(base)
        except OSError:
            pass
    return tempfile.mkdtemp(prefix="gaitladder-")


def library_path(digest: str) -> str:
    return os.path.join(cache_dir(), f"gaitladder_eq_{digest}.so")


def compile_library(source: str, library: str, compiler: str) -> None:
    """Compile C ``source`` into the shared library ``library`` (atomically: whole or absent)."""
    if shutil.which(compiler) is None:
        raise OSError(f"no C compiler {compiler!r} on PATH (set CC)")
    _STATE["compiles"] += 1
    with tempfile.TemporaryDirectory(dir=os.path.dirname(library)) as work:
        c_file = os.path.join(work, "eq.c")
        with open(c_file, "w") as fh:
            fh.write(source)
        tmp_lib = os.path.join(work, "eq.so")
        proc = subprocess.run([compiler, *COMPILE_FLAGS, c_file, "-o", tmp_lib, "-lm"],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"{compiler} failed: {proc.stderr.strip().splitlines()[-1:]}")
        os.replace(tmp_lib, library)  # atomic: a concurrent process sees the whole library or none
