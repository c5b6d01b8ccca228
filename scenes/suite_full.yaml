# The full bench suite: every scene of the design at its full length, every stage.
# Long (tens of minutes on two cores); run it on a cluster with --scheduler or --workers.
name: full
scenes:
  - {name: wall_sr3000, scene: wall_sr3000.yaml, seed: 21, stages: [decode]}
  - {name: trackline_sr3000, scene: trackline_sr3000.yaml, seed: 11, stages: [decode, distance], wall: wall_sr3000}
  - {name: warmup_sr3000, scene: warmup_sr3000.yaml, seed: 31, stages: [decode, warmup]}
  - {name: wall_sr2, scene: wall_sr2.yaml, seed: 21, stages: [decode]}
  - {name: trackline_sr2, scene: trackline_sr2.yaml, seed: 11, stages: [decode, distance], wall: wall_sr2}
  - {name: warmup_sr2, scene: warmup_sr2.yaml, seed: 31, stages: [decode, warmup]}
  - {name: ledfield_sr2, scene: ledfield_sr2.yaml, seed: 41, stages: [geometry]}
  - {name: ledfield_sr3000, scene: ledfield_sr3000.yaml, seed: 41, stages: [geometry]}
  - {name: walk_one, scene: walk_one.yaml, seed: 51, stages: [decode, tracking], calibration_from: trackline_sr3000}
  - {name: walk_one_25hz, scene: walk_one_25hz.yaml, seed: 52, stages: [decode, tracking], calibration_from: trackline_sr3000}
  - {name: walk_cross, scene: walk_cross.yaml, seed: 61, stages: [decode, tracking], calibration_from: trackline_sr3000}
  - {name: walk_sit, scene: walk_sit.yaml, seed: 71, stages: [decode, tracking], calibration_from: trackline_sr3000}
  - {name: walk_three_25hz, scene: walk_three_25hz.yaml, seed: 81, stages: [decode, tracking], calibration_from: trackline_sr3000}
