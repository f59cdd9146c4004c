walking_side: right
nodes:
  - { id: J1, x: 2.0, y: 2.0, kind: intersection }
  - { id: C2, x: 8.0, y: 2.0, kind: corner }
  - { id: E3, x: 2.0, y: 15.0, kind: end }
lanes:
  - { from: J1, to: C2, width: 2.2 }
corridors:
  - { between: [J1, E3], width: 2.4 }
