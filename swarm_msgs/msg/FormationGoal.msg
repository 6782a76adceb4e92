# Formation goal for moment-statistics control (thesis Ch. 5), SI units.
# Moment order: [x, y, x^2, x*y, y^2] (m, m, m^2, m^2, m^2).
std_msgs/Header header
# goal moments f*
float64[] f_star
# diagonal of the gradient gain Gamma (same order as f_star), SI units
float64[] gamma_diag
# diagonal of the nonlinear damping Lambda (5.15, 5.32); empty = keep the agent's own
float64[] lambda_diag
# increases with every new goal so agents and logs can tell goals apart
uint32 goal_id
