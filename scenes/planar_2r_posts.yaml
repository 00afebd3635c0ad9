# A planar 2R arm (robots/planar_2r.yaml) between two posts and a wall: the C-space is a torus
# along joint1 (continuous) and the C-obstacles are the images of the posts (cf. Siciliano et
# al., Fig. 12.4). `manipplan cspace scenes/planar_2r_posts.yaml --png cspace.png` draws it.
name: planar_2r_posts
description: >
  Planar 2R arm swings from the right side to the upper left, around a post next to its
  shoulder; the shorter way is blocked, so the grid search goes around.
robot: planar_2r
start: {joint1: -0.3, joint2: 0.4}
goal: {joint1: 2.2, joint2: -0.6}
obstacles:
  - name: post
    type: box
    size: [0.15, 0.15, 0.3]
    pose: {position: [0.35, 0.45, 0.0]}
  - name: wall
    type: box
    size: [0.1, 0.6, 0.3]
    pose: {position: [-0.7, -0.3, 0.0]}
  - name: pillar
    type: cylinder
    radius: 0.08
    length: 0.3
    pose: {position: [0.05, -0.75, 0.0]}
planner:
  name: GridAstar
  time_limit: 5.0
