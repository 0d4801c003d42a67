"""Small valid documents that the hostile-input tests (tests/io, tests/cli) break one way each."""

#: a two-state machine with one parameter and one transition
MACHINE = """[parameters]
speed = 0.0
[states.idle]
clip = "idle"
[states.walk]
clip = "walk"
[[transitions]]
from = "idle"
to = "walk"
conditions = "speed > 0.5"
"""
