"""The control callback's machine code is cached on disk (numba ``cache=True``): a second
process loads it instead of compiling it, and flies the same flight as the numpy path, bit for
bit (its run-time constants, offsets and the slot table's addresses, are this process's)."""

import hashlib
import subprocess
import sys

import numpy as np

from quadmfc import scenario
from quadmfc.flight import sim

ARGS = ("square", ["duration_s=0.3"])
CODE = f"""
import hashlib, numpy as np
from quadmfc import scenario
from quadmfc.flight import callback, sim
log = sim.fly(scenario.load(*{ARGS!r}), "ipd", engine="numba-callback")
digest = hashlib.sha256(b"".join(np.ascontiguousarray(log.data[k]).tobytes()
                                 for k in sorted(log.data))).hexdigest()
print(log.engine, callback._state["cfunc"].cache_hits, digest)
"""


def test_a_second_process_loads_the_callback_from_the_cache_and_flies_bit_for_bit():
    runs = [subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True,
                           check=True).stdout.split() for _ in range(2)]
    log = sim.fly(scenario.load(*ARGS), "ipd", engine="numpy")
    want = hashlib.sha256(b"".join(np.ascontiguousarray(log.data[k]).tobytes()
                                   for k in sorted(log.data))).hexdigest()
    for engine, _, digest in runs:  # the first may compile (an empty cache), then saves it
        assert engine == "numba-callback" and digest == want
    assert runs[1][1] == "1"  # loaded from numba's cache, not compiled
