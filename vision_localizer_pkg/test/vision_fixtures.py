"""What the vision tests share: a small arena (four floor markers, three robots) and a 640 x 480 camera."""

ARENA_TEXT = """
dictionary: DICT_4X4_50
floor_markers:
  40: {x: -0.45, y: -0.3, size: 0.08}
  41: {x: 0.45, y: -0.3, size: 0.08}
  42: {x: 0.45, y: 0.3, size: 0.08}
  43: {x: -0.45, y: 0.3, size: 0.08}
robots:
  10: {robot_id: 0, size: 0.05, height: 0.052}
  11: {robot_id: 1, size: 0.05, height: 0.052}
  12: {robot_id: 2, size: 0.05, height: 0.052}
"""
#: the camera matrix and plumb_bob distortion of a 640 x 480 camera about 1 m above that arena
K = [[520.0, 0.0, 322.0], [0.0, 518.0, 239.0], [0.0, 0.0, 1.0]]
D = [-0.1, 0.02, 0.0004, -0.0002, 0.0]
