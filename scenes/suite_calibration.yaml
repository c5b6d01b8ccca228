# Calibration benchmark dataset of SR-3000 camera units (`simbench generate scenes/suite_calibration.yaml
# --units 0-9 --seeds 0 -o DIR`): per unit, what a calibration method may fit on (split: fit) and the
# recordings it is scored on (split: heldout, rendered at seed + 1000). See the README's
# "Calibration benchmark datasets" section and the card the command writes (DIR/README.md).
#
#   ledfield      the LED test field, 35 stations x 2 frames (geometric self-calibration)
#   checkerboard  a printed chessboard, 20 stations x 2 frames (geometric calibration on known targets)
#   trackline     plate stepped 0.5 -> 7.4 m, 2 frames a step (cyclic error, reflectivity)
#   wall          wall at 2.463 m, 20 frames (FPN map)
#   warmup        the wall from power-on for 15 min, a frame every 10 s (warm-up drift)
#   trackline_heldout, wall_heldout, walk_one_heldout: scored on
name: calibration
scenes:
  - {name: ledfield, scene: ledfield_sr3000.yaml, split: fit}
  - {name: checkerboard, scene: checkerboard_sr3000.yaml, split: fit}
  - {name: trackline, scene: dataset_trackline_sr3000.yaml, split: fit}
  - {name: wall, scene: wall_sr3000.yaml, frames: 20, split: fit}
  - {name: warmup, scene: warmup_sr3000.yaml, frames: 91, split: fit}
  - {name: trackline_heldout, scene: dataset_trackline_sr3000.yaml, split: heldout}
  - {name: wall_heldout, scene: wall_sr3000.yaml, frames: 20, split: heldout}
  - {name: walk_one_heldout, scene: walk_one.yaml, frames: 30, split: heldout}
