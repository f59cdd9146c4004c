# Lanes drawn for this project over map 005 of aws-robotics/aws-robomaker-small-warehouse-world
# (map_rotated.png, 0.05 m, 14.3 × 21.2 m; the map itself is not part of this project: see README.md).
walking_side: left
nodes:
  - { id: WS, x: -3.75, y: -9.0, kind: end }
  - { id: W1, x: -3.75, y: -3.5, kind: intersection }
  - { id: W0, x: -3.75, y: -0.3, kind: intersection }
  - { id: WN, x: -3.75, y: 9.2, kind: end }
  - { id: CS, x: 0.75, y: -9.0, kind: end }
  - { id: C1, x: 0.75, y: -3.5, kind: intersection }
  - { id: C0, x: 0.75, y: -0.3, kind: intersection }
  - { id: C2, x: 0.75, y: 2.2, kind: intersection }
  - { id: CN, x: 0.75, y: 7.2, kind: end }
  - { id: R2, x: 3.65, y: 2.2, kind: intersection }
  - { id: RS, x: 3.65, y: -8.5, kind: end }
  - { id: RE, x: 5.6, y: 2.2, kind: corner }
  - { id: ES, x: 5.6, y: -8.5, kind: end }
corridors:
  - { between: [WS, W1], width: 2.0 }
  - { between: [W1, W0], width: 2.0 }
  - { between: [W0, WN], width: 2.0 }
  - { between: [CS, C1], width: 3.0 }
  - { between: [C1, C0], width: 3.0 }
  - { between: [C0, C2], width: 3.0 }
  - { between: [C2, CN], width: 3.0 }
  - { between: [W1, C1], width: 2.0 }
  - { between: [W0, C0], width: 2.0 }
  - { between: [C2, R2], width: 1.8 }
  - { between: [R2, RE], width: 1.8 }
  - { between: [R2, RS], width: 1.8 }
  - { between: [RE, ES], width: 1.8 }
