"""Memory a matrix model's evaluation needs, estimated before anything is computed.

The estimates are upper-end figures from the model's size, sparsity and the
study's lines; :func:`memory_problem` compares one with the memory available
(``MemAvailable`` of ``/proc/meminfo``, else the physical memory) and returns a
one-line refusal naming the model, the estimate and the fix.
"""

from __future__ import annotations

import os
from pathlib import Path

from pipeline.models.matrices import DENSE_MAX_DOFS, MatrixModel
from pipeline.problems import Problem

#: Fill of a sparse LU of FE matrices, as a multiple of the matrix's non-zeros (2-3x
#: measured on plates with minimum-degree ordering; 3-D solids fill more).
LU_FILL = 30
#: Lanczos vectors per wanted mode (eigsh's ncv = 2k + 1) plus the shapes themselves.
VECTORS_PER_MODE = 4
#: Share of the available memory a study may plan to use.
USABLE_SHARE = 0.8
_COMPLEX, _REAL = 16, 8


def available_bytes() -> int:
    """Memory this process can still take, bytes."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def estimate_bytes(model: MatrixModel, lines: int) -> int:
    """Peak bytes of evaluating ``model`` on ``lines`` lines (module notes)."""
    n, needed = model.n_dof, len(model.dofs)
    nnz = sum(m.nnz for m in model.matrices().values())
    result = lines * needed**2 * _COMPLEX * 2  # the FRF and its copy in the coupling
    evaluation = model.evaluation
    if evaluation.method == "direct":
        if n <= DENSE_MAX_DOFS:
            return result + 4 * n * n * _COMPLEX * min(lines, 64)
        factor = LU_FILL * model.stiffness.nnz * _COMPLEX
        return result + nnz * 12 + factor + 3 * n * needed * _COMPLEX
    modes = evaluation.modes or 200  # a cut-off search: a typical count
    factor = LU_FILL * model.stiffness.nnz * _REAL
    vectors = VECTORS_PER_MODE * n * (modes + needed) * _REAL
    return result + nnz * 12 + factor + vectors


def memory_problem(model: MatrixModel, lines: int, where: str) -> Problem | None:
    """A one-line refusal when ``model`` cannot be evaluated in the available memory."""
    need, have = estimate_bytes(model, lines), available_bytes()
    if need <= USABLE_SHARE * have:
        return None
    fix = (
        "use responses = 'needed' (the FRF on every DoF is lines x n_dof^2)"
        if model.kept is None and model.n_dof > 100
        else "use evaluation = 'modal' (or 'craig-bampton') with fewer modes, or fewer lines"
    )
    return Problem(
        where,
        f"{model.name!r} ({model.n_dof} DoFs, {len(model.dofs)} responses, "
        f"{lines} lines, {model.evaluation.method}) needs about {need / 2**30:.1f} GiB, "
        f"{have / 2**30:.1f} GiB are available; {fix}",
    )
