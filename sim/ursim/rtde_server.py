"""An RTDE protocol (version 2) server: the controller side of UR's Real-Time Data Exchange.

It speaks what UR's RTDE guide specifies, so the unmodified ur_rtde client can connect:
every package is ``uint16 size | uint8 type | payload`` (big-endian, size includes the header);
``V`` negotiates the protocol version, ``v`` answers the controller version, ``O``/``I`` set up
output/input recipes (the reply is the recipe id and the comma-separated type of each variable,
``NOT_FOUND`` for unknown names, ``IN_USE`` for an input another client already writes), ``S``/``P``
start/pause the stream and ``U`` carries data both ways. Output packages are sent at the rate each
client asked for, decimated from the controller's 500 Hz cycle.

The server holds no robot logic: the controller publishes output values each cycle through a
:class:`StateBoard` and reads the inputs the clients wrote from it.

Output packages are written by the controller's own cycle (:meth:`RTDEServer.send_outputs`),
as a real controller's real-time loop produces them: a non-blocking write per streaming client
and cycle. A sender thread per client woken every cycle was the loop's largest cost on a
2-core host (each wake-up a hand-over of the interpreter lock, measured 0.6-0.7 ms of the 2 ms
period with two streaming clients); a client that does not read loses packages (the kernel
buffer full), it never delays the cycle. Each client's reader thread answers its requests.
"""

from __future__ import annotations

import logging
import re
import socket
import struct
import threading
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from tendtree.sim.ursim.tcp_server import MAX_CLIENTS, listen, throttled

log = logging.getLogger(__name__)

# Package types (ASCII letters), RTDE guide "Protocol".
REQUEST_PROTOCOL_VERSION = 86  # V
GET_URCONTROL_VERSION = 118  # v
TEXT_MESSAGE = 77  # M
TEXT_ERROR = 1  # warning level of a text message: 0 exception, 1 error, 2 warning, 3 info
DATA_PACKAGE = 85  # U
SETUP_OUTPUTS = 79  # O
SETUP_INPUTS = 73  # I
START = 83  # S
PAUSE = 80  # P

#: struct codes (big-endian) of the RTDE data types.
TYPE_CODES: dict[str, str] = {
    "BOOL": "?",
    "UINT8": "B",
    "UINT32": "I",
    "UINT64": "Q",
    "INT32": "i",
    "DOUBLE": "d",
    "VECTOR3D": "3d",
    "VECTOR6D": "6d",
    "VECTOR6INT32": "6i",
    "VECTOR6UINT32": "6I",
}

_V6 = "VECTOR6D"
#: Controller outputs (RTDE guide, "Field names and associated types", e-Series).
OUTPUT_TYPES: dict[str, str] = {
    "timestamp": "DOUBLE",
    **{
        n: _V6
        for n in (
            "target_q",
            "target_qd",
            "target_qdd",
            "target_current",
            "target_moment",
            "actual_q",
            "actual_qd",
            "actual_qdd",
            "actual_current",
            "actual_current_window",
            "joint_control_output",
            "actual_TCP_pose",
            "actual_TCP_speed",
            "actual_TCP_force",
            "target_TCP_pose",
            "target_TCP_speed",
            "joint_temperatures",
            "actual_joint_voltage",
            "ft_raw_wrench",
            "payload_inertia",
            "actual_current_as_torque",
        )
    },
    "actual_digital_input_bits": "UINT64",
    "actual_digital_output_bits": "UINT64",
    "actual_execution_time": "DOUBLE",
    "robot_mode": "INT32",
    "joint_mode": "VECTOR6INT32",
    "safety_mode": "INT32",
    "safety_status": "INT32",
    "actual_tool_accelerometer": "VECTOR3D",
    "speed_scaling": "DOUBLE",
    "target_speed_fraction": "DOUBLE",
    "actual_momentum": "DOUBLE",
    "actual_main_voltage": "DOUBLE",
    "actual_robot_voltage": "DOUBLE",
    "actual_robot_current": "DOUBLE",
    "runtime_state": "UINT32",
    "elbow_position": "VECTOR3D",
    "elbow_velocity": "VECTOR3D",
    "robot_status_bits": "UINT32",
    "safety_status_bits": "UINT32",
    "analog_io_types": "UINT32",
    "standard_analog_input0": "DOUBLE",
    "standard_analog_input1": "DOUBLE",
    "standard_analog_output0": "DOUBLE",
    "standard_analog_output1": "DOUBLE",
    "io_current": "DOUBLE",
    "tool_mode": "UINT32",
    "tool_analog_input_types": "UINT32",
    "tool_analog_input0": "DOUBLE",
    "tool_analog_input1": "DOUBLE",
    "tool_output_voltage": "INT32",
    "tool_output_current": "DOUBLE",
    "tool_temperature": "DOUBLE",
    "tcp_force_scalar": "DOUBLE",
    "output_bit_registers0_to_31": "UINT32",
    "output_bit_registers32_to_63": "UINT32",
    "input_bit_registers0_to_31": "UINT32",
    "input_bit_registers32_to_63": "UINT32",
    "tool_output_mode": "UINT8",
    "tool_digital_output0_mode": "UINT8",
    "tool_digital_output1_mode": "UINT8",
    "payload": "DOUBLE",
    "payload_cog": "VECTOR3D",
    "script_control_line": "UINT32",
    "joint_position_deviation_ratio": "DOUBLE",
    "collision_detection_ratio": "DOUBLE",
    "time_scale_source": "UINT32",
}

#: Controller inputs a client may write.
INPUT_TYPES: dict[str, str] = {
    "speed_slider_mask": "UINT32",
    "speed_slider_fraction": "DOUBLE",
    "standard_digital_output_mask": "UINT8",
    "standard_digital_output": "UINT8",
    "configurable_digital_output_mask": "UINT8",
    "configurable_digital_output": "UINT8",
    "tool_digital_output_mask": "UINT8",
    "tool_digital_output": "UINT8",
    "standard_analog_output_mask": "UINT8",
    "standard_analog_output_type": "UINT8",
    "standard_analog_output_0": "DOUBLE",
    "standard_analog_output_1": "DOUBLE",
    "input_bit_registers0_to_31": "UINT32",
    "input_bit_registers32_to_63": "UINT32",
    "external_force_torque": _V6,
}

_REGISTER = re.compile(r"^(input|output)_(int|double|bit)_register_(\d+)$")


def variable_type(name: str, direction: str) -> str | None:
    """RTDE type of a variable, or None when the controller has no such variable.

    Args:
        name: RTDE field name (``actual_q``, ``input_double_register_7``, ...).
        direction: ``"output"`` (controller to client) or ``"input"`` (client to controller).
    """
    m = _REGISTER.match(name)
    if m:
        io, kind, idx = m.group(1), m.group(2), int(m.group(3))
        if direction == "input" and io == "output":
            return None
        limit = 128 if kind == "bit" else 48
        lo = 64 if kind == "bit" else 0
        if not lo <= idx < limit:
            return None
        return {"int": "INT32", "double": "DOUBLE", "bit": "BOOL"}[kind]
    table = OUTPUT_TYPES if direction == "output" else INPUT_TYPES
    return table.get(name)


@dataclass
class Recipe:
    """A set-up recipe: the variables of one data package, in order."""

    recipe_id: int
    names: list[str]
    types: list[str]
    frequency: float = 0.0
    fmt: struct.Struct = field(init=False)

    def __post_init__(self) -> None:
        self.fmt = struct.Struct(">" + "".join(TYPE_CODES[t] for t in self.types))

    def pack(self, values: dict[str, Any]) -> bytes:
        """Serialise the recipe's variables from ``values`` (vectors as sequences)."""
        flat: list[Any] = []
        for n, t in zip(self.names, self.types, strict=True):
            v = values[n]
            if t.startswith("VECTOR"):
                flat.extend(v)
            else:
                flat.append(v)
        return bytes([self.recipe_id]) + self.fmt.pack(*flat)

    def unpack(self, payload: bytes) -> dict[str, Any]:
        """Decode a data package body (after the recipe id byte)."""
        flat = list(self.fmt.unpack(payload))
        out: dict[str, Any] = {}
        for n, t in zip(self.names, self.types, strict=True):
            k = int(TYPE_CODES[t][0]) if t.startswith("VECTOR") else 1
            out[n] = tuple(flat[:k]) if k > 1 else flat[0]
            del flat[:k]
        return out


class StateBoard:
    """Shared between the controller loop and the RTDE connections.

    The controller calls :meth:`publish` once per cycle with every output value; connection
    threads wait on it and send what their recipes ask for. Clients' input packages land in
    :meth:`write_inputs`; the controller reads them with :meth:`inputs`.
    """

    def __init__(self, cycle_hz: float = 500.0) -> None:
        self.cycle_hz = cycle_hz
        self._out_lock = threading.Lock()
        self._outputs: dict[str, Any] = {}
        self._cycle = 0
        self._inputs: dict[str, Any] = {}
        self._in_lock = threading.Lock()
        self._input_seq = 0
        self._events: list[dict[str, Any]] = []

    def publish(self, outputs: dict[str, Any]) -> int:
        """Make a new output snapshot the current one (called at 500 Hz); its cycle number."""
        with self._out_lock:
            self._outputs = outputs
            self._cycle += 1
            return self._cycle

    def latest(self) -> tuple[int, dict[str, Any]]:
        """The newest snapshot and its cycle number."""
        with self._out_lock:
            return self._cycle, self._outputs

    def write_inputs(self, values: dict[str, Any]) -> None:
        """Latch a client's input package. Packages with a ``*_mask`` field (digital and analog
        outputs, speed slider) are also queued as events: each one changes only its masked bits."""
        with self._in_lock:
            self._inputs.update(values)
            self._input_seq += 1
            if any(k.endswith("_mask") for k in values):
                self._events.append(values)

    def drain_events(self) -> list[dict[str, Any]]:
        """The masked input packages received since the last call, oldest first."""
        with self._in_lock:
            ev, self._events = self._events, []
            return ev

    @property
    def input_seq(self) -> int:
        """Number of input packages received so far (the watchdog watches it)."""
        return self._input_seq

    def inputs(self) -> dict[str, Any]:
        """A copy of the latest value of every input any client has written."""
        with self._in_lock:
            return dict(self._inputs)

    def input_value(self, name: str, default: Any = 0) -> Any:
        with self._in_lock:
            return self._inputs.get(name, default)


def _recv_exact(sock: socket.socket, n: int) -> bytes:
    buf = bytearray()
    while len(buf) < n:
        chunk = sock.recv(n - len(buf))
        if not chunk:
            raise ConnectionError("client closed the connection")
        buf += chunk
    return bytes(buf)


def _package(ptype: int, payload: bytes = b"") -> bytes:
    return struct.pack(">HB", 3 + len(payload), ptype) + payload


class _Connection:
    """One RTDE client: a reader thread (setup, inputs); its outputs are written by the
    controller's cycle (:meth:`push`)."""

    def __init__(self, server: RTDEServer, sock: socket.socket, addr: Any) -> None:
        self.server = server
        self.sock = sock
        self.addr = addr
        self.output: Recipe | None = None
        self.inputs: dict[int, Recipe] = {}
        self.started = False
        self.streaming = False  # started with an output recipe: a package every few cycles
        self.closed = threading.Event()
        self._send_lock = threading.Lock()
        self._sent_at = -(1 << 30)  # cycle of the last output package
        self._partial = b""  # the unsent tail of a package the kernel took only part of
        self.dropped = 0  # output packages not sent: the client did not read
        self.reader = threading.Thread(
            target=self._read_loop, name=f"rtde-read-{addr}", daemon=True
        )

    def start(self) -> None:
        self.reader.start()

    def owned_inputs(self) -> set[str]:
        return {n for r in self.inputs.values() for n in r.names}

    def close(self) -> None:
        if self.closed.is_set():
            return
        self.closed.set()
        try:
            self.sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self.sock.close()

    def _send(self, data: bytes) -> None:
        """A reply from the reader thread (blocking), after the rest of a partial package."""
        with self._send_lock:
            self.sock.sendall(self._partial + data)
            self._partial = b""

    # --- requests ---------------------------------------------------------------------------
    def _read_loop(self) -> None:
        try:
            while not self.closed.is_set():
                size, ptype = struct.unpack(">HB", _recv_exact(self.sock, 3))
                payload = _recv_exact(self.sock, size - 3) if size > 3 else b""
                self.handle(ptype, payload)
        except (ConnectionError, OSError, struct.error) as e:
            if not self.closed.is_set():
                log.debug("rtde connection %s ended: %s", self.addr, e)
        finally:
            self.close()
            self.server._forget(self)

    def _handle(self, ptype: int, payload: bytes) -> None:
        srv = self.server
        if ptype == REQUEST_PROTOCOL_VERSION:
            (version,) = struct.unpack(">H", payload[:2])
            self._send(_package(ptype, bytes([1 if version in (1, 2) else 0])))
        elif ptype == GET_URCONTROL_VERSION:
            self._send(_package(ptype, struct.pack(">IIII", *srv.controller_version)))
        elif ptype == SETUP_OUTPUTS:
            (freq,) = struct.unpack(">d", payload[:8])
            names = [n for n in payload[8:].decode().split(",") if n]
            types = [variable_type(n, "output") or "NOT_FOUND" for n in names]
            ok = "NOT_FOUND" not in types and 0 < freq <= srv.board.cycle_hz
            recipe_id = 1 if ok else 0
            if ok:
                self.output = Recipe(recipe_id, names, types, freq)
            self._send(_package(ptype, bytes([recipe_id]) + ",".join(types).encode()))
        elif ptype == SETUP_INPUTS:
            names = [n for n in payload.decode().split(",") if n]
            taken = srv._inputs_owned_by_others(self)
            types = []
            for n in names:
                t = variable_type(n, "input")
                types.append("NOT_FOUND" if t is None else "IN_USE" if n in taken else t)
            ok = all(t in TYPE_CODES for t in types)
            recipe_id = len(self.inputs) + 1 if ok else 0
            if ok:
                self.inputs[recipe_id] = Recipe(recipe_id, names, types)
            self._send(_package(ptype, bytes([recipe_id]) + ",".join(types).encode()))
        elif ptype == START:
            self.started = self.output is not None or bool(self.inputs)
            self._send(_package(ptype, bytes([1 if self.started else 0])))
            if self.started and self.output is not None:
                self.streaming = True
        elif ptype == PAUSE:
            self.started = False
            self.streaming = False
            self._send(_package(ptype, bytes([1])))
        elif ptype == DATA_PACKAGE:
            recipe = self.inputs.get(payload[0])
            if recipe is None or len(payload) - 1 != recipe.fmt.size:
                throttled(
                    logging.WARNING,
                    "rtde-recipe",
                    "rtde: data package with unknown recipe %d / size %d",
                    payload[0],
                    len(payload),
                )
                return
            srv.board.write_inputs(recipe.unpack(payload[1:]))
        else:
            throttled(logging.WARNING, "rtde-type", "rtde: unsupported package type %d", ptype)

    def handle(self, ptype: int, payload: bytes) -> None:
        """Answer one package; a malformed one gets a protocol error, never an exception."""
        try:
            self._handle(ptype, payload)
        except (struct.error, IndexError, ValueError, OverflowError) as e:  # UnicodeDecode too
            self._protocol_error(ptype, e)

    def _protocol_error(self, ptype: int, e: Exception) -> None:
        """A malformed package: answer with an RTDE text message (level error), keep serving."""
        text = f"malformed package {chr(ptype) if 32 < ptype < 127 else ptype}: {e}"
        throttled(logging.WARNING, "rtde-malformed", "rtde %s: %s", self.addr, text)
        msg, source = text.encode()[:255], b"ursim"
        body = bytes([len(msg)]) + msg + bytes([len(source)]) + source + bytes([TEXT_ERROR])
        self._send(_package(TEXT_MESSAGE, body))

    # --- outputs ----------------------------------------------------------------------------
    def push(self, cycle: int, outputs: dict[str, Any]) -> None:
        """Write this cycle's output package if one is due (called from the controller's cycle;
        never blocks: a full socket buffer drops the package, a reply being written by the
        reader thread postpones it to the next cycle)."""
        recipe = self.output
        if not (self.streaming and self.started and recipe is not None) or self.closed.is_set():
            return
        every = max(1, round(self.server.board.cycle_hz / recipe.frequency))
        if cycle - self._sent_at < every or not self._send_lock.acquire(blocking=False):
            return
        try:
            if self._partial:  # finish the package the kernel took part of: framing first
                self._partial = self._partial[self.sock.send(self._partial, socket.MSG_DONTWAIT) :]
                if self._partial:
                    self.dropped += 1
                    return
            data = _package(DATA_PACKAGE, recipe.pack(outputs))
            self._sent_at = cycle
            self._partial = data[self.sock.send(data, socket.MSG_DONTWAIT) :]
        except BlockingIOError:
            self.dropped += 1
        except OSError as e:
            if not self.closed.is_set():
                log.debug("rtde send to %s failed: %s", self.addr, e)
            self.close()
        finally:
            self._send_lock.release()


class RTDEServer:
    """RTDE server on ``host:port`` fed by a :class:`StateBoard`.

    Args:
        board: the controller's shared state.
        host: address to bind (loopback only unless you mean otherwise).
        port: TCP port (UR: 30004).
        controller_version: (major, minor, bugfix, build) reported to ``v``; major > 3 makes
            ur_rtde pick 500 Hz (e-Series).
    """

    def __init__(
        self,
        board: StateBoard,
        host: str = "127.0.0.1",
        port: int = 30004,
        controller_version: tuple[int, int, int, int] = (5, 15, 0, 0),
    ) -> None:
        self.board = board
        self.host = host
        self.port = port
        self.controller_version = controller_version
        self.stalled = threading.Event()
        self._lock = threading.Lock()
        self._conns: list[_Connection] = []
        self._sock: socket.socket | None = None
        self._accepting = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        """Bind and start accepting clients (raises OSError when the port is taken)."""
        self._sock = listen(self.host, self.port)
        self._accepting.set()
        self._thread = threading.Thread(target=self._accept_loop, name="rtde-accept", daemon=True)
        self._thread.start()

    def _accept_loop(self) -> None:
        assert self._sock is not None
        while self._accepting.is_set():
            try:
                c, addr = self._sock.accept()
            except TimeoutError:
                continue
            except OSError:
                break
            with self._lock:
                full = len(self._conns) >= MAX_CLIENTS
            if full:  # clients that hung up whose reader has not yet seen it free their slot
                full = self._reap_hung_up() == 0
            if full:
                throttled(
                    logging.WARNING,
                    "rtde-refused",
                    "rtde: %d clients already, closing a new one",
                    MAX_CLIENTS,
                )
                c.close()
                continue
            c.settimeout(None)
            c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            conn = _Connection(self, c, addr)
            with self._lock:
                self._conns.append(conn)
            conn.start()

    def _reap_hung_up(self) -> int:
        """Close the connections whose client has closed its end (end of stream pending, the
        reader thread not yet scheduled to read it); returns how many."""
        gone = []
        for conn in self._snapshot():
            try:
                hung_up = conn.sock.recv(1, socket.MSG_PEEK | socket.MSG_DONTWAIT) == b""
            except BlockingIOError:
                hung_up = False  # open, nothing to read
            except OSError:
                hung_up = True  # reset or already closed
            if hung_up:
                gone.append(conn)
        for conn in gone:
            conn.close()
            self._forget(conn)
        return len(gone)

    def _forget(self, conn: _Connection) -> None:
        with self._lock:
            if conn in self._conns:
                self._conns.remove(conn)

    def _inputs_owned_by_others(self, conn: _Connection) -> set[str]:
        with self._lock:
            return set().union(*(c.owned_inputs() for c in self._conns if c is not conn))

    def connection_count(self) -> int:
        with self._lock:
            return len(self._conns)

    def drop_connections(self) -> int:
        """Close every client connection (fault injection: cable pulled); returns how many."""
        with self._lock:
            conns = list(self._conns)
        for c in conns:
            c.close()
        return len(conns)

    def stop(self, join_timeout: float = 1.0) -> None:
        """Stop accepting, close all connections and join the threads."""
        self._accepting.clear()
        if self._sock is not None:
            self._sock.close()
        conns = self._snapshot()
        self.drop_connections()
        threads: Iterable[threading.Thread | None] = [self._thread] + [c.reader for c in conns]
        for t in threads:
            if t is not None and t.is_alive():
                t.join(join_timeout)

    def send_outputs(self, cycle: int, outputs: dict[str, Any]) -> None:
        """Write the cycle's output packages to the streaming clients (the controller's cycle
        calls it after :meth:`StateBoard.publish`; nothing is sent while stalled)."""
        if self.stalled.is_set():
            return
        for c in self._snapshot():
            c.push(cycle, outputs)

    def _snapshot(self) -> list[_Connection]:
        with self._lock:
            return list(self._conns)
