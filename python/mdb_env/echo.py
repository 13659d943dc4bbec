"""The echo side of `orchestrator bench --echo-python PYTHON`: the round trip between the Rust
orchestrator and a Python process over iceoryx2's Python bindings, beside the Rust one
(shared/node/src/latency.rs). As the environment of the run `--prefix`, it answers every
`Control` with a `Status` carrying its `last_iteration`, asleep on its inbox in between, until
told to shut down or 5 s of silence.
"""
import argparse
import os

from . import messages as m
from .protocol import Channel


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m mdb_env.echo", description=__doc__.split("\n\n")[0])
    p.add_argument("--prefix", required=True, help="the run's iceoryx2 prefix (the bench makes one)")
    a = p.parse_args(argv)
    ch = Channel(a.prefix)
    inbox = ch.subscriber("control")
    out = ch.publisher("status")
    reply = m.Status(role=m.ROLES["environment"], state=m.READY, pid=os.getpid(), waiting_on=0, iteration=0,
                     generation=0, invalid_messages=0)
    out.send(reply)
    while ch.wait(5.0):
        for c in inbox.drain(m.validate_control):
            if c.command == m.SHUTDOWN:
                return
            reply.iteration = c.last_iteration
            out.send(reply)


if __name__ == "__main__":
    main()
