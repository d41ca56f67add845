"""Seeded, physically consistent variants of the nominal TV800: "another robot" for the
identification (``ejcosim perturb-robot --seed N --out X.ssv``).

A variant changes the *bodies*, not the base parameters directly, so that it stays a physical arm:

* every link body (links 1–6, link 6 without the payload) is scaled in mass by a factor
  1 ± U(``link_mass``) — its mass, first moments and inertia alike, a body of the same shape and
  centre of mass — and then moved by a centre-of-mass shift of at most ``com_shift`` (m) per axis
  in its own frame (parallel-axis theorem);
* the payload sphere's mass is scaled by 1 ± U(``payload``);
* each joint's k_G, d_M, d_L, d_G and f_M by 1 ± U(range) (independent signs and magnitudes).

n_G, e and the motor inertias m_M are the drive's data sheet and stay nominal. The base
parameters follow from the standard parameters by the base map of :mod:`.nominal_fit`
(π = π_nominal + K (φ − φ_nominal), so the nominal set is reproduced exactly by no change), and
the variant is accepted only if M_L is positive definite (smallest eigenvalue ≥ ``min_eig``) on
the identification's workspace postures (the plant FMU's check grid and random postures).

The nominal bodies (standard parameters per link, payload included in link 6) and the payload's
centre are read from ``TV800_nominal.md``, the nominal fit's report next to the nominal .ssv.
"""

from __future__ import annotations

import json
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ejcosim.model.geometry import NJ
from ejcosim.model.parameters import ALL_BASE_NAMES
from ejcosim.model.paramsets import PlantParameters, read_ssv, write_ssv

#: Payload of the nominal set (Table 2): mass (kg) and radius (m) of its uniform sphere.
PAYLOAD_MASS, PAYLOAD_RADIUS = 2.5, 0.042
JOINT_FIELDS: tuple[str, ...] = ("k_G", "d_M", "d_L", "d_G", "f_M")


@dataclass(frozen=True)
class Ranges:
    """Relative change magnitudes (uniform in [lo, hi], random sign) and the COM shift (m)."""

    link_mass: tuple[float, float] = (0.10, 0.40)
    payload: tuple[float, float] = (0.10, 0.40)
    joints: tuple[float, float] = (0.10, 0.40)  #: k_G, d_M, d_L, d_G, f_M
    com_shift: float = 0.02  #: largest COM shift per axis (m)
    min_eig: float = 1e-4  #: smallest accepted eigenvalue of M_L over the workspace (kg m²)


@dataclass
class Variant:
    """A generated robot: its parameter set and what was changed (the truth for a report)."""

    params: PlantParameters
    seed: int
    link_mass_factor: list[float]  #: per link body (1)
    com_shift: list[list[float]]  #: per link body (m, own frame)
    payload_factor: float
    joint_factor: dict[str, list[float]]
    min_eig: float  #: smallest eigenvalue of M_L over the workspace postures (kg m²)
    min_eig_posture: list[float]  #: where (rad)
    ranges: dict = field(default_factory=dict)

    def summary(self) -> dict:
        """JSON-able description (without the parameter set itself)."""
        d = asdict(self)
        d.pop("params")
        d["link_masses_kg"] = self.__dict__.get("_masses", None)
        return d


def nominal_bodies(md: str | Path) -> tuple[np.ndarray, float]:
    """The nominal standard parameters per link (6 × 10, pinocchio order, payload in link 6) and
    the payload centre z6 (m), from the nominal fit's report ``md``."""
    text = Path(md).read_text()
    rows = re.findall(r"^link (\d): (.+)$", text, flags=re.M)
    z = re.search(r"centre on the z6 axis at z6 = ([0-9.]+) m", text)
    if len(rows) != NJ or z is None:
        raise ValueError(f"{md}: no 'Standard parameters per link' block (links 1-6) or payload centre")
    std = np.array([[float(x) for x in r[1].split(",")] for r in sorted(rows)])
    return std, float(z.group(1))


def sphere(mass: float, radius: float, z: float) -> np.ndarray:
    """Standard parameters (10) of a uniform sphere on the z axis at z (m)."""
    c = np.array([0.0, 0.0, z])
    sigma = mass * ((radius**2 / 5) * np.eye(3) + np.outer(c, c))
    return _standard(mass, c, sigma)


def _standard(m: float, c: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """[M, MX, MY, MZ, XX, XY, YY, XZ, YZ, ZZ] from mass, COM and second moment Σ about the origin."""
    i = np.trace(sigma) * np.eye(3) - sigma
    return np.array([m, *(m * c), i[0, 0], i[0, 1], i[1, 1], i[0, 2], i[1, 2], i[2, 2]])


def moved(phi: np.ndarray, scale: float, shift: np.ndarray) -> np.ndarray:
    """A body ``phi`` (10) scaled in mass by ``scale`` and moved by ``shift`` (m): the same shape."""
    m = phi[0]
    c = phi[1:4] / m
    io = np.array([[phi[4], phi[5], phi[7]], [phi[5], phi[6], phi[8]], [phi[7], phi[8], phi[9]]])
    i_c = io - m * (np.dot(c, c) * np.eye(3) - np.outer(c, c))  # about the COM
    c2 = c + shift
    io2 = scale * (i_c + m * (np.dot(c2, c2) * np.eye(3) - np.outer(c2, c2)))
    m2 = scale * m
    return np.array([m2, *(m2 * c2), io2[0, 0], io2[0, 1], io2[1, 1], io2[0, 2], io2[1, 2], io2[2, 2]])


def _factor(rng: np.random.Generator, lo_hi: tuple[float, float], n: int | None = None) -> np.ndarray:
    mag = rng.uniform(lo_hi[0], lo_hi[1], n)
    return 1.0 + np.where(rng.random(n) < 0.5, -mag, mag)


def perturb_robot(seed: int, nominal: PlantParameters, md: str | Path, ranges: Ranges = Ranges(),
                  max_tries: int = 20) -> Variant:
    """A physically consistent variant of ``nominal`` (see the module docstring), deterministic per
    ``seed``; ``md``: the nominal fit's report with its bodies."""
    from ejcosim.model.consistency import Consistency
    from ejcosim.model.nominal_fit import base_map

    std0, z_p = nominal_bodies(md)
    k = base_map()
    pi0 = nominal.pi_vector()
    payload0 = sphere(PAYLOAD_MASS, PAYLOAD_RADIUS, z_p)
    cons = Consistency()
    rng = np.random.default_rng(seed)
    for _ in range(max_tries):
        fm = _factor(rng, ranges.link_mass, NJ)
        shift = rng.uniform(-ranges.com_shift, ranges.com_shift, (NJ, 3))
        fp = float(_factor(rng, ranges.payload))
        fj = {f: _factor(rng, ranges.joints, NJ) for f in JOINT_FIELDS}
        std = std0.copy()
        std[5] -= payload0
        std = np.array([moved(std[j], fm[j], shift[j]) for j in range(NJ)])
        std[5] += fp * payload0
        pi = pi0 + k @ (std - std0).reshape(-1)
        lam, q = cons.min_eig(pi)
        if lam >= ranges.min_eig:
            break
    else:
        raise ValueError(f"seed {seed}: no variant with M_L positive definite in {max_tries} tries")
    kw = {f: tuple(float(x) for x in nominal.array(f) * fj[f]) for f in JOINT_FIELDS}
    params = PlantParameters(
        name=f"TV800_variant_seed{seed}",
        pi={n: float(v) for n, v in zip(ALL_BASE_NAMES, pi)},
        n_G=tuple(nominal.array("n_G")), e=tuple(nominal.array("e")), m_M=tuple(nominal.array("m_M")),
        description=f"ejcosim perturb-robot --seed {seed}: a physically consistent variant of the nominal "
                    "TV800 (link bodies scaled and moved, payload scaled, joint stiffness, damping and "
                    "friction changed)",
        author="ejcosim.model.perturb", **kw,
    )
    v = Variant(params, seed, fm.tolist(), shift.tolist(), fp, {f: fj[f].tolist() for f in JOINT_FIELDS},
                lam, q.tolist(), asdict(ranges))
    v.__dict__["_masses"] = std[:, 0].tolist()
    return v


def write_variant(v: Variant, out: str | Path) -> tuple[Path, Path]:
    """The variant's .ssv (``out``) and its description (``out`` with .json)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_ssv(v.params, out)
    js = out.with_suffix(".json")
    js.write_text(json.dumps(v.summary(), indent=1))
    return out, js


def main_perturb(seed: int, out: str | Path, ssp: str | Path | None = None) -> int:
    """``ejcosim perturb-robot``: write the variant of ``seed`` to ``out`` (and its .json)."""
    from ejcosim.paths import ssp_dir

    folder = ssp_dir(ssp) / "parameters"
    nominal = read_ssv(folder / "TV800_nominal.ssv")
    v = perturb_robot(seed, nominal, folder / "TV800_nominal.md")
    ssv, js = write_variant(v, out)
    masses = ", ".join(f"{f:.2f}" for f in v.link_mass_factor)
    print(f"wrote {ssv} and {js}: link masses x [{masses}], payload x {v.payload_factor:.2f}, "
          f"smallest eigenvalue of M_L {v.min_eig:.4g} kg m^2")
    return 0
