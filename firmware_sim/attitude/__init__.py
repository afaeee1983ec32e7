"""Attitude algorithms of the flight software: QUEST and TRIAD determination,
the multiplicative EKF, pointing targets and reaction-wheel / magnetorquer
control laws."""
from firmware_sim.attitude.quest import QuestResult, quest, weights_from_sigma
from firmware_sim.attitude.triad import triad
from firmware_sim.attitude.mekf import (MekfSpec, MekfState, MekfUpdate, propagate,
                                        update_attitude, update_vector)
from firmware_sim.attitude.control import (AttitudeControlSpec, Target, WheelCommand,
                                           bdot_dipole, momentum_dump_dipole,
                                           target_inertial, target_nadir, target_sun,
                                           target_velocity, wheel_control)

__all__ = ["QuestResult", "quest", "weights_from_sigma", "triad",
           "MekfSpec", "MekfState", "MekfUpdate", "propagate", "update_attitude",
           "update_vector", "AttitudeControlSpec", "Target", "WheelCommand",
           "bdot_dipole", "momentum_dump_dipole", "target_inertial", "target_nadir",
           "target_sun", "target_velocity", "wheel_control"]
