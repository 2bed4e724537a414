"""Control on the reduced model (docs/control.md).

    static_map     which fields reach a peak, the reachable set, pull-in and wrinkling boundaries
    model          a rung discretised at the sample time (backward Euler), scaled for the solver
    nmpc           real-time-iteration NMPC: one Gauss-Newton QP per sample (CasADi conic)
    plant          the plants a controller drives: the FMU through fmpy, or the rung itself
    loop           the closed loop: estimator, controller, plant, one sample at a time
    transition     the open-loop fastest move between two shapes
    demo           the tracking task of `contractile control demo` and its plot
"""
