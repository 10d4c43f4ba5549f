"""Compile a `casadi.Function` to C, cached on disk by expression hash.

`maybe_compile(f)` generates C for `f`, compiles it with the system C compiler
(`$CC`, default `cc`) into a shared library under the cache folder
(`$MPC_MASS_CACHE`, default `~/.cache/mpc_mass`) and returns the loaded
`casadi.external`. The file name is the SHA-256 of the serialised expression
and the compiler flags, so an unchanged expression is never compiled twice and
a changed one never reuses a stale library. Without a working compiler it
warns once and returns `f` itself (the CasADi virtual machine).

Flags (`compile_flags`): portable by default — `-O2` for the machine's baseline instruction set, with
floating-point contraction off (`-ffp-contract=off`: no fused multiply-adds, whose rounding differs from the
separate operations), so that a compiled function gives the same bits on every CPU of an architecture and a
result does not move with the machine it ran on. `MPC_MASS_NATIVE=1` builds for this CPU instead
(`-march=native`, contraction allowed: faster, but results may then differ in the last bits from one CPU to
another); the flags in use are recorded with every result (`mpc_mass.episode.provenance`).
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import warnings
from collections.abc import Callable
from pathlib import Path

import casadi as ca

PORTABLE_CFLAGS = ("-O2", "-ffp-contract=off", "-fPIC", "-shared")
NATIVE_CFLAGS = ("-O2", "-march=native", "-fPIC", "-shared")
NATIVE_ENV = "MPC_MASS_NATIVE"


def compile_flags() -> tuple[str, ...]:
    """Return the C compiler flags of compiled functions: portable, or this CPU's with `MPC_MASS_NATIVE=1`."""
    return NATIVE_CFLAGS if os.environ.get(NATIVE_ENV, "").strip() in ("1", "true", "yes") else PORTABLE_CFLAGS


def cpu_description() -> str:
    """Return the CPU's model and instruction-set flags (Linux `/proc/cpuinfo`; else `platform`'s names)."""
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        lines = []
    keys = ("model name", "flags", "Features", "CPU part")  # x86 and ARM spellings
    wanted = sorted({ln.strip() for ln in lines if ln.split(":")[0].strip() in keys})
    return "\n".join(wanted) or f"{platform.machine()} {platform.processor()}"


def cache_dir() -> Path:
    """Return the folder of compiled functions (created on demand)."""
    path = Path(os.environ.get("MPC_MASS_CACHE", Path.home() / ".cache" / "mpc_mass"))
    path.mkdir(parents=True, exist_ok=True)
    return path


def compiler() -> str | None:
    """Return the C compiler's path, or None when there is none."""
    return shutil.which(os.environ.get("CC", "cc"))


def _library(stem: str, keys: tuple[str, ...], functions: Callable[[], list[ca.Function]], what: str,
             flags: tuple[str, ...]) -> Path:
    """Return the cached shared library `<stem>_<hash>.so` of `functions()` (generated to C and compiled only when the
    cache lacks it), its hash taken over `keys` (and this CPU's description under `-march=native`). Raises
    RuntimeError naming `what` if there is no compiler or compiling fails."""
    cc = compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (set $CC or install gcc)")
    digest = hashlib.sha256()
    for key in keys:
        digest.update(key.encode())
    if "-march=native" in flags:
        digest.update(cpu_description().encode())
    lib = cache_dir() / f"{stem}_{digest.hexdigest()[:20]}.so"
    if not lib.exists():
        with tempfile.TemporaryDirectory(dir=cache_dir()) as tmp:
            src = f"{stem}.c"
            gen = ca.CodeGenerator(src, {"with_header": False})
            for g in functions():
                gen.add(g)
            gen.generate(tmp + os.sep)
            tmp_lib = Path(tmp) / lib.name
            result = subprocess.run(
                [cc, *flags, src, "-o", str(tmp_lib), "-lm"], cwd=tmp, capture_output=True, text=True
            )
            if result.returncode != 0:
                raise RuntimeError(f"compiling {what} failed:\n{result.stderr[-2000:]}")
            os.replace(tmp_lib, lib)  # atomic: concurrent builders never see half a library
    return lib


def compile_function(
    f: ca.Function, flags: tuple[str, ...] | None = None, extra: tuple[ca.Function, ...] = ()
) -> ca.Function:
    """Return `f` compiled to a shared library (cached by hash), with `extra` functions in the same library.

    `extra` carries derivatives by CasADi's naming convention (e.g. `jac_<name>`), which
    `casadi.external` then uses for AD. Raises RuntimeError if compilation fails.
    """
    flags = compile_flags() if flags is None else flags
    functions = (f, *extra)
    keys = tuple(g.serialize() for g in functions) + (" ".join(flags),)
    lib = _library(f.name(), keys, lambda: list(functions), f.name(), flags)
    return ca.external(f.name(), str(lib))


def compiled_nlpsol(name: str, plugin: str, nlp: dict, opts: dict) -> ca.Function:
    """Return `ca.nlpsol(name, plugin, nlp, opts)` with the NLP's functions (its oracle and every derivative the
    solver asks for: nlp_f, nlp_g, nlp_grad_f, nlp_jac_g, nlp_hess_l, …) compiled to a shared library, cached by
    hash as `compile_function`'s; the solver itself (e.g. IPOPT) is the plugin's. Without a working compiler it warns
    once and returns the solver on the CasADi virtual machine (the same functions, evaluated slower)."""
    solver = ca.nlpsol(name, plugin, nlp, opts)
    flags = compile_flags()

    def functions() -> list[ca.Function]:
        return [solver.oracle()] + [solver.get_function(d) for d in solver.get_function()]

    try:
        keys = (solver.oracle().serialize(), f"{plugin} {' '.join(flags)}")
        lib = _library(f"{name}_nlp", keys, functions, f"{name}'s NLP", flags)
        return ca.nlpsol(name, plugin, str(lib), opts)
    except (RuntimeError, OSError) as exc:
        warnings.warn(f"{name}: its NLP stays on the CasADi virtual machine: {exc}", RuntimeWarning, stacklevel=2)
        return solver


def maybe_compile(f: ca.Function, extra: tuple[ca.Function, ...] = ()) -> ca.Function:
    """Return `f` compiled (with `extra`, e.g. its Jacobian, in one library) when a compiler works, else `f` (VM)."""
    try:
        return compile_function(f, extra=tuple(extra))
    except (RuntimeError, OSError) as exc:
        warnings.warn(f"{f.name()}: falling back to the CasADi virtual machine: {exc}", RuntimeWarning, stacklevel=2)
        return f
