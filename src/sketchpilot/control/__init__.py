"""Control: the PD controller, the autopilot modes, the arbiter and the 100 Hz loop."""
