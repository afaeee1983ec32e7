"""Thrust-determination manoeuvres of the flight software: estimators from the
RAAN change, the along-track energy change, the spin-up and the accelerometer,
and the burn planner."""
from firmware_sim.thrust.estimate import ThrustEstimate
from firmware_sim.thrust.gve import raan_thrust, raan_thrust_coast_referenced, along_track_thrust
from firmware_sim.thrust.spinup import spinup_thrust
from firmware_sim.thrust.accel import accel_thrust
from firmware_sim.thrust.planner import BurnPlan, next_burn_start, burn_active, burn_direction_eci

__all__ = ["ThrustEstimate", "raan_thrust", "raan_thrust_coast_referenced", "along_track_thrust", "spinup_thrust",
           "accel_thrust", "BurnPlan", "next_burn_start", "burn_active", "burn_direction_eci"]
