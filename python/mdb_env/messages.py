"""The messages of the MDB's topics as ctypes structures: the same `repr(C)` layout, field for
field, as shared/wire/src/messages.rs, and the same iceoryx2 type names, so a Python process
opens the very services the Rust roles use. docs/protocol.md is the contract; a test of the
Rust workspace (tests/tests/protocol.rs) checks these layouts against the Rust types.

Standard library only: importing this module needs neither iceoryx2 nor MuJoCo.
"""
import ctypes
import math

MAX_SENSED = 4
MAX_GENES = 8
MAX_LAYERS = 8
MAX_WEIGHTS = 512
MAX_TRAJECTORY = 512

u32, u64, f32 = ctypes.c_uint32, ctypes.c_uint64, ctypes.c_float


class _Message(ctypes.Structure):
    """A message: its iceoryx2 type name is `mdb::<class name>`, as the Rust `#[type_name]`."""

    @classmethod
    def type_name(cls):
        return f"mdb::{cls.__name__}"


class Perception(_Message):
    _fields_ = [("iteration", u64), ("n_sensed", u32), ("sensed", f32 * MAX_SENSED)]


class ActionPerceptionPair(_Message):
    _fields_ = [
        ("iteration", u64),
        ("n_sensed", u32),
        ("n_genes", u32),
        ("sensed_before", f32 * MAX_SENSED),
        ("genes", f32 * MAX_GENES),
        ("sensed_after", f32 * MAX_SENSED),
        ("internal_state", f32),
        ("stale", u32),
    ]


class CurrentModel(_Message):
    _fields_ = [
        ("iteration", u64),
        ("kind", u32),
        ("form", u32),
        ("n_layers", u32),
        ("layers", u32 * MAX_LAYERS),
        ("members", u32),
        ("n_weights", u32),
        ("weights", f32 * MAX_WEIGHTS),
        ("mse", f32),
        ("generation", u64),
    ]


class CurrentStrategy(_Message):
    _fields_ = [
        ("iteration", u64),
        ("n_genes", u32),
        ("genes", f32 * MAX_GENES),
        ("predicted_internal_state", f32),
        ("world_model_iteration", u64),
        ("internal_model_iteration", u64),
        ("world_model_generation", u64),
        ("internal_model_generation", u64),
        ("generation", u64),
    ]


class EpisodeReport(_Message):
    _fields_ = [
        ("iteration", u64),
        ("strategy_generation", u64),
        ("efficiency", f32),
        ("distance_to_cone", f32),
        ("cone_x", f32),
        ("cone_y", f32),
        ("cone_event", u32),
        ("max_tilt_deg", f32),
        ("physics_seconds", f32),
        ("n_trajectory", u32),
        ("trajectory", (f32 * 4) * MAX_TRAJECTORY),
    ]


class Control(_Message):
    _fields_ = [("command", u32), ("last_iteration", u64)]


class Status(_Message):
    _fields_ = [
        ("role", u32),
        ("state", u32),
        ("pid", u32),
        ("waiting_on", u32),
        ("iteration", u64),
        ("generation", u64),
        ("invalid_messages", u64),
    ]


# Topic: payload, subscribing roles (whose inboxes a publisher notifies), subscriber buffer,
# history (shared/wire/src/topics.rs). The environment's topics only.
TOPICS = {
    "perception": (Perception, ["strategy-evolver", "orchestrator"], 64, 1),
    "pairs": (ActionPerceptionPair, ["world-evolver", "internal-evolver", "strategy-evolver", "orchestrator"], 64, 1),
    "strategy": (CurrentStrategy, ["environment", "orchestrator"], 64, 1),
    "episode": (EpisodeReport, ["orchestrator"], 64, 0),
    "control": (Control, ["environment", "world-evolver", "internal-evolver", "strategy-evolver"], 16, 1),
    "status": (Status, ["orchestrator"], 256, 0),
}

# What Rust's shared/node/src/shell.rs, transport.rs, error.rs and checkpoint.rs use.
TICK = 0.5  # seconds a waiting role sleeps at most between looks at its deadlines
HEARTBEAT = 1.0  # a status is repeated at least this often
MAX_PORTS = 16  # publishers and subscribers a service admits (nodes: twice, notifiers: 4 x)
EXIT_REFUSED = 78  # an error a restart cannot mend: the supervisor stops the run
PAIR_LOG_MAGIC = b"MDBPAIR"
PAIR_LOG_FORMAT = 7

MESSAGES = [Perception, ActionPerceptionPair, CurrentModel, CurrentStrategy, EpisodeReport, Control, Status]

# The closed sets of codes (shared/wire/src/role.rs and messages.rs).
ROLES = {"environment": 0, "world-evolver": 1, "internal-evolver": 2, "strategy-evolver": 3, "orchestrator": 4}
RUN, SHUTDOWN = 1, 2
READY, WORKING, WAITING, PEER_LATE, DONE = 1, 2, 3, 4, 5
CONE_NONE = 0


def bit(role):
    """The role's bit in a Status's `waiting_on` mask."""
    return 1 << ROLES[role]


def layout():
    """What docs/protocol.md states, as this package has it: every message's type name, size,
    alignment and fields' (offset, size), the topics and the constants."""
    messages = {}
    for m in MESSAGES:
        messages[m.__name__] = {
            "type_name": m.type_name(),
            "size": ctypes.sizeof(m),
            "align": ctypes.alignment(m),
            "fields": {name: [getattr(m, name).offset, getattr(m, name).size] for name, _ in m._fields_},
        }
    topics = {f"mdb/{t}": {"payload": p.__name__, "subscribers": s, "buffer": b, "history": h}
              for t, (p, s, b, h) in TOPICS.items()}
    constants = {"max_ports": MAX_PORTS, "exit_refused": EXIT_REFUSED, "pair_log_format": PAIR_LOG_FORMAT,
                 "pair_log_magic": PAIR_LOG_MAGIC.decode(), "tick_ms": int(TICK * 1000),
                 "heartbeat_ms": int(HEARTBEAT * 1000)}
    return {"messages": messages, "topics": topics, "constants": constants}


class Invalid(ValueError):
    """A received message that failed validation: which message, which field, what was wrong."""


def _finite(message, field, values):
    for i, v in enumerate(values):
        if not math.isfinite(v):
            raise Invalid(f"invalid {message} message: field `{field}` has a non-finite value {v} at index {i}")


def validate_strategy(s, n_genes):
    """A CurrentStrategy's checks (Rust's `Validate`), plus the task's gene count."""
    if s.n_genes > MAX_GENES:
        raise Invalid(f"invalid CurrentStrategy message: field `n_genes` is {s.n_genes}, more than the capacity {MAX_GENES}")
    _finite("CurrentStrategy", "genes", s.genes[: s.n_genes])
    _finite("CurrentStrategy", "predicted_internal_state", [s.predicted_internal_state])
    if s.n_genes != n_genes:
        raise Invalid(f"invalid CurrentStrategy message: field `n_genes` is {s.n_genes}, the task has {n_genes} genes")


def validate_control(c):
    if c.command not in (RUN, SHUTDOWN):
        raise Invalid(f"invalid Control message: field `command` is {c.command}, not a known command")


if __name__ == "__main__":
    import json

    print(json.dumps(layout(), sort_keys=True))
