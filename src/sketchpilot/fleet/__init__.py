"""A fleet across machines: drone nodes and one ground station over Eclipse Zenoh.

Pure parts: `keys` (key expressions, in zenoh-bridge-ros2dds' mapping of ROS 2 names),
`ros` (ROS 2 Humble messages in CDR, through rosbags), `info` (a node's description),
`registry` (the ground station's view of the drones), `safety` (what a node does
without its ground station, and the cmd_vel watchdog). I/O: `bus` (Zenoh sessions),
`node` (topics <-> one drone's flight), `ground` (the ground station's web side).
"""
