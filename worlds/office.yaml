# An open-plan office (y < 5) with a meeting room and a private office behind it (y > 5), reached through doors.
# The robot starts in the open-plan corner and must weave between desk clusters to the private office.
# Walls are painted (weak texture), as in real buildings; furniture and the floor carry richer texture.
name: office
start: [1.0, 1.0, 0.0]
goal: [10.3, 7.6]
goal_tolerance_m: 0.5
timeout_s: 150
bounds: [0.0, 0.0, 12.0, 9.0]
lighting: {direction: [0.3, -0.5, 1.0], ambient: 0.62, diffuse: 0.33, specular: 0.04}
ground: {pattern: tiles, colors: [[0.62, 0.6, 0.56], [0.5, 0.48, 0.45], [0.7, 0.68, 0.62]], strength: 0.7, scale_m: 2.0}
surfaces:
  paint_white: {pattern: plain, colors: [[0.86, 0.85, 0.8]], strength: 0.06, scale_m: 1.0}
  paint_blue: {pattern: plain, colors: [[0.45, 0.56, 0.7]], strength: 0.15, scale_m: 1.0}
  brick: {pattern: brick, colors: [[0.62, 0.3, 0.22], [0.5, 0.24, 0.18], [0.78, 0.72, 0.62]], strength: 0.9, scale_m: 1.2}
  oak: {pattern: wood, colors: [[0.6, 0.43, 0.26], [0.48, 0.33, 0.2], [0.7, 0.54, 0.35]], strength: 0.8, scale_m: 1.0}
  grey_metal: {pattern: noise, colors: [[0.55, 0.57, 0.6], [0.42, 0.44, 0.47]], strength: 0.35, scale_m: 0.5}
  fabric: {pattern: noise, colors: [[0.2, 0.25, 0.35], [0.3, 0.34, 0.45]], strength: 0.8, scale_m: 0.3}
  plant: {pattern: noise, colors: [[0.15, 0.35, 0.12], [0.25, 0.5, 0.2], [0.1, 0.22, 0.08]], strength: 1.0, scale_m: 0.4}
  pot: {pattern: noise, colors: [[0.55, 0.3, 0.2], [0.45, 0.25, 0.16]], strength: 0.5, scale_m: 0.3}
obstacles:
  # Outer walls (centre lines on the bounds; 0.1 m thick, 2.6 m high).
  - {name: wall_south, wall: {from: [0, 0], to: [12, 0], thickness: 0.1, height: 2.6}, surface: paint_white}
  - {name: wall_east, wall: {from: [12, 0], to: [12, 9], thickness: 0.1, height: 2.6}, surface: brick}
  - {name: wall_north, wall: {from: [12, 9], to: [0, 9], thickness: 0.1, height: 2.6}, surface: paint_white}
  - {name: wall_west, wall: {from: [0, 9], to: [0, 0], thickness: 0.1, height: 2.6}, surface: paint_blue}
  # Partition at y = 5 with two 1.0 m doors (x 2.5-3.5 into the meeting room, x 8.5-9.5 into the office).
  - {name: partition_a, wall: {from: [0, 5], to: [2.5, 5], thickness: 0.1, height: 2.6}, surface: paint_white}
  - {name: partition_b, wall: {from: [3.5, 5], to: [8.5, 5], thickness: 0.1, height: 2.6}, surface: paint_blue}
  - {name: partition_c, wall: {from: [9.5, 5], to: [12, 5], thickness: 0.1, height: 2.6}, surface: paint_white}
  - {name: partition_rooms, wall: {from: [6, 5], to: [6, 9], thickness: 0.1, height: 2.6}, surface: paint_white}
  # Open-plan desk clusters (solid desk bodies with modesty panels) and chairs.
  - {name: desk_1, box: {size: [1.4, 0.7, 0.75]}, position: [3.0, 1.4], surface: oak}
  - {name: desk_2, box: {size: [1.4, 0.7, 0.75]}, position: [3.0, 2.1], surface: oak}
  - {name: desk_3, box: {size: [1.4, 0.7, 0.75]}, position: [6.2, 2.9], surface: oak}
  - {name: desk_4, box: {size: [1.4, 0.7, 0.75]}, position: [6.2, 3.6], surface: oak}
  - {name: desk_5, box: {size: [1.4, 0.7, 0.75]}, position: [9.4, 1.6], yaw: 1.5708, surface: oak}
  - {name: chair_1, cylinder: {radius: 0.28, height: 0.9}, position: [2.6, 0.75], surface: fabric}
  - {name: chair_2, cylinder: {radius: 0.28, height: 0.9}, position: [3.5, 2.85], surface: fabric}
  - {name: chair_3, cylinder: {radius: 0.28, height: 0.9}, position: [6.0, 2.2], surface: fabric}
  - {name: chair_4, cylinder: {radius: 0.28, height: 0.9}, position: [10.15, 1.9], surface: fabric}
  - {name: filing_1, box: {size: [0.5, 0.6, 1.3]}, position: [0.35, 3.2], surface: grey_metal}
  - {name: filing_2, box: {size: [0.5, 0.6, 1.3]}, position: [0.35, 3.85], surface: grey_metal}
  - {name: printer, box: {size: [0.6, 0.5, 1.0]}, position: [11.6, 4.4], surface: grey_metal}
  - {name: column, box: {size: [0.4, 0.4, 2.6]}, position: [8.0, 4.0], surface: paint_white}
  - {name: plant_pot, cylinder: {radius: 0.22, height: 0.45}, position: [4.6, 4.4], surface: pot}
  - {name: plant_leaves, sphere: {radius: 0.42}, position: [4.6, 4.4, 0.85], surface: plant}
  # Meeting room: a table on legs (the robot could pass under it), chairs around it.
  - {name: meeting_table, mesh: {file: meshes/table.obj}, position: [3.0, 7.2], surface: oak}
  - {name: meeting_chair_1, cylinder: {radius: 0.26, height: 0.9}, position: [2.2, 6.3], surface: fabric}
  - {name: meeting_chair_2, cylinder: {radius: 0.26, height: 0.9}, position: [3.8, 6.3], surface: fabric}
  - {name: meeting_chair_3, cylinder: {radius: 0.26, height: 0.9}, position: [2.6, 8.1], surface: fabric}
  - {name: whiteboard, box: {size: [1.8, 0.04, 1.2]}, position: [3.0, 8.9, 1.4], surface: paint_white}
  # Private office: desk, bookcases, cabinet.
  - {name: office_desk, box: {size: [1.6, 0.8, 0.75]}, position: [8.0, 7.8], surface: oak}
  - {name: office_chair, cylinder: {radius: 0.28, height: 0.95}, position: [8.1, 6.95], surface: fabric}
  - {name: bookcase_1, box: {size: [1.0, 0.35, 1.9]}, position: [11.75, 6.2], yaw: 1.5708, surface: oak}
  - {name: bookcase_2, box: {size: [1.0, 0.35, 1.9]}, position: [6.25, 6.0], yaw: 1.5708, surface: oak}
  - {name: cabinet, box: {size: [0.8, 0.45, 1.1]}, position: [11.0, 8.7], surface: grey_metal}
