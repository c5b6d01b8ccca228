# The default bench suite (`make demo`, `simbench bench`): the calibration scenes of the
# SR-3000 and the SR-2 and the people scenes, with reduced frame counts so the whole suite
# renders, processes and scores in a few minutes on two cores.
#
# Each entry names its scene file (relative to this file), the seed, the frames rendered
# (`simbench render --frames`), and the stages that process it:
#   decode    decode the raw taps and score the distance against the true range
#   distance  rimproc calibrate distance (track line + wall for the FPN map), scored on a
#             recording of another seed (holdout_seed, default seed + 1000)
#   warmup    rimproc calibrate warmup, scored on a held-out recording
#   geometry  rimproc calibrate geometry (LED field), scored against the true intrinsics
#   tracking  rimproc track with each method (condensation, threshold), scored against the
#             true boxes and body centres
# `seeds: N` runs an entry at N seeds (seed, seed + 1, ...): here only the cheap scenes run at
# several seeds, so that `make demo` stays within its time; scenes/suite_full.yaml runs more.
name: default
scenes:
  - {name: wall_sr3000, scene: wall_sr3000.yaml, seed: 21, seeds: 5, frames: 20, stages: [decode]}
  - {name: trackline_sr3000, scene: trackline_sr3000.yaml, seed: 11, stages: [decode, distance], wall: wall_sr3000}
  - {name: warmup_sr3000, scene: warmup_sr3000.yaml, seed: 31, stages: [warmup]}
  - {name: wall_sr2, scene: wall_sr2.yaml, seed: 21, seeds: 5, frames: 20, stages: [decode]}
  - {name: trackline_sr2, scene: trackline_sr2.yaml, seed: 11, stages: [decode, distance], wall: wall_sr2}
  - {name: warmup_sr2, scene: warmup_sr2.yaml, seed: 31, stages: [warmup]}
  - {name: ledfield_sr2, scene: ledfield_sr2.yaml, seed: 41, stages: [geometry]}
  # the people scenes are tracked with the SR-3000 distance calibration fitted above (the
  # realistic pipeline: calibrate, then track); the nominal /camera gives the intrinsics
  - {name: walk_one, scene: walk_one.yaml, seed: 51, seeds: 3, frames: 30, stages: [decode, tracking],
     methods: [condensation, threshold], calibration_from: trackline_sr3000}
  - {name: walk_cross, scene: walk_cross.yaml, seed: 61, stages: [decode, tracking],
     methods: [condensation, threshold], calibration_from: trackline_sr3000}
