//! The browser layer: DOM panels, the three-d renderer, REST and WebSocket to the server.
