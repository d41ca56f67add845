/*
 * variables.h — the variable table of Feedthrough, a test-only model in the style of a supplier's
 * FMU (tests/test_master_supplier_fmu.py): no units, and a direct feedthrough y = u. Rows as in every
 * model of the package: S(type, name, causality, variability, initial, unit, min, max, description).
 */
#ifndef FEEDTHROUGH_VARIABLES_H
#define FEEDTHROUGH_VARIABLES_H

#define FEEDTHROUGH_VARIABLES(S, A)                                                                  \
    S(Real, u, input, continuous, none, "", -1e6, 1e6, "input signal (no unit given)")                \
    S(Real, y, output, continuous, calculated, "", -FMU_INF, FMU_INF,                               \
      "output signal: y = u at the same instant (direct feedthrough, no unit given)")

#endif /* FEEDTHROUGH_VARIABLES_H */
