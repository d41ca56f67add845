"""Parameter names and conventions of the elastic-joint TV800 model.

The rigid-body link dynamics depend only on the *base inertial parameters* (SYMORO
regrouping, Khalil–Kleinfinger frames of :mod:`ejcosim.model.geometry`). Setting every
non-base standard parameter to zero and each base parameter in the place of the standard
parameter it is named after (XXR2 → XX2, MYR2 → MY2, …) gives exactly the same M_L, c_L, g_L.

Units: second moments (XX, ZZ, products) kg m²; first moments (MX, MY) kg m.
"""

from __future__ import annotations

import numpy as np

#: The 21 base inertial parameters of the paper's Tables 1 and 3, in table order.
BASE_NAMES: tuple[str, ...] = (
    "ZZR1",
    "XXR2", "ZZR2", "MX2", "MYR2",
    "XXR3", "ZZR3", "MXR3", "MYR3",
    "XXR4", "ZZR4", "MX4", "MYR4",
    "XXR5", "ZZR5", "MX5", "MYR5",
    "XXR6", "ZZ6", "MX6", "MY6",
)

#: The 15 base products of inertia (links 2–6) that the paper takes as zero (kg m²).
PRODUCT_NAMES: tuple[str, ...] = tuple(
    f"{p}{'' if j == 6 else 'R'}{j}" for j in range(2, 7) for p in ("XY", "XZ", "YZ")
)

#: All 36 link-side base parameters, in the order of the model's parameter vector ``pi``.
ALL_BASE_NAMES: tuple[str, ...] = BASE_NAMES + PRODUCT_NAMES

#: Number of link-side base parameters (length of ``pi``).
NPI: int = len(ALL_BASE_NAMES)

#: Standard parameters of one link, in the order of pinocchio's dynamic parameter vector:
#: mass (kg), first moments (kg m), inertia about the frame origin (kg m²).
STANDARD_NAMES: tuple[str, ...] = ("M", "MX", "MY", "MZ", "XX", "XY", "YY", "XZ", "YZ", "ZZ")


def standard_slot(name: str) -> tuple[int, int]:
    """(link index 0…5, index into :data:`STANDARD_NAMES`) where base parameter ``name`` sits."""
    link = int(name[-1]) - 1
    stem = name[:-1].rstrip("R") if name[:-1].endswith("R") else name[:-1]
    if stem not in STANDARD_NAMES:
        raise KeyError(f"unknown base parameter name {name!r}")
    return link, STANDARD_NAMES.index(stem)


def base_to_standard(pi: np.ndarray) -> np.ndarray:
    """Standard parameters (6×10, pinocchio order per link) equivalent to base vector ``pi`` (36)."""
    pi = np.asarray(pi, dtype=float)
    if pi.shape != (NPI,):
        raise ValueError(f"base parameter vector must have shape ({NPI},), got {pi.shape}")
    std = np.zeros((6, len(STANDARD_NAMES)))
    for name, value in zip(ALL_BASE_NAMES, pi):
        link, k = standard_slot(name)
        std[link, k] = value
    return std


def base_vector(values: dict[str, float]) -> np.ndarray:
    """Base vector ``pi`` (36) from a name → value mapping; missing products default to 0."""
    unknown = set(values) - set(ALL_BASE_NAMES)
    if unknown:
        raise KeyError(f"unknown base parameter(s): {sorted(unknown)}")
    missing = [n for n in BASE_NAMES if n not in values]
    if missing:
        raise KeyError(f"missing base parameter(s): {missing}")
    return np.array([float(values.get(n, 0.0)) for n in ALL_BASE_NAMES])
