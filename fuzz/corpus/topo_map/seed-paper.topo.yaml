# tagalong topological lane map (format: docs/maps.md)
walking_side: left
nodes:
  - { id: C1, x: 5.0, y: 5.0, kind: corner }
  - { id: J1, x: 30.0, y: 5.0, kind: intersection }
  - { id: C2, x: 55.0, y: 5.0, kind: corner }
  - { id: E1, x: 55.0, y: 26.0, kind: end }
  - { id: J2, x: 5.0, y: 20.0, kind: intersection }
  - { id: E2, x: 16.0, y: 20.0, kind: end }
  - { id: J3, x: 30.0, y: 20.0, kind: intersection }
  - { id: C3, x: 45.0, y: 20.0, kind: corner }
  - { id: C4, x: 5.0, y: 34.0, kind: corner }
  - { id: J4, x: 30.0, y: 34.0, kind: intersection }
  - { id: J5, x: 45.0, y: 34.0, kind: intersection }
  - { id: E3, x: 52.0, y: 34.0, kind: end }
corridors:
  - { between: [C1, J1], width: 2.4 }
  - { between: [J1, C2], width: 2.4 }
  - { between: [C2, E1], width: 2.2 }
  - { between: [C1, J2], width: 2.2 }
  - { between: [J2, C4], width: 2.2 }
  - { between: [J2, E2], width: 2.0 }
  - { between: [J1, J3], width: 2.5 }
  - { between: [J3, J4], width: 2.5 }
  - { between: [J3, C3], width: 2.2 }
  - { between: [C3, J5], width: 2.2 }
  - { between: [C4, J4], width: 2.2 }
  - { between: [J4, J5], width: 2.2 }
  - { between: [J5, E3], width: 2.0 }
