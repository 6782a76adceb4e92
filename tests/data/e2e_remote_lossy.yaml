# The multi-host test's second run (tests/test_multi_host.py): e2e_remote.yaml cut to 6 s, run over
# a link that also loses 1 % of its packets, to show the lock step holds across a lossy network.
base: e2e_remote.yaml
name: e2e_remote_lossy
description: end-to-end test scenario over a lossy link between two machines (network namespaces), 4 robots, 6 s
duration: 6.0
