"""The web interface: aiohttp server, WebSocket schema, MJPEG video, static page."""
