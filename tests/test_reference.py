"""Exact references agree with each other; modal-real shows its real error."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.sparse

from pipeline import reference
from pipeline.compare import peaks, relative_error
from pipeline.errors import ConfigError, DimensionError, InvalidOptionError
from pipeline.models import half_car
from pipeline.models.assembled import assemble
from pipeline.models.matrices import MatrixModel
from pipeline.models.modal import ModalModel
from pipeline.study import run_study

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def car_and_direct(paper, axis):
    car = half_car.car(paper)
    return car, reference.direct(car, axis)


def test_direct_is_the_inverse_of_the_dynamic_stiffness(car_and_direct, axis):
    car, direct = car_and_direct
    product = np.einsum("fij,fjk->fik", car.dynamic_stiffness(axis), direct.values)
    np.testing.assert_allclose(product, np.broadcast_to(np.eye(4), product.shape), atol=1e-10)


def test_determinant_equals_direct(car_and_direct, axis):
    car, direct = car_and_direct
    assert relative_error(reference.determinant(car, axis), direct).max() < 1e-10
    part = reference.determinant(car, axis, outputs=["u3"], inputs=["u2", "u4"])
    assert relative_error(part, direct.select(["u3"], ["u2", "u4"])).max() < 1e-10


def test_complex_modes_are_exact_for_non_proportional_damping(car_and_direct, axis):
    car, direct = car_and_direct
    assert relative_error(reference.modal_complex(car, axis), direct).max() < 1e-8


def test_real_modes_show_the_non_proportional_damping_error(car_and_direct, axis):
    car, direct = car_and_direct
    error = relative_error(reference.modal_real(car, axis), direct).max(axis=0)
    driving = np.diag(error)
    assert np.all((driving > 0.03) & (driving < 0.10))  # several per cent, not hidden
    assert error[2, 3] > 0.5  # H34 couples the two close hop modes: large error


def test_truncation_drops_the_hop_modes(car_and_direct, axis):
    car, direct = car_and_direct
    truncated = reference.modal_complex(car, axis, n_modes=2)
    low = axis < 0.5
    assert relative_error(truncated, direct)[:, 2, 2].max() > 0.5
    assert relative_error(truncated, direct)[low, 0, 0].max() < 0.05
    with pytest.raises(InvalidOptionError, match="n_modes must be between 1 and 4"):
        reference.modal_real(car, axis, n_modes=5)


def test_modes_of_the_paper_car(car_and_direct):
    car, _ = car_and_direct
    found = reference.modes(car)
    np.testing.assert_allclose(found.undamped_hz, [0.999, 1.600, 9.208, 9.317], atol=0.005)
    assert np.all(found.damped_hz < found.undamped_hz)
    assert np.all((found.damping_ratio > 0.1) & (found.damping_ratio < 0.25))


def test_peaks_of_a_single_dof_oscillator():
    frequency = np.linspace(1.0, 20.0, 2000)
    fn, zeta = 7.0, 0.02
    values = 1.0 / (fn**2 - frequency**2 + 2j * zeta * fn * frequency)
    peak_hz, dip_hz = peaks(frequency, values)
    expected = fn * np.sqrt(1 - 2 * zeta**2)
    np.testing.assert_allclose(peak_hz, [expected], atol=1e-3)
    assert dip_hz.size == 0


def test_a_modal_model_and_a_large_matrix_model_have_no_assembled_reference(tmp_path):
    """The sparse assembly takes physical matrices only: mixing a modal model with a matrix
    model over 200 DoFs is refused by ``assemble`` and, with its key, by the study."""
    frame = ROOT / "data" / "fe_frame"
    shapes = ", ".join(f'"{2000 + i}:+Z" = [0.3]' for i in range(1, 5))
    study = tmp_path / "study.toml"
    study.write_text(
        '[study]\nname = "modal_on_fe"\n[frequency]\nstart_hz = 2.0\nstop_hz = 50.0\n'
        'lines = 10\n[[substructures]]\nname = "frame"\nmodel = "matrices"\n'
        f'matrices = "{(frame / "frame.npz").as_posix()}"\n'
        f'dofs_file = "{(frame / "frame_dofs.csv").as_posix()}"\n'
        '[[substructures]]\nname = "engine"\nmodel = "modal"\nfrequencies_hz = [12.0]\n'
        f"damping_ratios = [0.02]\nshapes = {{ {shapes} }}\n[coupling]\n"
        'interfaces = [["1:+Z", "2001:+Z"], ["40:+Z", "2002:+Z"], ["1161:+Z", "2003:+Z"], '
        '["1200:+Z", "2004:+Z"]]\n[reference]\nmodel = "assembled"\n'
    )
    with pytest.raises(
        ConfigError,
        match=r"reference.model: 'assembled' of modal models "
        r"\(substructures\[1\]\) and matrix models over 200 DoFs "
        r"\(substructures\[0\]\) is not supported",
    ):
        run_study(study)
    plan_modules = [
        ModalModel("engine", ("e",), np.array([10.0]), np.array([0.02]), np.array([[1.0]])),
        _chain_matrix_model(250),
    ]
    with pytest.raises(DimensionError, match="modal models and matrix models over 200 DoFs"):
        assemble(plan_modules, [("1:+Z", "e")])


def _chain_matrix_model(n: int) -> MatrixModel:
    """A free chain of ``n`` unit masses and 1e4 N/m springs on DoFs ``"1:+Z"``..."""
    stiffness = (
        scipy.sparse.diags(
            [np.r_[1.0, 2.0 * np.ones(n - 2), 1.0], -np.ones(n - 1), -np.ones(n - 1)], [0, 1, -1]
        ).tocsr()
        * 1e4
    )
    labels = tuple(f"{i}:+Z" for i in range(1, n + 1))
    return MatrixModel(
        "chain", labels, scipy.sparse.identity(n, format="csr"), 1e-4 * stiffness, stiffness
    )
