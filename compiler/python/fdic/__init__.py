"""fdic: fault detection and isolation filters from ``.ema`` models.

The compiler as a library. A :class:`Session` holds model sources (files or
strings), parses each once and computes on demand, memoized, what is asked:
linearizations, a specification's signatures and verified filter bank,
generated C99/Rust code, simulations. An edit of a source
(:meth:`Session.set_text`) recomputes only what depended on it.

>>> import fdic
>>> s = fdic.Session.open("models/ema.ema")           # doctest: +SKIP
>>> lin = s.linearize("EmaSynthesis")                  # doctest: +SKIP
>>> bank = s.synthesize("PaperFull")                   # doctest: +SKIP
>>> bank.residuals[0].to_control()                     # doctest: +SKIP

Matrices are numpy arrays; a linearization or a residual filter converts to
a python-control ``StateSpace`` (``to_control()``); signatures and
isolability come as boolean arrays with the fault and residual names;
simulations as arrays with named columns (a pandas ``DataFrame`` when pandas
is installed). Errors in a source raise :class:`DiagnosticError`, with the
diagnostic's code, message, place and hint. The interpreter lock is released
while fdic computes.
"""

from __future__ import annotations

import io
import json
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from . import _native

__all__ = [
    "Session",
    "Linearization",
    "Analysis",
    "Bank",
    "Residual",
    "Simulation",
    "Diagnostic",
    "DiagnosticError",
    "FdicError",
    "VERSION",
]

VERSION: str = _native.VERSION


class FdicError(Exception):
    """A computation failed (no standard form, a numerical stage, a file)."""


@dataclass
class Diagnostic:
    """One diagnostic of a source: its code (``E0002``), message, place."""

    code: str
    message: str
    file: str
    line: int
    column: int
    end_line: int
    end_column: int
    start: int
    end: int
    label: str = ""
    hint: Optional[str] = None

    def __str__(self) -> str:
        s = f"{self.file}:{self.line}:{self.column}: error[{self.code}]: {self.message}"
        if self.hint:
            s += f"\n  help: {self.hint}"
        return s


class DiagnosticError(FdicError):
    """The source is wrong: ``diagnostics`` says where and why.

    ``code``, ``message``, ``line``, ``column`` and ``hint`` are those of the
    first diagnostic.
    """

    def __init__(self, diagnostics: List[Diagnostic]):
        self.diagnostics = diagnostics
        d = diagnostics[0]
        self.code, self.line, self.column, self.hint = d.code, d.line, d.column, d.hint
        self.span = (d.start, d.end)
        super().__init__("\n".join(str(x) for x in diagnostics))

    @property
    def message(self) -> str:
        return self.diagnostics[0].message


def _call(f, *args, **kwargs):
    try:
        return f(*args, **kwargs)
    except _native.NativeError as e:
        payload = json.loads(e.args[0])
        if payload["kind"] == "diagnostics" and payload["diagnostics"]:
            raise DiagnosticError([Diagnostic(**d) for d in payload["diagnostics"]]) from None
        raise FdicError(payload["message"]) from None


def _mat(rows, nrows: int = 0, ncols: int = 0) -> np.ndarray:
    a = np.array(rows, dtype=float)
    if a.size == 0:
        return np.zeros((nrows, ncols))
    return a


def _state_space(a, b, c, d, dt, inputs=None, outputs=None, states=None):
    import control  # python-control, an optional dependency

    names = {}
    if inputs is not None:
        names["inputs"] = list(inputs)
    if outputs is not None:
        names["outputs"] = list(outputs)
    if states is not None and len(states) == a.shape[0]:
        names["states"] = list(states)
    if dt is None:
        return control.ss(a, b, c, d, **names)
    return control.ss(a, b, c, d, dt, **names)


@dataclass
class Linearization:
    """A model's synthesis form ``E x' = A x + B u``, ``y = C x + D u`` at an
    operating point. ``E`` is ``None`` in standard form (``E = I``)."""

    model: str
    operating_point: str
    states: List[str]
    inputs: List[str]
    outputs: List[str]
    groups: Dict[str, int]
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    E: Optional[np.ndarray]
    sample_time: Optional[float]
    rank_e: int
    max_derivative: float
    _standard: Optional["Linearization"] = field(default=None, repr=False)

    @classmethod
    def _from_json(cls, text: str) -> "Linearization":
        v = json.loads(text)
        n, m, p = len(v["states"]), len(v["inputs"]), len(v["outputs"])
        return cls(
            model=v["model"],
            operating_point=v["operating_point"],
            states=v["states"],
            inputs=v["inputs"],
            outputs=v["outputs"],
            groups=v["groups"],
            A=_mat(v["A"], n, n),
            B=_mat(v["B"], n, m),
            C=_mat(v["C"], p, n),
            D=_mat(v["D"], p, m),
            E=None if v["E"] is None else _mat(v["E"], n, n),
            sample_time=v["sample_time"],
            rank_e=v["rank_e"],
            max_derivative=v["max_derivative"],
        )

    def input_group(self, name: str) -> List[str]:
        """The inputs of one group: ``controls``, ``disturbances``,
        ``faults``, ``noise`` or ``aux`` (Varga's order)."""
        order = ["controls", "disturbances", "faults", "noise", "aux"]
        start = sum(self.groups[g] for g in order[: order.index(name)])
        return self.inputs[start : start + self.groups[name]]

    def to_control(self):
        """A python-control ``StateSpace``. A descriptor system (``E`` not
        the identity) is first brought to standard form by fdic (its proper
        part: ``E`` singular with a proper transfer matrix gives a standard
        system of order ``rank E``, or lower); an improper model raises
        :class:`FdicError`."""
        sys = self if self.E is None else self._standard
        if sys is None:
            raise FdicError("no standard form was computed for this linearization")
        return _state_space(sys.A, sys.B, sys.C, sys.D, sys.sample_time, sys.inputs, sys.outputs, sys.states)


@dataclass
class Residual:
    """One residual filter ``r = Q [y; u]`` of a bank and its decisions."""

    name: str
    signature: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    sample_time: Optional[float]
    poles: np.ndarray
    dc_gains: np.ndarray
    least_order: Optional[int]
    threshold: Optional[float]
    inputs: List[str] = field(default_factory=list)

    @property
    def order(self) -> int:
        return self.A.shape[0]

    def to_control(self):
        """The filter ``Q`` as a python-control ``StateSpace`` (inputs: the
        bank's inputs in order, measured outputs then known inputs)."""
        return _state_space(self.A, self.B, self.C, self.D, self.sample_time, self.inputs, [self.name])


@dataclass
class Bank:
    """A verified residual bank (the ``fdic.bank/3`` file ``fdic
    synthesize`` writes), with its filters as arrays."""

    name: str
    model: str
    inputs: List[str]
    faults: List[str]
    residuals: List[Residual]
    signatures: np.ndarray
    raw: dict = field(repr=False)

    @classmethod
    def _from_json(cls, text: str) -> "Bank":
        v = json.loads(text)
        faults = [f if isinstance(f, str) else f.get("name", "") for f in v["faults"]]
        inputs = [i["name"] for i in v["inputs"]]
        res = []
        for r in v["residuals"]:
            f = r["filter"]
            n = len(f["A"])
            res.append(
                Residual(
                    name=r["name"],
                    signature=np.array(r["signature"], dtype=bool),
                    A=_mat(f["A"], n, n),
                    B=_mat(f["B"], n, len(inputs)),
                    C=_mat(f["C"], 1, n),
                    D=_mat(f["D"], 1, len(inputs)),
                    sample_time=f.get("sample_time"),
                    poles=np.array([complex(p["re"], p["im"]) for p in r.get("poles", [])]),
                    dc_gains=np.array(
                        [np.nan if g is None or isinstance(g, str) else g for g in r.get("dc_gains", [])],
                        dtype=float,
                    ),
                    least_order=r.get("least_order"),
                    threshold=r.get("threshold"),
                    inputs=inputs,
                )
            )
        sig = np.array([r.signature for r in res], dtype=bool) if res else np.zeros((0, len(faults)), bool)
        return cls(v["name"], v["model"], inputs, faults, res, sig, v)


@dataclass
class Analysis:
    """A specification's analysis: the report of ``fdic analyze --format
    json`` (``report``), with the signatures and isolability as arrays."""

    report: dict
    faults: List[str]
    achievable: np.ndarray
    requested: np.ndarray
    feasible: np.ndarray
    least_orders: List[Optional[int]]
    isolability: Optional[np.ndarray]
    """The bank's achieved signature matrix (residuals × faults)."""
    residuals: List[str]

    @classmethod
    def _from_json(cls, text: str) -> "Analysis":
        r = json.loads(text)
        faults = list(r.get("faults", []))
        m = len(faults)

        def bits(s: str) -> List[bool]:
            return [c == "1" for c in s.strip("[]").split()]

        ach = np.array([bits(s) for s in r.get("achievable", [])], dtype=bool).reshape(-1, m)
        req = r.get("requested", [])
        rows = np.array([bits(x["signature"]) for x in req], dtype=bool).reshape(-1, m)
        feas = np.array([bool(x["feasible"]) for x in req], dtype=bool)
        iso = r.get("isolability") or {}
        iso_m = np.array(iso["weak"], dtype=bool) if iso.get("weak") else None
        names: List[str] = list(iso.get("residuals", []))
        return cls(r, faults, ach, rows, feas, [x.get("least_order") for x in req], iso_m, names)


@dataclass
class Simulation:
    """A simulated scenario: ``time`` and one array per column (``columns``
    in order: inputs and faults, model outputs, the bank's residuals,
    thresholds, firing and decisions when monitored), units by name."""

    scenario: str
    columns: List[str]
    units: Dict[str, Optional[str]]
    data: np.ndarray

    @property
    def time(self) -> np.ndarray:
        return self.data[:, 0]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[:, self.columns.index(name)]

    def to_pandas(self):
        """A pandas ``DataFrame`` (columns by name, without units)."""
        import pandas as pd

        return pd.DataFrame(self.data, columns=self.columns)

    @classmethod
    def _from_csv(cls, scenario: str, text: str) -> "Simulation":
        head, _, body = text.partition("\n")
        cols, units = [], {}
        for h in head.split(","):
            h = h.strip()
            if h.endswith("]") and " [" in h:
                name, unit = h[:-1].split(" [", 1)
            else:
                name, unit = h, None
            cols.append(name)
            units[name] = unit
        data = np.loadtxt(io.StringIO(body), delimiter=",", ndmin=2) if body.strip() else np.zeros((0, len(cols)))
        return cls(scenario, cols, units, data)


class Session:
    """Sources and everything computed from them (memoized).

    Create with :meth:`open` (a file) or :meth:`from_string`; add more
    sources with :meth:`add`. Queries name a model, specification or
    scenario of the session's first source unless ``source=`` says which.
    """

    def __init__(self) -> None:
        self._native = _native.NativeSession()
        self._sources: List[int] = []

    @classmethod
    def open(cls, path: str) -> "Session":
        """A session on the file at ``path``."""
        s = cls()
        s._sources.append(_call(s._native.open, str(path)))
        return s

    @classmethod
    def from_string(cls, text: str, name: str = "<string>") -> "Session":
        """A session on ``text`` (shown as ``name`` in diagnostics)."""
        s = cls()
        s._sources.append(s._native.add(name, text))
        return s

    def add(self, text: str, name: str = "<string>") -> int:
        """Add a source; its index (for ``source=``)."""
        i = self._native.add(name, text)
        self._sources.append(i)
        return i

    def set_text(self, text: str, source: Optional[int] = None) -> None:
        """Replace a source's text: only what depended on it is recomputed."""
        _call(self._native.set_text, self._src(source), text)

    def text(self, source: Optional[int] = None) -> str:
        """A source's current text."""
        return _call(self._native.text, self._src(source))

    def _src(self, source: Optional[int]) -> int:
        return self._sources[0] if source is None else source

    def models(self, source: Optional[int] = None) -> List[str]:
        """The models (and ``linear``/``transfer`` blocks) declared."""
        return _call(self._native.names, self._src(source))[0]

    def specs(self, source: Optional[int] = None) -> List[str]:
        """The FDI specifications declared."""
        return _call(self._native.names, self._src(source))[1]

    def scenarios(self, source: Optional[int] = None) -> List[str]:
        """The scenarios declared."""
        return _call(self._native.names, self._src(source))[2]

    def linearize(self, model: str, at: Optional[str] = None, source: Optional[int] = None) -> Linearization:
        """The synthesis form of ``model`` linearized at the operating point
        ``at`` (the model's default point when ``None``)."""
        src = self._src(source)
        lin = Linearization._from_json(_call(self._native.linearize, src, model, at, False))
        if lin.E is not None:
            try:
                lin._standard = Linearization._from_json(_call(self._native.linearize, src, model, at, True))
            except FdicError:
                lin._standard = None
        return lin

    def analyze(self, spec: str, achievable: bool = False, source: Optional[int] = None) -> Analysis:
        """Signatures, feasibility, the bank and its verification for
        ``spec`` (``achievable``: list the achievable signatures even when
        the specification does not ask)."""
        return Analysis._from_json(_call(self._native.analyze, self._src(source), spec, achievable))

    def synthesize(self, spec: str, source: Optional[int] = None) -> Bank:
        """The verified filter bank of ``spec``."""
        return Bank._from_json(_call(self._native.synthesize, self._src(source), spec))

    def compile(self, spec: str, target: str = "c", float: bool = False, source: Optional[int] = None) -> Dict[str, str]:
        """The generated sources of ``spec``'s bank, by file name
        (``target``: ``"c"`` for C99, ``"rust"``; ``float``: single
        precision)."""
        return dict(_call(self._native.compile, self._src(source), spec, target, float))

    def simulate(
        self,
        scenario: str,
        duration: Optional[float] = None,
        seed: int = 0,
        source: Optional[int] = None,
    ) -> Simulation:
        """Simulate ``scenario`` (its bank in the loop when it names one)."""
        text = _call(self._native.simulate, self._src(source), scenario, duration, seed)
        return Simulation._from_csv(scenario, text)
