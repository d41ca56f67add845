"""The closed-loop simulator of step 4, in CasADi, with exact parameter sensitivities.

It runs one control sample of the MotionController — the sample law written once in
:mod:`ejcosim.model.control_law`, with the gains of the controller that ran the experiments (TVFB and
feedforward off: the identification runs' set-up) — and the plant (eqs. 1–2) over the sample:

* the law: measured velocity w = (θ_M − θ_M,prev)/Ts, FF–I–P servo (6), joint 5's low-pass;
* the plant over [t, t + Ts] with u held: ``n_sub`` classical RK4 steps of eqs. (1)–(2) with the
  link dynamics M_L, c_L + g_L of :func:`ejcosim.model.symbolic.functions` — the expressions the
  FMUs' C code is generated from.

Coulomb friction: stick–slip as the plant decides it (``ej_friction_modes``), once per step from
the state at its start — a motor at rest stays locked while |e u − n_G τ_G| ≤ f_M, else it breaks
away; a sliding motor whose velocity reverses within the step is stopped at the step's end (the
plant cuts the step at the exact instant). The mode choice is piecewise constant, so the
sensitivities are those of the mode sequence taken. (A smooth f_M tanh(θ̇_M/ω_c) with the ω_c =
0.3 rad/s that one RK4 step per 0.25 ms tolerates made the held motors creep and biased the
identified f_M by 5–15 %.) Other deliberate differences from the FMUs, measured in the tests:
the encoder is not quantised; one RK4 step per sample instead of the plant's four.

State per experiment (37): plant [θ_M, θ̇_M, θ_L, θ̇_L] (24), θ_M of the previous sample (6),
the servo integral I_v (6), joint 5's filter state (1). The initial state is the one the log
starts in (:func:`initial_state`): the plant at rest in the sagged equilibrium K_G (q0 − θ_L) =
g_L(θ_L) of the parameters (three Newton steps, differentiable), the controller in its steady
start with the integral that produced the logged first command — the controller's own model's
hold torque, which differs from the plant's when the controller's model is not the truth.

Parameters ``p`` (42, :data:`P_NAMES`): ZZR1, ZZR2, ZZR3, ZZR4, ZZR5, ZZ6, then m_M, k_G, d_M,
d_L, d_G, f_M (6 each). Constants ``c``: the other link base parameters, n_G, e (drive data), the
controller's gains (:class:`Setup`).

Sensitivities: the sample map's derivative is propagated exactly (internal differentiation of
RK4): the right-hand side's Jacobians with respect to state, input and parameters come from one
SX function (``rhs_jac``) called at the four RK4 stages, the products with the sensitivity
matrix exploiting its sparsity; the whole sample map with sensitivities (~120 000 operations) is
generated as C and compiled once (``gcc -Og``, ~18 s, cached on disk by a hash of the source).
``-Og`` and not ``-O1``: the same speed of the straight-line code, in 60 % of the compile time (most
of it register allocation), and the same doubles (neither contracts nor reorders arithmetic).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from ejcosim import paths
from ejcosim.constants import GRAVITY
from ejcosim.identification.data import IdentificationError
from ejcosim.master import cbuild
from ejcosim.model import control_law as cl
from ejcosim.model import symbolic
from ejcosim.model.geometry import NJ
from ejcosim.model.parameters import ALL_BASE_NAMES, NPI

#: The 42 physical parameters of step 4, in the order of ``p``.
ZZ_NAMES: tuple[str, ...] = ("ZZR1", "ZZR2", "ZZR3", "ZZR4", "ZZR5", "ZZ6")
JOINT_GROUPS: tuple[str, ...] = ("m_M", "k_G", "d_M", "d_L", "d_G", "f_M")
P_NAMES: tuple[str, ...] = ZZ_NAMES + tuple(f"{g}[{i}]" for g in JOINT_GROUPS for i in range(1, NJ + 1))
NP = len(P_NAMES)
ZZ_INDEX = tuple(ALL_BASE_NAMES.index(z) for z in ZZ_NAMES)
NX = 24  #: plant states
NZ = 37  #: plant + controller states
NY = 12  #: outputs per sample: measured velocity w (6), command u (6)
#: Layout of the constant vector c: link base parameters (the ZZ slots unused), the plant's gear
#: ratios and torque coefficients (drive data), the gains of the controller that ran
#: (:func:`ejcosim.model.control_law.gain_vector`).
C_PI, C_NG, C_E = slice(0, 36), slice(36, 42), slice(42, 48)
C_G = slice(48, 48 + cl.NG)
C_TS = 48 + cl.G_TS
NC = 48 + cl.NG


@dataclass(frozen=True)
class Setup:
    """The fixed part of the simulator: link base parameters (36; the ZZ slots are overwritten by
    p), gear ratios and torque coefficients (drive data), and the gain vector of the controller
    that ran the experiments (:func:`ejcosim.model.control_law.gain_vector`; TVFB and τ_FF1 must be off,
    as in the step tests: the simulator has no observer and no feedforward)."""

    pi: np.ndarray
    n_G: np.ndarray
    e: np.ndarray
    gains: np.ndarray

    def __post_init__(self) -> None:
        if self.gains[cl.G_TVFB] or self.gains[cl.G_FF1]:
            raise IdentificationError(
                "the step-4 simulator models the servo alone: the experiments must run with "
                             "enable_TVFB and enable_FF off")

    @property
    def Ts(self) -> float:
        """Control period (s)."""
        return float(self.gains[cl.G_TS])

    def vector(self) -> np.ndarray:
        return np.concatenate([self.pi, self.n_G, self.e, self.gains])


def _unpack(p: ca.SX, c: ca.SX) -> dict[str, ca.SX]:
    pi = ca.vertcat(*[p[ZZ_INDEX.index(k)] if k in ZZ_INDEX else c[k] for k in range(NPI)])
    d = {g: p[6 + 6 * k : 12 + 6 * k] for k, g in enumerate(JOINT_GROUPS)}
    d.update(pi=pi, n=c[C_NG], e=c[C_E])
    return d


def _chol_solve(m: ca.SX, b: ca.SX) -> ca.SX:
    """Solve m x = b for a symmetric positive definite 6×6 m (unrolled Cholesky)."""
    n = m.shape[0]
    low = [[None] * n for _ in range(n)]
    for j in range(n):
        s = m[j, j]
        for k in range(j):
            s = s - low[j][k] ** 2
        d = ca.sqrt(s)
        low[j][j] = d
        for i in range(j + 1, n):
            s = m[i, j]
            for k in range(j):
                s = s - low[i][k] * low[j][k]
            low[i][j] = s / d
    y: list = [None] * n
    for i in range(n):
        s = b[i]
        for k in range(i):
            s = s - low[i][k] * y[k]
        y[i] = s / low[i][i]
    x: list = [None] * n
    for i in reversed(range(n)):
        s = y[i]
        for k in range(i + 1, n):
            s = s - low[k][i] * x[k]
        x[i] = s / low[i][i]
    return ca.vertcat(*x)


def _gear_torque(x: ca.SX, d: dict[str, ca.SX]) -> ca.SX:
    n = d["n"]
    return d["k_G"] * (n * x[0:6] - x[12:18]) + d["d_G"] * (n * x[6:12] - x[18:24])


def rhs(x: ca.SX, u: ca.SX, p: ca.SX, c: ca.SX, lock: ca.SX, sgn: ca.SX) -> ca.SX:
    """Eqs. (1)–(2) in a fixed friction mode: dx/dt (24). ``lock`` (6, 0/1): motor held by
    stiction; ``sgn`` (6, −1/0/1): direction of the sliding friction f_M sgn."""
    d = _unpack(p, c)
    dyn = symbolic.functions()["dynamics"]
    w_m, th_l, w_l = x[6:12], x[12:18], x[18:24]
    n = d["n"]
    tau_g = _gear_torque(x, d)
    m_l, h = dyn(th_l, w_l, d["pi"], GRAVITY)
    free = 1 - lock
    wmd = free * (d["e"] * u - d["d_M"] * w_m - d["f_M"] * sgn - n * tau_g) / d["m_M"]
    wld = _chol_solve(m_l, tau_g - h - d["d_L"] * w_l)
    return ca.vertcat(free * w_m, wmd, w_l, wld)


def friction_modes(x: ca.SX, u: ca.SX, p: ca.SX, c: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Stick–slip modes at the start of a step, as the plant decides them (``ej_friction_modes``):
    a motor at rest (θ̇_M exactly 0) stays locked while |e u − n_G τ_G| ≤ f_M, else it breaks away
    in the direction of that torque; a moving motor slides with sgn(θ̇_M)."""
    d = _unpack(p, c)
    tau = d["e"] * u - d["n"] * _gear_torque(x, d)
    w_m = x[6:12]
    rest = w_m == 0
    stuck = ca.logic_and(rest, ca.fabs(tau) <= d["f_M"])
    sgn = ca.if_else(rest, ca.if_else(stuck, 0, ca.sign(tau)), ca.sign(w_m))
    return stuck, sgn


def _controller(z: ca.SX, th_mr: ca.SX, c: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """One sample of the controller (:func:`ejcosim.model.control_law.sample`, observer and feedforward
    unused): (u (6), next controller state (13), outputs y = [w, u] (12))."""
    th_m, prev, iv, l5 = z[0:6], z[24:30], z[30:36], z[36]
    zero = ca.SX.zeros(NJ)
    mem = ca.vertcat(iv, zero, zero, zero, prev, l5, 0.0, 1.0)
    res = cl.sample()(mem, ca.SX.zeros(4 * NJ), th_m, zero, th_mr, zero, zero, c[C_G])
    u, m1 = res[0], res[1]
    w = res[2 + cl.OUTPUTS.index("omega_M_meas")]
    return u, ca.vertcat(m1[cl.M_PREV], m1[cl.M_IV], m1[cl.M_L5]), ca.vertcat(w, u)


def initial_state(th_m0: ca.SX, u0: ca.SX, th_mr0: ca.SX, p: ca.SX, c: ca.SX, newton: int = 3) -> ca.SX:
    """The state (37) the log starts in: the plant at rest in the sagged equilibrium
    K_G (n_G θ_M0 − θ_L) = g_L(θ_L) of the set ``p`` (three Newton steps, differentiable), the
    controller in its steady start with the servo integral that made the logged first command
    ``u0`` (V) from θ_M0 and the first reference θ_MR0 (its own model's hold torque, whatever p)."""
    d = _unpack(p, c)
    f = symbolic.functions()
    n = d["n"]
    q0 = n * th_m0
    th_l = q0
    for _ in range(newton):
        g = f["gravity"](th_l, d["pi"], GRAVITY)
        jg = f["gravity_jacobian"](th_l, d["pi"], GRAVITY)
        res = d["k_G"] * (q0 - th_l) - g
        jac = -ca.diag(d["k_G"]) - jg
        th_l = th_l - ca.solve(jac, res)
    gn = c[C_G]
    ts, kpv, tiv = gn[cl.G_TS], gn[cl.G_KPV], gn[cl.G_TIV]
    v_mr = gn[cl.G_KPP] * (th_mr0 - th_m0)
    c1 = kpv * (gn[cl.G_KFV] * v_mr + ts * v_mr / tiv)  # the first command less k_PV I_v0 / t_IV
    a = ca.vertcat(ca.SX.zeros(4), gn[cl.G_A5] * gn[cl.G_LPF], 0.0)  # joint 5's filter pole
    iv = (u0 - (1 - a) * c1) * tiv / kpv  # u0 = k_PV I_v0 / t_IV + (1 - a) c1 (steady start)
    return ca.vertcat(th_m0, ca.SX.zeros(6), th_l, ca.SX.zeros(6), th_m0, iv, (kpv * iv / tiv)[4])


class Functions:
    """The CasADi functions of the simulator (built once per process; see the module docstring)."""

    def __init__(self, n_sub: int = 1) -> None:
        x, u = ca.SX.sym("x", NX), ca.SX.sym("u", NJ)
        p, c = ca.SX.sym("p", NP), ca.SX.sym("c", NC)
        lock, sgn = ca.SX.sym("lock", NJ), ca.SX.sym("sgn", NJ)
        f = rhs(x, u, p, c, lock, sgn)
        self.rhs = ca.Function("ej_rhs", [x, u, p, c, lock, sgn], [f], {"cse": True})
        self.rhs_jac = ca.Function(
            "ej_rhs_jac",
            [x, u, p, c, lock, sgn],
            [f, ca.jacobian(f, x), ca.jacobian(f, u), ca.jacobian(f, p)],
            {"cse": True},
        )
        self.modes = ca.Function("ej_modes", [x, u, p, c], list(friction_modes(x, u, p, c)))
        z, th_mr = ca.SX.sym("z", NZ), ca.SX.sym("thMR", NJ)
        uu, zc, y = _controller(z, th_mr, c)
        self.ctrl = ca.Function(
            "ej_ctrl", [z, th_mr, c], [uu, zc, y, ca.jacobian(uu, z), ca.jacobian(zc, z), ca.jacobian(y, z)]
        )
        th0, u0, thr0 = ca.SX.sym("th0", NJ), ca.SX.sym("u0", NJ), ca.SX.sym("thr0", NJ)
        z0 = initial_state(th0, u0, thr0, p, c)
        self.init = ca.Function("ej_init", [th0, u0, thr0, p, c], [z0, ca.jacobian(z0, p)], {"cse": True})
        self.n_sub = n_sub
        self.sample, self.sample_sens = self._sample_functions()

    def _sample_functions(self) -> tuple[ca.Function, ca.Function]:
        z, s = ca.MX.sym("z", NZ), ca.MX.sym("S", NZ, NP)
        th_mr, p, c = ca.MX.sym("thMR", NJ), ca.MX.sym("p", NP), ca.MX.sym("c", NC)
        u, zc, y, du_dz, dzc_dz, dy_dz = self.ctrl(z, th_mr, c)
        h = c[C_TS] / self.n_sub
        x = z[0:NX]
        dx = s[0:NX, :]
        du = ca.mtimes(du_dz, s)
        xs, dxs = x, dx
        for _ in range(self.n_sub):
            lock, sgn = self.modes(xs, u, p, c)
            xs = ca.vertcat(xs[0:6], (1 - lock) * xs[6:12], xs[12:24])  # held motors at rest
            dxs = ca.vertcat(dxs[0:6, :], ca.repmat(1 - lock, 1, NP) * dxs[6:12, :], dxs[12:24, :])
            ks, dks = [], []
            xi, dxi = xs, dxs
            for a in (0.5, 0.5, 1.0, None):
                fi, fx, fu, fp = self.rhs_jac(xi, u, p, c, lock, sgn)
                dfi = ca.mtimes(fx, dxi) + ca.mtimes(fu, du) + fp
                ks.append(fi)
                dks.append(dfi)
                if a is not None:
                    xi = xs + a * h * fi
                    dxi = dxs + a * h * dfi
            xs = xs + h / 6 * (ks[0] + 2 * ks[1] + 2 * ks[2] + ks[3])
            dxs = dxs + h / 6 * (dks[0] + 2 * dks[1] + 2 * dks[2] + dks[3])
            # a sliding motor whose velocity reversed within the step stops (and sticks)
            keep = 1 - (1 - lock) * (xs[6:12] * sgn <= 0) * (sgn != 0)
            xs = ca.vertcat(xs[0:6], keep * xs[6:12], xs[12:24])
            dxs = ca.vertcat(dxs[0:6, :], ca.repmat(keep, 1, NP) * dxs[6:12, :], dxs[12:24, :])
        zn = ca.vertcat(xs, zc)
        dzn = ca.vertcat(dxs, ca.mtimes(dzc_dz, s))
        dy = ca.mtimes(dy_dz, s)
        sens = self._as_sx(ca.Function("ej_sample_sens", [z, s, th_mr, p, c], [zn, dzn, y, dy]))
        # plain sample (no sensitivities)
        xs = x
        for _ in range(self.n_sub):
            lock, sgn = self.modes(xs, u, p, c)
            xs = ca.vertcat(xs[0:6], (1 - lock) * xs[6:12], xs[12:24])
            k1 = self.rhs(xs, u, p, c, lock, sgn)
            k2 = self.rhs(xs + h / 2 * k1, u, p, c, lock, sgn)
            k3 = self.rhs(xs + h / 2 * k2, u, p, c, lock, sgn)
            k4 = self.rhs(xs + h * k3, u, p, c, lock, sgn)
            xs = xs + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            keep = 1 - (1 - lock) * (xs[6:12] * sgn <= 0) * (sgn != 0)
            xs = ca.vertcat(xs[0:6], keep * xs[6:12], xs[12:24])
        plain = self._as_sx(ca.Function("ej_sample", [z, th_mr, p, c], [ca.vertcat(xs, zc), y]))
        return plain, sens

    @staticmethod
    def _as_sx(f: ca.Function) -> ca.Function:
        """The same function as one SX graph (calls inlined, common subexpressions merged): straight-
        line C with the sparse products unrolled, ~1.5× faster than the MX graph's generic loops."""
        args = [ca.SX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
        return ca.Function(
            f.name(),
            args,
            f(*args),
            [f.name_in(i) for i in range(f.n_in())],
            [f.name_out(i) for i in range(f.n_out())],
            {"cse": True},
        )


def cache_dir() -> Path:
    """Where compiled simulators are kept: :func:`ejcosim.paths.cache_dir` (``$EJCOSIM_CACHE_DIR``,
    else the user cache folder ``$XDG_CACHE_HOME/ejcosim`` or ``~/.cache/ejcosim``)."""
    return paths.cache_dir()


def _source_key(n_sub: int, flags: str) -> str:
    """Hash of everything the generated C depends on: this module, the symbolic robot model,
    CasADi's version, the sub-steps and the compiler flags."""
    h = hashlib.sha256()
    for f in (Path(__file__), Path(symbolic.__file__), Path(cl.__file__)):
        h.update(f.read_bytes())
    h.update(f"{ca.__version__}|{n_sub}|{flags}".encode())
    return h.hexdigest()[:16]


#: The compiler flags of the simulator (module docstring: why ``-Og``).
FLAGS = "-Og"


def library_path(n_sub: int = 1, flags: str = FLAGS) -> Path:
    """Where the compiled simulator for these settings is (or will be) cached."""
    return cbuild.library_path("ej_sim", _source_key(n_sub, flags))


def compiled_library(n_sub: int = 1, flags: str = FLAGS, progress=None) -> Path:
    """The shared library of the simulator's functions: generated C compiled once (~18 s) and
    cached by :func:`_source_key` (:func:`ejcosim.master.cbuild.cached_library`). ``progress``: optional
    callable for status messages."""

    def source() -> str:
        fn = Functions(n_sub)
        cg = ca.CodeGenerator("ej_sim.c", {"with_header": False})
        for f in (fn.sample, fn.sample_sens, fn.init):
            cg.add(f)
        with tempfile.TemporaryDirectory() as tmp:
            cwd = os.getcwd()
            try:
                os.chdir(tmp)
                cg.generate()
            finally:
                os.chdir(cwd)
            return (Path(tmp) / "ej_sim.c").read_text()

    return cbuild.cached_library("ej_sim", _source_key(n_sub, flags), source, [flags],
                                 what="the closed-loop simulator", progress=progress)


class Simulator:
    """Compiled (or interpreted) closed-loop simulation of one or more experiments.

    ``compiled``: True to load (building if needed) the C library of :func:`compiled_library`, or
    the path of that library; False for CasADi's virtual machine (no compiler needed, ~4× slower)."""

    def __init__(self, compiled: bool | str | Path = True, n_sub: int = 1, progress=None) -> None:
        self.n_sub = n_sub
        if compiled:
            lib = str(
                compiled if isinstance(compiled, (str, Path)) else compiled_library(n_sub, progress=progress)
            )
            self.sample = ca.external("ej_sample", lib)
            self.sample_sens = ca.external("ej_sample_sens", lib)
            self.init = ca.external("ej_init", lib)
        else:
            fn = Functions(n_sub)
            self.sample, self.sample_sens, self.init = fn.sample, fn.sample_sens, fn.init
        self._plain: dict[int, ca.Function] = {}
        self._sens: dict[int, ca.Function] = {}

    #: samples per mapaccum call: building a mapaccum costs ~1 ms per step, so long runs are
    #: simulated in chunks of this many samples
    CHUNK = 200

    def _chunks(self, n: int) -> list[tuple[int, int]]:
        return [(a, min(a + self.CHUNK, n)) for a in range(0, n, self.CHUNK)]

    def run(self, th_m0: np.ndarray, u0: np.ndarray, th_mr: np.ndarray, p: np.ndarray,
            c: np.ndarray) -> np.ndarray:
        """Outputs y (N × 12: w, u) for references θ_MR (N × 6, rad, motor side), from the state
        the log starts in (motor angles θ_M0, first command u0; :func:`initial_state`)."""
        z = self.init(th_m0, u0, th_mr[0], p, c)[0]
        ys = []
        for a, b in self._chunks(len(th_mr)):
            m = b - a
            if m not in self._plain:
                self._plain[m] = self.sample.mapaccum("ej_run", m, [0], [0])
            zs, y = self._plain[m](z, th_mr[a:b].T, p, c)
            z = zs[:, -1]
            ys.append(np.asarray(y))
        return np.hstack(ys).T

    def run_sens(
        self, th_m0: np.ndarray, u0: np.ndarray, th_mr: np.ndarray, p: np.ndarray, c: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Outputs y (N × 12) and their sensitivities dy/dp (N × 12 × 42); see :meth:`run`."""
        z, s = self.init(th_m0, u0, th_mr[0], p, c)
        ys, dys = [], []
        for a, b in self._chunks(len(th_mr)):
            m = b - a
            if m not in self._sens:
                self._sens[m] = self.sample_sens.mapaccum("ej_run_sens", m, [0, 1], [0, 1])
            zs, ss, y, dy = self._sens[m](z, s, th_mr[a:b].T, p, c)
            z, s = zs[:, -1], ss[:, -NP:]
            ys.append(np.asarray(y))
            dys.append(np.asarray(dy).reshape(NY, m, NP))
        y = np.hstack(ys).T
        dy = np.concatenate(dys, axis=1).transpose(1, 0, 2)
        return y, dy
