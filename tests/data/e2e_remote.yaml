# The multi-host test's run (tests/test_multi_host.py): e2e_epuck.yaml's four e-pucks, 20 s, no events.
base: e2e_epuck.yaml
name: e2e_remote
description: end-to-end test scenario for a run spread over two machines (network namespaces), 4 robots, 20 s
duration: 20.0
events: []
