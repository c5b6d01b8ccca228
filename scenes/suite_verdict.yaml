# The suite the verdict itself is measured on (README "The verdict"): cheap scenes whose
# metrics vary from seed to seed, so that a pool of seeds is affordable on two cores:
#   python -m benchmarks.verdict_power      (false alarms over 20 reruns, injected regressions)
# The distance metrics are measured separately on the track-line pairs (see the README).
name: verdict
seeds: 5
scenes:
  - {name: wall_sr3000, scene: wall_sr3000.yaml, seed: 21, frames: 20, stages: [decode]}
  - {name: walk_one, scene: walk_one.yaml, seed: 51, frames: 20, stages: [decode, tracking],
     methods: [condensation, threshold]}
