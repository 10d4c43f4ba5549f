"""The generated backend: C code for the `QPProblem` by CVXPYgen (OSQP inside), built once, cached, imported.

The solver is compiled into the cache folder (`$MPC_MASS_CACHE`, default
`~/.cache/mpc_mass`) as `qp_<key>/`, the key (`structure_key`) covering the
problem's structure, the robot and weights its sample data come from (OSQP's
scaling) and the cvxpy / cvxpygen versions; later runs import it.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import importlib.metadata
import importlib.util
import io
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from types import ModuleType

import cvxpy as cp
import numpy as np

from mpc_mass.control.backends import SOLVED_STATUSES, QPError
from mpc_mass.control.problem import QPProblem
from mpc_mass.model.compile import cache_dir

CODEGEN_FORMAT = 7  # bump when the generated code must change without the problem's structure changing


def structure_key(qp: QPProblem, *extra) -> str:
    """Return a hex digest of the problem's structure and constants, the tool versions and `extra`."""
    digest = hashlib.sha256()
    meta = {
        "format": CODEGEN_FORMAT, "cvxpy": cp.__version__, "cvxpygen": _version("cvxpygen"),
        "python": list(sys.version_info[:2]), "problem": str(qp.problem), "extra": [str(e) for e in extra],
        "parameters": [(name, list(par.shape)) for name, par in qp.parameters.items()],
    }
    digest.update(json.dumps(meta, sort_keys=True).encode())
    for const in qp.problem.constants():
        digest.update(np.ascontiguousarray(const.value, dtype=float).tobytes())
    return digest.hexdigest()[:20]


def _version(dist: str) -> str:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return "absent"


class CodegenBackend:
    """The CVXPYgen solver generated from the same problem (OSQP in C), called directly.

    `solve` passes the parameter values straight to the generated
    `cpg_module.solve` (no cvxpy bookkeeping per tick) and keeps the solver's
    settings between ticks, so OSQP's adapted step size ρ and its warm start
    carry over; after a failed solve (infeasible, iteration cap) the next one
    starts cold, since the failed iterates are no guide. (cvxpygen's documented
    route, `problem.solve(method="CPG")`, runs the same C code but resets the
    settings, ρ included, on every call, and is several times slower.) The
    module has one static workspace: backends of the same key share it; every
    call sets every parameter, so answers do not depend on that, only warm
    starts do.
    """

    name = "cvxpygen-osqp"

    def __init__(self, qp: QPProblem, sample: dict[str, np.ndarray], key: str, tolerance: float,
                 max_iter: int) -> None:
        self.options = dict(eps_abs=tolerance, eps_rel=tolerance, max_iter=max_iter)
        solver_module = load_generated(qp, sample, key)
        self.folder = Path(solver_module.__file__).parent  # the cached qp_<key>/ folder
        self.module = solver_module.cpg_module
        self._params = getattr(self.module, f"{_prefix(key)}cpg_params")()
        self._updated = getattr(self.module, f"{_prefix(key)}cpg_updated")()
        for name in qp.parameters:
            setattr(self._updated, name, True)
        # A new backend (one per episode) must not depend on what the module's one static workspace solved
        # before (another episode, another formulation): OSQP keeps data there that a cold start does not reset
        # (measured: up to 6e-8 N m on the next episode). Solving the generation sample cold puts the workspace
        # in the same state whatever ran before. (`set_solver_default_settings` would restore OSQP's library
        # defaults, not the generated settings: never called.)
        self._cold = True
        self.solve(sample)
        self._cold = True

    def solve(self, values: dict[str, np.ndarray]) -> tuple[np.ndarray | None, str]:
        """Return (x = [a; τ], solver status) for the parameter `values` (passed column-major, as cvxpygen wants)."""
        for name, value in values.items():
            setattr(self._params, name, np.ravel(value, order="F").tolist())
        self.module.set_solver_eps_abs(self.options["eps_abs"])
        self.module.set_solver_eps_rel(self.options["eps_rel"])
        self.module.set_solver_max_iter(self.options["max_iter"])
        self.module.set_solver_warm_starting(0 if self._cold else 1)
        result = self.module.solve(self._updated, self._params)
        self._cold = result.cpg_info.status not in SOLVED_STATUSES
        return np.array(result.cpg_prim.x), result.cpg_info.status


def _prefix(key: str) -> str:
    """Return the prefix of the generated solver's names (unique per key: pybind11 types are process-global)."""
    return f"qp{key}_"


def load_generated(qp: QPProblem, sample: dict[str, np.ndarray], key: str) -> ModuleType:
    """Return the generated `cpg_solver` module for `key`, generating it from `qp` at `sample` if not cached."""
    name, root = f"qp_{key}", cache_dir()
    if not (root / name / "cpg_solver.py").is_file() or not list((root / name).glob("cpg_module*")):
        qp.assign(sample)  # OSQP's scaling is computed from these values
        _generate(qp, root, name, _prefix(key))
    return _import_package_module(root, name, "cpg_solver")


def _generate(qp: QPProblem, root: Path, name: str, prefix: str) -> None:
    """Generate C for `qp` with cvxpygen, build its Python extension, then move it to `root/name` atomically."""
    from cvxpygen import cpg  # optional dependency: ImportError means "not possible here"

    build_parent = Path(tempfile.mkdtemp(prefix=".build-", dir=root))
    try:
        # cvxpygen derives the module's import path from code_dir: it must be a bare relative name
        with contextlib.chdir(build_parent), contextlib.redirect_stdout(io.StringIO()):
            cpg.generate_code(qp.problem, code_dir=name, solver="OSQP",
                              solver_opts={"verbose": False, "adaptive_rho": False},
                              prefix=prefix.rstrip("_"), wrapper=False)
        build = subprocess.run(
            [sys.executable, "-m", "pip", "install", "--no-build-isolation", "--no-deps", "--no-compile",
             "--quiet", "--target", ".", "."],
            cwd=build_parent / name, capture_output=True, text=True,
        )
        if build.returncode != 0:
            raise QPError(f"compiling the generated QP solver failed:\n{(build.stdout + build.stderr)[-3000:]}")
        shutil.rmtree(build_parent / name / "c" / "build", ignore_errors=True)
        try:
            os.rename(build_parent / name, root / name)  # fails if a concurrent build got there first: use theirs
        except OSError:
            if not (root / name / "cpg_solver.py").is_file():
                raise
    finally:
        shutil.rmtree(build_parent, ignore_errors=True)


def _import_package_module(root: Path, package: str, module: str) -> ModuleType:
    """Import `package.module` from the folder `root` without adding `root` to sys.path."""
    if package not in sys.modules:
        spec = importlib.util.spec_from_file_location(
            package, root / package / "__init__.py", submodule_search_locations=[str(root / package)]
        )
        pkg = importlib.util.module_from_spec(spec)
        sys.modules[package] = pkg
        try:
            spec.loader.exec_module(pkg)
        except BaseException:
            del sys.modules[package]
            raise
    return importlib.import_module(f"{package}.{module}")
