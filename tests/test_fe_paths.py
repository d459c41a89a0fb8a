"""The three evaluation paths of a sparse matrix model (direct, modal, Craig-Bampton)
against dense solves of random FE-like models, the FE plate of the benchmarks, the
memory refusal, and a matrix model's ``responses`` in a study.

The models are built here, independently of the pipeline: a chain of ``n`` DoFs with
random springs between near neighbours (numbered in a random order, so the matrices
are scattered like an FE export), lumped masses plus some consistent (SPD) mass
coupling, free-free or with a few springs to ground, and Rayleigh, structural or
non-proportional (discrete dampers) damping.  The reference is always
``np.linalg.solve(K + j D + j w C - w^2 M, I)``.  Errors are relative to each entry's
peak over the band (``max_f |H - H_ref| / max_f |H_ref|``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
import scipy.sparse

import pipeline.models.memory as memory
from benchmarks.fe_models import plate
from pipeline import run_study
from pipeline.config import load_config
from pipeline.errors import ConfigError, SingularMatrixError
from pipeline.models.lumped import LumpedModel
from pipeline.models.matrices import DENSE_MAX_DOFS, Evaluation, MatrixModel
from pipeline.models.matrix_files import read_matrices, save_matrices
from pipeline.models.sparse_solve import LineProblem
from pipeline.plan import prepare
from pipeline.threads import single_threaded_blas

DAMPING = ("none", "light", "rayleigh", "structural", "discrete")


@pytest.fixture(autouse=True)
def _one_blas_thread():
    """The dense reference solves are small: BLAS threads only contend on a busy
    machine (an eigh of 260 DoFs took 3 s with them, 10 ms without)."""
    with single_threaded_blas():
        yield


# ------------------------------------------------------------------ models
@dataclass(frozen=True)
class FE:
    """Dense M, C, K (D) of a random FE-like model, its labels, and its dense solves."""

    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    structural: np.ndarray | None
    labels: tuple[str, ...]

    @property
    def n(self) -> int:
        return len(self.labels)

    def model(
        self, evaluation: Evaluation = Evaluation(), kept: list[int] | None = None, name: str = "fe"
    ) -> MatrixModel:
        csr = scipy.sparse.csr_array
        return MatrixModel(
            name,
            self.labels,
            csr(self.mass),
            csr(self.damping),
            csr(self.stiffness),
            None if self.structural is None else csr(self.structural),
            evaluation,
            kept=None if kept is None else tuple(self.labels[i] for i in kept),
        )

    def receptance(self, frequency: np.ndarray, kept: list[int]) -> np.ndarray:
        """``np.linalg.solve`` of the dynamic stiffness at every line, on ``kept``."""
        columns = np.eye(self.n)[:, kept]
        values = np.empty((frequency.size, len(kept), len(kept)), dtype=complex)
        for line, f in enumerate(frequency):
            w = 2 * np.pi * f
            z = self.stiffness + 1j * w * self.damping - w**2 * self.mass
            if self.structural is not None:
                z = z + 1j * self.structural
            values[line] = np.linalg.solve(z, columns)[kept]
        return values

    def modes_hz(self) -> np.ndarray:
        """Undamped natural frequencies by scipy.linalg.eigh, Hz."""
        eigenvalues = scipy.linalg.eigh(self.stiffness, self.mass, eigvals_only=True)
        return np.sqrt(np.clip(eigenvalues, 0.0, None)) / (2 * np.pi)


def _two_node(matrix: np.ndarray, i: int, j: int | None, value: float) -> None:
    matrix[i, i] += value
    if j is not None:
        matrix[j, j] += value
        matrix[i, j] -= value
        matrix[j, i] -= value


def random_fe(
    n: int, seed: int, *, grounded: bool, damping: str = "rayleigh", equal_springs: bool = False
) -> FE:
    """A random sparse chain of ``n`` DoFs (module notes); ``damping`` one of
    :data:`DAMPING`.  ``equal_springs``: every spring 1e4 N/m, no extra coupling (the
    factorisation of a singular part meets an exact zero pivot)."""
    rng = np.random.default_rng(seed)
    m = np.diag(rng.uniform(0.5, 2.0, n))
    k, c = np.zeros((n, n)), np.zeros((n, n))
    for i in range(n - 1):
        _two_node(k, i, i + 1, 1e4 if equal_springs else rng.uniform(1e4, 1e5))
        for j in range(i + 2, min(n, i + 5)):
            if not equal_springs and rng.random() < 0.3:
                _two_node(k, i, j, rng.uniform(1e3, 1e4))
        if not equal_springs and rng.random() < 0.3:  # consistent mass of a bar: SPD
            pair = np.ix_([i, i + 1], [i, i + 1])
            m[pair] += rng.uniform(0.05, 0.2) / 6 * np.array([[2.0, 1.0], [1.0, 2.0]])
    if grounded:
        for i in rng.choice(n, 3, replace=False):
            _two_node(k, int(i), None, rng.uniform(1e4, 1e5))
    structural = None
    if damping == "light":
        c = 0.01 * m + 1e-6 * k
    elif damping == "rayleigh":
        c = 0.2 * m + 2e-5 * k
    elif damping == "structural":
        structural = 0.02 * k
    elif damping == "discrete":
        for _ in range(4):
            i, j = rng.choice(n, 2, replace=False)
            _two_node(c, int(i), int(j), rng.uniform(1.0, 10.0))
        _two_node(c, int(rng.integers(n)), None, 5.0)
    elif damping != "none":
        raise ValueError(damping)
    order = rng.permutation(n)  # scattered numbering, as an FE export
    matrices = [None if a is None else a[np.ix_(order, order)] for a in (m, c, k, structural)]
    return FE(*matrices, tuple(f"{i + 1}:+Z" for i in range(n)))


def relative_to_peak(
    values: np.ndarray, reference: np.ndarray, peak: np.ndarray | None = None
) -> float:
    """``max |values - reference| / peak`` over lines and entries (peak: of reference)."""
    peak = np.abs(reference).max(axis=0) if peak is None else peak
    return float((np.abs(values - reference) / peak).max())


def test_the_random_models_are_what_they_claim() -> None:
    """The helper's models: symmetric, sparse, M SPD, K PSD with one rigid-body mode
    free-free and SPD grounded."""
    for grounded in (False, True):
        fe = random_fe(150, 1, grounded=grounded, damping="discrete")
        for matrix in (fe.mass, fe.damping, fe.stiffness):
            assert np.array_equal(matrix, matrix.T)
        assert np.count_nonzero(fe.stiffness) < 0.06 * fe.n**2
        assert np.linalg.eigvalsh(fe.mass).min() > 0
        eigenvalues = scipy.linalg.eigh(fe.stiffness, fe.mass, eigvals_only=True)
        rigid = int((np.abs(eigenvalues) < 1e-8 * eigenvalues.max()).sum())
        assert rigid == (0 if grounded else 1)
        assert eigenvalues.min() > -1e-8 * eigenvalues.max()


# ------------------------------------------------------------ direct path
@pytest.mark.parametrize("damping", ["rayleigh", "structural", "discrete"])
@pytest.mark.parametrize("grounded", [False, True], ids=["free-free", "grounded"])
@pytest.mark.parametrize("n", [120, 260], ids=["dense-branch", "sparse-branch"])
def test_direct_path_is_the_dense_solve(monkeypatch, n: int, grounded: bool, damping: str) -> None:
    fe = random_fe(n, n + 7 * grounded, grounded=grounded, damping=damping)
    top = float(fe.modes_hz()[-1])
    frequency = np.linspace(0.5, 1.2 * top, 90)  # above 0 Hz: free-free K is singular
    kept = [n - 3, 4, n // 2, 17, 1]  # a subset, not in label order
    solved = []
    original = LineProblem.solve
    monkeypatch.setattr(
        LineProblem, "solve", lambda self, f: solved.append(f.size) or original(self, f)
    )
    frf = fe.model(kept=kept).frf(frequency)
    assert (n > DENSE_MAX_DOFS) == (sum(solved) == frequency.size)  # the branch taken
    assert frf.outputs == frf.inputs == tuple(fe.labels[i] for i in kept)
    assert frf.metadata["evaluation"]["evaluation"] == "direct"
    error = relative_to_peak(frf.values, fe.receptance(frequency, kept))
    # measured: 0 on the dense branch (the same LAPACK solve), 3e-13 - 2e-12 sparse
    assert error < 1e-10, f"direct path differs from the dense solve by {error:.2e}"


def test_direct_path_on_every_dof_by_default() -> None:
    fe = random_fe(60, 2, grounded=False, damping="rayleigh")
    frequency = np.linspace(1.0, 40.0, 30)
    frf = fe.model().frf(frequency)
    assert frf.outputs == fe.labels
    everything = list(range(fe.n))
    assert relative_to_peak(frf.values, fe.receptance(frequency, everything)) < 1e-10


# -------------------------------------------------------------- modal path
KEPT = [0, 10, 33, 70]


@pytest.mark.parametrize("damping", ["light", "structural"])
@pytest.mark.parametrize("grounded", [False, True], ids=["free-free", "grounded"])
def test_modal_path_with_many_modes_matches_below_a_fifth(grounded: bool, damping: str) -> None:
    fe = random_fe(80, 4, grounded=grounded, damping=damping)
    model = fe.model(Evaluation("modal", modes=75), kept=KEPT)
    top = float(fe.modes_hz()[74])
    frequency = np.linspace(0.5, top / 5, 100)
    frf = model.frf(frequency)
    assert model.details["modes"] == 75 and model.details["residual"] is True
    assert model.details["highest_mode_hz"] == pytest.approx(top, rel=1e-8)
    error = relative_to_peak(frf.values, fe.receptance(frequency, KEPT))
    # measured: 2.0e-6 (free-free) and 4.2e-7 (grounded) with light Rayleigh damping,
    # 3.2e-6 and 1.7e-6 with the loss factor 0.02
    assert error < 1e-5, f"75 of 80 modes + residual: {error:.2e} below a fifth"


@pytest.mark.parametrize("damping", ["light", "structural"])
@pytest.mark.parametrize("grounded", [False, True], ids=["free-free", "grounded"])
def test_residual_reduces_the_truncation_error_tenfold(grounded: bool, damping: str) -> None:
    fe = random_fe(120, 5, grounded=grounded, damping=damping)
    top = float(fe.modes_hz()[39])
    frequency = np.linspace(0.3, 1.2 * top, 150)
    below = frequency <= top / 5
    reference = fe.receptance(frequency, KEPT)
    peak = np.abs(reference).max(axis=0)
    errors = {}
    for residual in (False, True):
        model = fe.model(Evaluation("modal", modes=40, residual=residual), kept=KEPT)
        values = model.frf(frequency).values
        assert model.details["residual"] is residual
        assert model.details["highest_mode_hz"] == pytest.approx(top, rel=1e-8)
        errors[residual] = relative_to_peak(values[below], reference[below], peak)
    # measured: with the residual 1.0e-6 - 1.1e-5, without 1.8e-3 - 1.1e-2, ratios
    # 1000-1850 (the residual is second order in (f / f_c)^2: a static-only residual
    # would give ratios of about (f_c / f)^2 >= 25 here)
    assert errors[True] * 10 <= errors[False], f"residual gains less than 10x: {errors}"
    assert errors[True] * 100 <= errors[False], f"residual not second order: {errors}"
    assert errors[True] < 1e-4, errors


@pytest.mark.parametrize("cut_modes", [10, 40], ids=["first-pass", "grown"])
@pytest.mark.parametrize("grounded", [False, True], ids=["free-free", "grounded"])
def test_modes_below_hz_keeps_every_mode_below_the_cut_off(grounded: bool, cut_modes: int) -> None:
    """Cut-off between modes ``cut_modes`` and ``cut_modes + 1``: 10 are found in the
    first pass of 24 modes, 40 only after the count grew (24 -> 36 -> 54)."""
    fe = random_fe(150, 6, grounded=grounded, damping="light")
    exact = fe.modes_hz()
    cut = float(exact[cut_modes - 1] + exact[cut_modes]) / 2
    model = fe.model(Evaluation("modal", below_hz=cut), kept=KEPT)
    frf = model.frf(np.linspace(0.5, cut / 5, 20))
    assert int((exact <= cut).sum()) == cut_modes
    assert model.details["modes"] == cut_modes
    assert model.details["highest_mode_hz"] == pytest.approx(exact[cut_modes - 1], rel=1e-8)
    assert frf.metadata["evaluation"]["modes"] == cut_modes
    # a count with the cut-off is the least number kept
    model = fe.model(Evaluation("modal", modes=cut_modes + 5, below_hz=cut), kept=KEPT)
    model.frf(np.linspace(0.5, cut / 5, 5))
    assert model.details["modes"] == cut_modes + 5


@pytest.mark.parametrize("damping", ["none", "light"])
@pytest.mark.parametrize("grounded", [False, True], ids=["free-free", "grounded"])
def test_modal_error_bound_holds_below_a_fifth(grounded: bool, damping: str) -> None:
    fe = random_fe(100, 8, grounded=grounded, damping=damping)
    for modes in (20, 50):
        model = fe.model(Evaluation("modal", modes=modes), kept=KEPT)
        top = float(fe.modes_hz()[modes - 1])
        frequency = np.linspace(0.3, 1.2 * top, 160) + 1e-3  # off the undamped modes
        values = model.frf(frequency).values
        reference = fe.receptance(frequency, KEPT)
        fifth = frequency <= top / 5
        error = relative_to_peak(values[fifth], reference[fifth], np.abs(values).max(axis=0))
        bound = model.details["error_bound"]["relative_to_peak_below_fifth"]
        # measured: errors 0.15-0.64 of the bound on these models
        assert 0 < error <= bound, f"{modes} modes: error {error:.2e} over the bound {bound:.2e}"


def test_modal_error_bound_holds_for_a_band_far_below_the_modes() -> None:
    """Every line far below the highest kept mode (3 modes kept, lines up to f_3 / 300).
    The bound is ``x^2 / (1 - x)`` times the static residual's share, ``x = (f / f_3)^2``
    (1.2e-10 at f_3 / 300).  But the residual is expanded about the shift
    ``sigma = -1e-4 w_3^2`` (modal_synthesis.residual_flexibility), not about 0: each
    truncated term's error is ``y^2 / (1 - y)`` with ``y = (w^2 - sigma) / (w_r^2 - sigma)
    >= 1e-4 w_3^2 / w_r^2``, so it cannot fall below ~1e-8 of the residual whatever the
    frequency.  Measured: error 1.3e-8, bound 1.7e-10 (dense solve vs the sum over all
    eigh modes: 3e-13); the same residual with the shift -1e-7 w_3^2 gives 1.3e-10,
    within the bound."""
    fe = random_fe(60, 2, grounded=True, damping="none")
    kept = KEPT[:3]
    model = fe.model(Evaluation("modal", modes=3), kept=kept)
    top = float(fe.modes_hz()[2])
    frequency = np.linspace(0.01, top / 300, 20)
    values = model.frf(frequency).values
    error = relative_to_peak(values, fe.receptance(frequency, kept), np.abs(values).max(axis=0))
    bound = model.details["error_bound"]["relative_to_peak_below_fifth"]
    assert error > 1e-11  # far above the dense solve's own error
    assert error <= bound, (
        f"LIBRARY BUG (pipeline/models/matrices.py _error_bound with "
        f"modal_synthesis.truncation_bound): the modal error bound {bound:.2e} is below the "
        f"actual error {error:.2e} for lines under f_top / 300; the residual is expanded "
        "about sigma = -1e-4 w_top^2, and that shift's error (~(1e-4)^2 of the residual) is "
        "missing from the bound (x should be (f^2 + 1e-4 f_top^2) / f_c^2, not f^2 / f_c^2)"
    )


# ----------------------------------------------------------- Craig-Bampton
BOUNDARY = [0, 40, 79]


def _fixed_interface_hz(fe: FE, boundary: list[int]) -> np.ndarray:
    inner = np.setdiff1d(np.arange(fe.n), boundary)
    eigenvalues = scipy.linalg.eigh(
        fe.stiffness[np.ix_(inner, inner)], fe.mass[np.ix_(inner, inner)], eigvals_only=True
    )
    return np.sqrt(np.clip(eigenvalues, 0.0, None)) / (2 * np.pi)


@pytest.mark.parametrize("grounded", [False, True], ids=["free-free", "grounded"])
def test_craig_bampton_reproduces_the_model_below_its_first_fixed_interface_mode(
    grounded: bool,
) -> None:
    fe = random_fe(80, 9, grounded=grounded, damping="rayleigh")
    fixed = _fixed_interface_hz(fe, BOUNDARY)
    frequency = np.linspace(0.3, fixed[0], 120, endpoint=False)
    reference = fe.receptance(frequency, BOUNDARY)
    errors = []
    for modes in (5, 40, fixed.size - 1):
        model = fe.model(Evaluation("craig-bampton", modes=modes), kept=BOUNDARY)
        frf = model.frf(frequency)
        assert frf.outputs == tuple(fe.labels[i] for i in BOUNDARY)
        assert model.details["modes"] == modes
        assert model.details["highest_mode_hz"] == pytest.approx(fixed[modes - 1], rel=1e-8)
        errors.append(relative_to_peak(frf.values, reference))
    # measured (free-free / grounded): 5 modes 6.4e-2 / 1.0e-1, 40 modes 7.0e-5 / 7.5e-4,
    # 76 of the 77 fixed-interface modes 2e-13 / 7e-13
    assert errors[1] < 3e-3, errors
    assert errors[1] < errors[0] / 50, errors  # converging with the modes
    assert errors[2] < 1e-10, errors  # all but one: exact


@pytest.mark.parametrize("structural", [False, True], ids=["viscous", "loss-factor"])
def test_craig_bampton_npz_round_trip(tmp_path: Path, structural: bool) -> None:
    fe = random_fe(90, 10, grounded=True, damping="structural" if structural else "discrete")
    model = fe.model(Evaluation("craig-bampton", modes=12), kept=[5, 44, 60, 88])
    frequency = np.linspace(0.5, 60.0, 80)
    cb = model.frf(frequency)
    path = model.reduced().save(tmp_path / "cb.npz")
    matrices, dofs, responses = read_matrices(path)
    assert responses == cb.outputs
    assert len(dofs) == 4 + 12 and dofs[:4] == responses
    assert set(matrices) == ({"M", "C", "K", "D"} if structural else {"M", "C", "K"})
    dense = {key: value.toarray() for key, value in matrices.items()}
    lumped = LumpedModel(dofs, dense["M"], dense["C"], dense["K"], structural=dense.get("D"))
    again = lumped.frf(frequency).select(responses, responses)
    assert relative_to_peak(again.values, cb.values) < 1e-10


def test_craig_bampton_with_one_boundary_dof_of_a_free_free_chain() -> None:
    """One boundary DoF holds a free-free chain statically: no error, and the FRF."""
    fe = random_fe(60, 11, grounded=False, damping="rayleigh")
    fixed = _fixed_interface_hz(fe, [7])
    model = fe.model(Evaluation("craig-bampton", modes=25), kept=[7])
    frequency = np.linspace(0.3, fixed[0], 60, endpoint=False)
    error = relative_to_peak(model.frf(frequency).values, fe.receptance(frequency, [7]))
    assert error < 3e-6, error  # measured 2.7e-7


def _two_parts(equal_springs: bool) -> FE:
    """A grounded chain (DoFs 0-29) and a free-free chain (30-49), not connected."""
    held = random_fe(30, 12, grounded=True)
    free = random_fe(20, 13, grounded=False, equal_springs=equal_springs)
    blocks = [
        scipy.linalg.block_diag(getattr(held, key), getattr(free, key))
        for key in ("mass", "damping", "stiffness")
    ]
    return FE(*blocks, None, tuple(f"{i + 1}:+Z" for i in range(50)))


def test_craig_bampton_refuses_a_boundary_that_leaves_a_part_free() -> None:
    """The boundary on the held part only: K_ii has the free part's rigid-body mode.
    With springs of equal value the factorisation meets an exact zero pivot."""
    fe = _two_parts(equal_springs=True)
    model = fe.model(Evaluation("craig-bampton", modes=5), kept=[0, 29])
    with pytest.raises(SingularMatrixError, match="(?i)craig-bampton") as caught:
        model.frf(np.linspace(1.0, 10.0, 5))
    assert "boundary" in str(caught.value)


def test_craig_bampton_refuses_a_free_part_with_generic_stiffness() -> None:
    """The same topology with random spring values: K_ii is as singular (rank n_i - 1),
    but SuperLU's pivot comes out ~1e-12 instead of 0, and K_ib is consistent with
    K_ii (a PSD K: K_ii v = 0 implies K_ib^T v = 0), so the residual check passes too.
    reduce() documents SingularMatrixError for 'a free part'."""
    fe = _two_parts(equal_springs=False)
    model = fe.model(Evaluation("craig-bampton", modes=5), kept=[0, 29])
    raised = None
    try:
        model.reduced()
    except SingularMatrixError as err:
        raised = err
    assert raised is not None and "boundary" in str(raised), (
        "LIBRARY BUG (pipeline/models/craig_bampton.py reduce, the K_ii Factor): a "
        "boundary that leaves a disconnected free-free part free is not refused when the "
        "stiffness values are generic (no exact zero pivot); the fixed-interface modes "
        "then include the free part's 0 Hz rigid-body mode"
    )


# ---------------------------------------------------------------- FE plate
def test_plate_sparse_direct_is_the_dense_solve() -> None:
    grillage = plate(8, 8)
    n = len(grillage.dofs)
    assert n == 384 > DENSE_MAX_DOFS
    corners = list(grillage.corner_dofs())
    kept = [grillage.dofs.index(d) for d in corners]
    loss = 0.02
    fe = FE(
        grillage.mass.toarray(),
        np.zeros((n, n)),
        grillage.stiffness.toarray(),
        loss * grillage.stiffness.toarray(),
        grillage.dofs,
    )
    model = MatrixModel(
        "plate",
        grillage.dofs,
        grillage.mass,
        scipy.sparse.csr_array((n, n)),
        grillage.stiffness,
        loss * grillage.stiffness,
        kept=tuple(corners),
    )
    # The rigid-body inertia makes the free-free plate's dynamic stiffness ill
    # conditioned at low lines (6e11 at 5 Hz, 6e9 at 50 Hz): checked against iterative
    # refinement (residuals in long double), the sparse solve is there within 2e-10 of
    # the peak and the dense one within 1.2e-9 from 50 Hz, 8e-11 / 1.3e-10 from 100 Hz,
    # 1.6e-11 / 2.1e-11 from 200 Hz.  So the band starts at 200 Hz (elastic modes from
    # 729 Hz; measured sparse vs dense 2.8e-11).
    frequency = np.linspace(200.0, 3000.0, 40)
    error = relative_to_peak(model.frf(frequency).values, fe.receptance(frequency, kept))
    assert error < 1e-9, error


# ------------------------------------------------------------------ memory
def test_memory_problem_refuses_a_model_over_the_available_memory(monkeypatch) -> None:
    fe = random_fe(150, 14, grounded=True)
    small = fe.model(name="small", kept=[0, 1])
    assert memory.memory_problem(small, 200, "substructures[0]") is None  # real memory
    monkeypatch.setattr(memory, "available_bytes", lambda: 10 * 2**20)
    for model, fix in (
        (fe.model(name="big"), "responses = 'needed'"),
        (fe.model(name="big", kept=[0, 1]), "evaluation = 'modal'"),
    ):
        problem = memory.memory_problem(model, 2000, "substructures[0]")
        assert problem is not None and problem.path == "substructures[0]"
        message = str(problem)
        assert "\n" not in message and message.startswith("substructures[0]: 'big' (150 DoFs")
        assert "GiB" in message and fix in message


STUDY = """[study]
name = "fe"

[frequency]
start_hz = 1.0
stop_hz = 40.0
lines = 60

[[substructures]]
name = "X"
model = "matrices"
matrices = "X.npz"
{extra}
[[substructures]]
name = "L"
model = "lumped"
masses = {{ "1001:+Z" = 2.0, "1002:+Z" = 1.0 }}
springs = [["1001:+Z", "1002:+Z", 5e4], ["1002:+Z", "ground", 2e4]]
dampers = [["1001:+Z", "1002:+Z", 5.0]]

[coupling]
interfaces = [["150:+Z", "1001:+Z"]]
methods = ["lm-fbs"]

[reference]
model = "assembled"
methods = ["direct"]
"""


def _study(folder: Path, fe: FE, extra: str = "") -> Path:
    save_matrices(folder / "X.npz", {"M": fe.mass, "K": fe.stiffness, "C": fe.damping}, fe.labels)
    path = folder / "study.toml"
    path.write_text(STUDY.format(extra=extra), encoding="utf-8")
    return path


def test_a_study_over_the_memory_is_refused_before_computing(tmp_path: Path, monkeypatch) -> None:
    """Its FRF on all 260 DoFs is 60 lines x 260^2 (0.12 GiB with its copy)."""
    fe = random_fe(260, 15, grounded=True)
    path = _study(tmp_path, fe, 'responses = "all"\n')

    def computed(*args, **kwargs):
        raise AssertionError("a refused study computed an FRF")

    monkeypatch.setattr(LineProblem, "solve", computed)
    monkeypatch.setattr(MatrixModel, "frf", computed)
    assert prepare(load_config(path)).substructures[0].dofs == fe.labels  # real memory
    monkeypatch.setattr(memory, "available_bytes", lambda: 10 * 2**20)
    with pytest.raises(ConfigError, match="GiB") as caught:
        prepare(load_config(path))
    message = str(caught.value)
    assert "substructures[0]: 'X' (260 DoFs, 260 responses, 60 lines, direct)" in message
    assert "responses = 'needed'" in message
    with pytest.raises(ConfigError, match="GiB"):
        run_study(path, tmp_path / "out")
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------- responses
def _coupled_truth(fe: FE, frequency: np.ndarray) -> tuple[tuple[str, ...], np.ndarray]:
    """The study's assembly by a dense solve: X's 150 DoFs, then 1002:+Z (1001 -> 150)."""
    n = fe.n + 1
    m, c, k = (np.zeros((n, n)) for _ in range(3))
    for total, block in zip((m, c, k), (fe.mass, fe.damping, fe.stiffness)):
        total[:-1, :-1] += block
    at, other = fe.labels.index("150:+Z"), n - 1
    m[at, at] += 2.0
    m[other, other] += 1.0
    _two_node(k, at, other, 5e4)
    _two_node(k, other, None, 2e4)
    _two_node(c, at, other, 5.0)
    w = 2 * np.pi * frequency[:, None, None]
    return fe.labels + ("1002:+Z",), np.linalg.inv(k + 1j * w * c - w**2 * m)


@pytest.mark.parametrize(
    ("extra", "own"),
    [
        ("", ("1:+Z", "150:+Z")),
        ('responses = ["5:+Z"]\n', ("1:+Z", "5:+Z", "150:+Z")),
        ('responses = "all"\n', None),
    ],
    ids=["auto", "listed", "all"],
)
def test_responses_of_a_matrix_model_in_a_study(
    tmp_path: Path, extra: str, own: tuple[str, ...] | None
) -> None:
    """150 DoFs > 100: auto is 'needed' (the interface 150:+Z and the default
    component's first DoF 1:+Z); a list adds to it; 'all' keeps every DoF."""
    fe = random_fe(150, 16, grounded=False, damping="rayleigh")
    path = _study(tmp_path, fe, extra)
    own = fe.labels if own is None else own
    result = run_study(path)
    assert result.plan.substructures[0].dofs == own
    coupled = result.coupled["lm-fbs"]
    assert coupled.outputs == coupled.inputs == own + ("1002:+Z",)
    labels, truth = _coupled_truth(fe, result.plan.frequency)
    rows = [labels.index(d) for d in coupled.outputs]
    error = relative_to_peak(coupled.values, truth[:, rows][:, :, rows])
    assert error < 1e-10, error  # measured 1e-14 (auto) - 1.5e-13 (all)


def test_an_unknown_response_dof_is_refused(tmp_path: Path) -> None:
    fe = random_fe(150, 16, grounded=False)
    path = _study(tmp_path, fe, 'responses = ["5:+Z", "999:+Z"]\n')
    with pytest.raises(ConfigError, match=r"substructures\[0\]\.responses") as caught:
        prepare(load_config(path))
    assert "999:+Z" in str(caught.value) and "'5:+Z'" not in str(caught.value)
