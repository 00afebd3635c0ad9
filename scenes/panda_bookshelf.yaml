# Panda turns to a bookshelf on its right and reaches into a gap between books.
name: panda_bookshelf
description: >
  A bookshelf 0.62 m to the robot's right (-y), open towards the robot. The hand, pointing at
  the shelf with its fingers vertical, goes into the gap between two rows of books on the
  middle board.
robot: panda
start: ready
goal: {panda_joint1: -1.571, panda_joint2: 0.6, panda_joint3: 0.0, panda_joint4: -1.3,
       panda_joint5: 0.0, panda_joint6: 3.4, panda_joint7: -0.786}   # hand tcp ≈ (0, -0.85, 0.57)
obstacles:
  - {name: case_back,  type: box, size: [1.00, 0.02, 1.20], pose: {position: [0.0, -1.01, 0.60]}}
  - {name: case_left,  type: box, size: [0.02, 0.40, 1.20], pose: {position: [0.50, -0.82, 0.60]}}
  - {name: case_right, type: box, size: [0.02, 0.40, 1.20], pose: {position: [-0.50, -0.82, 0.60]}}
  - {name: board_low,  type: box, size: [0.98, 0.40, 0.02], pose: {position: [0.0, -0.82, 0.40]}}
  - {name: board_high, type: box, size: [0.98, 0.40, 0.02], pose: {position: [0.0, -0.82, 0.76]}}
  - {name: board_top,  type: box, size: [0.98, 0.40, 0.02], pose: {position: [0.0, -0.82, 1.19]}}
  # books standing on board_low (top surface z = 0.41), leaving a gap |x| < 0.11
  - {name: books_left,  type: box, size: [0.30, 0.22, 0.24], pose: {position: [0.30, -0.85, 0.53]}}
  - {name: books_right, type: box, size: [0.30, 0.22, 0.24], pose: {position: [-0.30, -0.85, 0.53]}}
  - {name: book_leaning, type: box, size: [0.03, 0.20, 0.25], pose: {position: [0.125, -0.85, 0.53], rpy: [0.0, 0.2, 0.0]}}
planner: {name: RRTConnect, time_limit: 5.0, seed: 0}
