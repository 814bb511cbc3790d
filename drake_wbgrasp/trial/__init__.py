"""One trial: the grasp diagram, its run, its log and how it ended.

The diagram that plugs the controller, the sequencer and the logger into a
station (`diagram`), the trial's random start (`starts`), the runner
(`runner`) and what it returns (`result`), the probe logger (`logger`), the
final grasp's outcome (`outcome`) and the physical hold test (`hold_test`).
"""
