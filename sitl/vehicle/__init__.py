"""The PX4-flavoured MAVLink multicopter of the SITL.

``autopilot`` is the pure flight logic (modes, commands, failsafes, geofence) on simulated
time; ``server`` is the pymavlink shell around it (links, telemetry, PARAM protocol);
``slots`` calls the LoRa world once per slot and writes the record; ``follow`` replaces the
simulated vehicle by an external one. See README.md in this folder.
"""
