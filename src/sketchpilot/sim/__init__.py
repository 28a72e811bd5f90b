"""The built-in simulator: MuJoCo physics and rendering in a child process.

- `config`: `SimConfig` and the airframe and camera parameters (`params/*.toml`).
- `world`: the room and its named objects as data, and their MJCF.
- `dynamics`: the AR.Drone-like flight model (pure).
- `camera`: offscreen rendering and ground-truth projection.
- `engine`: `SimWorld`, all of it in one process, stepped by its caller.
- `process`: the child process that runs a `SimWorld` for `sketchpilot.drone.sim.SimDrone`.
- `truth`: the ground-truth types; `cli`: `sketchpilot sim snapshot` and `sim demo`.
- `emulate`: the simulator behind real drones' protocols.

Importing this package imports nothing heavy; `engine` and `camera` import MuJoCo (see
`gl` for how its OpenGL backend is chosen).
"""
