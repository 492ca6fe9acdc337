"""The Python package on the shipped EMA model, checked in numpy against
what the compiler claims: the standard form has the descriptor model's
frequency response, every residual filter decouples the known inputs and
disturbances and sees exactly its signature's faults (evaluated here from
the plant and Q, not read from fdic's report), edits recompute, diagnostics
carry their place, and the interpreter lock is released while fdic works.

Run: pytest compiler/python/tests (with the wheel installed; see README).
"""

import os
import threading

import numpy as np
import pytest

import fdic

ROOT = os.path.normpath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
EMA = os.path.join(ROOT, "models", "ema.ema")


@pytest.fixture(scope="module")
def session():
    return fdic.Session.open(EMA)


def response(A, B, C, D, E, s):
    n = A.shape[0]
    E = np.eye(n) if E is None else E
    if n == 0:
        return D.astype(complex)
    return C @ np.linalg.solve(s * E - A, B) + D


def test_names(session):
    assert "EmaSynthesis" in session.models()
    assert "PaperFull" in session.specs()
    assert "BiasVelocity" in session.scenarios()


def test_linearization_and_its_standard_form(session):
    lin = session.linearize("EmaSynthesis")
    n = len(lin.states)
    assert lin.A.shape == (n, n) and lin.B.shape == (n, len(lin.inputs))
    assert lin.input_group("faults") == ["f_w", "f_I", "f_x"]
    ctl = pytest.importorskip("control")
    sys = lin.to_control()
    assert isinstance(sys, ctl.StateSpace)
    assert list(sys.input_labels) == lin.inputs
    # The standard form (E singular here: algebraic variables) has the
    # descriptor model's transfer matrix.
    for w in [0.3, 7.0, 150.0]:
        g = response(lin.A, lin.B, lin.C, lin.D, lin.E, 1j * w)
        h = response(np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C), np.asarray(sys.D), None, 1j * w)
        assert np.allclose(g, h, rtol=1e-7, atol=1e-9 * np.abs(g).max())


def test_analysis_arrays(session):
    a = session.analyze("PaperFull")
    assert a.faults == ["f_w", "f_I", "f_x"]
    assert a.requested.shape == (3, 3) and a.feasible.all()
    assert (a.isolability == np.eye(3, dtype=bool)).all()
    assert a.residuals == ["r1", "r2", "r3"]


def test_bank_filters_decouple_and_see_their_signature(session):
    bank = session.synthesize("PaperFull")
    plant = bank.raw["plant"]
    # (Inputs in the plant's units; the offsets are the operating point's,
    # which the linear filter reads deviations from.)
    assert all(i["scale"] == 1.0 for i in bank.raw["inputs"])
    A, B, C, D = (np.array(plant[k], dtype=float) for k in "ABCD")
    E = np.array(plant["E"], dtype=float) if plant.get("E") else None
    g = plant["input_groups"]
    mu, md, mf = g["controls"], g["disturbances"], g["faults"]
    p = C.shape[0]
    assert [r.signature.tolist() for r in bank.residuals] == np.eye(3, dtype=bool).tolist()
    for r in bank.residuals:
        # (Off DC: the plant has an integrator there.)
        for w in [0.5, 2.0, 40.0]:
            G = response(A, B, C, D, E, 1j * w)
            # [G; I 0 0]: the filter reads y and the known inputs u.
            Ge = np.vstack([G, np.hstack([np.eye(mu), np.zeros((mu, G.shape[1] - mu))])])
            Q = response(r.A, r.B, r.C, r.D, None, 1j * w)
            R = Q @ Ge
            # Each channel against its own size (a cosine).
            size = np.linalg.norm(Q) * np.linalg.norm(Ge, axis=0)
            cos = np.abs(R[0]) / size
            assert cos[: mu + md].max() <= 1e-8, (r.name, w, cos)
            seen = cos[mu + md : mu + md + mf] > 1e-6
            assert seen.tolist() == r.signature.tolist(), (r.name, w, cos)
        assert np.all(r.poles.real < 0)
    ctl = pytest.importorskip("control")
    q = bank.residuals[0].to_control()
    assert q.ninputs == p + mu


def test_compile_c_and_rust(session):
    c = session.compile("PaperDiscrete", target="c")
    assert any(n.endswith(".h") for n in c) and any(n.endswith(".c") for n in c)
    rs = session.compile("PaperDiscrete", target="rust")
    assert any(n.endswith(".rs") for n in rs)
    with pytest.raises(fdic.FdicError, match="unknown target"):
        session.compile("PaperDiscrete", target="ada")


def test_simulation_columns(session):
    sim = session.simulate("BiasVelocity", duration=1.5)
    assert sim.columns[0] == "t" and sim.units["y_w"] == "rad/s"
    t = sim.time
    assert np.all(np.diff(t) > 0) and abs(t[-1] - 1.5) < 1e-9
    # The velocity bias (at 1 s) fires the velocity residual only.
    after = t > 1.2
    assert sim["fired.r1"][after].max() == 1
    assert sim["fired.r2"].max() == 0 and sim["fired.r3"].max() == 0
    pd = pytest.importorskip("pandas")
    df = sim.to_pandas()
    assert isinstance(df, pd.DataFrame) and list(df.columns) == sim.columns


MODEL = """model M "first order" {
    parameter a = 2;
    input u : control;
    input f : fault;
    state x;
    output y = x;
    der(x) = -a*x + u + f;
}
"""


def test_an_edit_recomputes():
    s = fdic.Session.from_string(MODEL, name="m.ema")
    assert s.linearize("M").A[0, 0] == pytest.approx(-2.0)
    s.set_text(MODEL.replace("a = 2", "a = 5"))
    assert s.linearize("M").A[0, 0] == pytest.approx(-5.0)


def test_diagnostics_raise_with_code_and_place():
    bad = MODEL.replace("-a*x", "-gain*x")
    s = fdic.Session.from_string(bad, name="bad.ema")
    with pytest.raises(fdic.DiagnosticError) as e:
        s.linearize("M")
    err = e.value
    assert err.code.startswith("E")
    assert "gain" in err.message
    assert err.line == 7 and err.column > 1
    assert bad[err.span[0] : err.span[1]] == "gain"
    with pytest.raises(fdic.DiagnosticError):
        fdic.Session.from_string("model M {\n    parameter k = ;\n}\n").models()


def test_the_interpreter_lock_is_released(session):
    s = fdic.Session.open(EMA)  # a cold session: the analysis runs
    done = threading.Event()

    def work():
        s.analyze("PaperFull")
        done.set()

    t = threading.Thread(target=work)
    t.start()
    ticks = 0
    while not done.is_set():
        ticks += 1
    t.join()
    # Python ran in this thread while fdic computed in the other.
    assert ticks > 1000
