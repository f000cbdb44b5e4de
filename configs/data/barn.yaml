# BARN worlds for training: 230 of the 250 shipped BARN worlds, every one but the 20 that the closed-loop sweeps
# (configs/sweeps/barn-*.yaml) drive in, on the default ZED2-like rig and 64^3 ROI of configs/data/sim.yaml, so
# that a network trained on it can be judged in closed loop on worlds it never saw. The split is by world as in
# every dataset: about 10% of these BARN worlds are val, 10% test (`simnav eval --data DIR` scores them).
# Domain randomisation is the default, as in sim.yaml. Run:
#   simnav gen-data --config configs/data/barn.yaml --out $DATA/barn --workers 2
seed: 0
data:
  num_samples: 4800
  samples_per_world: 16
  weight_cluttered: 0.0
  weight_corridor: 0.0
  weight_office: 0.0
  weight_mesh: 0.0
  weight_barn: 1.0
  # Nearly always an obstacle at most 2 m from the footprint, as all through a BARN trial; half the poses face it
  # (often the field's boundary wall), half look along a random heading.
  near_obstacle_prob: 0.9
  near_max_m: 2.0
  barn_worlds: [
    2, 3, 4, 5, 7, 8, 9, 10, 11, 13, 15, 16, 17, 19, 20, 21, 22, 23, 25, 26, 28, 29, 31, 32, 33, 34, 35, 37,
    38, 39, 41, 43, 44, 45, 46, 47, 49, 50, 51, 52, 55, 56, 57, 58, 59, 61, 62, 63, 64, 67, 68, 69, 70, 71,
    73, 74, 75, 76, 77, 80, 81, 82, 83, 85, 86, 87, 88, 89, 91, 93, 94, 95, 97, 98, 99, 100, 101, 103, 104,
    106, 107, 109, 110, 111, 112, 113, 115, 116, 117, 119, 121, 122, 123, 124, 125, 127, 128, 129, 130, 133,
    134, 135, 136, 137, 139, 140, 141, 142, 145, 146, 147, 148, 149, 151, 152, 153, 154, 155, 158, 159, 160,
    161, 163, 164, 165, 166, 167, 169, 171, 172, 173, 175, 176, 177, 178, 179, 181, 182, 184, 185, 187, 188,
    189, 190, 191, 193, 194, 195, 197, 199, 200, 201, 202, 203, 205, 206, 207, 208, 211, 212, 213, 214, 215,
    217, 218, 219, 220, 223, 224, 225, 226, 227, 229, 230, 231, 232, 233, 236, 237, 238, 239, 241, 242, 243,
    244, 245, 247, 249, 250, 251, 253, 254, 255, 256, 257, 259, 260, 261, 262, 263, 265, 266, 267, 268, 269,
    271, 272, 273, 274, 275, 277, 278, 279, 280, 281, 283, 284, 285, 286, 287, 289, 290, 291, 292, 293, 295,
    296, 297, 298, 299]
