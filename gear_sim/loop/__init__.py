"""The plant's sample loop without ROS: what the plant node wires to its topics and its executor.

:mod:`~gear_sim.loop.answers`
    which control answers which sample (:class:`AnswerMatcher`), and the wait for the answer to sample k.
:mod:`~gear_sim.loop.policy`
    the control to apply when the answer is late or missing: hold, decay, fail-safe (:class:`ControlPolicy`).
:mod:`~gear_sim.loop.schedule`
    real time: absolute deadlines, catch-up and the restart after an overrun (:class:`DeadlineSchedule`).
:mod:`~gear_sim.loop.startup`
    the start-up gates: which peers (controller, recorder) are still missing (:class:`StartGate`).
:mod:`~gear_sim.loop.progress`
    lockstep flow control: the recorder's reported progress and how far the plant is ahead of it.

Each takes the executor's ``spin_once`` (or the graph's counts) as a plain callable, so that it is
tested without DDS (test/test_sim_loop_*.py).
"""
