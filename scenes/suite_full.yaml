# The full bench suite: every scene of the design at its full length, every stage.
# Long (tens of minutes on two cores); run it on a cluster with --scheduler or --workers.
# Every scene at 5 seeds, the LED fields at 10 (the honesty of the reported sigmas).
name: full
seeds: 5
scenes:
  - {name: wall_sr3000, scene: wall_sr3000.yaml, seed: 21, stages: [decode]}
  - {name: trackline_sr3000, scene: trackline_sr3000.yaml, seed: 11, stages: [decode, distance], wall: wall_sr3000}
  - {name: dataset_trackline_sr3000, scene: dataset_trackline_sr3000.yaml, seed: 11, stages: [decode, distance], wall: wall_sr3000}
  - {name: warmup_sr3000, scene: warmup_sr3000.yaml, seed: 31, stages: [decode, warmup]}
  - {name: wall_sr2, scene: wall_sr2.yaml, seed: 21, stages: [decode]}
  - {name: trackline_sr2, scene: trackline_sr2.yaml, seed: 11, stages: [decode, distance], wall: wall_sr2}
  - {name: warmup_sr2, scene: warmup_sr2.yaml, seed: 31, stages: [decode, warmup]}
  - {name: ledfield_sr2, scene: ledfield_sr2.yaml, seed: 41, seeds: 10, stages: [geometry]}
  - {name: ledfield_sr3000, scene: ledfield_sr3000.yaml, seed: 41, seeds: 10, stages: [geometry]}
  - {name: checkerboard_sr3000, scene: checkerboard_sr3000.yaml, seed: 91, stages: [geometry]}
  - {name: walk_one, scene: walk_one.yaml, seed: 51, stages: [decode, tracking], calibration_from: trackline_sr3000}
  - {name: walk_one_25hz, scene: walk_one_25hz.yaml, seed: 52, stages: [decode, tracking], calibration_from: trackline_sr3000}
  - {name: walk_cross, scene: walk_cross.yaml, seed: 61, stages: [decode, tracking], calibration_from: trackline_sr3000}
  - {name: walk_sit, scene: walk_sit.yaml, seed: 71, stages: [decode, tracking], calibration_from: trackline_sr3000}
  - {name: walk_three_25hz, scene: walk_three_25hz.yaml, seed: 81, stages: [decode, tracking], calibration_from: trackline_sr3000}
  # what people do in a room: standing still, side by side, hidden for over a second, at the image edge, close
  # to the camera; each at the seed's 5 Hz and at 25 Hz
  - {name: stand_5hz, scene: stand_5hz.yaml, seed: 61, stages: [decode, tracking], calibration_from: trackline_sr3000}
  - {name: stand_25hz, scene: stand_25hz.yaml, seed: 161, stages: [decode, tracking], calibration_from: trackline_sr3000}
  - {name: side_by_side_5hz, scene: side_by_side_5hz.yaml, seed: 62, stages: [decode, tracking], calibration_from: trackline_sr3000}
  - {name: side_by_side_25hz, scene: side_by_side_25hz.yaml, seed: 162, stages: [decode, tracking], calibration_from: trackline_sr3000}
  - {name: three_hidden_5hz, scene: three_hidden_5hz.yaml, seed: 63, stages: [decode, tracking], calibration_from: trackline_sr3000}
  - {name: three_hidden_25hz, scene: three_hidden_25hz.yaml, seed: 163, stages: [decode, tracking], calibration_from: trackline_sr3000}
  - {name: edge_5hz, scene: edge_5hz.yaml, seed: 64, stages: [decode, tracking], calibration_from: trackline_sr3000}
  - {name: edge_25hz, scene: edge_25hz.yaml, seed: 164, stages: [decode, tracking], calibration_from: trackline_sr3000}
  - {name: near_5hz, scene: near_5hz.yaml, seed: 65, stages: [decode, tracking], calibration_from: trackline_sr3000}
  - {name: near_25hz, scene: near_25hz.yaml, seed: 165, stages: [decode, tracking], calibration_from: trackline_sr3000}
  # people scenes made after the tracker's rules: another camera position and room, a table-height camera at
  # 10 Hz, a child and a tall adult in dark clothes
  - {name: wall_cam_25hz, scene: wall_cam_25hz.yaml, seed: 301, stages: [decode, tracking], calibration_from: trackline_sr3000}
  - {name: low_cam_10hz, scene: low_cam_10hz.yaml, seed: 302, stages: [decode, tracking], calibration_from: trackline_sr3000}
  - {name: mixed_5hz, scene: mixed_5hz.yaml, seed: 303, stages: [decode, tracking], calibration_from: trackline_sr3000}
  # time and materials: the taps at their own instants (motion artefacts), skin, hair, retro-reflectors
  - {name: run_sr3000_25hz, scene: run_sr3000_25hz.yaml, seed: 73, stages: [decode, tracking], calibration_from: trackline_sr3000}
  - {name: jog_cross_25hz, scene: jog_cross_25hz.yaml, seed: 311, stages: [decode, tracking], calibration_from: trackline_sr3000}
  - {name: retroboard_sr3000, scene: retroboard_sr3000.yaml, seed: 91, stages: [decode]}
  - {name: walk_one_25hz_motion, scene: walk_one_25hz_motion.yaml, seed: 52, stages: [decode, tracking], calibration_from: trackline_sr3000}
  - {name: walk_three_25hz_motion, scene: walk_three_25hz_motion.yaml, seed: 81, stages: [decode, tracking], calibration_from: trackline_sr3000}
  # multipath (one diffuse bounce): an empty corner alone, and the people scenes with it on (~1 s a frame)
  - {name: corner_sr3000, scene: corner_sr3000.yaml, seed: 81, stages: [decode]}
  - {name: walk_one_effects, scene: walk_one_effects.yaml, seed: 51, stages: [decode, tracking], calibration_from: trackline_sr3000}
  - {name: walk_cross_effects, scene: walk_cross_effects.yaml, seed: 61, stages: [decode, tracking], calibration_from: trackline_sr3000}
  - {name: walk_sit_effects, scene: walk_sit_effects.yaml, seed: 71, stages: [decode, tracking], calibration_from: trackline_sr3000}
  # the camera's scattering: a person standing 1.2 m from an SR-3000 before a far wall
  - {name: near_person_sr3000, scene: near_person_sr3000.yaml, seed: 181, stages: [decode]}
