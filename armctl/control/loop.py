"""The real-time loop: Cartesian or joint goals to servo goals at a fixed rate.

Each cycle sends the state request (one bus transaction), and while the replies are on the wire
moves the setpoint (a planned line, a jog twist, a joint move, or hold) and takes one IK increment
toward it warm-started from the last commanded q (:func:`armctl.ik.ik_step`; it needs no
measurement). Then it collects the state, limits the increment against it (e-stop, joint limits,
velocity, acceleration, lead cap: :class:`~armctl.control.limiter.JointLimiter`) and writes the
goals (one sync write); the progress checks of the motion run while those are on the wire.
Deadlines are absolute on the monotonic clock, so the rate does not drift; every cycle's compute
time, bus time, period and overrun are measured.

The :class:`Controller` is the thread-safe command interface used by teleop, scripts and a
future network bridge; every method may be called from any thread. Units: m, rad, s.
"""

from __future__ import annotations

import gc
import math
import os
import sys
import threading
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from armctl.control.limiter import JointLimiter
from armctl.control.log import CycleLog
from armctl.control.trajectory import CartesianLine, JointMove, ProfileKind
from armctl.errors import ArmctlError, BusError, ServoFault, WatchdogTripped
from armctl.hardware.bus import ArmBus, ArmState
from armctl.ik import (
    Damping,
    DirectionTask,
    JointLimits,
    PoseTask,
    PositionTask,
    Task,
    ik_step,
    joint_limit_gradient,
)
from armctl.ik.tasks import pose_error
from armctl.kinematics import Chain
from armctl.model import TOOL
from armctl.rotations import rotvec_to_matrix

Array = NDArray[np.float64]
JogFrame = Literal["base", "tool"]


class ControlError(ArmctlError):
    """The loop stopped itself (lost communication, a servo fault, an internal error)."""


@dataclass(frozen=True)
class LoopConfig:
    """Settings of the loop. Speeds in m/s and rad/s, times in s, angles in rad."""

    rate_hz: float = 100.0
    frame: str = TOOL
    method: str = "adaptive"
    priority: str = "strict"
    damping: Damping = field(default_factory=lambda: Damping(lam=0.02, eps=0.04, lam_max=0.08))
    margin: float = 0.01
    velocity_scale: float = 1.0
    acceleration: float = 20.0
    lead: float = 0.25
    linear_speed: float = 0.10
    angular_speed: float = 0.8
    linear_accel: float = 0.5
    angular_accel: float = 3.0
    profile: ProfileKind = "trapezoid"
    jog_timeout: float = 0.25
    jog_decay: float = 0.05
    limit_avoidance: float = 0.05
    tracking_tolerance: float = 0.005
    rotation_tolerance: float = 0.05
    settle_tolerance: float = 1e-3
    settle_timeout: float = 2.0
    read_retries: int = 1
    hold_after: int = 3
    fault_after: int = 10
    stats_window: int = 2000
    full_pose: bool | None = None  # None: full pose on 6+ DOF, position + approach below
    realtime_priority: int = 0  # > 0: run the loop thread SCHED_FIFO at this priority (Linux, root)
    spin: float = 0.0  # s before each deadline spent polling the clock instead of asleep (costs CPU)
    # while the thread runs, Python hands the GIL over at least this often (s; the default 5 ms
    # lets a busy UI thread hold the loop back for 5 ms); None leaves the interpreter's setting
    gil_switch_interval: float | None = 0.0005


@dataclass(frozen=True)
class LoopStats:
    """Measured over the last ``stats_window`` cycles (s): compute time (IK + limits +
    bookkeeping), bus time (read + write), period (start to start), jitter (period minus the
    nominal one); ``overruns`` counts cycles that ended after their deadline, ever."""

    cycles: int
    overruns: int
    rate_hz: float
    compute_p50: float
    compute_p99: float
    bus_p50: float
    bus_p99: float
    jitter_p50: float
    jitter_p99: float
    comm_failures: int


@dataclass(frozen=True)
class ControlState:
    """A snapshot published every cycle; readers never block the loop."""

    time: float
    q: Array
    q_command: Array
    tool_pose: Array  # the tool's world pose from the measured q
    setpoint: Array  # the control frame's world setpoint
    mode: str
    position_error: float
    orientation_error: float
    manipulability: float
    damping: float
    clamped: tuple[str, ...]
    limited: bool
    estopped: bool
    torque: bool
    temperatures: Array | None
    servo_errors: tuple[tuple[str, ...], ...]
    message: str
    stats: LoopStats
    gripper: float | None = None
    busy: bool = False


@dataclass
class MoveResult:
    """How a move ended: ``success`` and, when not, ``reason``; ``final_pose`` (4, 4)."""

    success: bool
    reason: str
    final_pose: Array | None = None
    final_q: Array | None = None


class MoveHandle:
    """A move in progress: :meth:`wait` blocks until it ends and returns its result."""

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._event = threading.Event()
        self._result: MoveResult | None = None

    @property
    def done(self) -> bool:
        return self._event.is_set()

    def wait(self, timeout: float | None = None) -> MoveResult:
        if not self._event.wait(timeout):
            return MoveResult(False, f"still moving after {timeout:g} s")
        assert self._result is not None
        return self._result

    def finish(self, result: MoveResult) -> None:
        if not self._event.is_set():
            self._result = result
            self._event.set()


@dataclass
class _Motion:
    kind: Literal["hold", "line", "joint", "jog", "jog_joints"]
    handle: MoveHandle | None = None
    line: CartesianLine | None = None
    joint: JointMove | None = None
    started: float = -1.0  # trajectory time (s); -1 until the first cycle
    behind: int = 0


def _precise_timers() -> None:
    """Ask Linux for 1 us of timer slack on this thread (the default 50 us makes every sleep
    of the loop end up to 50 us late); elsewhere, or if refused, nothing changes."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(29, 1000, 0, 0, 0)  # PR_SET_TIMERSLACK, ns
    except (OSError, AttributeError):
        pass


@dataclass
class _Plan:
    """The IK half of one cycle (computed while the state read is on the wire)."""

    motion: _Motion  # the motion this cycle sampled
    current: _Motion  # the motion in force when the plan was done (the sample may have ended it)
    started_before: float  # the motion's trajectory time before this cycle advanced it (s)
    t: float  # trajectory time of this cycle's sample (s)
    q_wish: Array  # joint vector the IK increment asks for (rad/m)
    clamped: list[str]
    manip: float
    damp: float


class Controller:
    """The control loop and its command interface.

    ``with Controller(bus, chain) as ctl:`` starts the thread from the measured pose (goal :=
    present before torque on, done by the bus) and stops it on leaving; the bus session around
    it applies the exit policy. ``step()`` runs one cycle synchronously (for tests and
    simulations that step time themselves).
    """

    def __init__(self, bus: ArmBus, chain: Chain | None = None,
                 config: LoopConfig | None = None, *, log: str | None = None,
                 exit_policy: str = "hold") -> None:
        self.bus = bus
        #: what the loop does to the servos when it stops itself on a fault: "hold" keeps
        #: torque on (the last good goal), "release" or "park" turn it off (parking needs the
        #: bus, which a fault has just lost)
        self.exit_policy = exit_policy
        self.chain = chain or Chain(bus.model)
        self.config = config or LoopConfig()
        self.period = 1.0 / self.config.rate_hz
        #: the frame the Cartesian commands drive (the tool unless a command names another)
        self.frame = self.config.frame
        cfg = self.config
        self.limiter = JointLimiter.from_chain(self.chain, margin=cfg.margin,
                                               acceleration=cfg.acceleration, lead=cfg.lead,
                                               velocity_scale=cfg.velocity_scale)
        self._ik_limits = JointLimits(self.limiter.lower, self.limiter.upper,
                                      self.limiter.velocity)
        self._full_pose = self.chain.dof >= 6 if cfg.full_pose is None else cfg.full_pose
        self._approach = np.array(self.chain.model.approach, dtype=float)
        self._lock = threading.Lock()
        self._motion = _Motion("hold")
        self._twist = np.zeros(6)
        self._joint_twist = np.zeros(self.chain.dof)
        self._twist_frame: JogFrame = "base"
        self._twist_time = -math.inf
        self._tasks: dict[str, Task] = {}
        self._estop_request = False
        self._estopped = False
        self._estop_done = threading.Event()
        self._estop_written = False
        self._stats_time = -math.inf
        self._torque = False  # read from the servos at start
        self._stop_request = False
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = None
        self._switch_restore: float | None = None  # the GIL switch interval to put back
        self._running = threading.Event()
        self._q_cmd: Array | None = None
        self._dq_prev = np.zeros(self.chain.dof)
        self._setpoint = np.eye(4)
        self._state: ControlState | None = None
        self._fail_count = 0
        self._comm_failures = 0
        self._cycles = 0
        self._overruns = 0
        n = self.config.stats_window
        self._compute: deque[float] = deque(maxlen=n)
        self._bus_t: deque[float] = deque(maxlen=n)
        self._periods: deque[float] = deque(maxlen=n)
        self._last_start: float | None = None
        self._log = CycleLog(log, self.chain) if log else None
        self._last_state: ArmState | None = None
        self._gripper_goal: float | None = None
        self._message = ""
        self._sigma_min = 1.0
        self._pose_task: PoseTask | None = None
        self._position_task: PoseTask | None = None
        self._direction_task: DirectionTask | None = None
        self._warm_up()

    def _warm_up(self) -> None:
        """Run the cycle's maths once before touching the bus: loading compiled kernels can take
        longer than the servos' Bus Watchdog, which must not lapse between start and cycle 1."""
        q = self.chain.mid_q()
        self._setpoint = self.chain.fk(q, self.frame)
        ik_step(self.chain, q, self._main_tasks(), method=self.config.method,  # type: ignore[arg-type]
                damping=self.config.damping, limits=self._ik_limits, dt=self.period)
        self._tracking_error(q)

    # ------------------------------------------------------------------ lifecycle

    def start(self, thread: bool = True) -> Controller:
        """Read the arm and take its measured pose as the first goal and setpoint; with
        ``thread`` start the fixed-rate thread. The Bus Watchdog is (re-)armed here, as the
        stream of goals starts: a pause between torque-on and the first cycle must not trip it."""
        # everything allocated so far (numba, the UI...) leaves the garbage collector's view: a
        # full collection of a large heap can pause every thread for longer than the watchdog
        gc.collect()
        gc.freeze()
        rearm = getattr(self.bus, "rearm_watchdog", None)
        if rearm is not None:
            rearm()
        self._torque = bool(np.all(self.bus.torque_enabled()))
        state = self._read()
        q = self.limiter.clamp(state.position)
        self._q_cmd = state.position.copy()
        self._setpoint = self.chain.fk(q, self.frame)
        self._last_state = state
        self._publish(state, np.zeros(0), [], 0.0, 0.0, False)
        if thread:
            wanted = self.config.gil_switch_interval
            if wanted is not None and wanted < sys.getswitchinterval():
                self._switch_restore = sys.getswitchinterval()
                sys.setswitchinterval(wanted)
            self._running.set()
            self._thread = threading.Thread(target=self._run, name="armctl-control", daemon=True)
            self._thread.start()
        return self

    def close(self) -> None:
        """Stop the thread (the motion stops with it: the servos hold the last goal)."""
        self._running.clear()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        if self._switch_restore is not None:
            if sys.getswitchinterval() == self.config.gil_switch_interval:
                sys.setswitchinterval(self._switch_restore)
            self._switch_restore = None
        if self._log is not None:
            self._log.close()
        with self._lock:
            if self._motion.handle is not None:
                self._motion.handle.finish(MoveResult(False, "controller closed"))

    def __enter__(self) -> Controller:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ commands

    @property
    def state(self) -> ControlState:
        """The latest published state (never blocks the loop)."""
        self._raise_error()
        assert self._state is not None, "call start() first"
        return self._state

    @property
    def error(self) -> BaseException | None:
        return self._error

    def move_linear(self, target: ArrayLike, *, speed: float | None = None,
                    angular_speed: float | None = None, frame: str | None = None) -> MoveHandle:
        """A straight line (position linear, orientation slerp) from the present setpoint to the
        (4, 4) world ``target`` of the control frame (or of ``frame``, which then becomes the
        control frame), under the speed limits (m/s, rad/s)."""
        self._raise_error()
        goal = np.asarray(target, dtype=float)
        if goal.shape != (4, 4):
            raise ArmctlError(f"move_linear needs a (4, 4) pose, got shape {goal.shape}")
        handle = MoveHandle("line")
        with self._lock:
            self._check_not_estopped()
            if frame is not None and frame != self.frame:
                self.chain._path(frame)  # validates the name
                self.frame = frame
                self._pose_task = self._position_task = self._direction_task = None
                assert self._q_cmd is not None
                self._setpoint = self.chain.fk(self._q_cmd, frame)
            cfg = self.config
            line = CartesianLine.plan(self._setpoint, goal,
                                      linear_speed=speed or cfg.linear_speed,
                                      angular_speed=angular_speed or cfg.angular_speed,
                                      linear_accel=cfg.linear_accel,
                                      angular_accel=cfg.angular_accel, kind=cfg.profile)
            self._replace_motion(_Motion("line", handle, line=line))
        return handle

    def move_joints(self, q: ArrayLike, *, duration: float | None = None,
                    speed_scale: float = 1.0) -> MoveHandle:
        """A joint-space move where all joints arrive together (rad / m), under the per-joint
        speed and acceleration limits; ``duration`` (s) stretches it."""
        self._raise_error()
        target = np.asarray(q, dtype=float)
        if target.shape != (self.chain.dof,):
            raise ArmctlError(f"move_joints needs {self.chain.dof} values for "
                              f"{list(self.chain.joint_names)}, got shape {target.shape}")
        outside = (target < self.limiter.lower - 1e-9) | (target > self.limiter.upper + 1e-9)
        if outside.any():
            names = [self.chain.joint_names[i] for i in np.flatnonzero(outside)]
            raise ArmctlError(f"joint target outside the limits for {', '.join(names)}")
        handle = MoveHandle("joint")
        with self._lock:
            self._check_not_estopped()
            assert self._q_cmd is not None
            move = JointMove.plan(self._q_cmd, target, self.limiter.velocity * speed_scale,
                                  self.limiter.acceleration * speed_scale, duration=duration,
                                  kind=self.config.profile)
            self._replace_motion(_Motion("joint", handle, joint=move))
        return handle

    def jog(self, linear: ArrayLike = (0.0, 0.0, 0.0), angular: ArrayLike = (0.0, 0.0, 0.0),
            frame: JogFrame = "base") -> None:
        """Set a Cartesian velocity (m/s, rad/s) in the base or tool frame. It must be refreshed
        within ``jog_timeout``; otherwise it decays to zero by itself."""
        self._raise_error()
        twist = np.concatenate((np.asarray(linear, dtype=float), np.asarray(angular, dtype=float)))
        with self._lock:
            self._check_not_estopped()
            if self._motion.kind != "jog":
                self._replace_motion(_Motion("jog"))
            self._twist = twist
            self._twist_frame = frame
            self._twist_time = time.monotonic()

    def jog_joints(self, velocity: ArrayLike) -> None:
        """Set joint velocities (rad/s, m/s for prismatic joints), e.g. one joint at a time.
        Like :meth:`jog`, it must be refreshed within ``jog_timeout`` or it decays to zero; the
        limiter keeps the joints within their limits."""
        self._raise_error()
        v = np.asarray(velocity, dtype=float)
        if v.shape != (self.chain.dof,):
            raise ArmctlError(f"jog_joints needs {self.chain.dof} velocities for "
                              f"{list(self.chain.joint_names)}, got shape {v.shape}")
        with self._lock:
            self._check_not_estopped()
            if self._motion.kind != "jog_joints":
                self._replace_motion(_Motion("jog_joints"))
            self._joint_twist = v.copy()
            self._twist_time = time.monotonic()

    def add_task(self, name: str, task: Task) -> None:
        """A secondary task (posture, keep-orientation...) solved below the main one."""
        task.priority = max(task.priority, 1)  # below the main Cartesian task
        with self._lock:
            self._tasks[name] = task

    def remove_task(self, name: str) -> None:
        with self._lock:
            self._tasks.pop(name, None)

    def set_gripper(self, value: float) -> None:
        """Gripper servo goal (rad), sent with the next cycle's goals."""
        with self._lock:
            self._gripper_goal = float(value)

    def stop(self) -> None:
        """Stop moving (decelerating within the acceleration limit) and hold."""
        with self._lock:
            self._stop_request = True

    def estop(self, timeout: float = 1.0) -> bool:
        """Emergency stop: the next cycle commands goal := measured position and latches the
        stop. Returns True once a cycle has done it and read back that the goal equals the
        measured position (within one cycle in the threaded loop)."""
        self._estop_done.clear()
        with self._lock:
            self._estop_request = True
        if self._thread is None:
            self.step()
        return self._estop_done.wait(timeout)

    def reset_estop(self) -> None:
        """Clear a latched e-stop; the setpoint restarts from the measured pose."""
        with self._lock:
            if not self._estopped:
                return
            self._estopped = False
            state = self._last_state
            if state is not None:
                self._q_cmd = self.limiter.clamp(state.position)
                self._setpoint = self.chain.fk(self._q_cmd, self.frame)
            self._dq_prev = np.zeros(self.chain.dof)

    def reset_target(self) -> None:
        """Drop any motion and make the setpoint the present commanded pose."""
        with self._lock:
            self._replace_motion(_Motion("hold"))
            if self._q_cmd is not None:
                self._setpoint = self.chain.fk(self._q_cmd, self.frame)

    def wait_idle(self, timeout: float = 30.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self._raise_error()
            with self._lock:
                if self._motion.kind == "hold":
                    return True
            time.sleep(self.period / 2)
        return False

    # ------------------------------------------------------------------ the cycle

    def _run(self) -> None:
        if self.config.realtime_priority > 0:
            self._go_realtime(self.config.realtime_priority)
        _precise_timers()
        spin = max(0.0, self.config.spin)
        next_deadline = time.monotonic()
        while self._running.is_set():
            try:
                self.step()
            except BaseException as exc:  # the loop must never die silently
                self._fail(exc)
                return
            next_deadline += self.period
            now = time.monotonic()
            if now > next_deadline:
                self._overruns += 1
                # skip the missed slots instead of bursting to catch up
                next_deadline = now + self.period - ((now - next_deadline) % self.period)
            delay = next_deadline - time.monotonic() - spin
            if delay > 0:
                time.sleep(delay)
            while time.monotonic() < next_deadline:
                pass

    def _go_realtime(self, priority: int) -> None:
        """Ask the OS for a real-time (SCHED_FIFO) slot for this thread; say so if refused."""
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))  # 0: this thread
        except (AttributeError, OSError) as exc:
            self._message = f"running without real-time priority ({exc})"

    def step(self) -> None:
        """One control cycle: send the state request, run the IK increment while the replies
        are on the wire (it needs q_cmd and the setpoint, not the measurement), collect the
        state, then limit against it and write the goals."""
        start = time.monotonic()
        if self._last_start is not None:
            self._periods.append(start - self._last_start)
        self._last_start = start
        self._cycles += 1
        try:
            self.bus.begin_read()
        except WatchdogTripped as exc:
            self._recover_watchdog(exc)
        except BusError:
            pass  # read_state retries the whole read and reports
        bus_begin = time.monotonic() - start
        t0 = time.monotonic()
        with self._lock:
            plan = self._plan()
        compute = time.monotonic() - t0
        t_bus = time.monotonic()
        state = self._read_with_retry()
        bus_read = bus_begin + time.monotonic() - t_bus
        if state is None:
            if plan is not None:
                plan.motion.started = plan.started_before  # this sample is taken again
            return
        if state.faulted:
            self._servo_fault(state)
            return
        t0 = time.monotonic()
        with self._lock:
            goal, limited, track = self._finish_goal(state, plan)
            gripper = self._gripper_goal
        compute += time.monotonic() - t0
        t_bus = time.monotonic()
        self.bus.write_goals(goal, gripper=gripper) if gripper is not None \
            else self.bus.write_goals(goal)
        bus_write = time.monotonic() - t_bus
        # the progress checks only shape the next cycle: they run while the goals are on the wire
        t0 = time.monotonic()
        with self._lock:
            evals_err, clamped, manip, damp = self._progress(state, plan, goal, track)
        compute += time.monotonic() - t0
        self._compute.append(compute)
        self._bus_t.append(bus_read + bus_write)
        self._publish(state, goal, clamped, manip, damp, limited, evals_err)
        if self._estop_written:
            self._estop_written = False
            self._estop_done.set()
        if self._log is not None:
            self._log.write(time.monotonic(), state.position, goal, self._setpoint,
                            self._state, compute, bus_read + bus_write,
                            self._periods[-1] if self._periods else 0.0)

    def _compute_goal(self, state: ArmState) -> tuple[Array, Array, list[str], float, float, bool]:
        """The whole computation of one cycle from a measured state: (goal, [position error m,
        orientation error rad], clamped joints, manipulability, damping, limited)."""
        plan = self._plan()
        goal, limited, track = self._finish_goal(state, plan)
        errs, clamped, manip, damp = self._progress(state, plan, goal, track)
        return goal, errs, clamped, manip, damp, limited

    def _plan(self) -> _Plan | None:
        """The IK half of a cycle: the wished joint vector from q_cmd and the setpoint, without
        the measurement. None while an e-stop is asked or active (the finish holds)."""
        assert self._q_cmd is not None
        cfg = self.config
        if self._estop_request or self._estopped:
            return None
        if self._stop_request:
            self._stop_request = False
            self._replace_motion(_Motion("hold"), reason="stopped")
            self._setpoint = self.chain.fk(self._q_cmd, self.frame)
        motion = self._motion
        now = time.monotonic()
        before = motion.started
        # trajectories advance by the nominal period per cycle: sampling them on the wall clock
        # would turn scheduling jitter into velocity noise (and acceleration spikes)
        motion.started = 0.0 if motion.started < 0 else motion.started + self.period
        t = motion.started
        q_wish: Array
        clamped: list[str] = []
        manip = damp = 0.0
        if motion.kind == "joint":
            assert motion.joint is not None
            q_wish = motion.joint.sample(t)
            self._setpoint = self.chain.fk(self.limiter.clamp(q_wish), self.frame)
        elif motion.kind == "jog_joints":
            q_wish = self.limiter.clamp(self._q_cmd + self._joint_twist * self.period)
            self._setpoint = self.chain.fk(q_wish, self.frame)
            if now - self._twist_time > self.config.jog_timeout:  # the same watchdog as jog()
                self._joint_twist *= math.exp(-self.period / self.config.jog_decay)
                if np.max(np.abs(self._joint_twist)) < 1e-5:
                    self._replace_motion(_Motion("hold"))
        else:
            if motion.kind == "line":
                assert motion.line is not None
                self._setpoint = motion.line.sample(t)
            elif motion.kind == "jog":
                self._integrate_twist(now)
            tasks = self._main_tasks()
            tasks.extend(self._tasks.values())
            q_now = self.limiter.clamp(self._q_cmd)
            z = cfg.limit_avoidance * joint_limit_gradient(q_now, self._ik_limits) \
                if cfg.limit_avoidance else None
            step = ik_step(self.chain, q_now, tasks,
                           method=cfg.method, priority=cfg.priority,  # type: ignore[arg-type]
                           damping=cfg.damping, limits=self._ik_limits, dt=self.period, z=z)
            q_wish = step.q
            clamped = [self.chain.joint_names[i] for i in step.clamped]
            manip = step.manipulability
            damp = step.damping[0] if step.damping else 0.0
            top = step.singular_values[0] if step.singular_values else np.zeros(0)
            self._sigma_min = float(top[-1]) if top.size == min(6, self.chain.dof) else 0.0
        return _Plan(motion, self._motion, before, t, q_wish, clamped, manip, damp)

    def _finish_goal(self, state: ArmState, plan: _Plan | None) -> tuple[Array, bool, bool]:
        """The measured half: e-stop, joint limits, velocity/acceleration and the lead cap
        against the fresh measurement. Returns (goal, limited, whether the plan's motion is to
        be checked by :meth:`_progress`)."""
        assert self._q_cmd is not None
        q_meas = state.position
        if self._estop_request:
            self._estop_request = False
            self._estopped = True
            self._replace_motion(_Motion("hold"))
            self._q_cmd = q_meas.copy()
            self._dq_prev = np.zeros(self.chain.dof)
            self._setpoint = self.chain.fk(self.limiter.clamp(q_meas), self.frame)
            self._estop_written = True  # confirmed once the goal is written and published
            self._message = "E-STOP: holding the measured position"
            return q_meas.copy(), False, False
        if self._estopped or plan is None:
            return self._q_cmd.copy(), False, False
        q_wish = plan.q_wish
        replaced = plan.current is not self._motion
        if replaced:
            # a command replaced the motion while the state was read: slow down to hold this
            # cycle; the next one plans the new motion
            q_wish = self._q_cmd
        goal, limited = self.limiter.apply(self._q_cmd, q_wish, self._dq_prev, q_meas, self.period)
        self._dq_prev = goal - self._q_cmd
        self._q_cmd = goal
        return goal, limited, not replaced

    def _progress(self, state: ArmState, plan: _Plan | None, goal: Array,
                  track: bool) -> tuple[Array, list[str], float, float]:
        """Tracking error of the goal and the motion's checks (done, behind, settled):
        ([position error m, orientation error rad], clamped joints, manipulability, damping)."""
        if plan is None:
            return np.zeros(2), [], 0.0, 0.0
        perr, rerr = self._tracking_error(goal)
        if track:
            self._check_motion(plan.motion, plan.t, perr, rerr, plan.clamped, plan.manip,
                               state.position)
        return np.array([perr, rerr]), plan.clamped, plan.manip, plan.damp

    def _main_tasks(self) -> list[Task]:
        """The Cartesian task: the full pose on 6+ DOF arms; on fewer joints the position first
        and the approach direction one level below (what a 4- or 5-DOF arm can do). The task
        objects are made once and retargeted every cycle."""
        if self._full_pose:
            if self._pose_task is None:
                self._pose_task = PoseTask(self._setpoint, self.frame, name="pose")
            self._pose_task.target = self._setpoint
            return [self._pose_task]
        if self._position_task is None:
            self._position_task = PositionTask(self._setpoint[:3, 3], self.frame, name="position")
            self._direction_task = DirectionTask(self._setpoint[:3, :3] @ self._approach, self.frame,
                                                 self._approach, priority=1, name="approach")
        assert self._direction_task is not None
        self._position_task.target[:3, 3] = self._setpoint[:3, 3]
        self._direction_task.direction = self._setpoint[:3, :3] @ self._approach
        return [self._position_task, self._direction_task]

    def _tracking_error(self, goal: Array) -> tuple[float, float]:
        """Position (m) and orientation (rad) distance of the goal's frame from the setpoint;
        on a partial arm the orientation part is the approach direction's angle."""
        pose = self.chain.fk(goal, self.frame)
        dp = float(np.linalg.norm(self._setpoint[:3, 3] - pose[:3, 3]))
        if self._full_pose:
            return dp, float(np.linalg.norm(pose_error(self._setpoint, pose)[3:]))
        a = pose[:3, :3] @ self._approach
        b = self._setpoint[:3, :3] @ self._approach
        return dp, float(np.arccos(np.clip(a @ b, -1.0, 1.0)))

    def _integrate_twist(self, now: float) -> None:
        cfg = self.config
        age = now - self._twist_time
        if age > cfg.jog_timeout:
            # the watchdog: a twist that is not refreshed decays to zero
            self._twist *= math.exp(-self.period / cfg.jog_decay)
            if np.max(np.abs(self._twist)) < 1e-5:
                self._twist[:] = 0.0
                self._replace_motion(_Motion("hold"))
                assert self._q_cmd is not None
                self._setpoint = self.chain.fk(self._q_cmd, self.frame)
                return
        # keep the setpoint within reach: do not integrate ahead of what the arm follows
        assert self._q_cmd is not None
        lag_p, lag_r = self._tracking_error(self._q_cmd)
        if lag_p > cfg.tracking_tolerance or (self._full_pose and lag_r > cfg.rotation_tolerance):
            return
        v, w = self._twist[:3] * self.period, self._twist[3:] * self.period
        sp = self._setpoint.copy()
        if self._twist_frame == "tool":
            rot = sp[:3, :3]
            sp[:3, 3] += rot @ v
            sp[:3, :3] = rot @ rotvec_to_matrix(w)
        else:
            sp[:3, 3] += v
            sp[:3, :3] = rotvec_to_matrix(w) @ sp[:3, :3]
        self._setpoint = sp

    def _check_motion(self, motion: _Motion, t: float, perr: float, rerr: float,
                      clamped: Sequence[str], manip: float, q_meas: Array) -> None:
        cfg = self.config
        if motion.kind == "line":
            assert motion.line is not None
            # on a partial arm the approach direction is best effort (a lower priority level)
            behind = perr > cfg.tracking_tolerance or (self._full_pose
                                                       and rerr > cfg.rotation_tolerance)
            motion.behind = motion.behind + 1 if behind else 0
            if motion.behind > max(5, int(0.2 / self.period)):
                # it cannot follow: stop at the closest reachable point and say why
                assert self._q_cmd is not None
                if clamped:
                    why = f"joint limits: {', '.join(clamped)} at a limit"
                elif self._sigma_min < 0.02:
                    why = (f"singularity: the smallest singular value of the task Jacobian is "
                           f"{self._sigma_min:.2g} (manipulability {manip:.2g})")
                else:
                    why = "unreachable: the arm cannot follow the line"
                self._setpoint = self.chain.fk(self._q_cmd, self.frame)
                self._replace_motion(_Motion("hold"), reason=why)
                return
            if t >= motion.line.duration and perr < cfg.settle_tolerance:
                self._replace_motion(_Motion("hold"), reason="")
            elif t >= motion.line.duration + cfg.settle_timeout:
                self._replace_motion(_Motion("hold"), reason=(
                    f"did not settle: {perr * 1e3:.1f} mm from the line's end "
                    f"{cfg.settle_timeout:g} s after it"))
        elif motion.kind == "joint":
            assert motion.joint is not None and self._q_cmd is not None
            gap = float(np.max(np.abs(self._q_cmd - motion.joint.end)))
            if t >= motion.joint.duration and gap < 1e-9:
                self._replace_motion(_Motion("hold"), reason="")
            elif t >= motion.joint.duration + cfg.settle_timeout:
                worst = self.chain.joint_names[int(np.argmax(np.abs(self._q_cmd - motion.joint.end)))]
                self._replace_motion(_Motion("hold"), reason=(
                    f"did not settle: joint {worst!r} is {gap:.3g} from its goal "
                    f"{cfg.settle_timeout:g} s after the move's end"))

    def _replace_motion(self, motion: _Motion, reason: str = "replaced by a new command") -> None:
        if motion.kind != "hold":
            self._stop_request = False  # a stop asked before this command must not cancel it
        old = self._motion
        if old.handle is not None and not old.handle.done:
            ok = reason == ""
            q = None if self._q_cmd is None else self._q_cmd.copy()
            pose = None if q is None else self.chain.fk(q, self.frame)
            old.handle.finish(MoveResult(ok, reason or "done", pose, q))
        self._motion = motion
        if motion.kind != "jog":
            self._twist[:] = 0.0
        if motion.kind != "jog_joints":
            self._joint_twist[:] = 0.0

    # ------------------------------------------------------------------ bus and faults

    def _read(self) -> ArmState:
        return self.bus.read_state()

    def _read_with_retry(self) -> ArmState | None:
        last: BaseException | None = None
        for _ in range(1 + self.config.read_retries):
            try:
                state = self._read()
            except WatchdogTripped as exc:
                self._recover_watchdog(exc)
                last = exc
                continue
            except BusError as exc:
                last = exc
                continue
            self._fail_count = 0
            self._last_state = state
            return state
        self._fail_count += 1
        self._comm_failures += 1
        if self._fail_count == self.config.hold_after:
            with self._lock:
                self._replace_motion(_Motion("hold"), reason=f"communication lost: {last}")
                self._message = f"communication trouble, holding: {last}"
        if self._fail_count >= self.config.fault_after:
            raise ControlError(f"lost communication for {self._fail_count} cycles, "
                               f"stopping: {last}") from last
        return None

    def _recover_watchdog(self, exc: WatchdogTripped) -> None:
        """The loop stalled past the servos' Bus Watchdog, so they stopped. Re-arm it with goal :=
        present (nothing jumps), drop the motion and hold where the arm stopped."""
        rearm = getattr(self.bus, "rearm_watchdog", None)
        if rearm is None:
            raise exc
        rearm()
        with self._lock:
            self._replace_motion(_Motion("hold"), reason=f"stopped: {exc}")
            state = self._read()
            self._q_cmd = self.limiter.clamp(state.position)
            self._dq_prev = np.zeros(self.chain.dof)
            self._setpoint = self.chain.fk(self._q_cmd, self.frame)
            self._message = f"the Bus Watchdog tripped (the loop stalled); holding: {exc}"

    def _servo_fault(self, state: ArmState) -> None:
        faults = [f"{self.chain.joint_names[i]}: {', '.join(errs)}"
                  for i, errs in enumerate(state.hardware_errors) if errs]
        if state.gripper_errors:
            faults.append(f"gripper: {', '.join(state.gripper_errors)}")
        msg = "servo hardware error, arm stopped: " + "; ".join(faults)
        try:
            self.bus.write_goals(self.limiter.clamp(state.position))
        except ArmctlError:
            pass
        raise ServoFault(msg)

    def _fail(self, exc: BaseException) -> None:
        self._error = exc
        self._running.clear()
        with self._lock:
            self._replace_motion(_Motion("hold"), reason=f"controller stopped: {exc}")
        self._message = str(exc)
        try:  # apply the exit policy now; the port is closed (a later close is a no-op)
            self.bus.close(disable_torque=self.exit_policy != "hold")
            self._torque = self._torque and self.exit_policy == "hold"
        except ArmctlError as close_error:
            self._message += f"; while stopping: {close_error}"
        self._estop_done.set()

    def _raise_error(self) -> None:
        if self._error is not None:
            if isinstance(self._error, ArmctlError):
                raise self._error
            raise ControlError(f"the control loop failed: {self._error!r}") from self._error

    def _check_not_estopped(self) -> None:
        if self._estopped:
            raise ControlError("e-stop is latched; call reset_estop() first")

    # ------------------------------------------------------------------ publishing

    def stats(self) -> LoopStats:
        def pct(d: deque[float], p: float) -> float:
            return float(np.percentile(np.fromiter(d, float), p)) if d else 0.0

        periods = np.fromiter(self._periods, float) if self._periods else np.zeros(1)
        jitter = np.abs(periods - self.period)
        return LoopStats(
            cycles=self._cycles, overruns=self._overruns,
            rate_hz=float(1.0 / periods.mean()) if periods.mean() > 0 else 0.0,
            compute_p50=pct(self._compute, 50), compute_p99=pct(self._compute, 99),
            bus_p50=pct(self._bus_t, 50), bus_p99=pct(self._bus_t, 99),
            jitter_p50=float(np.percentile(jitter, 50)), jitter_p99=float(np.percentile(jitter, 99)),
            comm_failures=self._comm_failures)

    def _publish(self, state: ArmState, goal: Array, clamped: Sequence[str], manip: float,
                 damp: float, limited: bool, errs: Array | None = None) -> None:
        assert self._q_cmd is not None
        q = state.position
        tool = self.chain.fk(self.limiter.clamp(q))
        # the percentiles cost ~0.1 ms: refreshed four times a second, not every cycle
        now = time.monotonic()
        if self._state is None or now - self._stats_time >= 0.25:
            self._stats_time = now
            stats = self.stats()
        else:
            stats = self._state.stats
        self._state = ControlState(
            time=state.time, q=q.copy(), q_command=self._q_cmd.copy(), tool_pose=tool,
            setpoint=self._setpoint.copy(), mode=self._motion.kind,
            position_error=float(errs[0]) if errs is not None and errs.size else 0.0,
            orientation_error=float(errs[1]) if errs is not None and errs.size else 0.0,
            manipulability=manip, damping=damp, clamped=tuple(clamped), limited=limited,
            estopped=self._estopped, torque=self._torque and not state.faulted,
            temperatures=None if state.temperature is None else state.temperature.copy(),
            servo_errors=state.hardware_errors, message=self._message, stats=stats,
            gripper=state.gripper, busy=self._motion.kind != "hold")
