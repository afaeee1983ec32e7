"""Attitude algorithms of the flight software: QUEST and TRIAD determination,
the multiplicative EKF, pointing targets and reaction-wheel / magnetorquer
control laws."""
from firmware_sim.attitude.quest import QuestResult, quest, weights_from_sigma
from firmware_sim.attitude.triad import triad

__all__ = ["QuestResult", "quest", "weights_from_sigma", "triad"]
