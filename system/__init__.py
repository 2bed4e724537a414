"""The membrane in a pneumatic circuit: the system spec, the SSP, its co-simulation, the monolithic truth."""
