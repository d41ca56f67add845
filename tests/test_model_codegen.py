"""Tests of the generated C robot model (fmu_src/robot_model) and its CasADi source.

The C library (robot_model.c + the generated tv800_dynamics_gen.c) is compiled once per session
with the FMU's strict flags and called through ctypes; it is checked against the independent
pinocchio model (:class:`ejcosim.model.pinocchio_reference.PinocchioArm`), the reference
vectors (docs/reference), finite differences, and the CasADi functions it was generated from.
Also: byte-identical regeneration, no writable data in the objects, and the cost of ``rm_dynamics``.
"""

from __future__ import annotations

import ctypes
import json
import shutil
import subprocess
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import REFERENCE, ROOT
from ejcosim.constants import FLANGE_TCP, GRAVITY
from ejcosim.model import codegen, symbolic
from ejcosim.model.geometry import BASE_HEIGHT, JOINT_LIMITS
from ejcosim.model.parameters import BASE_NAMES, NPI, base_vector
from ejcosim.model.pinocchio_reference import PinocchioArm, build_model

SRC = ROOT / "fmu_src" / "robot_model"

CC = shutil.which("gcc")
CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-fvisibility=hidden"]
SOURCES = ("robot_model.c", "tv800_dynamics_gen.c")
N_STATES = 1000
REL_TOL = 1e-10

pytestmark = pytest.mark.skipif(CC is None, reason="gcc not available")

#: An array argument: numpy array or sequence of floats.
Arr = np.ndarray | Sequence[float]

#: Random states (q, qd, qdd, tcp), each (N_STATES, n).
States = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]

_D = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
_SIGNATURES = {
    "rm_dynamics": [_D, _D, _D, ctypes.c_double, _D, _D],
    "rm_mass": [_D, _D, _D],
    "rm_gravity": [_D, _D, ctypes.c_double, _D],
    "rm_gravity_jacobian": [_D, _D, ctypes.c_double, _D],
    "rm_rnea": [_D, _D, _D, _D, ctypes.c_double, _D],
    "rm_tip": [_D, _D, _D, _D, _D, _D, _D],
    "rm_tip_position": [_D, _D, _D],
    "rm_frame6": [_D, _D, _D],
    "rm_rpy_matrix": [_D, _D],
    "rm_mount_pose": [_D, _D, _D, _D, _D],
    "rm_tip_frame": [_D, _D, _D, _D, _D, _D, _D],
}


# ---------------------------------------------------------------------------------------------
# Building and wrapping the C library
# ---------------------------------------------------------------------------------------------


def _gcc(args: list[str]) -> None:
    proc = subprocess.run(
        [CC, *args],  # type: ignore[list-item]
        capture_output=True, text=True, check=False,
    )
    assert proc.returncode == 0, f"gcc {' '.join(args)} failed:\n{proc.stderr}"
    assert proc.stderr == "", f"gcc warned:\n{proc.stderr}"


@pytest.fixture(scope="module")
def build(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Objects (-fPIC, strict flags), the shared library, in a temporary directory."""
    tmp = tmp_path_factory.mktemp("robot_model")
    objs = {}
    for src in SOURCES:
        obj = tmp / (Path(src).stem + ".o")
        _gcc([*CFLAGS, "-fPIC", "-DRM_SHARED_EXPORT", "-c", str(SRC / src), "-o", str(obj)])
        objs[src] = obj
    lib = tmp / "librobot_model.so"
    _gcc([*CFLAGS, "-fPIC", "-shared", *map(str, objs.values()), "-o", str(lib), "-lm"])
    return {"dir": tmp, "lib": lib, **objs}


class CModel:
    """ctypes wrapper of robot_model.h taking and returning numpy arrays."""

    def __init__(self, path: Path) -> None:
        self.lib = ctypes.CDLL(str(path))
        for name, argtypes in _SIGNATURES.items():
            fn = getattr(self.lib, name)
            fn.argtypes = argtypes
            fn.restype = None

    @staticmethod
    def _a(x: Arr) -> np.ndarray:
        return np.ascontiguousarray(x, dtype=np.float64)

    def dynamics(self, q: Arr, qd: Arr, pi: Arr, g: float = GRAVITY) -> tuple[np.ndarray, ...]:
        """(M_L 6×6 kg m², h = c_L + g_L 6 N m) from rm_dynamics."""
        m, h = np.empty(36), np.empty(6)
        self.lib.rm_dynamics(self._a(q), self._a(qd), self._a(pi), g, m, h)
        return m.reshape(6, 6), h

    def mass(self, q: Arr, pi: Arr) -> np.ndarray:
        """M_L (6×6, kg m²) from rm_mass."""
        m = np.empty(36)
        self.lib.rm_mass(self._a(q), self._a(pi), m)
        return m.reshape(6, 6)

    def gravity(self, q: Arr, pi: Arr, g: float = GRAVITY) -> np.ndarray:
        """g_L (6, N m) from rm_gravity."""
        out = np.empty(6)
        self.lib.rm_gravity(self._a(q), self._a(pi), g, out)
        return out

    def gravity_jacobian(self, q: Arr, pi: Arr, g: float = GRAVITY) -> np.ndarray:
        """d g_L / d q (6×6, N m/rad, [i, j] = d gL_i / d q_j) from rm_gravity_jacobian."""
        out = np.empty(36)
        self.lib.rm_gravity_jacobian(self._a(q), self._a(pi), g, out)
        return out.reshape(6, 6)

    def rnea(self, q: Arr, qd: Arr, qdd: Arr, pi: Arr, g: float = GRAVITY) -> np.ndarray:
        """tau (6, N m) from rm_rnea."""
        out = np.empty(6)
        self.lib.rm_rnea(self._a(q), self._a(qd), self._a(qdd), self._a(pi), g, out)
        return out

    def tip(self, q: Arr, qd: Arr, qdd: Arr, tcp: Arr = FLANGE_TCP) -> tuple[np.ndarray, ...]:
        """Tool (p m, v m/s, a m/s²) in the floor frame from rm_tip."""
        p, v, a = np.empty(3), np.empty(3), np.empty(3)
        self.lib.rm_tip(self._a(q), self._a(qd), self._a(qdd), self._a(tcp), p, v, a)
        return p, v, a

    def tip_position(self, q: Arr, tcp: Arr = FLANGE_TCP) -> np.ndarray:
        """Tool position (3, m) in the floor frame from rm_tip_position."""
        p = np.empty(3)
        self.lib.rm_tip_position(self._a(q), self._a(tcp), p)
        return p

    def frame6(self, q: Arr) -> tuple[np.ndarray, np.ndarray]:
        """Origin (3, m) and rotation (3×3, frame 6 → floor) of frame 6 from rm_frame6."""
        o, r = np.empty(3), np.empty(9)
        self.lib.rm_frame6(self._a(q), o, r)
        return o, r.reshape(3, 3)

    def tip_frame(self, q: Arr, qd: Arr, qdd: Arr, tcp: Arr) -> tuple[np.ndarray, ...]:
        """(p m, a m/s², R frame 6 → floor) from rm_tip_frame."""
        p, a, r = np.empty(3), np.empty(3), np.empty(9)
        self.lib.rm_tip_frame(self._a(q), self._a(qd), self._a(qdd), self._a(tcp), p, a, r)
        return p, a, r.reshape(3, 3)

    def mount_pose(self, q: Arr, mount: Arr, rpy: Arr) -> tuple[np.ndarray, np.ndarray]:
        """Origin (3, m) and rotation (3×3, mounted frame → floor) from rm_mount_pose."""
        p, r = np.empty(3), np.empty(9)
        self.lib.rm_mount_pose(self._a(q), self._a(mount), self._a(rpy), p, r)
        return p, r.reshape(3, 3)


@pytest.fixture(scope="module")
def cmodel(build: dict[str, Path]) -> CModel:
    return CModel(build["lib"])


# ---------------------------------------------------------------------------------------------
# Data
# ---------------------------------------------------------------------------------------------


def _params() -> dict:
    return json.loads((REFERENCE / "tv800_params.json").read_text())


@pytest.fixture(scope="module")
def pi_random() -> np.ndarray:
    """Table 3 'before' link set plus random products of inertia ~ N(0, 0.01²) (kg m²)."""
    pi = base_vector(_params()["table3_elastic_joint_parameters"]["link_base_before"])
    pi[len(BASE_NAMES):] = 0.01 * np.random.default_rng(1).standard_normal(NPI - len(BASE_NAMES))
    return pi


@pytest.fixture(scope="module")
def states() -> States:
    """N_STATES random (q within the joint limits, qd, qdd ~ N(0, 1), tcp near the flange)."""
    rng = np.random.default_rng(2)
    q = rng.uniform(JOINT_LIMITS[:, 0], JOINT_LIMITS[:, 1], size=(N_STATES, 6))
    qd = rng.standard_normal((N_STATES, 6))
    qdd = rng.standard_normal((N_STATES, 6))
    tcp = np.array(FLANGE_TCP) + 0.1 * rng.standard_normal((N_STATES, 3))
    return q, qd, qdd, tcp


def _rel(a: np.ndarray, ref: np.ndarray) -> float:
    """Max abs error relative to the max abs entry of the reference."""
    return float(np.max(np.abs(np.asarray(a) - ref)) / np.max(np.abs(ref)))


class _Worst:
    """Running maximum of relative errors per quantity (for the assertion message)."""

    def __init__(self) -> None:
        self.err: dict[str, float] = {}

    def add(self, key: str, a: np.ndarray, ref: np.ndarray) -> None:
        self.err[key] = max(self.err.get(key, 0.0), _rel(a, ref))

    def check(self, tol: float) -> None:
        print({k: f"{v:.2e}" for k, v in self.err.items()})
        bad = {k: v for k, v in self.err.items() if not v <= tol}
        assert not bad, f"relative errors above {tol:g}: {bad}"


# ---------------------------------------------------------------------------------------------
# (a) against pinocchio on random states
# ---------------------------------------------------------------------------------------------


def test_dynamics_against_pinocchio(
    cmodel: CModel, pi_random: np.ndarray, states: States
) -> None:
    """M_L, c_L + g_L (rm_dynamics, rm_mass), tau (rm_rnea), g_L, tip position."""
    arm = PinocchioArm(pi_random)
    worst = _Worst()
    zero = np.zeros(6)
    for q, qd, qdd, tcp in zip(*states):
        m_ref = arm.mass(q)
        m, h = cmodel.dynamics(q, qd, pi_random)
        worst.add("M (rm_dynamics)", m, m_ref)
        worst.add("M (rm_mass)", cmodel.mass(q, pi_random), m_ref)
        worst.add("h = c + g", h, arm.rnea(q, qd, zero))
        worst.add("tau (rm_rnea)", cmodel.rnea(q, qd, qdd, pi_random), arm.rnea(q, qd, qdd))
        worst.add("gL", cmodel.gravity(q, pi_random), arm.gravity(q))
        p_ref = arm.tip_position(q, tuple(tcp))
        worst.add("tip p (rm_tip_position)", cmodel.tip_position(q, tcp), p_ref)
        worst.add("tip p (rm_tip)", cmodel.tip(q, qd, qdd, tcp)[0], p_ref)
    worst.check(REL_TOL)


def test_gravity_off_and_scaling(cmodel: CModel, pi_random: np.ndarray, states: States) -> None:
    """g = 0 gives c_L alone; g_L scales linearly with g."""
    arm = PinocchioArm(pi_random)
    q, qd = states[0][0], states[1][0]
    _, c = cmodel.dynamics(q, qd, pi_random, 0.0)
    assert _rel(c, arm.coriolis(q, qd)) <= REL_TOL
    assert _rel(cmodel.gravity(q, pi_random, 2 * GRAVITY), 2 * arm.gravity(q)) <= REL_TOL
    assert np.all(cmodel.gravity(q, pi_random, 0.0) == 0.0)


def _fd4(
    f: Callable[[np.ndarray], np.ndarray], x: np.ndarray, dx: np.ndarray, h: float
) -> np.ndarray:
    """Fourth-order central difference of f along dx."""
    return (-f(x + 2 * h * dx) + 8 * f(x + h * dx) - 8 * f(x - h * dx) + f(x - 2 * h * dx)) / (
        12 * h
    )


def test_gravity_jacobian(cmodel: CModel, pi_random: np.ndarray, states: States) -> None:
    """rm_gravity_jacobian (row-major, [i, j] = d gL_i / d q_j) against finite differences of
    pinocchio's gravity torque."""
    arm = PinocchioArm(pi_random)
    worst = _Worst()
    for q in states[0][:100]:
        fd = np.column_stack([_fd4(arm.gravity, q, e, 1e-3) for e in np.eye(6)])
        worst.add("dg/dq vs FD(pinocchio)", cmodel.gravity_jacobian(q, pi_random), fd)
    worst.check(1e-8)


def _pin_tcp_model(tcp: np.ndarray) -> tuple[pin.Model, pin.Data, int]:
    model, frame = build_model()
    parent = model.frames[frame].parentJoint
    fid = model.addFrame(
        pin.Frame("tcp", parent, frame, pin.SE3(np.eye(3), np.asarray(tcp, float)),
                  pin.FrameType.OP_FRAME)
    )
    return model, model.createData(), fid


def test_tip_velocity_acceleration(cmodel: CModel, states: States) -> None:
    """rm_tip v = J qd (pinocchio frame Jacobian) and a (pinocchio classical acceleration),
    and both against finite differences of rm_tip_position along q(t) = q + qd t + qdd t²/2."""
    worst = _Worst()
    worst_fd = _Worst()
    for k, (q, qd, qdd, tcp) in enumerate(zip(*states)):
        p, v, a = cmodel.tip(q, qd, qdd, tcp)
        model, data, fid = _pin_tcp_model(tcp)
        jac = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        worst.add("v vs J qd", v, jac[:3] @ qd)
        pin.forwardKinematics(model, data, q, qd, qdd)
        pin.updateFramePlacements(model, data)
        worst.add("p", p, data.oMf[fid].translation + [0.0, 0.0, BASE_HEIGHT])
        acc = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        worst.add("a vs pinocchio", a, acc.linear)
        if k < 100:
            def pos(
                t: float,
                q: np.ndarray = q,
                qd: np.ndarray = qd,
                qdd: np.ndarray = qdd,
                tcp: np.ndarray = tcp,
            ) -> np.ndarray:
                return cmodel.tip_position(q + qd * t + 0.5 * qdd * t * t, tcp)

            h = 1e-3
            p2, p1, p0, m1, m2 = (pos(2 * h), pos(h), pos(0.0), pos(-h), pos(-2 * h))
            v_fd = (-p2 + 8 * p1 - 8 * m1 + m2) / (12 * h)
            a_fd = (-p2 + 16 * p1 - 30 * p0 + 16 * m1 - m2) / (12 * h * h)
            worst_fd.add("v vs FD", v, v_fd)
            worst_fd.add("a vs FD", a, a_fd)
    worst.check(REL_TOL)
    worst_fd.check(1e-7)


# ---------------------------------------------------------------------------------------------
# (b) the reference vectors (docs/reference/tv800_test_vectors.json)
# ---------------------------------------------------------------------------------------------


def test_reference_vectors(cmodel: CModel) -> None:
    """Table 3 'before' (link only) and Table 1 (rigid, with motor inertias IA3..IA6 on the
    diagonal): M, c, g and the flange tip position at the six reference postures."""
    ref = json.loads((REFERENCE / "tv800_test_vectors.json").read_text())
    params = _params()
    pi3 = base_vector(params["table3_elastic_joint_parameters"]["link_base_before"])
    t1 = params["table1_rigid_base_parameters"]
    pi1 = base_vector(t1["inertial"])
    ia = np.diag([0.0, 0.0, *(t1["motor_inertia"][f"IA{i}"] for i in range(3, 7))])
    worst = _Worst()
    for vec in ref["vectors"]:
        q, qd = np.array(vec["q_rad"]), np.array(vec["qd_rad_s"])
        sets = (("table3_before_link_only", pi3, 0.0), ("table1_rigid_with_IA", pi1, ia))
        for key, pi, extra in sets:
            exp = vec[key]
            m, h = cmodel.dynamics(q, qd, pi)
            _, c = cmodel.dynamics(q, qd, pi, 0.0)
            worst.add(f"{key} M", m + extra, np.array(exp["M"]))
            worst.add(f"{key} M (rm_mass)", cmodel.mass(q, pi) + extra, np.array(exp["M"]))
            worst.add(f"{key} c", c, np.array(exp["c"]))
            worst.add(f"{key} g", cmodel.gravity(q, pi), np.array(exp["g"]))
            worst.add(f"{key} c+g", h, np.array(exp["c"]) + np.array(exp["g"]))
        worst.add("tip position", cmodel.tip_position(q), np.array(vec["tip_position_m"]))
    # the reference values are printed with 11-12 significant digits
    worst.check(1e-10)


# ---------------------------------------------------------------------------------------------
# (c) deterministic, committed generation; (d) no writable data; symbols
# ---------------------------------------------------------------------------------------------


def test_regeneration_is_byte_identical(tmp_path: Path) -> None:
    written = codegen.generate(tmp_path)
    assert sorted(p.name for p in written) == ["tv800_dynamics_gen.c", "tv800_dynamics_gen.h"]
    for path in written:
        committed = SRC / path.name
        assert committed.read_bytes() == path.read_bytes(), (
            f"{committed} differs from a fresh generation: rerun "
            "`PYTHONPATH=python python -m ejcosim.model.codegen`"
        )


def test_generated_banner() -> None:
    for name in ("tv800_dynamics_gen.c", "tv800_dynamics_gen.h"):
        head = (SRC / name).read_text().splitlines()[:3]
        assert head[0].startswith("/* GENERATED FILE - DO NOT EDIT.")
        assert "python -m ejcosim.model.codegen" in head[1]


def _nm(path: Path, *opts: str) -> list[tuple[str, str]]:
    out = subprocess.run(["nm", *opts, str(path)], capture_output=True, text=True, check=True)
    rows = []
    for line in out.stdout.splitlines():
        parts = line.split()
        if len(parts) >= 2:
            rows.append((parts[-2], parts[-1]))
    return rows


@pytest.mark.skipif(shutil.which("nm") is None, reason="nm not available")
def test_no_writable_data_and_prefixed_symbols(build: dict[str, Path]) -> None:
    """No global/static mutable data (nm types b B d D g G s S C); every defined external
    symbol prefixed rm_ or tv800_; the shared library exports only the rm_ API."""
    for src in SOURCES:
        rows = _nm(build[src])
        writable = [(t, s) for t, s in rows if t in "bBdDgGsSC"]
        assert not writable, f"{src}: writable data symbols {writable}"
        external = [s for t, s in rows if t.isupper() and t != "U"]
        assert external
        assert all(s.startswith(("rm_", "tv800_")) for s in external), external
    exported = {s for t, s in _nm(build["lib"], "-D", "--defined-only") if t == "T"}
    assert exported == set(_SIGNATURES), exported


# ---------------------------------------------------------------------------------------------
# (e) the CasADi functions equal the C ones
# ---------------------------------------------------------------------------------------------


def test_casadi_functions_equal_c(
    cmodel: CModel, pi_random: np.ndarray, states: States
) -> None:
    f = symbolic.functions()
    worst = _Worst()
    g = GRAVITY
    for q, qd, qdd, tcp in list(zip(*states))[:100]:
        m, h = cmodel.dynamics(q, qd, pi_random)
        dyn = f["dynamics"](q=q, qd=qd, pi=pi_random, g=g)
        worst.add("dynamics M", m, np.array(dyn["M"]))
        worst.add("dynamics h", h, np.array(dyn["h"]).ravel())
        worst.add("mass", cmodel.mass(q, pi_random), np.array(f["mass"](q=q, pi=pi_random)["M"]))
        worst.add("bias", h, np.array(f["bias"](q=q, qd=qd, pi=pi_random, g=g)["h"]).ravel())
        worst.add("gravity", cmodel.gravity(q, pi_random),
                  np.array(f["gravity"](q=q, pi=pi_random, g=g)["gL"]).ravel())
        worst.add("gravity_jacobian", cmodel.gravity_jacobian(q, pi_random),
                  np.array(f["gravity_jacobian"](q=q, pi=pi_random, g=g)["dgdq"]))
        worst.add("rnea", cmodel.rnea(q, qd, qdd, pi_random),
                  np.array(f["rnea"](q=q, qd=qd, qdd=qdd, pi=pi_random, g=g)["tau"]).ravel())
        tip = f["tip"](q=q, qd=qd, qdd=qdd, tcp=tcp)
        for name, val in zip("pva", cmodel.tip(q, qd, qdd, tcp)):
            worst.add(f"tip {name}", val, np.array(tip[name]).ravel())
        worst.add("tip_position", cmodel.tip_position(q, tcp),
                  np.array(f["tip_position"](q=q, tcp=tcp)["p"]).ravel())
        o6, r6 = cmodel.frame6(q)
        fr = f["frame6"](q=q)
        worst.add("frame6 o", o6, np.array(fr["o"]).ravel())
        worst.add("frame6 R", r6, np.array(fr["R"]))
        c = np.array(f["coriolis"](q=q, qd=qd, pi=pi_random)["c"]).ravel()
        worst.add("coriolis + gravity = bias", h, c + cmodel.gravity(q, pi_random))
    worst.check(1e-13)


def test_frame6_and_mount_pose_are_the_tip_kinematics(cmodel: CModel, states: States) -> None:
    """The pose of frame 6 is the tip position's: p(q, r) = o + R r for any point r, R a rotation
    (orthonormal, det 1); a mounted body's pose composes it with R(rpy) = Rz Ry Rx (scipy's);
    rm_tip_frame is rm_tip's position and acceleration with rm_frame6's rotation."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(3)
    for q, qd, qdd, tcp in list(zip(*states))[:100]:
        p, a, rt = cmodel.tip_frame(q, qd, qdd, tcp)
        p_ref, _, a_ref = cmodel.tip(q, qd, qdd, tcp)
        assert np.allclose(p, p_ref, rtol=0, atol=1e-14) and np.allclose(a, a_ref, rtol=1e-13, atol=1e-12)
        o, r = cmodel.frame6(q)
        assert np.allclose(rt, r, rtol=0, atol=1e-15)
        assert np.allclose(o + r @ tcp, cmodel.tip_position(q, tcp), rtol=0, atol=1e-14)
        assert np.allclose(r @ r.T, np.eye(3), atol=1e-14) and abs(np.linalg.det(r) - 1) < 1e-14
        rpy = rng.uniform(-3, 3, 3)
        p, rm = cmodel.mount_pose(q, tcp, rpy)
        assert np.allclose(p, cmodel.tip_position(q, tcp), rtol=0, atol=1e-14)
        assert np.allclose(rm, r @ Rotation.from_euler("xyz", rpy).as_matrix(), rtol=0, atol=1e-14)


def test_casadi_function_signatures() -> None:
    """Named inputs and outputs of the Python-side Functions (used for identification)."""
    f = symbolic.functions()
    expect = {
        "rnea": (["q", "qd", "qdd", "pi", "g"], ["tau"]),
        "mass": (["q", "pi"], ["M"]),
        "bias": (["q", "qd", "pi", "g"], ["h"]),
        "gravity": (["q", "pi", "g"], ["gL"]),
        "gravity_jacobian": (["q", "pi", "g"], ["dgdq"]),
        "tip": (["q", "qd", "qdd", "tcp"], ["p", "v", "a"]),
        "tip_position": (["q", "tcp"], ["p"]),
        "dynamics": (["q", "qd", "pi", "g"], ["M", "h"]),
        "frame6": (["q"], ["o", "R"]),
        "tip_frame": (["q", "qd", "qdd", "tcp"], ["p", "a", "R"]),
    }
    for name, (ins, outs) in expect.items():
        assert f[name].name_in() == ins and f[name].name_out() == outs, name
    # exact geometry constants: no 6.12e-17 leftovers of cos(pi/2) in the generated code
    code = (SRC / "tv800_dynamics_gen.c").read_text()
    assert "e-17" not in code and "e-16" not in code


def test_operation_counts_justify_choices() -> None:
    """CRBA is cheaper than the unit-acceleration method and the Jacobian of the RNEA; the
    tip formulation used is the cheapest of the three tried."""
    n = symbolic.operation_counts()
    print(n)
    assert n["mass_crba"] < min(n["mass_unit_acceleration"], n["mass_jacobian"])
    assert n["tip"] <= min(n["tip_recursive"], n["tip_ad"])
