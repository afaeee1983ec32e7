"""Orbit algorithms of the flight software: the onboard force model, the
continuous–discrete orbit EKF, orbital elements and the energy-hold thrust
controller."""
from firmware_sim.orbit.models import ForceModelSpec, specific_energy
from firmware_sim.orbit.ekf import OrbitEkfSpec, OrbitEkfState, GpsUpdate, predict, update_gps
from firmware_sim.orbit.elements import Elements, rv_to_elements, elements_to_rv
from firmware_sim.orbit.energy import (EnergyControllerSpec, EnergyCommand,
                                       target_energy, energy_thrust)

__all__ = ["ForceModelSpec", "specific_energy", "OrbitEkfSpec", "OrbitEkfState",
           "GpsUpdate", "predict", "update_gps", "Elements", "rv_to_elements",
           "elements_to_rv", "EnergyControllerSpec", "EnergyCommand",
           "target_energy", "energy_thrust"]
