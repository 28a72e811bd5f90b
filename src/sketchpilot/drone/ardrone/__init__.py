"""The Parrot AR.Drone 2.0 driver, over the drone's own protocol.

Pure protocol code (`at`, `navdata`, `pave`), the sign mapping (`signs`), H.264 video
(`video`), a sans-I/O session (`session`), asyncio transports (`transport`) and the
`Drone` implementation (`drone`).
"""
