"""The flight software's cycle as a pipeline of stages, each owning its state.

One cycle (firmware_sim.core.FlightSoftware.cycle) runs, in this order:

1. `drivers.Drivers`: decoded frames in → timed, checked samples in a freshness store
   (and the bench clock: tick period, run epoch);
2. `estimation.Estimation`: orbit EKF, QUEST and the attitude filter against the
   onboard references, and the in-flight thrust determination of a burn;
   `fdir.Fdir` runs between the two estimators: frozen and implausible data
   isolated, the filters' innovation gates, failed wheels declared;
3. `modes.Modes`: sensor health, the mode sequence, the burn plan;
4. `control.Control`: pointing, B-dot, momentum dumping, burn and energy control →
   wheel torques, dipoles, thrust level (and the propellant they used);
5. `commands.encode`: those outputs as raw DBC signals.

`model.FswModel` is the frozen block every stage reads (what the configuration
table implies); `guard.Guard` runs each stage so that nothing ends the flight
software; `telemetry.record` builds the log row from the stage states.
"""
