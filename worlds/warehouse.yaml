# A warehouse hall with three rows of pallet-rack shelving (meshes/shelf.obj), a cross aisle between the row
# halves, pallets and crates in the aisles and steel pillars. Start in the south-west corner, goal in the north-east
# aisle: the robot must find the cross aisle and dodge the pallets. The shelves are see-through below the boards.
name: warehouse
start: [1.0, 1.3, 0.0]
goal: [14.8, 10.6]
goal_tolerance_m: 0.5
timeout_s: 180
bounds: [0.0, 0.0, 16.0, 12.0]
lighting: {direction: [-0.2, 0.3, 1.0], ambient: 0.58, diffuse: 0.38, specular: 0.04}
ground: {pattern: noise, colors: [[0.52, 0.52, 0.5], [0.4, 0.4, 0.39], [0.6, 0.59, 0.55]], strength: 0.75, scale_m: 3.0}
surfaces:
  concrete_wall: {pattern: noise, colors: [[0.72, 0.72, 0.7], [0.62, 0.62, 0.6]], strength: 0.2, scale_m: 2.0}
  cladding: {pattern: plain, colors: [[0.55, 0.62, 0.68]], strength: 0.08, scale_m: 1.0}
  rack: {pattern: noise, colors: [[0.85, 0.45, 0.12], [0.2, 0.3, 0.55], [0.7, 0.7, 0.7]], strength: 0.9, scale_m: 0.6}
  pallet_wood: {pattern: wood, colors: [[0.7, 0.55, 0.35], [0.58, 0.44, 0.28]], strength: 0.8, scale_m: 0.8}
  cardboard: {pattern: noise, colors: [[0.66, 0.5, 0.32], [0.56, 0.42, 0.26], [0.75, 0.62, 0.42]], strength: 0.7, scale_m: 0.5}
  pillar_steel: {pattern: noise, colors: [[0.85, 0.75, 0.15], [0.2, 0.2, 0.2]], strength: 0.9, scale_m: 0.4}
  bin_blue: {pattern: plain, colors: [[0.15, 0.3, 0.6]], strength: 0.25, scale_m: 0.5}
obstacles:
  - {name: wall_south, wall: {from: [0, 0], to: [16, 0], thickness: 0.2, height: 4.0}, surface: concrete_wall}
  - {name: wall_east, wall: {from: [16, 0], to: [16, 12], thickness: 0.2, height: 4.0}, surface: cladding}
  - {name: wall_north, wall: {from: [16, 12], to: [0, 12], thickness: 0.2, height: 4.0}, surface: concrete_wall}
  - {name: wall_west, wall: {from: [0, 12], to: [0, 0], thickness: 0.2, height: 4.0}, surface: cladding}
  # Shelf rows at y = 3, 6, 9: two shelves west of the cross aisle (x 2.0-6.8), two east of it (x 8.8-13.6).
  - {name: shelf_a1, mesh: {file: meshes/shelf.obj}, position: [3.2, 3.0], surface: rack}
  - {name: shelf_a2, mesh: {file: meshes/shelf.obj}, position: [5.6, 3.0], surface: rack}
  - {name: shelf_a3, mesh: {file: meshes/shelf.obj}, position: [10.0, 3.0], surface: rack}
  - {name: shelf_a4, mesh: {file: meshes/shelf.obj}, position: [12.4, 3.0], surface: rack}
  - {name: shelf_b1, mesh: {file: meshes/shelf.obj}, position: [3.2, 6.0], surface: rack}
  - {name: shelf_b2, mesh: {file: meshes/shelf.obj}, position: [5.6, 6.0], surface: rack}
  - {name: shelf_b3, mesh: {file: meshes/shelf.obj}, position: [10.0, 6.0], surface: rack}
  - {name: shelf_b4, mesh: {file: meshes/shelf.obj}, position: [12.4, 6.0], yaw: 3.14159, surface: rack}
  - {name: shelf_c1, mesh: {file: meshes/shelf.obj}, position: [3.2, 9.0], surface: rack}
  - {name: shelf_c2, mesh: {file: meshes/shelf.obj}, position: [5.6, 9.0], yaw: 3.14159, surface: rack}
  - {name: shelf_c3, mesh: {file: meshes/shelf.obj}, position: [10.0, 9.0], surface: rack}
  - {name: shelf_c4, mesh: {file: meshes/shelf.obj}, position: [12.4, 9.0], surface: rack}
  # A row end closed by a wall of stacked goods: the east ends of rows a and b are blocked to the east wall.
  - {name: stack_east_a, box: {size: [1.2, 0.8, 1.6]}, position: [15.2, 3.0], surface: cardboard}
  - {name: stack_east_b, box: {size: [1.2, 0.8, 1.6]}, position: [15.2, 6.0], surface: cardboard}
  # Pillars along the cross aisle's edges.
  - {name: pillar_1, box: {size: [0.3, 0.3, 4.0]}, position: [7.0, 4.5], surface: pillar_steel}
  - {name: pillar_2, box: {size: [0.3, 0.3, 4.0]}, position: [8.6, 7.5], surface: pillar_steel}
  # Pallets and crates in the aisles.
  - {name: pallet_1, box: {size: [1.2, 0.8, 0.15]}, position: [4.5, 1.6], surface: pallet_wood}
  - {name: crates_1, box: {size: [1.1, 0.75, 0.7]}, position: [4.5, 1.6, 0.5], surface: cardboard}
  - {name: pallet_2, box: {size: [1.2, 0.8, 0.15]}, position: [7.9, 6.2], yaw: 1.5708, surface: pallet_wood}
  - {name: crates_2, box: {size: [0.7, 1.0, 0.9]}, position: [7.9, 6.2, 0.6], surface: cardboard}
  - {name: pallet_3, box: {size: [1.2, 0.8, 0.15]}, position: [11.2, 10.4], surface: pallet_wood}
  - {name: crates_3, box: {size: [0.6, 0.6, 0.6]}, position: [11.0, 10.4, 0.45], yaw: 0.3, surface: cardboard}
  - {name: bin_1, cylinder: {radius: 0.3, height: 0.8}, position: [9.6, 7.4], surface: bin_blue}
  - {name: bin_2, cylinder: {radius: 0.3, height: 0.8}, position: [13.2, 10.9], surface: bin_blue}
  - {name: loose_box, box: {size: [0.5, 0.4, 0.35]}, position: [7.4, 2.3], yaw: 0.6, surface: cardboard}
