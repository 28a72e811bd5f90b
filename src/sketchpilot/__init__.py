"""sketchpilot: sketch to fly a quadcopter, select an object, and let the drone photograph it."""

__version__ = "0.1.0"
