"""Gymnasium environments over the batch: ``import quadmfc.envs`` registers
``quadmfc/Track-v0``, any scenario as a tracking task (needs ``gymnasium``, in the ``test``
extra).

``gymnasium.make("quadmfc/Track-v0", scenario="square", overrides=["duration_s=10"])`` is one
environment (:class:`TrackEnv`); ``gymnasium.make_vec("quadmfc/Track-v0", num_envs=1024,
vectorization_mode="vector_entry_point", ...)`` the native vector environment
(:class:`TrackVectorEnv`, next-step autoreset). Their arguments: ``scenario``, ``overrides``,
``mode`` (``"attitude"`` or ``"rotors"``), ``lookahead_s``, ``effort_weight``, ``penalty``,
``randomize`` (``["payload.mass_kg=uniform:0:0.3", ...]``). Observations, actions, reward and
episodes: :mod:`quadmfc.envs.tasks`; the docs' page "Learning" has the tables.
"""

from gymnasium.envs.registration import register, registry

from quadmfc.envs.track import TrackEnv, TrackVectorEnv

__all__ = ["ID", "TrackEnv", "TrackVectorEnv"]

ID = "quadmfc/Track-v0"

if ID not in registry:
    register(id=ID, entry_point="quadmfc.envs.track:TrackEnv",
             vector_entry_point="quadmfc.envs.track:TrackVectorEnv")
