"""One run of a scenario: the tick loop, the links to the flight software, the processes it starts.

`run_scenario(scenario, RunOptions(...))` is the entry point; `runner` holds the loop,
`links` the plant's end of each link, `processes` what the run launches, `options` the
checks made before anything starts, `build` the construction of the plant, sensors and
flight-software configuration from a scenario, `express` the compiled quiet ticks of
`direct` mode, `replay` the regression of flight code against a recorded run.
"""
