"""The Dynamixel X-series driver, on the real dynamixel-sdk (Protocol 2.0).

Layers:

- :class:`NoSpinPortHandler`: the SDK's ``PortHandler`` whose ``readPort`` blocks in ``select``
  until bytes arrive or the SDK's packet deadline passes (the stock port polls a non-blocking
  serial port and burns a core), on a monotonic clock.
- :class:`DynamixelLink`: one port at one baud rate; ping, broadcast ping, READ/WRITE of
  control-table items (from :mod:`armctl.hardware.control_table`, never hard-coded addresses),
  REBOOT, with bounded retries and messages naming the servo, joint, port and baud.
- :class:`DynamixelBus`: the :class:`~armctl.hardware.bus.ArmBus` of one arm: the start-up
  sequence, GroupSyncWrite of the goals, GroupSyncRead (or Fast Sync Read) of one contiguous
  state block (whole, or split: ``begin_read`` sends, ``read_state`` collects), two's-complement
  decoding, hardware-error decoding, and missing-servo detection.
- :class:`PacketHandler`: the SDK's Protocol 2.0 handler with a table-once CRC and stuffing that
  skips packets without FF FF FD (same bytes, a fraction of the Python time).

The port may be a device path (``/dev/ttyUSB0``, a ``/dev/pts/N`` of the emulator) or any object
with the SDK ``PortHandler`` methods (e.g. ``sim.port.SimPort``).
"""

from __future__ import annotations

import functools
import math
import os
import select
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import replace
from typing import Any, Literal, TypeVar, cast

import dynamixel_sdk as sdk
import numpy as np
from dynamixel_sdk.protocol2_packet_handler import Protocol2PacketHandler
from numpy.typing import ArrayLike, NDArray

from armctl.errors import ArmctlError, BusError, ConfigError, ServoFault, WatchdogTripped
from armctl.hardware.bus import (
    ArmBus,
    ArmState,
    JointLimitError,
    ServoInfo,
    check_finite,
)
from armctl.hardware.control_table import (
    ControlItem,
    ControlTable,
    known_models,
    load_control_table,
    model_name_for_number,
)
from armctl.hardware.mapping import (
    MODE_NAMES,
    POSITION_MODES,
    ServoMap,
    check_reach,
    limits_ok,
    mode_number,
    q_to_ticks,
    servo_maps,
)
from armctl.model import ArmModel

# ----------------------------------------------------------------------------- protocol facts

#: Hardware Error Status(70) / Shutdown(63) bits (X series).
HARDWARE_ERROR_BITS: dict[int, str] = {
    0: "input voltage",
    2: "overheating",
    3: "motor encoder",
    4: "electrical shock",
    5: "overload",
}
#: Status-packet error numbers (bits 0-6 of the error byte).
STATUS_ERRORS: dict[int, str] = {
    1: "result fail",
    2: "instruction error",
    3: "CRC error",
    4: "data range error",
    5: "data length error",
    6: "data limit error",
    7: "access error",
}
ERRBIT_ALERT = 0x80
#: Baud_Rate(8) index per bit rate (X series); 4.5 Mbps is refused by the Python SDK's port.
BAUD_INDEX: dict[int, int] = {9600: 0, 57600: 1, 115200: 2, 1_000_000: 3, 2_000_000: 4,
                              3_000_000: 5, 4_000_000: 6, 4_500_000: 7}
#: Bit rates the SDK's PortHandler accepts that an X-series servo can use (for --all-bauds).
SCAN_BAUDS: tuple[int, ...] = (57600, 1_000_000, 115200, 2_000_000, 3_000_000, 4_000_000, 9600)
#: Fast Sync Read needs this firmware or later (XL330: 46; rustypot PR #122, e-Manual).
FAST_SYNC_MIN_FIRMWARE_DEFAULT = 45
FAST_SYNC_MIN_FIRMWARE: dict[str, int] = {"XL330-M077": 46, "XL330-M288": 46}
#: Items of the state block, in address order (Moving .. Present_Temperature, 25 bytes).
FULL_BLOCK = ("Moving", "Present_Temperature")
POSITION_BLOCK = ("Present_Position", "Present_Position")
#: Time a servo takes to answer again after REBOOT (s), polled up to this long.
REBOOT_WAIT_S = 2.0


def decode_hardware_error(bits: int) -> tuple[str, ...]:
    """Names of the set bits of Hardware Error Status(70), e.g. ``("overload",)``."""
    names = [name for bit, name in HARDWARE_ERROR_BITS.items() if bits & (1 << bit)]
    unknown = bits & ~sum(1 << b for b in HARDWARE_ERROR_BITS) & 0xFF
    if unknown:
        names.append(f"unknown bits 0x{unknown:02x}")
    return tuple(names)


def decode_status_error(error: int) -> str:
    """A status error byte as text: ``"access error"``, ``"hardware alert"``, ..."""
    parts = []
    num = error & 0x7F
    if num:
        parts.append(STATUS_ERRORS.get(num, f"error {num}"))
    if error & ERRBIT_ALERT:
        parts.append("hardware alert")
    return ", ".join(parts) or "no error"


def comm_text(result: int | str) -> str:
    """SDK communication result code as text."""
    if isinstance(result, str):
        return result
    names = {sdk.COMM_PORT_BUSY: "port busy", sdk.COMM_TX_FAIL: "transmit failed",
             sdk.COMM_RX_FAIL: "receive failed", sdk.COMM_TX_ERROR: "bad instruction packet",
             sdk.COMM_RX_TIMEOUT: "no status packet (timeout)",
             sdk.COMM_RX_CORRUPT: "corrupt status packet (CRC or framing)",
             sdk.COMM_NOT_AVAILABLE: "not available"}
    return names.get(result, f"result {result}")


def signed(value: int, size: int) -> int:
    """Two's-complement decoding of an unsigned SDK value of ``size`` bytes."""
    bits = 8 * size
    value &= (1 << bits) - 1
    return value - (1 << bits) if value >= 1 << (bits - 1) else value


_Method = TypeVar("_Method", bound=Callable[..., Any])


def _exclusive(method: _Method) -> _Method:
    """Run the method holding the port's lock (``port_lock()``): one transaction at a time."""
    @functools.wraps(method)
    def run(self: Any, *args: Any, **kwargs: Any) -> Any:
        with self.port_lock():
            return method(self, *args, **kwargs)
    return cast(_Method, run)


# ----------------------------------------------------------------------------- ports


class NoSpinPortHandler(sdk.PortHandler):  # type: ignore[misc]
    """``dynamixel_sdk.PortHandler`` that waits in ``select`` instead of spinning.

    ``readPort`` returns at once when bytes are waiting; otherwise it blocks on the serial file
    descriptor until bytes arrive or the deadline of the request under way (``setPacketTimeout``)
    passes. Time comes from ``time.monotonic`` (the stock port uses the wall clock). Reads and
    writes go straight to the descriptor that pyserial opened (non-blocking): pyserial's own
    ``read``/``write`` cost several microseconds of Python per call, twenty calls per cycle.
    """

    def __init__(self, port_name: str) -> None:
        super().__init__(port_name)
        self._rx = bytearray()  # bytes read from the descriptor, not yet handed to the SDK

    def getCurrentTime(self) -> float:  # noqa: N802 (SDK name)
        """Monotonic time in ms."""
        return time.monotonic() * 1000.0

    def clearPort(self) -> None:  # noqa: N802
        """Drop everything received so far (the SDK does this before each request)."""
        self._rx.clear()
        super().clearPort()

    def closePort(self) -> None:  # noqa: N802
        self._rx.clear()
        super().closePort()

    def getBytesAvailable(self) -> int:  # noqa: N802
        return len(self._rx) + int(super().getBytesAvailable())

    def _fd(self) -> int | None:
        fd = getattr(self.ser, "fd", None)
        return fd if isinstance(fd, int) and fd >= 0 else None

    def _read_now(self, fd: int | None, length: int) -> bytes:
        """Up to ``length`` bytes at once: first the ones kept from an earlier read; from the
        descriptor everything waiting is taken in one call (the SDK asks for a status packet in
        two pieces), the rest kept for the next call."""
        rx = self._rx
        if not rx:
            if fd is None:
                return bytes(self.ser.read(length))
            try:
                rx += os.read(fd, 4096)
            except BlockingIOError:
                return b""
        out = bytes(rx[:length])
        del rx[:length]
        return out

    def readPort(self, length: int) -> bytes:  # noqa: N802
        """Up to ``length`` bytes; waits (no spin) until some arrive or the deadline."""
        if length <= 0:
            return b""
        fd = self._fd()
        data = self._read_now(fd, length)
        if data:
            return data
        remaining_ms = self.packet_timeout - (self.getCurrentTime() - self.packet_start_time)
        if remaining_ms > 0:
            try:
                select.select([self.ser.fileno() if fd is None else fd], [], [],
                              remaining_ms / 1000.0)
            except (OSError, ValueError):
                return data
            data = self._read_now(fd, length)
        return data

    def writePort(self, packet: Sequence[int]) -> int:  # noqa: N802
        """Write the whole packet (waiting in ``select`` while the driver's buffer is full);
        returns the number of bytes written, short only after 0.1 s without progress."""
        fd = self._fd()
        if fd is None:
            return int(self.ser.write(bytes(packet)))
        data = bytes(packet)
        done = 0
        while done < len(data):
            try:
                done += os.write(fd, data[done:])
            except BlockingIOError:
                if not select.select([], [fd], [], 0.1)[1]:
                    break
        return done


def make_port(port: str | Any, *, no_spin: bool = True) -> Any:
    """A PortHandler for a device path (no-spin by default), or ``port`` itself if it is one."""
    if isinstance(port, str):
        return NoSpinPortHandler(port) if no_spin else sdk.PortHandler(port)
    return port


# the SDK's own table, read back through its CRC of each single byte from state 0
_CRC_TABLE = tuple(Protocol2PacketHandler().updateCRC(0, [i], 1) for i in range(256))


class PacketHandler(Protocol2PacketHandler):  # type: ignore[misc]
    """The SDK's Protocol 2.0 packet handler with its per-byte helpers made cheap, same results:
    the CRC-16 from a table built once (the SDK rebuilds its 256-entry table on every call), and
    byte stuffing that returns the packet untouched when it holds no FF FF FD (nearly always)."""

    def updateCRC(self, crc_accum: int, data_blk_ptr: Sequence[int],  # noqa: N802
                  data_blk_size: int) -> int:
        table = _CRC_TABLE
        for b in data_blk_ptr[:data_blk_size]:
            crc_accum = ((crc_accum << 8) ^ table[((crc_accum >> 8) ^ b) & 0xFF]) & 0xFFFF
        return crc_accum

    def addStuffing(self, packet: list[int]) -> list[int]:  # noqa: N802
        n = packet[5] | packet[6] << 8  # LEN: instruction .. CRC
        if b"\xff\xff\xfd" not in bytes(packet[5:5 + n]):
            return packet
        return super().addStuffing(packet)  # type: ignore[no-any-return]

    def removeStuffing(self, packet: list[int]) -> list[int]:  # noqa: N802
        n = packet[5] | packet[6] << 8
        if b"\xff\xff\xfd\xfd" not in bytes(packet[5:7 + n]):
            return packet
        return super().removeStuffing(packet)  # type: ignore[no-any-return]


class _SyncRead(sdk.GroupSyncRead):  # type: ignore[misc]
    """GroupSyncRead that keeps each servo's status error byte and the first silent ID.

    ``errors[id]`` is the error byte of the last reply; ``failed_id`` the first servo whose reply
    was missing or corrupt (replies after it are lost too: the SDK reads them in list order).
    """

    def __init__(self, port: Any, ph: Any, start: int, length: int) -> None:
        super().__init__(port, ph, start, length)
        self.errors: dict[int, int] = {}
        self.failed_id: int | None = None

    def rxPacket(self) -> int:  # noqa: N802
        self.last_result = False
        self.failed_id = None
        if not self.data_dict:
            return int(sdk.COMM_NOT_AVAILABLE)
        result = sdk.COMM_RX_FAIL
        for dxl_id in self.data_dict:
            data, result, error = self.ph.readRx(self.port, dxl_id, self.data_length)
            if result == sdk.COMM_SUCCESS and len(data) != self.data_length:
                result = sdk.COMM_RX_CORRUPT  # a short status (DynamixelSDK PR #665)
            if result != sdk.COMM_SUCCESS:
                self.failed_id = dxl_id
                return int(result)
            self.data_dict[dxl_id] = data
            self.errors[dxl_id] = error
        self.last_result = True
        return int(result)

    def fastSyncReadRxPacket(self) -> int:  # noqa: N802
        self.last_result = False
        self.failed_id = None
        if not self.data_dict:
            return int(sdk.COMM_NOT_AVAILABLE)
        n = len(self.data_dict)
        seg = self.data_length + 4  # ERR ID DATA CRC
        raw, result, _ = self.ph.fastSyncReadRx(self.port, sdk.BROADCAST_ID, seg * n)
        if result != sdk.COMM_SUCCESS:
            return int(result)
        raw = bytearray(raw)
        if len(raw) < seg * n - 2:  # the last segment's CRC is the packet CRC
            # a silent device makes the reply short; the stock SDK raises IndexError here
            ids = list(self.data_dict)
            self.failed_id = ids[min(len(raw) // seg, n - 1)]
            return int(sdk.COMM_RX_CORRUPT)
        seen = set()
        for k in range(n):
            off = k * seg
            dxl_id = raw[off + 1]
            if dxl_id not in self.data_dict or dxl_id in seen:
                return int(sdk.COMM_RX_CORRUPT)
            seen.add(dxl_id)
            self.errors[dxl_id] = raw[off]
            self.data_dict[dxl_id] = raw[off + 2:off + 2 + self.data_length]
        self.last_result = True
        return int(sdk.COMM_SUCCESS)


# ----------------------------------------------------------------------------- link


class DynamixelLink:
    """One serial port at one baud rate, Protocol 2.0, with bounded retries.

    ``port`` is a device path or a PortHandler-like object; ``retries`` the number of attempts for
    each request that fails on the wire (timeout, corrupt reply, CRC error reported by the servo).
    """

    def __init__(self, port: str | Any, baud: int = 1_000_000, *, retries: int = 3,
                 no_spin: bool = True) -> None:
        self.port = make_port(port, no_spin=no_spin)
        self.port_name = port if isinstance(port, str) else str(self.port.getPortName())
        self.baud = int(baud)
        self.retries = max(1, int(retries))
        self.ph = PacketHandler()
        self._open = False
        self.pending: Callable[[], None] | None = None
        """Collects a request still on the wire (a begun state read); every other request runs
        it first, so no two transactions overlap on the half-duplex line."""
        self.lock = threading.RLock()
        """Held for every transaction, and from a begun read until it is collected, so that
        threads sharing the port take turns instead of mixing up each other's replies."""

    # ------------------------------------------------------------------ port
    @property
    def is_open(self) -> bool:
        """True while the port is open."""
        return self._open

    def where(self) -> str:
        """``"on /dev/ttyUSB0 at 1000000 bps"``."""
        return f"on {self.port_name} at {self.baud} bps"

    def open(self) -> None:
        """Open the port at ``baud``; BusError when the device or the rate is refused."""
        try:
            ok = self.port.setBaudRate(self.baud)
        except (OSError, ValueError) as exc:  # serial.SerialException is an OSError
            raise BusError(f"cannot open serial port {self.port_name}: {exc}") from exc
        if not ok:
            raise BusError(f"cannot open {self.port_name} at {self.baud} bps: dynamixel-sdk's "
                           "PortHandler accepts only 9600 .. 4000000 bps from its list (4.5 Mbps "
                           "is refused); choose another baud rate")
        self._open = True

    def close(self) -> None:
        """Close the port (idempotent)."""
        self.pending = None
        if self._open or getattr(self.port, "is_open", False):
            try:
                self.port.closePort()
            except (OSError, AttributeError):
                pass
        self._open = False

    def set_baud(self, baud: int) -> None:
        """Re-open the port at another rate."""
        self.baud = int(baud)
        self.open()

    def now(self) -> float:
        """The port's clock in s (bus time for the emulator's in-process port)."""
        return float(self.port.getCurrentTime()) / 1000.0

    def _require_open(self) -> None:
        if not self._open:
            raise BusError(f"the port {self.port_name} is not open")
        self.settle()

    def port_lock(self) -> threading.RLock:
        """The lock every transaction on this port holds."""
        return self.lock

    def settle(self) -> None:
        """Finish the request still on the wire, if any (its replies are collected, or dropped)."""
        finish, self.pending = self.pending, None
        if finish is not None:
            finish()

    # ------------------------------------------------------------------ requests
    @_exclusive
    def ping(self, servo_id: int, *, tries: int | None = None) -> tuple[int, int] | None:
        """(model number, status error byte), or None when no reply after ``tries`` attempts."""
        self._require_open()
        for _ in range(tries or self.retries):
            model_number, result, error = self.ph.ping(self.port, servo_id)
            if result == sdk.COMM_SUCCESS:
                return int(model_number), int(error)
        return None

    @_exclusive
    def broadcast_ping(self) -> dict[int, tuple[int, int]]:
        """{id: (model number, firmware)} of every servo answering at this baud rate."""
        self._require_open()
        found, result = self.ph.broadcastPing(self.port)
        if result not in (sdk.COMM_SUCCESS, sdk.COMM_RX_TIMEOUT) and not found:
            raise BusError(f"broadcast ping failed {self.where()}: {comm_text(result)}")
        return {int(k): (int(v[0]), int(v[1])) for k, v in found.items()}

    def read(self, servo_id: int, item: ControlItem, *, what: str | None = None) -> int:
        """Read one item (raw value, sign-decoded); BusError after ``retries`` failures."""
        data, _ = self.read_block(servo_id, item.address, item.size, what=what or
                                  f"{item.name} of servo ID {servo_id}")
        return item.decode(bytes(data))

    @_exclusive
    def read_block(self, servo_id: int, address: int, length: int, *,
                   what: str) -> tuple[bytes, int]:
        """Read ``length`` bytes at ``address``: (data, status error byte)."""
        self._require_open()
        last = ""
        for _ in range(self.retries):
            data, result, error = self.ph.readTxRx(self.port, servo_id, address, length)
            if result == sdk.COMM_SUCCESS and len(data) == length:
                num = error & 0x7F
                if num == 3:  # the servo saw a corrupted instruction: retry
                    last = "the servo reported a CRC error"
                    continue
                if num:
                    raise BusError(f"reading {what} {self.where()}: the servo answered "
                                   f"{decode_status_error(error)}")
                return bytes(data), int(error)
            last = comm_text(result) if result != sdk.COMM_SUCCESS else "short reply"
        raise BusError(f"reading {what} {self.where()} failed {self.retries} times ({last}); "
                       "check power, cabling, the ID and the baud rate")

    @_exclusive
    def write(self, servo_id: int, item: ControlItem, value: int, *, what: str | None = None,
              alert_is_fault: bool = False) -> int:
        """Write one item (raw value); returns the status error byte.

        BusError on a communication failure after ``retries`` attempts or on a status error
        (access error on an EEPROM item names the torque); ServoFault when ``alert_is_fault`` and
        the servo carries the hardware-alert bit.
        """
        self._require_open()
        what = what or f"servo ID {servo_id}"
        if not item.writable:
            raise BusError(f"{item.name} of {what} is read-only")
        data = list(item.encode(int(value)))
        last = ""
        for _ in range(self.retries):
            result, error = self.ph.writeTxRx(self.port, servo_id, item.address, item.size, data)
            if result != sdk.COMM_SUCCESS:
                last = comm_text(result)
                continue
            num = error & 0x7F
            if num == 3:
                last = "the servo reported a CRC error"
                continue
            if num:
                hint = ""
                if num == 7 and item.eeprom:
                    hint = " (an EEPROM item: writable only with torque off)"
                elif num in (4, 6):
                    hint = f" (accepted range {item.min}..{item.max}"
                    hint += f", also within +-{item.limit_item})" if item.limit_item else ")"
                raise BusError(f"writing {item.name}={value} to {what} {self.where()}: the servo "
                               f"answered {decode_status_error(error)}{hint}")
            if alert_is_fault and error & ERRBIT_ALERT:
                raise ServoFault(f"{what} {self.where()} has a hardware error; "
                                 f"{item.name}={value} had no effect")
            return int(error)
        raise BusError(f"writing {item.name}={value} to {what} {self.where()} failed "
                       f"{self.retries} times ({last}); check power, cabling, ID and baud rate")

    @_exclusive
    def reboot(self, servo_id: int, *, what: str | None = None) -> None:
        """Send REBOOT (retried on communication failure); does not wait for the restart."""
        self._require_open()
        last = ""
        for _ in range(self.retries):
            result, error = self.ph.reboot(self.port, servo_id)
            if result == sdk.COMM_SUCCESS:
                return
            last = comm_text(result)
        raise BusError(f"reboot of {what or f'servo ID {servo_id}'} {self.where()} failed "
                       f"{self.retries} times ({last})")

    def table_of(self, servo_id: int) -> ControlTable:
        """The control table of the servo with this ID, from its model number (ping)."""
        got = self.ping(servo_id)
        if got is None:
            raise BusError(f"no reply from servo ID {servo_id} {self.where()}; check power, "
                           "cabling, the ID and the baud rate (armctl scan --all-bauds)")
        return load_control_table(model_name_for_number(got[0]))


def scan_port(port: str | Any, bauds: Iterable[int], *, no_spin: bool = True) -> list[ServoInfo]:
    """Broadcast ping at each baud rate in turn; every servo found, with its baud."""
    out: list[ServoInfo] = []
    link: DynamixelLink | None = None
    try:
        for baud in bauds:
            if link is None:
                link = DynamixelLink(port, baud, no_spin=no_spin)
                link.open()
            else:
                link.set_baud(baud)
            for sid, (number, fw) in sorted(link.broadcast_ping().items()):
                try:
                    name = model_name_for_number(number)
                except ConfigError:
                    name = f"unknown model {number}"
                out.append(ServoInfo(sid, number, name, fw, baud))
    finally:
        if link is not None:
            link.close()
    return out


# ----------------------------------------------------------------------------- the arm bus


class DynamixelBus(ArmBus):
    """The bus of one arm on Dynamixel X-series servos, through the real dynamixel-sdk.

    Parameters: ``port`` (device path or PortHandler-like object), ``baud`` (bit/s; default the
    model's bus section, else 1 Mbps); ``modes`` per-joint operating mode override;
    ``include_gripper``; ``retries`` per request; ``fast_read`` (None = when every servo's
    firmware supports it); ``state_block`` ``"full"`` (Moving .. Present_Temperature, 25 bytes) or
    ``"position"`` (Present_Position only, 4 bytes); ``watchdog_s`` Bus Watchdog (s, 20 ms steps;
    None = off); ``configure`` run the EEPROM/RAM set-up (False: only ping and check models, e.g.
    for calibration); ``reboot_on_error`` reboot servos found in a hardware-error state at
    start-up instead of raising; ``profile_from_limits`` set Profile Velocity from the joints'
    velocity limits; ``sleep`` the wait function (bus clock); ``no_spin`` the port class for a
    device path.
    """

    def __init__(self, model: ArmModel, port: str | Any, baud: int | None = None, *,
                 modes: dict[str, str | int] | None = None, include_gripper: bool = True,
                 retries: int = 3, fast_read: bool | None = None,
                 state_block: Literal["full", "position"] = "full",
                 watchdog_s: float | None = 0.5, configure: bool = True,
                 reboot_on_error: bool = False, profile_from_limits: bool = True,
                 sleep: Callable[[float], None] | None = None, no_spin: bool = True) -> None:
        self.model = model
        if baud is None:
            baud = model.bus.baud if model.bus is not None else 1_000_000
        self.link = DynamixelLink(port, baud, retries=retries, no_spin=no_spin)
        maps, grip = servo_maps(model, modes=modes, include_gripper=include_gripper)
        self.maps: list[ServoMap] = maps
        self.gripper_map: ServoMap | None = grip
        self.retries = max(1, int(retries))
        self.fast_read_requested = fast_read
        self.fast_read = False
        self.state_block = state_block
        if watchdog_s is not None and not 0.02 <= watchdog_s <= 127 * 0.02:
            raise ConfigError(f"watchdog_s must be within 0.02 .. 2.54 s (20 ms steps), "
                              f"not {watchdog_s}")
        self.watchdog_s = watchdog_s
        self.configure = configure
        self.reboot_on_error = reboot_on_error
        self.profile_from_limits = profile_from_limits
        self._sleep = sleep or time.sleep
        self.firmware: dict[int, int] = {}
        self.sim: Any = None
        """The emulator's SimBus when this driver runs on the in-process simulation."""
        self._profile: dict[int, tuple[int | None, int | None]] = {}
        self._goal_ticks: dict[int, int] = {}
        self._last_traffic = 0.0
        self._block_items: dict[tuple[int, int, int], list[tuple[Any, int]]] = {}
        self._reader: _SyncRead | None = None
        self._writer: Any = None
        self._block: list[tuple[str, ControlItem]] = []
        self._block_start = 0
        self._block_len = 0
        self._begun: tuple[int, float] | None = None  # a begun state read: (send result, time)

    # ------------------------------------------------------------------ naming
    @property
    def servos(self) -> list[ServoMap]:
        """Every servo on the bus: the joints in order, then the gripper."""
        return [*self.maps, *([self.gripper_map] if self.gripper_map else [])]

    def _who(self, m: ServoMap) -> str:
        what = "gripper" if m.index < 0 else f"joint {m.name!r}"
        return f"servo ID {m.servo_id} ({what})"

    def _resolve(self, joint: str | int) -> ServoMap:
        for m in self.servos:
            if joint == m.name or (isinstance(joint, int) and joint == m.servo_id):
                return m
        valid = ", ".join(f"{m.name} (ID {m.servo_id})" for m in self.servos)
        raise ConfigError(f"no joint or servo {joint!r} on this bus; valid: {valid}")

    def _targets(self, joints: Sequence[str] | None) -> list[ServoMap]:
        return self.servos if joints is None else [self._resolve(j) for j in joints]

    @property
    def is_open(self) -> bool:
        return self.link.is_open

    @property
    def port_name(self) -> str:
        """The port's name (device path or the emulator's name)."""
        return self.link.port_name

    @property
    def baud(self) -> int:
        """The bus bit rate, bit/s."""
        return self.link.baud

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            self._sleep(seconds)

    # ------------------------------------------------------------------ start-up
    def open(self) -> None:
        self.link.open()
        try:
            self._startup()
        except BaseException:
            self.link.close()
            raise

    def _startup(self) -> None:
        link = self.link
        missing, wrong, alerts = [], [], []
        for m in self.servos:
            got = link.ping(m.servo_id)
            if got is None:
                missing.append(m)
                continue
            number, error = got
            if number != m.table.model_number:
                try:
                    found = model_name_for_number(number)
                except ConfigError:
                    found = "an unknown model"
                wrong.append(f"{self._who(m)}: expected {m.model} (model number "
                             f"{m.table.model_number}), found {found} (model number {number})")
            if error & ERRBIT_ALERT:
                alerts.append(m)
        if missing:
            ids = "; ".join(self._who(m) for m in missing)
            raise BusError(f"no valid reply from {ids} {link.where()} after {self.retries} tries "
                           "each; "
                           "check power, cabling, the ID and the baud rate "
                           f"(armctl scan --port {link.port_name} --all-bauds)")
        if wrong:
            raise BusError("servo model mismatch: " + "; ".join(wrong)
                           + " (fix the config's servo model or the servo ID)")
        for m in self.servos:
            self.firmware[m.servo_id] = link.read(m.servo_id, m.table.item("Firmware_Version"),
                                                  what=f"firmware of {self._who(m)}")
        faults = []
        for m in self.servos:
            bits = link.read(m.servo_id, m.table.item("Hardware_Error_Status"),
                             what=f"Hardware Error Status of {self._who(m)}")
            if bits:
                faults.append((m, bits))
        if faults:
            if not self.reboot_on_error:
                text = "; ".join(f"{self._who(m)}: {', '.join(decode_hardware_error(b))}"
                                 for m, b in faults)
                raise ServoFault(f"hardware error at start-up {link.where()}: {text}. Remove "
                                 "the cause, then reboot the servo (armctl servo --port "
                                 f"{link.port_name} ID reboot, or reboot_on_error=True)")
            for m, _ in faults:
                self._reboot_and_wait(m)
        if self.configure:
            for m in self.servos:
                self._configure_eeprom(m)
            for m in self.servos:
                self._configure_ram(m)
        self._build_groups()
        self._choose_read_mode()
        self._last_traffic = link.now()

    def _configure_eeprom(self, m: ServoMap) -> None:
        """Return Delay Time 0, Drive Mode (host-side direction, velocity-based profile),
        Operating Mode, Min/Max Position Limit: written only when they differ."""
        t = m.table
        first, last = t.item("Return_Delay_Time"), t.item("Min_Position_Limit")
        raw, _ = self.link.read_block(m.servo_id, first.address, last.end - first.address,
                                      what=f"EEPROM settings of {self._who(m)}")

        def current(name: str) -> int:
            it = t.item(name)
            return it.decode(raw[it.address - first.address:it.end - first.address])

        wanted: list[tuple[str, int]] = [("Return_Delay_Time", 0),
                                         ("Drive_Mode", current("Drive_Mode") & ~0x05),
                                         ("Operating_Mode", m.mode)]
        if m.mode == 3:
            lo, hi = m.tick_limits()
            wanted += [("Max_Position_Limit", hi), ("Min_Position_Limit", lo)]
        todo = [(n, v) for n, v in wanted if current(n) != v]
        if not todo:
            return
        torque = t.item("Torque_Enable")
        if self.link.read(m.servo_id, torque, what=f"Torque Enable of {self._who(m)}"):
            self.link.write(m.servo_id, torque, 0, what=self._who(m))
        for name, value in todo:
            self.link.write(m.servo_id, t.item(name), value, what=self._who(m))

    def _configure_ram(self, m: ServoMap) -> None:
        """Status Return Level 2, Bus Watchdog, profile, gripper current: RAM, after any boot."""
        t = m.table
        srl = t.item("Status_Return_Level")
        # a WRITE is answered only at level 2: after a timeout the level was lower, and the
        # write itself (executed all the same) set it to 2, which a READ confirms
        try:
            self.link.write(m.servo_id, srl, 2, what=self._who(m))
        except BusError:
            if self.link.read(m.servo_id, srl, what=self._who(m)) != 2:
                raise
        wd = t.item("Bus_Watchdog")
        self.link.write(m.servo_id, wd, 0, what=self._who(m))  # also clears a tripped watchdog
        pv = pa = None
        if m.servo_id in self._profile:
            pv, pa = self._profile[m.servo_id]
        elif self.profile_from_limits and m.index >= 0:
            vl = self.model.joints[m.index].velocity_limit
            if vl:
                pv = self._checked_raw(m, "Profile_Velocity", abs(m.velocity_to_raw(vl)))
        if pv is not None:
            self.link.write(m.servo_id, t.item("Profile_Velocity"), pv, what=self._who(m))
        if pa is not None:
            self.link.write(m.servo_id, t.item("Profile_Acceleration"), pa, what=self._who(m))
        self._profile[m.servo_id] = (pv, pa)
        if m.index < 0 and m.mode == 5 and self.model.gripper is not None \
                and self.model.gripper.current_limit is not None:
            raw = min(m.current_to_raw(self.model.gripper.current_limit),
                      t.item("Goal_Current").max)
            self.link.write(m.servo_id, t.item("Goal_Current"), raw, what=self._who(m))
        if self.watchdog_s is not None:
            self.link.write(m.servo_id, wd, max(1, round(self.watchdog_s / 0.02)),
                            what=self._who(m))

    def _build_groups(self) -> None:
        """The GroupSyncWrite of Goal Position and the GroupSyncRead of the state block."""
        names = FULL_BLOCK if self.state_block == "full" else POSITION_BLOCK
        layout: list[tuple[str, int, int]] | None = None
        for m in self.servos:
            t = m.table
            start, end = t.item(names[0]).address, t.item(names[1]).end
            items = sorted((it for it in t.items.values()
                            if it.address >= start and it.end <= end), key=lambda i: i.address)
            this = [(it.name, it.address, it.size) for it in items]
            if layout is None:
                layout = this
                self._block_start, self._block_len = start, end - start
            elif [(a, s) for _, a, s in this] != [(a, s) for _, a, s in layout]:
                raise ConfigError(f"the state block {names[0]}..{names[1]} differs between "
                                  f"{self.servos[0].model} and {m.model}; one sync read cannot "
                                  "cover both")
        self._reader = _SyncRead(self.link.port, self.link.ph, self._block_start,
                                 self._block_len)
        goal = self.servos[0].table.item("Goal_Position")
        self._writer = sdk.GroupSyncWrite(self.link.port, self.link.ph, goal.address, goal.size)
        for m in self.servos:
            self._reader.addParam(m.servo_id)
            self._writer.addParam(m.servo_id, [0] * goal.size)

    def _choose_read_mode(self) -> None:
        supported = all(self.firmware.get(m.servo_id, 0) >= FAST_SYNC_MIN_FIRMWARE.get(
            m.model, FAST_SYNC_MIN_FIRMWARE_DEFAULT) for m in self.servos)
        if self.fast_read_requested is False or not supported:
            self.fast_read = False
            return
        self.fast_read = True
        if self._transact_read() != sdk.COMM_SUCCESS:
            # the firmware should support it but the reply did not parse: fall back
            self.fast_read = False

    # ------------------------------------------------------------------ discovery
    def ping(self, servo_id: int) -> ServoInfo:
        got = self.link.ping(servo_id)
        if got is None:
            raise BusError(f"no reply from servo ID {servo_id} {self.link.where()}")
        number = got[0]
        try:
            name = model_name_for_number(number)
        except ConfigError:
            name = f"unknown model {number}"
        fw = None
        if name in known_models():
            fw = self.link.read(servo_id, load_control_table(name).item("Firmware_Version"))
        joint = next((m.name for m in self.servos if m.servo_id == servo_id), None)
        return ServoInfo(servo_id, number, name, fw, self.link.baud, joint)

    def scan(self) -> list[ServoInfo]:
        out = []
        for sid, (number, fw) in sorted(self.link.broadcast_ping().items()):
            try:
                name = model_name_for_number(number)
            except ConfigError:
                name = f"unknown model {number}"
            joint = next((m.name for m in self.servos if m.servo_id == sid), None)
            out.append(ServoInfo(sid, number, name, fw, self.link.baud, joint))
        self._last_traffic = self.link.now()
        return out

    # ------------------------------------------------------------------ the cycle
    def _send_read(self) -> int:
        assert self._reader is not None
        if self.fast_read:
            return int(self._reader.fastSyncReadTxPacket())
        return int(self._reader.txPacket())

    def _receive_read(self) -> int | str:
        assert self._reader is not None
        try:
            if self.fast_read:
                return int(self._reader.fastSyncReadRxPacket())
            return int(self._reader.rxPacket())
        except IndexError:
            # the stock SDK's fast read crashes on a short reply (a silent servo)
            self.link.port.is_using = False
            return "short fast-sync-read reply (IndexError in the SDK)"

    def _transact_read(self) -> int | str:
        result = self._send_read()
        return self._receive_read() if result == sdk.COMM_SUCCESS else result

    @_exclusive
    def begin_read(self) -> None:
        """Send the state request and return at once: the replies travel on the wire while the
        caller computes, and the next :meth:`read_state` collects them. Any other request in
        between collects (and drops) them first."""
        if self._reader is None or not self.is_open:
            raise BusError("the bus is not open")
        if self._begun is not None:
            return
        self._check_watchdog()
        self.link.lock.acquire()  # released when the replies are collected or dropped
        try:
            self._begun = (self._send_read(), self.link.now())
        except BaseException:
            self.link.lock.release()
            raise
        self.link.pending = self._drop_begun

    def _take_begun(self) -> tuple[int, float] | None:
        """Take the begun read (if any) off the books, releasing its hold on the port."""
        begun, self._begun = self._begun, None
        if begun is not None:
            self.link.pending = None
            self.link.lock.release()
        return begun

    @_exclusive
    def _drop_begun(self) -> None:
        begun = self._take_begun()
        if begun is not None and begun[0] == sdk.COMM_SUCCESS:
            self._receive_read()
            self._last_traffic = begun[1]

    @_exclusive
    def read_state(self) -> ArmState:
        if self._reader is None or not self.is_open:
            raise BusError("the bus is not open")
        begun = self._take_begun()
        if begun is None:
            # a silence longer than the Bus Watchdog may have tripped it: servos then refuse
            # goals without a word, so check before this read refreshes the traffic time
            self._check_watchdog()
        result: int | str = sdk.COMM_RX_FAIL
        sent = self.link.now() if begun is None else begun[1]
        for attempt in range(self.retries):
            if attempt == 0 and begun is not None:
                result = self._receive_read() if begun[0] == sdk.COMM_SUCCESS else begun[0]
            else:
                sent = self.link.now()
                result = self._transact_read()
            if result == sdk.COMM_SUCCESS and not any(
                    e & 0x7F for e in self._reader.errors.values()):
                break
        else:
            if self.fast_read and self.fast_read_requested is None and not self._probe_missing():
                self.fast_read = False  # every servo answers alone: drop the fast read
                return self.read_state()  # the lock is re-entrant
            self._raise_read_failure(result)
        # the servos heard the request when it was sent: that is the state's time, and the
        # moment the Bus Watchdog counts from
        self._last_traffic = sent
        return self._decode_state(sent)

    def _probe_missing(self) -> list[ServoMap]:
        """Ping each servo (the one the sync read stopped at first); those that stay silent."""
        assert self._reader is not None
        first = self._reader.failed_id
        order = sorted(self.servos, key=lambda m: m.servo_id != first)
        return [m for m in order if self.link.ping(m.servo_id, tries=2) is None]

    def _raise_read_failure(self, result: int | str) -> None:
        assert self._reader is not None
        kind = "fast sync read" if self.fast_read else "sync read"
        status = [(m, self._reader.errors.get(m.servo_id, 0)) for m in self.servos]
        bad_status = [(m, e) for m, e in status if e & 0x7F]
        if result == sdk.COMM_SUCCESS and bad_status:
            text = "; ".join(f"{self._who(m)}: {decode_status_error(e)}" for m, e in bad_status)
            raise BusError(f"{kind} of the state {self.link.where()} refused: {text}")
        missing = self._probe_missing()
        if missing:
            text = "; ".join(self._who(m) for m in missing)
            raise BusError(f"{kind} of the state failed {self.retries} times "
                           f"({comm_text(result)}) {self.link.where()}: no valid reply from {text} "
                           "(dropped off the bus? check its cable, power and ID)")
        raise BusError(f"{kind} of the state failed {self.retries} times ({comm_text(result)}) "
                       f"{self.link.where()}, although every servo answers a ping: check the "
                       "cabling, termination, the USB latency timer and Return Delay Time")

    def _items_in_block(self, m: ServoMap) -> list[tuple[Any, int]]:
        """The control-table items inside the state block, with their offsets (cached)."""
        key = (m.servo_id, self._block_start, self._block_len)
        found = self._block_items.get(key)
        if found is None:
            found = [(it, it.address - self._block_start) for it in m.table.items.values()
                     if it.address >= self._block_start
                     and it.end - self._block_start <= self._block_len]
            self._block_items[key] = found
        return found

    def _decode_state(self, now: float) -> ArmState:
        assert self._reader is not None
        servos = self.servos
        n = len(self.maps)
        raw: dict[int, dict[str, int]] = {}
        for m in servos:
            data = bytes(self._reader.data_dict[m.servo_id])
            raw[m.servo_id] = {it.name: it.decode(data[off:off + it.size])
                               for it, off in self._items_in_block(m)}
        hw: dict[int, tuple[str, ...]] = {}
        errors = self._reader.errors
        for m in servos:
            if errors.get(m.servo_id, 0) & ERRBIT_ALERT:
                bits = self.link.read(m.servo_id, m.table.item("Hardware_Error_Status"),
                                      what=f"Hardware Error Status of {self._who(m)}")
                hw[m.servo_id] = decode_hardware_error(bits) or ("hardware alert",)
        pos = np.array([m.from_ticks(raw[m.servo_id]["Present_Position"]) for m in self.maps])
        full = self.state_block == "full"
        vel = cur = load = temp = volt = None
        moving = None
        if full:
            vel = np.array([m.velocity_from_raw(raw[m.servo_id]["Present_Velocity"])
                            for m in self.maps])
            cur = np.array([m.current_from_raw(raw[m.servo_id].get("Present_Current", 0))
                            if m.has_current else math.nan for m in self.maps])
            load = np.array([m.load_from_raw(raw[m.servo_id]["Present_Load"])
                             if "Present_Load" in raw[m.servo_id] else math.nan
                             for m in self.maps])
            temp = np.array([float(raw[m.servo_id]["Present_Temperature"]) for m in self.maps])
            volt = np.array([m.table.item("Present_Input_Voltage").to_si(
                raw[m.servo_id]["Present_Input_Voltage"]) for m in self.maps])
            moving = np.array([bool(raw[m.servo_id]["Moving"]) for m in self.maps])
        grip = None
        gerr: tuple[str, ...] = ()
        if self.gripper_map is not None:
            g = self.gripper_map
            grip = g.from_ticks(raw[g.servo_id]["Present_Position"])
            gerr = hw.get(g.servo_id, ())
        assert pos.shape == (n,)
        return ArmState(time=now, position=pos, velocity=vel, current=cur, load=load,
                        temperature=temp, voltage=volt, moving=moving,
                        hardware_errors=tuple(hw.get(m.servo_id, ()) for m in self.maps),
                        gripper=grip, gripper_errors=gerr, raw=raw)

    def port_lock(self) -> threading.RLock:
        """The lock every transaction on this bus's port holds."""
        return self.link.lock

    @_exclusive
    def write_goals(self, q: ArrayLike, gripper: float | None = None) -> None:
        if self._writer is None or not self.is_open:
            raise BusError("the bus is not open")
        arr = np.asarray(q, dtype=float)
        if arr.shape != (len(self.maps),):
            raise JointLimitError(f"expected {len(self.maps)} goal values for "
                                  f"{', '.join(self.joint_names)}; got shape {arr.shape}")
        check_finite(arr, self.joint_names)
        bad = limits_ok(self.maps, arr)
        if gripper is not None:
            if self.gripper_map is None:
                raise JointLimitError("this bus has no gripper servo")
            g = self.gripper_map
            if not math.isfinite(gripper) or not g.lower - 1e-9 <= gripper <= g.upper + 1e-9:
                bad.append(f"gripper={gripper:.6g} rad (range [{g.lower:.6g}, {g.upper:.6g}])")
        if bad:
            raise JointLimitError("goal refused, nothing sent: outside the limits: "
                                  + "; ".join(bad))
        self._check_watchdog()
        goal = self.servos[0].table.item("Goal_Position")
        for m, t in zip(self.maps, q_to_ticks(self.maps, arr)):
            self._goal_ticks[m.servo_id] = t
            self._writer.changeParam(m.servo_id, list(goal.encode(t)))
        if self.gripper_map is not None:
            g = self.gripper_map
            if gripper is not None:
                lo, hi = g.tick_limits()
                self._goal_ticks[g.servo_id] = min(max(g.to_ticks(gripper), lo), hi)
            if g.servo_id in self._goal_ticks:
                self._writer.changeParam(g.servo_id, list(goal.encode(
                    self._goal_ticks[g.servo_id])))
            else:
                self._writer.removeParam(g.servo_id)
        self.link.settle()
        result = sdk.COMM_TX_FAIL
        for _ in range(self.retries):
            result = self._writer.txPacket()
            if result == sdk.COMM_SUCCESS:
                self._last_traffic = self.link.now()
                return
        raise BusError(f"sync write of the goals {self.link.where()} failed {self.retries} "
                       f"times ({comm_text(result)})")

    def _check_watchdog(self) -> None:
        """After a silence longer than the Bus Watchdog, check no servo tripped it."""
        if self.watchdog_s is None:
            return
        if self.link.now() - self._last_traffic <= self.watchdog_s * 0.9:
            return
        tripped = []
        for m in self.servos:
            wd = self.link.read(m.servo_id, m.table.item("Bus_Watchdog"),
                                what=f"Bus Watchdog of {self._who(m)}")
            if wd == -1:
                tripped.append(m)
        self._last_traffic = self.link.now()
        if tripped:
            raise WatchdogTripped(
                f"the Bus Watchdog ({self.watchdog_s:g} s) tripped on "
                f"{', '.join(self._who(m) for m in tripped)}: no instruction reached them for "
                "too long, so they stopped and refuse goals; call rearm_watchdog() to go on")

    def rearm_watchdog(self) -> None:
        """Clear a tripped Bus Watchdog (write 0, then the configured period) on every servo,
        after goal := present so nothing jumps."""
        for m in self.servos:
            wd = m.table.item("Bus_Watchdog")
            self.link.write(m.servo_id, wd, 0, what=self._who(m))
            present = self.link.read(m.servo_id, m.table.item("Present_Position"))
            self.link.write(m.servo_id, m.table.item("Goal_Position"), present, what=self._who(m))
            self._goal_ticks[m.servo_id] = present
            if self.watchdog_s is not None:
                self.link.write(m.servo_id, wd, max(1, round(self.watchdog_s / 0.02)),
                                what=self._who(m))
        self._last_traffic = self.link.now()

    # ------------------------------------------------------------------ settings
    def set_torque(self, on: bool, joints: Sequence[str] | None = None) -> None:
        targets = self._targets(joints)
        if not on:
            errors = []
            for m in targets:
                try:
                    self.link.write(m.servo_id, m.table.item("Torque_Enable"), 0,
                                    what=self._who(m))
                except BusError as exc:
                    errors.append(str(exc))
            self._last_traffic = self.link.now()
            if errors:
                raise BusError("torque off failed: " + "; ".join(errors))
            return
        for m in targets:
            t = m.table
            present = self.link.read(m.servo_id, t.item("Present_Position"),
                                     what=f"Present Position of {self._who(m)}")
            if m.mode == 3:
                lo, hi = m.tick_limits()
                if not lo - 2 <= present <= hi + 2:
                    raise BusError(
                        f"{self._who(m)} is at {m.from_ticks(present):.4g} {m.unit} (tick "
                        f"{present}), outside its limits [{m.lower:.4g}, {m.upper:.4g}] "
                        f"{m.unit}: torque on would jump it to the limit; move it inside by hand")
            # goal := present position before torque on, so nothing jumps
            self.link.write(m.servo_id, t.item("Goal_Position"), present, what=self._who(m))
            self._goal_ticks[m.servo_id] = present
            self.link.write(m.servo_id, t.item("Torque_Enable"), 1, what=self._who(m),
                            alert_is_fault=True)
        self._last_traffic = self.link.now()

    def torque_enabled(self) -> NDArray[np.bool_]:
        return np.array([bool(self.link.read(m.servo_id, m.table.item("Torque_Enable")))
                         for m in self.maps])

    def _checked_raw(self, m: ServoMap, name: str, raw: int) -> int:
        it = m.table.item(name)
        if not it.min <= raw <= it.max:
            raise JointLimitError(f"{name} for {self._who(m)} would be {raw} raw units, outside "
                                  f"{it.min}..{it.max} ({it.unit})")
        return raw

    def set_profile(self, velocity: float | ArrayLike | None = None,
                    acceleration: float | ArrayLike | None = None) -> None:
        n = len(self.maps)
        vs = None if velocity is None else np.broadcast_to(np.asarray(velocity, float), (n,))
        acc = None if acceleration is None else np.broadcast_to(
            np.asarray(acceleration, float), (n,))
        plan = []
        for m in self.maps:
            old_v, old_a = self._profile.get(m.servo_id, (None, None))
            pv = old_v if vs is None else self._checked_raw(
                m, "Profile_Velocity", abs(m.velocity_to_raw(float(vs[m.index]))))
            pa = old_a if acc is None else self._checked_raw(
                m, "Profile_Acceleration", m.acceleration_to_raw(float(acc[m.index])))
            plan.append((m, pv, pa))
        for m, pv, pa in plan:
            if vs is not None and pv is not None:
                self.link.write(m.servo_id, m.table.item("Profile_Velocity"), pv,
                                what=self._who(m))
            if acc is not None and pa is not None:
                self.link.write(m.servo_id, m.table.item("Profile_Acceleration"), pa,
                                what=self._who(m))
            self._profile[m.servo_id] = (pv, pa)
        self._last_traffic = self.link.now()

    def set_operating_mode(self, mode: int | str, joints: Sequence[str] | None = None) -> None:
        value = mode_number(mode)
        targets = self._targets(joints)
        for m in targets:
            if value not in m.table.operating_modes:
                raise ConfigError(f"{m.model} ({self._who(m)}) has no operating mode {value} "
                                  f"({MODE_NAMES.get(value)})")
            if value not in POSITION_MODES:
                raise ConfigError(f"mode {value} ({MODE_NAMES.get(value)}) does not take goal "
                                  "positions; the arm bus drives position modes 3, 4, 5")
            check_reach(replace(m, mode=value), self.model)
        on = [m for m in targets if self.link.read(m.servo_id, m.table.item("Torque_Enable"))]
        if on:
            raise BusError(f"Operating Mode is an EEPROM item: turn torque off first "
                           f"({', '.join(self._who(m) for m in on)} have torque on)")
        for m in targets:
            self.link.write(m.servo_id, m.table.item("Operating_Mode"), value, what=self._who(m))
            new = replace(m, mode=value)
            if value == 3:
                lo, hi = new.tick_limits()
                self.link.write(m.servo_id, m.table.item("Max_Position_Limit"), hi,
                                what=self._who(m))
                self.link.write(m.servo_id, m.table.item("Min_Position_Limit"), lo,
                                what=self._who(m))
            if m.index >= 0:
                self.maps[m.index] = new
            else:
                self.gripper_map = new
            self._configure_ram(new)  # a mode change resets the profile: restore it
        self._last_traffic = self.link.now()

    def _reboot_and_wait(self, m: ServoMap) -> None:
        self.link.reboot(m.servo_id, what=self._who(m))
        waited = 0.0
        while self.link.ping(m.servo_id, tries=1) is None:
            if waited >= REBOOT_WAIT_S:
                raise BusError(f"{self._who(m)} did not answer within {REBOOT_WAIT_S:g} s "
                               f"after REBOOT {self.link.where()}")
            self.sleep(0.05)
            waited += 0.05

    def reboot(self, joint: str | int) -> None:
        m = self._resolve(joint)
        self._reboot_and_wait(m)
        self._goal_ticks.pop(m.servo_id, None)
        if self.configure:
            self._configure_ram(m)
        self._last_traffic = self.link.now()

    def clear_error(self, joint: str | int) -> None:
        m = self._resolve(joint)
        item = m.table.item("Hardware_Error_Status")
        if self.link.read(m.servo_id, item, what=f"Hardware Error Status of {self._who(m)}"):
            self.reboot(m.servo_id)
            bits = self.link.read(m.servo_id, item,
                                  what=f"Hardware Error Status of {self._who(m)}")
            if bits:
                raise ServoFault(f"{self._who(m)} still reports "
                                 f"{', '.join(decode_hardware_error(bits))} after a reboot")

    def hardware_errors(self) -> dict[str, tuple[str, ...]]:
        """Decoded Hardware Error Status of every servo that has one (joint name -> names)."""
        out = {}
        for m in self.servos:
            bits = self.link.read(m.servo_id, m.table.item("Hardware_Error_Status"),
                                  what=f"Hardware Error Status of {self._who(m)}")
            if bits:
                out[m.name] = decode_hardware_error(bits)
        return out

    # ------------------------------------------------------------------ shutdown
    @_exclusive
    def close(self, disable_torque: bool = True) -> None:
        if not self.link.is_open:
            return
        errors: list[str] = []
        try:  # a begun state read: take its replies off the line before the exit policy talks
            self.link.settle()
        except (ArmctlError, OSError, IndexError):
            self._take_begun()
        # a signal (Ctrl-C, SIGTERM) may have cut a transaction short: the SDK then still holds
        # its plain is_using flag and would refuse every request of the exit policy as "port busy"
        self.link.port.is_using = False
        try:
            self.link.port.clearPort()
        except (OSError, AttributeError):
            pass
        try:
            for m in self.servos:
                try:
                    if disable_torque:
                        self.link.write(m.servo_id, m.table.item("Torque_Enable"), 0,
                                        what=self._who(m))
                    elif self.watchdog_s is not None:
                        # holding: let the servos keep the pose after this program ends
                        self.link.write(m.servo_id, m.table.item("Bus_Watchdog"), 0,
                                        what=self._who(m))
                except ArmctlError as exc:
                    errors.append(str(exc))
        finally:
            self.link.close()
            self._reader = None
            self._writer = None
        if errors:
            raise BusError("closing the bus: " + "; ".join(errors))
