# fig4_leaders.yaml with 20 % of the packet copies lost (independently per receiver).
base: fig4_leaders.yaml
name: fig4_leaders_loss
description: "Fig 4.2-4.3 with 20 % packet loss"
radio: {range: 1.0, loss: 0.2, latency: 0.0, jitter: 0.0}
