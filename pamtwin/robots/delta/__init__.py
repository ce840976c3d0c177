"""The PAM-driven Delta robot's own code (``models/delta/robot.yaml`` names it): what cannot be data.

``kinematics``, ``params`` and ``trajectory`` are numpy only; ``pose`` assembles the closed chains at any
joint angles; ``twin`` (MuJoCo) is :class:`pamtwin.robot.twin.RobotTwin` with its closed chains and plate;
``drivers`` holds the Delta's drivers of the one loop (:func:`pamtwin.run.loop.run_loop`); ``log`` its
plate topic; ``metrics`` what a Delta user reads; ``run`` its part of a run; ``render`` its part of a
render.  Which of these answer the generic stages' questions is data: the ``hooks`` of its ``robot.yaml``.
"""
