"""The two servers of ``kbcrane view``: a Foxglove WebSocket server and the page's HTTP server.

No rclpy here: :class:`ViewServer` takes plain data (a :class:`kbcrane_view.model.ViewModel`
and JSON dicts of the topics) and a ``commands`` callable that the ROS shell provides, so the
tests run it with or without a graph.

Foxglove channels (one :class:`foxglove.Context` per server, so several can run in a process):

=============================  =========================  ==========================================
topic                          schema (encoding)          carries (about 30 Hz)
=============================  =========================  ==========================================
``/kbcrane_view/scene``        foxglove.SceneUpdate       the crane, trail, plan, tool point (3D)
                               (protobuf)
``/tf``                        foxglove.FrameTransform    ``world`` -> ``base`` (identity)
``/kbcrane_view/page``         JSON                       the page's state (:meth:`ViewModel.page_state`)
``<ns>/actuator_state`` ...    the ROS type (cdr,         the newest sample of each kbcrane topic as
                               ``ros2msg`` schema)        the middleware delivered it (state,
                                                          setpoint, valve_command, path_status,
                                                          payload_state, /diagnostics), as
                                                          foxglove_bridge sends a ROS topic
=============================  =========================  ==========================================

HTTP (the page): ``/`` the page, ``/view.js``, ``/view.css``, ``/layout.json`` (the Foxglove
layout), ``/config.json`` (the WebSocket port, whether commands are allowed); with
``allow_commands`` ``POST /api/stop`` and ``POST /api/estop`` (JSON ``{"success", "message"}``),
else 403. Every asset ships in the package (``kbcrane_view/web``): no CDN, no internet.
"""

from __future__ import annotations

import http.server
import json
import threading
from collections import Counter
from collections.abc import Callable
from importlib import resources
from typing import Any

import foxglove
from foxglove.channels import FrameTransformChannel, SceneUpdateChannel
from foxglove.websocket import Capability, ServerListener, Service, ServiceSchema

from kbcrane_base.background import yield_cpu
from kbcrane_cli.msg_defs import complete_definition
from kbcrane_view.foxglove_scene import base_transform, scene_update
from kbcrane_view.model import ViewModel

#: name -> (success, message); the ROS shell's stop / estop service calls.
CommandFn = Callable[[str], tuple[bool, str]]

SCENE_TOPIC = "/kbcrane_view/scene"
TF_TOPIC = "/tf"
PAGE_TOPIC = "/kbcrane_view/page"
#: The page's commands and the services they call (relative to the crane namespace).
COMMANDS = ("stop", "estop")

WEB_FILES = {
    "/": ("index.html", "text/html; charset=utf-8"),
    "/index.html": ("index.html", "text/html; charset=utf-8"),
    "/view.js": ("view.js", "text/javascript; charset=utf-8"),
    "/view.css": ("view.css", "text/css; charset=utf-8"),
    "/layout.json": ("kbcrane_layout.json", "application/json"),
}


def web_asset(name: str) -> bytes:
    """A shipped file of ``kbcrane_view/web`` (importlib.resources: venv and colcon alike)."""
    return resources.files("kbcrane_view").joinpath("web", name).read_bytes()


def ros_channel(topic: str, type_name: str, context: foxglove.Context) -> foxglove.Channel:
    """A channel for a ROS topic's serialized samples: ``cdr`` encoding with the type's complete
    ``ros2msg`` definition, which the Foxglove app decodes by field name (as from foxglove_bridge
    or an MCAP recording)."""
    schema = foxglove.Schema(name=type_name, encoding="ros2msg", data=complete_definition(type_name).encode())
    return foxglove.Channel(topic, message_encoding="cdr", schema=schema, context=context)


class _Subscriptions(ServerListener):
    """Counts WebSocket subscribers per topic (called on the SDK's threads), so frames nobody
    watches are not built."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._count: Counter[str] = Counter()

    def on_subscribe(self, client: Any, channel: Any) -> None:
        with self._lock:
            self._count[channel.topic] += 1

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        with self._lock:
            self._count[channel.topic] = max(0, self._count[channel.topic] - 1)

    def watched(self, topic: str) -> bool:
        return self._count.get(topic, 0) > 0

    def any(self) -> bool:
        return any(self._count.values())


class ViewServer:
    """The Foxglove WebSocket server and the page's HTTP server.

    :param model: the view's model (read on :meth:`publish`, from the caller's thread).
    :param topics: ROS topic name (absolute) -> ROS type (``sensor_msgs/msg/JointState``) of each
        channel that carries a kbcrane topic's serialized samples.
    :param host: bind address (127.0.0.1 unless told otherwise).
    :param port: WebSocket port (0: any free one; :attr:`port` tells).
    :param http_port: the page's port (0: any free one; None: no page).
    :param commands: runs ``stop`` / ``estop``; None: no commands (the page shows no buttons,
        the API answers 403, no Foxglove services). Called on the HTTP or Foxglove thread; it
        may block until the service answers.
    """

    def __init__(
        self,
        model: ViewModel,
        topics: dict[str, str],
        host: str = "127.0.0.1",
        port: int = 8765,
        http_port: int | None = 8080,
        commands: CommandFn | None = None,
        name: str = "kbcrane view",
    ) -> None:
        self.model = model
        self.commands = commands
        #: the trail and plan (the bulk of a frame, slow to change) go with every n-th frame
        self.paths_every = 15
        self._frame = 0
        self.context = foxglove.Context()
        self.subs = _Subscriptions()
        self.scene = SceneUpdateChannel(SCENE_TOPIC, context=self.context)
        self.tf = FrameTransformChannel(TF_TOPIC, context=self.context)
        self.page = foxglove.Channel(PAGE_TOPIC, message_encoding="json", context=self.context)
        self.topics = {t: ros_channel(t, type_name, self.context) for t, type_name in topics.items()}
        services = []
        if commands is not None:
            services = [
                Service(name, schema=ServiceSchema(f"std_srvs/srv/Trigger ({name})"), handler=self._service(name))
                for name in COMMANDS
            ]
        self.ws = foxglove.start_server(
            name=name,
            host=host,
            port=port,
            context=self.context,
            server_listener=self.subs,
            capabilities=[Capability.Services] if services else None,
            supported_encodings=["json"] if services else None,
            services=services or None,
            message_backlog_size=64,  # a slow client loses old frames, not the server its memory
        )
        self.port = int(self.ws.port)
        self.http: http.server.ThreadingHTTPServer | None = None
        self.http_port: int | None = None
        if http_port is not None:
            try:
                self.http = http.server.ThreadingHTTPServer((host, http_port), self._handler())
            except BaseException:
                self.ws.stop()
                raise
            self.http.daemon_threads = True
            self.http_port = self.http.server_address[1]
            threading.Thread(target=self.http.serve_forever, name="kbcrane-view-http", daemon=True).start()

    # -- publishing (the caller's thread, at the frame rate) ----------------------------------
    def publish(self, stamp_ns: int, topic_values: dict[str, bytes] | None = None) -> None:
        """Send one frame: the scene, the page's state and the topics' new samples (CDR bytes),
        each only when a client watches it. The trail and plan go with every
        :attr:`paths_every`-th frame. The pieces are sent with a :func:`yield_cpu` between them."""
        m = self.model
        watched = self.subs.watched
        with_paths = self._frame % self.paths_every == 0
        self._frame += 1
        if m.pose is not None and watched(SCENE_TOPIC):
            update = scene_update(m.pose, m.trail.points(), m.plan.points(), stamp_ns, with_paths)
            yield_cpu()
            self.scene.log(update, log_time=stamp_ns)
            yield_cpu()
        if with_paths and watched(TF_TOPIC):  # a static transform: twice a second is plenty
            self.tf.log(base_transform(stamp_ns), log_time=stamp_ns)
        if watched(PAGE_TOPIC):
            self.page.log(json.dumps(m.page_state(with_paths=with_paths)).encode(), log_time=stamp_ns)
            yield_cpu()
        for topic, value in (topic_values or {}).items():
            ch = self.topics.get(topic)
            if ch is not None and watched(topic):
                ch.log(value, log_time=stamp_ns)

    def watched_any(self) -> bool:
        return self.subs.any()

    def close(self) -> None:
        if self.http is not None:
            self.http.shutdown()
            self.http.server_close()
        self.ws.stop()

    # -- commands -----------------------------------------------------------------------------
    def run_command(self, name: str) -> tuple[int, dict[str, Any]]:
        """(HTTP status, JSON body) of a page command."""
        if self.commands is None:
            return 403, {"success": False, "message": "commands are off: start kbcrane view --allow-commands"}
        if name not in COMMANDS:
            return 404, {"success": False, "message": f"no command {name!r}"}
        try:
            ok, message = self.commands(name)
        except Exception as exc:  # noqa: BLE001 - the page shows why
            return 503, {"success": False, "message": f"{name}: {exc}"}
        return 200, {"success": bool(ok), "message": message}

    def _service(self, name: str) -> Callable[[Any], bytes]:
        def handler(_request: Any) -> bytes:
            _status, body = self.run_command(name)
            return json.dumps(body).encode()

        return handler

    def _handler(self) -> type[http.server.BaseHTTPRequestHandler]:
        server = self

        class Handler(http.server.BaseHTTPRequestHandler):
            server_version = "kbcrane-view"

            def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - stdlib's name
                pass  # no line per request on the operator's terminal

            def _send(self, status: int, body: bytes, ctype: str) -> None:
                self.send_response(status)
                self.send_header("Content-Type", ctype)
                self.send_header("Content-Length", str(len(body)))
                self.send_header("Cache-Control", "no-store")
                self.end_headers()
                self.wfile.write(body)

            def do_GET(self) -> None:  # noqa: N802 - stdlib's name
                path = self.path.split("?", 1)[0]
                if path == "/config.json":
                    body = {"ws_port": server.port, "commands": server.commands is not None,
                            "page_topic": PAGE_TOPIC}
                    self._send(200, json.dumps(body).encode(), "application/json")
                    return
                entry = WEB_FILES.get(path)
                if entry is None:
                    self._send(404, b"not found\n", "text/plain")
                    return
                self._send(200, web_asset(entry[0]), entry[1])

            def do_POST(self) -> None:  # noqa: N802 - stdlib's name
                path = self.path.split("?", 1)[0]
                length = int(self.headers.get("Content-Length") or 0)
                if length:
                    self.rfile.read(min(length, 4096))
                if not path.startswith("/api/"):
                    self._send(404, b"not found\n", "text/plain")
                    return
                status, body = server.run_command(path[len("/api/"):])
                self._send(status, json.dumps(body).encode(), "application/json")

        return Handler
