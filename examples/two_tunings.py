"""Compare two tunings of one controller kind: the paper's PD and a stiffer one, on the payload.

    python examples/two_tunings.py
"""

import quadmfc

s = quadmfc.load("payload", ["duration_s=12"])
s = quadmfc.with_controller(s, "pd_stiff", kind="pd", kp=[3.0, 3.0, 9.0], kd=[4.0, 4.0, 5.0])
for log in quadmfc.compare(s, ["pd", "pd_stiff"]):
    sag = quadmfc.evaluate(log)["steady_state_error"]["z"]
    print(f"{log.controller:9s} z sag {sag:+.3f} m")  # (0.916/0.716 - 1) g / k_p
