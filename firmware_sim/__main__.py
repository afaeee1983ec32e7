"""`python -m firmware_sim`: the flight-software process."""

from firmware_sim.process import main

raise SystemExit(main())
