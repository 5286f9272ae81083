"""A small batch over payload mass: five flights in one MuJoCo Batch, the PD's sag against
the closed form (m_true / m_nominal - 1) g / k_p.

    python examples/payload_batch.py
"""

import numpy as np

import quadmfc

s = quadmfc.load("hover", ["start.on_floor=false", "start.position_m=[0, 0, 1]",
                           "disturbance=[]", "duration_s=12"])
masses = np.linspace(0.0, 0.2, 5)
log = quadmfc.fly(s, "pd", n=len(masses), payload_mass_kg=masses)
kp_z, m_nom = s.controller["pd"].params.kp[2], s.limits.nominal_mass_kg
for i, m in enumerate(masses):
    sag = -quadmfc.evaluate(log, i)["steady_state_error"]["z"]
    theory = ((log.vehicle.mass_kg + m) / m_nom - 1) * 9.81 / kp_z
    print(f"payload {m:.2f} kg: sag {sag:.4f} m, closed form {theory:.4f} m")
