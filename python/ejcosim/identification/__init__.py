"""Identification of the elastic-joint TV800 from motor-side signals (SPEC section 6, paper §3.4).

The four steps of the paper, each usable on its own and on logged data:

1. :mod:`.frf` — resonances: PRBS current on one joint (others braked), SISO ARX of high order
   by least squares, the FRF u → θ̇_M and its anti-resonances f_Z and resonances f_P;
2. :mod:`.rigid` — rigid-joint model: an exciting Fourier trajectory (:mod:`.excitation`, optimised
   for the condition number of the regressor), low-pass filtering and resampling at 25 ms, linear
   least squares of the base inertial and friction parameters (Table 1);
3. :mod:`.initial` — initial elastic parameters from steps 1 and 2;
4. :mod:`.elastic` — nonlinear least squares of the 42 physical parameters on closed-loop
   motor-velocity step responses, by automatic differentiation through a CasADi closed-loop
   simulator built on the same generated robot model as the FMUs.

:mod:`.acquire` runs the experiments on the plant FMU (the "real robot") and writes/reads the
logs as CSV (:mod:`.data`); :mod:`.pipeline` chains the steps; :mod:`.report` writes the report;
:mod:`.cli` is ``python -m ejcosim identify``.
"""
