"""Vision: trackers that follow a user-selected object in the camera frames.

`make_tracker("default" | "learned" | "filter" | "paper", rng)` builds one (see
`sketchpilot.vision.factory`); see `sketchpilot.vision.tracker` for the interface and
`sketchpilot.vision.draw` for overlays.
"""
