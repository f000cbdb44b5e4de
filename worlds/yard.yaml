# A fenced outdoor yard: a shed, a parked van, barrels, crates, tyres, rocks and two trees whose canopies hang above
# the robot. Start at the gate corner, goal across the yard behind the shed. Rich natural textures with a few
# weakly textured painted surfaces (the van, the shed door side).
name: yard
start: [1.2, 1.2, 0.6]
goal: [12.8, 10.6]
goal_tolerance_m: 0.6
timeout_s: 150
bounds: [0.0, 0.0, 14.0, 12.0]
lighting: {direction: [0.6, -0.4, 0.8], ambient: 0.55, diffuse: 0.45, specular: 0.05, color: [1.0, 0.97, 0.92]}
ground: {pattern: noise, colors: [[0.42, 0.4, 0.3], [0.3, 0.36, 0.2], [0.5, 0.47, 0.38], [0.26, 0.3, 0.18]], strength: 1.0, scale_m: 3.0}
surfaces:
  fence: {pattern: wood, colors: [[0.55, 0.42, 0.28], [0.42, 0.32, 0.22], [0.62, 0.5, 0.36]], strength: 0.9, scale_m: 1.5}
  shed_brick: {pattern: brick, colors: [[0.6, 0.32, 0.24], [0.5, 0.26, 0.2], [0.72, 0.68, 0.6]], strength: 0.9, scale_m: 1.2}
  van_paint: {pattern: plain, colors: [[0.85, 0.86, 0.88]], strength: 0.07, scale_m: 1.0}
  rust: {pattern: noise, colors: [[0.5, 0.25, 0.12], [0.35, 0.2, 0.12], [0.62, 0.38, 0.2]], strength: 1.0, scale_m: 0.5}
  blue_drum: {pattern: plain, colors: [[0.12, 0.28, 0.62]], strength: 0.3, scale_m: 0.5}
  crate_wood: {pattern: wood, colors: [[0.72, 0.58, 0.38], [0.6, 0.46, 0.3]], strength: 0.85, scale_m: 0.8}
  rubber: {pattern: noise, colors: [[0.12, 0.12, 0.12], [0.2, 0.2, 0.2]], strength: 0.8, scale_m: 0.3}
  stone: {pattern: noise, colors: [[0.5, 0.5, 0.48], [0.38, 0.37, 0.35], [0.6, 0.58, 0.55]], strength: 1.0, scale_m: 0.6}
  bark: {pattern: wood, colors: [[0.32, 0.24, 0.16], [0.22, 0.17, 0.12]], strength: 1.0, scale_m: 0.5}
  foliage: {pattern: noise, colors: [[0.12, 0.3, 0.1], [0.22, 0.45, 0.15], [0.08, 0.2, 0.06]], strength: 1.0, scale_m: 0.8}
  concrete: {pattern: noise, colors: [[0.66, 0.65, 0.62], [0.56, 0.55, 0.52]], strength: 0.4, scale_m: 1.0}
obstacles:
  # Fence around the yard (1.2 m), with the gate gap in the south fence near the start closed by a low kerb.
  - {name: fence_south, wall: {from: [0, 0], to: [14, 0], thickness: 0.08, height: 1.2}, surface: fence}
  - {name: fence_east, wall: {from: [14, 0], to: [14, 12], thickness: 0.08, height: 1.2}, surface: fence}
  - {name: fence_north, wall: {from: [14, 12], to: [0, 12], thickness: 0.08, height: 1.2}, surface: fence}
  - {name: fence_west, wall: {from: [0, 12], to: [0, 0], thickness: 0.08, height: 1.2}, surface: fence}
  # The shed blocks the direct line to the goal.
  - {name: shed, box: {size: [3.0, 2.4, 2.5]}, position: [10.5, 8.3], surface: shed_brick}
  - {name: van, box: {size: [4.6, 1.9, 1.9]}, position: [5.0, 9.6], yaw: 0.15, surface: van_paint}
  - {name: van_roof_box, box: {size: [1.2, 1.2, 0.1]}, position: [5.0, 9.6, 2.0], yaw: 0.15, surface: rust}
  - {name: barrel_1, cylinder: {radius: 0.3, height: 0.9}, position: [3.6, 3.2], surface: rust}
  - {name: barrel_2, cylinder: {radius: 0.3, height: 0.9}, position: [4.2, 3.5], surface: blue_drum}
  - {name: barrel_3, cylinder: {radius: 0.3, height: 0.9}, position: [3.9, 4.1], surface: rust}
  - {name: barrel_4, cylinder: {radius: 0.3, height: 0.9}, position: [8.6, 5.2], surface: blue_drum}
  - {name: crate_1, box: {size: [0.8, 0.8, 0.8]}, position: [6.3, 2.0], yaw: 0.4, surface: crate_wood}
  - {name: crate_2, box: {size: [0.8, 0.8, 0.8]}, position: [6.3, 2.0, 1.2], yaw: 0.9, surface: crate_wood}
  - {name: crate_3, box: {size: [1.2, 0.8, 0.6]}, position: [7.6, 4.0], yaw: -0.3, surface: crate_wood}
  - {name: crate_4, box: {size: [0.6, 0.6, 0.6]}, position: [11.5, 3.2], yaw: 0.7, surface: crate_wood}
  - {name: tyre_1, cylinder: {radius: 0.36, height: 0.25}, position: [2.4, 6.0], surface: rubber}
  - {name: tyre_2, cylinder: {radius: 0.36, height: 0.25}, position: [2.4, 6.0, 0.375], surface: rubber}
  - {name: tyre_3, cylinder: {radius: 0.36, height: 0.25}, position: [9.8, 2.0], roll: 1.5708, surface: rubber}
  - {name: rock_1, sphere: {radius: 0.45}, position: [5.6, 6.4, 0.15], surface: stone}
  - {name: rock_2, sphere: {radius: 0.3}, position: [12.2, 5.6, 0.1], surface: stone}
  - {name: rock_3, sphere: {radius: 0.25}, position: [1.5, 9.0, 0.1], surface: stone}
  - {name: tree_1_trunk, cylinder: {radius: 0.16, height: 3.0}, position: [8.0, 7.0], surface: bark}
  - {name: tree_1_canopy, sphere: {radius: 1.2}, position: [8.0, 7.0, 3.4], surface: foliage}
  - {name: tree_2_trunk, cylinder: {radius: 0.14, height: 2.6}, position: [3.0, 7.8], surface: bark}
  - {name: tree_2_canopy, sphere: {radius: 1.0}, position: [3.0, 7.8, 3.0], surface: foliage}
  - {name: slab, box: {size: [2.0, 1.0, 0.3]}, position: [12.0, 1.2], surface: concrete}
  - {name: pipe_stack, cylinder: {radius: 0.15, height: 3.0}, position: [10.0, 11.2, 0.15], pitch: 1.5708, surface: rust}
