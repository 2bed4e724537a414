"""Control on the reduced model (docs/control.md).

    controller     Controller: the NMPC and its estimator, one step() per sample, prepare() between
    estimator      an extended Kalman filter on the viscous states and the pressure, from the peak
    nmpc           real-time-iteration NMPC, split into preparation and feedback (CasADi, DAQP)
    model          a rung discretised at the sample time (backward Euler), scaled for the solver
    static_map     which fields reach a peak, the reachable set, pull-in and wrinkling boundaries
    plant          the plants a controller drives in our tests: the FMU through fmpy, or the rung itself
    loop           the closed loop on a plant, sample by sample, as a user's loop runs it
    transition     the open-loop fastest move between two shapes
    demo           the tracking task of `contractile control demo`, its conditions and its plot
    do_mpc_model   the sampled rung as a do-mpc model (optional: contractile[control])
"""

from contractile.control.controller import Controller, ControlWarning, PlantLost
from contractile.control.nmpc import Tuning

__all__ = ["Controller", "Tuning", "PlantLost", "ControlWarning"]
