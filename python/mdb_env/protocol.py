"""The environment's side of docs/protocol.md over iceoryx2's Python bindings: join the run,
follow the orchestrator's control, tell the status, and run the cycle (lock-step or concurrent)
for any robot that can apply a strategy for one episode.

A robot is an object with
    n_genes                       genes of a strategy (the walk: six phases)
    perception()                  what the robot senses now (a list of floats)
    episode(genes) -> Outcome     one episode in the world, from the current perception

`serve(robot, args)` is the whole process: `python -m mdb_env.mujoco run --prefix P --config C
--run-dir D` calls it.
"""
import ctypes
import dataclasses
import json
import os
import signal
import struct
import sys
import time

import iceoryx2 as iox

from . import messages as m

from .messages import EXIT_REFUSED, HEARTBEAT, MAX_PORTS, PAIR_LOG_FORMAT, PAIR_LOG_MAGIC, TICK, TOPICS

# The pair log (shared/node/src/checkpoint.rs): magic, format digit, experiment fingerprint.
PAIR_LOG_HEADER = 16


class Refused(Exception):
    """An error a restart cannot mend (a task this environment does not do, a foreign checkpoint)."""


@dataclasses.dataclass
class Outcome:
    """One episode: what was sensed before and after, the internal state, and the records."""

    before: list
    after: list
    internal_state: float
    efficiency: float
    distance_to_cone: float
    cone: tuple
    max_tilt_deg: float
    physics_seconds: float
    trajectory: list  # (t s, x m, y m, heading rad) samples


class Channel:
    """One node of the run `prefix` as the environment role: its inbox, its ports."""

    def __init__(self, prefix):
        cfg = iox.config.default()
        cfg.global_cfg.prefix = iox.FileName.new(prefix)
        self.node = (
            iox.NodeBuilder.new()
            .name(iox.NodeName.new("mdb-environment"))
            .config(cfg)
            .signal_handling_mode(iox.SignalHandlingMode.Disabled)
            .create(iox.ServiceType.Ipc)
        )
        self.inbox = self._event("environment").listener_builder().create()
        self._notifiers = {}

    def _event(self, role):
        return (
            self.node.service_builder(iox.ServiceName.new(f"mdb/inbox/{role}"))
            .event()
            .max_notifiers(MAX_PORTS * 4)
            .max_listeners(MAX_PORTS)
            .max_nodes(MAX_PORTS * 2)
            .open_or_create()
        )

    def _pubsub(self, topic):
        payload, _, buffer, history = TOPICS[topic]
        return (
            self.node.service_builder(iox.ServiceName.new(f"mdb/{topic}"))
            .publish_subscribe(payload)
            .history_size(history)
            .subscriber_max_buffer_size(buffer)
            .max_publishers(MAX_PORTS)
            .max_subscribers(MAX_PORTS)
            .max_nodes(MAX_PORTS * 2)
            .open_or_create()
        )

    def publisher(self, topic):
        notifiers = [self._event(role).notifier_builder().create() for role in TOPICS[topic][1]]
        return Outlet(self._pubsub(topic).publisher_builder().create(), notifiers)

    def subscriber(self, topic):
        _, subscribers, buffer, history = TOPICS[topic]
        assert "environment" in subscribers, f"the environment does not subscribe to {topic}"
        return Inlet(self._pubsub(topic).subscriber_builder().buffer_size(buffer).history_request(history).create())

    def wait(self, seconds):
        """Sleeps until the inbox is notified or `seconds` pass; True if notified."""
        notified = False
        if seconds > 1e-6:
            try:
                notified = len(self.inbox.timed_wait(iox.Duration.from_micros(int(seconds * 1e6)))) > 0
            except iox.ListenerWaitError:
                pass  # cut short by a signal: the caller looks at its flags and deadlines
        # Drain coalesced notifications so the next wait really sleeps.
        notified = len(self.inbox.try_wait()) > 0 or notified
        return notified


class Outlet:
    """A publisher that wakes every subscribing role after each send."""

    def __init__(self, publisher, notifiers):
        self.publisher, self.notifiers = publisher, notifiers

    def send(self, msg):
        self.publisher.send_copy(msg)
        for n in self.notifiers:
            n.notify()

    def resync(self):
        """Connects subscribers that joined since the last send (a restarted role), and wakes them."""
        self.publisher.update_connections()
        for n in self.notifiers:
            n.notify()


class Inlet:
    """A subscriber; samples that fail validation are dropped and counted."""

    def __init__(self, subscriber):
        self.subscriber = subscriber
        self.invalid = 0

    def drain(self, check):
        out = []
        while True:
            sample = self.subscriber.receive()
            if sample is None:
                return out
            msg = type(sample.payload().contents).from_buffer_copy(sample.payload().contents)
            sample.delete()
            try:
                check(msg)
                out.append(msg)
            except m.Invalid as e:
                self.invalid += 1
                print(f"dropped an invalid sample: {e}", file=sys.stderr, flush=True)


class Shell:
    """The role's link to the run: the control it follows and the status it tells (shell.rs)."""

    def __init__(self, channel):
        self.ch = channel
        self.control = channel.subscriber("control")
        self.status = channel.publisher("status")
        self.current = None
        self.sent_at = 0.0
        self.last_iteration = None
        self.shutdown = False
        self.resync = False
        self.parent = os.getppid()
        self.terminated = False
        for s in (signal.SIGTERM, signal.SIGINT):
            signal.signal(s, self._terminate)

    def _terminate(self, *_):
        self.terminated = True

    def orphaned(self):
        return os.getppid() != self.parent

    def report(self, state, iteration, waiting_on=0, invalid=0):
        now = (state, iteration, waiting_on, invalid)
        if now != self.current or time.monotonic() - self.sent_at >= HEARTBEAT:
            self.current, self.sent_at = now, time.monotonic()
            self.status.send(
                m.Status(
                    role=m.ROLES["environment"],
                    state=state,
                    pid=os.getpid(),
                    waiting_on=waiting_on,
                    iteration=iteration,
                    generation=0,
                    invalid_messages=invalid,
                )
            )

    def wait(self, seconds):
        """Sleeps, takes in the orchestrator's commands; False when the role must end."""
        self.ch.wait(min(seconds, TICK))
        for c in self.control.drain(m.validate_control):
            if c.command == m.RUN:
                # A repeated Run means a role restarted: its peers resend their history.
                self.resync |= self.last_iteration is not None
                self.last_iteration = c.last_iteration
            else:
                self.shutdown = True
        return not (self.terminated or self.shutdown or self.orphaned())


def die_with_parent():
    """SIGTERM when the orchestrator dies, even by SIGKILL (Linux's PR_SET_PDEATHSIG)."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)
    except (OSError, AttributeError):
        pass  # not Linux: the orphan check in Shell.wait still ends the role


# --- the run directory: the pair log and the checkpoint -------------------------------------


def _varint(n):
    """bincode 2's standard varint of an unsigned integer."""
    if n < 251:
        return bytes([n])
    if n < 1 << 16:
        return b"\xfb" + struct.pack("<H", n)
    if n < 1 << 32:
        return b"\xfc" + struct.pack("<I", n)
    return b"\xfd" + struct.pack("<Q", n)


def _read_varint(b, at):
    tag = b[at]
    if tag < 251:
        return tag, at + 1
    size, fmt = {251: (2, "<H"), 252: (4, "<I"), 253: (8, "<Q")}[tag]
    return struct.unpack_from(fmt, b, at + 1)[0], at + 1 + size


def encode_pair(iteration, before, genes, after, internal_state):
    """A StoredPair (shared/wire/src/pair.rs) as bincode 2 standard encodes it."""
    out = _varint(iteration)
    for values in (before, genes, after):
        out += _varint(len(values)) + struct.pack(f"<{len(values)}f", *values)
    return out + struct.pack("<f", internal_state)


class RunFiles:
    """The environment's files in the run directory: the pair log and its own checkpoint."""

    def __init__(self, run_dir, experiment):
        self.log = os.path.join(run_dir, "pairs.log")
        self.checkpoint = os.path.join(run_dir, "checkpoints", "environment.json")
        self.experiment = experiment
        os.makedirs(os.path.dirname(self.checkpoint), exist_ok=True)

    def header(self):
        return PAIR_LOG_MAGIC + bytes([ord("0") + PAIR_LOG_FORMAT]) + struct.pack("<Q", self.experiment)

    def append_pair(self, pair):
        record = encode_pair(pair.iteration, pair.sensed_before[: pair.n_sensed], pair.genes[: pair.n_genes],
                             pair.sensed_after[: pair.n_sensed], pair.internal_state)
        with open(self.log, "ab") as f:
            head = self.header() if f.tell() == 0 else b""
            f.write(head + struct.pack("<I", len(record)) + record)
            f.flush()
            os.fsync(f.fileno())

    def truncate_pairs(self, through):
        """Cuts the log back to the checkpoint: a torn last record, and pairs after `through`."""
        try:
            b = open(self.log, "rb").read()
        except FileNotFoundError:
            return
        if len(b) < PAIR_LOG_HEADER and self.header().startswith(b):
            keep = 0
        elif b[:PAIR_LOG_HEADER] != self.header():
            raise Refused(f"{self.log}: not the pair log of this experiment (header {b[:PAIR_LOG_HEADER]!r})")
        else:
            at = keep = PAIR_LOG_HEADER
            while at + 4 <= len(b):
                (n,) = struct.unpack_from("<I", b, at)
                if at + 4 + n > len(b) or n == 0:
                    break
                iteration, _ = _read_varint(b, at + 4)
                if iteration > through:
                    break
                at += 4 + n
                keep = at
            if keep == PAIR_LOG_HEADER:
                keep = 0
        if keep < len(b):
            with open(self.log, "r+b") as f:
                f.truncate(keep)
                os.fsync(f.fileno())

    def load(self):
        """The saved state, or None; a checkpoint that cannot be read is refused and left as it is."""
        try:
            text = open(self.checkpoint).read()
        except FileNotFoundError:
            return None
        try:
            saved = json.loads(text)
        except ValueError as e:
            raise Refused(f"{self.checkpoint}: damaged ({e}); it is left as it is")
        if saved.get("experiment") != self.experiment:
            raise Refused(
                f"{self.checkpoint}: the checkpoint of another experiment ({saved.get('experiment')}, "
                f"this run is {self.experiment})"
            )
        return saved

    def save(self, saved):
        tmp = self.checkpoint + ".tmp"
        with open(tmp, "w") as f:
            json.dump(dict(saved, experiment=self.experiment), f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.checkpoint)


# --- the cycle (environment/src/node.rs) ------------------------------------------------------


def _report(iteration, o, strategy_generation):
    r = m.EpisodeReport(
        iteration=iteration,
        strategy_generation=strategy_generation,
        efficiency=o["efficiency"],
        distance_to_cone=o["distance_to_cone"],
        cone_x=o["cone"][0],
        cone_y=o["cone"][1],
        cone_event=m.CONE_NONE,
        max_tilt_deg=o["max_tilt_deg"],
        physics_seconds=o["physics_seconds"],
    )
    traj = o["trajectory"]
    step = max(1, -(-len(traj) // m.MAX_TRAJECTORY))
    for i, s in enumerate(traj[::step][: m.MAX_TRAJECTORY]):
        r.trajectory[i][:] = [float(v) for v in s]
        r.n_trajectory = i + 1
    return r


def _pair(iteration, p, stale):
    msg = m.ActionPerceptionPair(iteration=iteration, n_sensed=len(p["before"]), n_genes=len(p["genes"]),
                                 internal_state=p["internal_state"], stale=int(stale))
    msg.sensed_before[: len(p["before"])] = p["before"]
    msg.genes[: len(p["genes"])] = p["genes"]
    msg.sensed_after[: len(p["after"])] = p["after"]
    return msg


def _perception(iteration, sensed):
    msg = m.Perception(iteration=iteration, n_sensed=len(sensed))
    msg.sensed[: len(sensed)] = sensed
    return msg


def run(robot, cfg, prefix, run_dir, experiment):
    """The environment role until shut down. Lock-step: episode k applies strategy k. Concurrent:
    episodes back to back, each with the newest strategy at its start (stale when no new one came
    since the last episode), paced to `realtime` x the simulated time if set; with `fresh_seconds`,
    waiting between episodes up to that long for a strategy whose world model learnt the last one."""
    concurrent = cfg.get("cycle", "lock-step") == "concurrent"
    realtime = float(cfg.get("realtime", 0.0))
    fresh_wait = float(cfg.get("fresh_seconds", 0.0))
    timeout = float(cfg["timeouts"]["peer_seconds"])
    shell = Shell(Channel(prefix))
    strategies = shell.ch.subscriber("strategy")
    perception_out = shell.ch.publisher("perception")
    pairs_out = shell.ch.publisher("pairs")
    episodes_out = shell.ch.publisher("episode")
    files = RunFiles(run_dir, experiment) if run_dir else None
    iteration, last = 0, None
    if files:
        saved = files.load()
        if saved:
            iteration, last = saved["iteration"], saved["last"]
            robot.restore(saved["robot"])
        files.truncate_pairs(iteration)
    current, rejected, started, since = None, 0, False, time.monotonic()
    applied = last["strategy_generation"] if last else None

    def check(s):
        m.validate_strategy(s, robot.n_genes)

    def knows(s, nxt):
        # The strategy was evolved on a world model that learnt the episode before `nxt`.
        return s.world_model_iteration + 1 >= nxt

    shell.report(m.READY, 0)
    while True:
        go_on = concurrent and current is not None and shell.last_iteration is not None and iteration < shell.last_iteration
        pause = 0.0
        if go_on and not knows(current, iteration + 1):
            pause = max(0.0, fresh_wait - (time.monotonic() - since))
        if not shell.wait(pause if go_on else timeout):
            break
        if shell.last_iteration is None:
            continue
        nxt = iteration + 1
        if not started:
            started = True
            if last:
                # Restarted: what the last iteration published may not have gone out.
                pairs_out.send(_pair(iteration, last["pair"], last["stale"]))
                episodes_out.send(_report(iteration, last, last["strategy_generation"]))
            perception_out.send(_perception(nxt, robot.perception()))
            since = time.monotonic()
        if shell.resync:
            shell.resync = False
            for o in (pairs_out, episodes_out, perception_out):
                o.resync()
        fresh = None
        for s in strategies.drain(check):
            if s.iteration == nxt:
                fresh = s
            if current is None or s.iteration >= current.iteration:
                current = s
        invalid = strategies.invalid + rejected + shell.control.invalid
        if nxt > shell.last_iteration:
            shell.report(m.DONE, nxt - 1, 0, invalid)
            continue
        stale_ok = time.monotonic() - since > timeout and current is not None
        if concurrent and current is not None and not knows(current, nxt) and time.monotonic() - since < fresh_wait:
            shell.report(m.WAITING, nxt - 1, m.bit("strategy-evolver"), invalid)
            continue
        if concurrent and current is not None:
            strategy, stale = current, applied == current.generation
        elif fresh is not None:
            strategy, stale = fresh, False
        elif stale_ok:
            strategy, stale = current, True
        else:
            late = time.monotonic() - since > timeout
            shell.report(m.PEER_LATE if late else m.WAITING, nxt - 1, m.bit("strategy-evolver"), invalid)
            continue
        shell.report(m.WORKING, nxt, 0, invalid)
        t0 = time.monotonic()
        genes = [float(g) for g in strategy.genes[: strategy.n_genes]]
        o = robot.episode(genes)
        if concurrent and realtime > 0:
            # A robot's episode takes its time: the evolvers think meanwhile.
            pace = o.trajectory[-1][0] / realtime
            while time.monotonic() - t0 < pace and not (shell.terminated or shell.orphaned()):
                time.sleep(min(0.02, pace - (time.monotonic() - t0)))
        applied = strategy.generation
        record = dict(dataclasses.asdict(o), pair=dict(before=o.before, genes=genes, after=o.after,
                                                      internal_state=o.internal_state),
                      stale=stale, strategy_generation=strategy.generation)
        pair = _pair(nxt, record["pair"], stale)
        report = _report(nxt, record, strategy.generation)
        iteration = nxt
        # On disk before anyone acts on it: the pair in the log, then the state with this
        # iteration's outputs, which a restarted environment sends again.
        if files:
            files.append_pair(pair)
            files.save({"iteration": iteration, "robot": robot.state(), "last": record})
        pairs_out.send(pair)
        episodes_out.send(report)
        if nxt < shell.last_iteration:
            perception_out.send(_perception(nxt + 1, robot.perception()))
        since = time.monotonic()
        shell.report(m.WAITING, nxt, m.bit("strategy-evolver"), invalid)
    invalid = strategies.invalid + rejected + shell.control.invalid
    shell.report(m.DONE, iteration, 0, invalid)


def serve(make_robot, argv=None, about=""):
    """The whole process: `PROGRAM [its options] run --prefix P --config C [--run-dir D]`.
    `make_robot(cfg, options)` builds the robot from the run's config.toml; a `Refused` error
    ends the process with the exit status that tells the supervisor a restart cannot help."""
    import argparse
    import tomllib

    p = argparse.ArgumentParser(description=about)
    make_robot.add_arguments(p)
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("run", help="join a run's cycle over iceoryx2 (started by the orchestrator)")
    r.add_argument("--prefix", required=True)
    r.add_argument("--config", required=True)
    r.add_argument("--run-dir")
    a = p.parse_args(argv)
    die_with_parent()
    name = p.prog
    try:
        with open(a.config, "rb") as f:
            cfg = tomllib.load(f)
        experiment = os.environ.get("MDB_EXPERIMENT")
        if a.run_dir and experiment is None:
            raise Refused("MDB_EXPERIMENT is not set: the orchestrator gives the run's experiment to its environment")
        robot = make_robot(cfg, a)
        run(robot, cfg, a.prefix, a.run_dir, int(experiment or 0))
    except Refused as e:
        print(f"{name}: error: {e}", file=sys.stderr, flush=True)
        sys.exit(EXIT_REFUSED)
    except Exception as e:  # noqa: BLE001 - said in the role's log; the supervisor restarts it
        print(f"{name}: error: {type(e).__name__}: {e}", file=sys.stderr, flush=True)
        sys.exit(1)
