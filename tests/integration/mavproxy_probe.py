"""A MAVProxy module for the ground-link tests: a few times a second it writes what a
stock MAVProxy holds of the vehicle (the flight mode it shows, the parameters it has
fetched, the last GLOBAL_POSITION_INT and GPS_RAW_INT) as JSON to the file named by
$CUBESAT_PROBE_OUT, and types into MAVProxy's own command line each line the test
leaves in $CUBESAT_PROBE_OUT.cmd (MAVProxy in --daemon mode reads no terminal).

Loaded with ``mavproxy.py --load-module tests.integration.mavproxy_probe`` (MAVProxy's
load_module imports a module by its name when it is not one of its own); it reads
MAVProxy's state through the module API only (mp_module.MPModule).
"""
from __future__ import annotations

import json
import os
import time

from MAVProxy.modules.lib import mp_module


class ProbeModule(mp_module.MPModule):
    def __init__(self, mpstate):
        super().__init__(mpstate, "mavproxy_probe", "writes MAVProxy's view of the vehicle for tests")
        self.path = os.environ["CUBESAT_PROBE_OUT"]
        self.last_write = 0.0

    def idle_task(self):
        now = time.time()
        if now - self.last_write < 0.2:
            return
        self.last_write = now
        cmd_path = self.path + ".cmd"
        if os.path.exists(cmd_path):
            with open(cmd_path) as f:
                lines = [line.strip() for line in f if line.strip()]
            os.remove(cmd_path)
            for line in lines:
                self.mpstate.functions.process_stdin(line)
        master = self.master
        pos = master.messages.get("GLOBAL_POSITION_INT") if master is not None else None
        raw = master.messages.get("GPS_RAW_INT") if master is not None else None
        state = {"flightmode": self.status.flightmode,
                 "mode_mapping": sorted((master.mode_mapping() or {}).keys()) if master is not None else [],
                 "params": sorted(self.mav_param.keys()) if self.mav_param is not None else [],
                 "position": None if pos is None else {"lat_degE7": pos.lat, "lon_degE7": pos.lon,
                                                       "alt_mm": pos.alt, "time_boot_ms": pos.time_boot_ms},
                 "gps_raw": None if raw is None else {"lat_degE7": raw.lat, "lon_degE7": raw.lon,
                                                      "time_usec": raw.time_usec, "fix_type": raw.fix_type}}
        tmp = self.path + ".part"
        with open(tmp, "w") as f:
            json.dump(state, f)
        os.replace(tmp, self.path)


def init(mpstate):
    return ProbeModule(mpstate)
