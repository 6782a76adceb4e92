# One broadcast of one agent. The radio node overwrites `sender` with the id
# taken from the topic the packet arrived on, so no agent can speak for another.
std_msgs/Header header
uint32 sender
# sender's sequence number (to count losses and reordering)
uint32 seq
# sender's reference-point position (m), world frame
float64 x
float64 y
# number of neighbours the sender currently hears (inverse-degree / Metropolis weights)
uint32 degree
# estimator states as named blocks packed into `data`: block k has name
# layout_names[k] and layout_sizes[k] consecutive values, in order
string[] layout_names
uint32[] layout_sizes
float64[] data
# HMAC-SHA256 of the packet under the run's key (swarm_agent_pkg/core/signing.py); empty when
# the run has no key (one host)
uint8[] signature
