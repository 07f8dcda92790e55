"""kbcrane view: the crane live, as a Foxglove WebSocket server and an offline web page."""
