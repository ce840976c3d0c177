"""The PAM-driven Delta robot: kinematics, parameters, the Delta twin, trajectories, drivers and metrics.

``kinematics``, ``params`` and ``trajectory`` are numpy only; ``twin`` (MuJoCo)
wraps :class:`pamtwin.twin.core.Twin`, whose PAM physics binds to the six
muscles of ``models/delta/delta.xml``; ``drivers`` holds the Delta's drivers of the
one loop (:func:`pamtwin.run.loop.run_loop`); ``log`` the versioned per-axis
and plate topics; ``metrics`` what a Delta user reads.
"""
