"""contractile: soft, electrically contractile membranes, from the material law to an FMU.

Data flows one way: scene -> material law -> model (fullfield | reduced) ->
quantities -> result.json; the FMU is generated from the reduced model.
This package holds the shared core: parameters, the law, scenes, quantities,
results and the command line. It contains no solver.
"""

__version__ = "0.1.0"
