"""An environment of the MDB in Python: the protocol of docs/protocol.md over iceoryx2's Python
bindings (`mdb_env.protocol`), and the MuJoCo hexapod with the walk task (`mdb_env.mujoco`).

`mdb_env.messages` needs only the standard library (ctypes); the rest needs requirements.txt.
"""
