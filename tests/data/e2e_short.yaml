# The end-to-end scenario cut to 25 s with no events, for the tests that interrupt a run or
# kill one of its processes part-way (tests/test_end_to_end.py): they need a running swarm,
# not the goal change and the switch-off.
base: e2e_epuck.yaml
name: e2e_short
description: end-to-end test scenario, 25 s, no events
duration: 25.0
events: []
