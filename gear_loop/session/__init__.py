"""One recorded loop session: plant, controller and recorder as three processes, then the report.

* :mod:`~gear_loop.session.plan`: the options checked and every decision taken
  before a process starts (:class:`SessionPlan`, :func:`plan_from_args`).
* :mod:`~gear_loop.session.supervisor`: child processes, their process groups,
  stopping with escalation.
* :mod:`~gear_loop.session.monitor`: the ROS node that follows the plant's
  simulation time from the supervising process.
* :mod:`~gear_loop.session.run`: the sequence (:func:`run_session`).

The command is :mod:`gear_loop.cli.session`.
"""
